"""Exact linearization of the implemented dynamics: a continuous-time state space (A, B, C, D).

``linearize(model, x_op, u_op, outputs)`` differentiates the symbolic model (CasADi
automatic differentiation on the expression graph, derived parameters substituted; never
finite differences) at an operating point and returns a :class:`StateSpace`. Any variant and
formulation: ``elastic`` (articulated body), ``rigid-connecting`` and ``rigid`` in the
``reduced`` and ``expansion`` formulations.

**How the derivatives are taken.** Every formulation solves ``M(q) a = b(x, u)`` (with
multipliers of the rigid connecting ropes in the expansion formulation). With the inverse
dynamics residual ``r(x, u, a) = M(q) a - b(x, u)`` (recursive Newton-Euler with the rope,
spring and external wrenches of the model), the implicit function theorem gives the exact
acceleration derivatives ``da/d(x, u) = -M^-1 dr/d(x, u)`` at the operating acceleration
(``T^T M T`` and ``T^T r`` in group coordinates for ``reduced``; the saddle-point system
``[M G^T; G 0]`` with the Baumgarte-stabilised constraint rows for ``expansion``), and
``M = dr/da``. The derivatives of r, of the kinematic rates and of the outputs are
Jacobian-vector (forward) or vector-Jacobian (reverse, when there are fewer rows than
columns) products (``casadi.jtimes``) of the graph, evaluated on unit seeds: an exact
Jacobian from a derivative graph about twice the model's size, instead of CasADi's full
symbolic Jacobian (about 40 times larger for the paper preset, 4 s to build).

**State coordinates** (``nx - 1`` numbers, no redundant direction): the model state
``x = [r, quat, angles, v, omega, rates]`` is written as

    x = x_op (+) dz,   dz = [dr, delta, d_angles, dv, d_omega, d_rates],
    quat = quat_op * exp(delta / 2)

(quaternion product, ``exp(delta/2) = (cos(|delta|/2), sin(|delta|/2) delta/|delta|)``): delta
is the rotation vector (rad) of the platform relative to its operating attitude, in the
platform frame (a right perturbation, ``R = R_op Exp(delta)``). The inverse is
``delta = 2 log(quat_op^* * quat)`` (:func:`to_local`, :func:`from_local`). Its rate is
``d delta/dt = J_r(delta)^-1 omega`` (omega the platform-frame angular velocity, ``J_r`` the
right Jacobian of SO(3)); at ``delta = 0`` its derivatives are ``-[omega_op]x / 2`` and I.
Every other coordinate is the model's own (deviation from the operating value). The
reduced formulation has group angles and rates; ``expansion`` keeps the full joint
coordinates (see ``reduce``).

The linear model is ``d(dz)/dt = xdot_op + A dz + B du``, ``y = y_op + C dz + D du``;
``xdot_op`` (local coordinates) is zero at an equilibrium.
"""

from __future__ import annotations

import hashlib
import json
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ._version import __version__
from .compiled import Model
from .dynamics.layout import STATE_BLOCK_UNITS
from .dynamics.topology import Topology, constraint_matrix, group_matrix
from .enums import RATE_INPUTS
from .fileio import atomic_write
from .model.errors import ModelError

SX = ca.SX

# ---------------------------------------------------------------------------------- names
STATE_UNITS = {  # the local state: the quaternion replaced by the attitude rotation vector
    ("platform_attitude" if k == "quaternion" else k): ("rad" if k == "quaternion" else u)
    for k, u in STATE_BLOCK_UNITS.items()
}
OUTPUT_UNITS = {
    "body_position": "m",
    "body_rotation": "1",
    "tip_position": "m",
    "tip_rotation": "1",
    "tip_attitude": "rad",
    "tension": "N",
    "rope_length": "m",
    "group_bending": "rad",
    "group_bending_rate": "rad/s",
    "kinetic_energy": "J",
    "spring_energy": "J",
    "rope_energy": "J",
    "linear_momentum": "kg*m/s",
    "angular_momentum": "kg*m^2/s",
    "com": "m",
    **STATE_UNITS,
}
# outputs computed here in addition to the model's output layout
EXTRA_OUTPUTS = ("platform_attitude", "tip_attitude", "group_bending_rate")
#: outputs without a derivative where they switch: max |.| (no derivative at the straight
#: arm) and the contact's least and largest values over the pairs
NONSMOOTH_OUTPUTS = (
    "constraint_violation",
    "body_clearance",
    "min_clearance",
    "closest_pair",
    "max_contact_force",
)
DEFAULT_OUTPUTS = ("group_bending", "group_bending_rate", "tip_position", "tip_attitude")
INPUT_ALIASES = {"l_drive": "drive", "motor_tension": "drive", "l_drive_rate": "drive_rate"}
FORMATS = (".npz", ".mat", ".json")
_ARRAYS = ("A", "B", "C", "D", "x_op", "u_op", "y_op", "xdot_op")
_NAMES = (
    "state_names",
    "state_units",
    "input_names",
    "input_units",
    "output_names",
    "output_units",
)


def _input_units(variant: str) -> dict[str, str]:
    rigid = variant == "rigid"
    return {
        "drive": "N" if rigid else "m",
        "drive_rate": "N/s" if rigid else "m/s",
        "platform_force": "N",
        "platform_torque": "N*m",
        "tip_force": "N",
        "tip_torque": "N*m",
    }


def _scalar_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """One name per scalar of a block: ``name[i]`` or ``name[i,j]`` (row major)."""
    if len(shape) == 2:
        return [f"{name}[{i},{j}]" for i in range(shape[0]) for j in range(shape[1])]
    return [f"{name}[{i}]" for i in range(int(np.prod(shape)))]


# ---------------------------------------------------------------------- attitude chart
def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (w, x, y, z)."""
    wa, va, wb, vb = a[0], a[1:], b[0], b[1:]
    return np.concatenate([[wa * wb - va @ vb], wa * vb + wb * va + np.cross(va, vb)])


def _left_matrix(q: np.ndarray) -> np.ndarray:
    """L(q) with ``q * p = L(q) p``."""
    w, x, y, z = q
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


def quat_exp(delta: np.ndarray) -> np.ndarray:
    """Unit quaternion ``exp(delta/2)`` of the rotation vector ``delta`` (rad)."""
    delta = np.asarray(delta, dtype=float)
    th = float(np.linalg.norm(delta))
    # sin(th/2)/th, by its series below 1e-4 rad (error below 1e-18)
    k = 0.5 - th * th / 48.0 if th < 1e-4 else np.sin(0.5 * th) / th
    return np.concatenate([[np.cos(0.5 * th)], k * delta])


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vector (rad, |.| <= pi) of a quaternion (w, x, y, z), any non-zero norm."""
    q = np.asarray(q, dtype=float) / np.linalg.norm(q)
    if q[0] < 0:
        q = -q
    s = float(np.linalg.norm(q[1:]))
    k = 2.0 / q[0] if s < 1e-8 else 2.0 * np.arctan2(s, q[0]) / s
    return k * q[1:]


def _chart_indices(nx: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the non-attitude entries in x (model state) and in dz (local state)."""
    ix = np.r_[0:3, 7:nx]
    iz = np.r_[0:3, 6 : nx - 1]
    return ix, iz


def to_local(x: np.ndarray, x_op: np.ndarray) -> np.ndarray:
    """Local coordinates ``dz`` (nx - 1) of the model state ``x`` about ``x_op``:
    ``delta = 2 log(quat_op^* * quat)``, every other entry ``x - x_op``. ``x`` may be a
    stack of states (last axis)."""
    x, x_op = np.asarray(x, dtype=float), np.asarray(x_op, dtype=float)
    if x.ndim > 1:
        return np.stack([to_local(row, x_op) for row in x.reshape(-1, x.shape[-1])]).reshape(
            *x.shape[:-1], x.shape[-1] - 1
        )
    ix, iz = _chart_indices(x.size)
    dz = np.zeros(x.size - 1)
    dz[iz] = x[ix] - x_op[ix]
    q_op = x_op[3:7] / np.linalg.norm(x_op[3:7])
    q_op_conj = q_op * np.array([1.0, -1.0, -1.0, -1.0])
    dz[3:6] = quat_log(quat_multiply(q_op_conj, x[3:7] / np.linalg.norm(x[3:7])))
    return dz


def from_local(dz: np.ndarray, x_op: np.ndarray) -> np.ndarray:
    """The model state of the local coordinates ``dz`` about ``x_op`` (inverse of
    :func:`to_local`): ``quat = quat_op * exp(delta/2)``, every other entry ``x_op + dz``."""
    dz, x_op = np.asarray(dz, dtype=float), np.asarray(x_op, dtype=float)
    ix, iz = _chart_indices(x_op.size)
    x = x_op.copy()
    x[ix] = x_op[ix] + dz[iz]
    q_op = x_op[3:7] / np.linalg.norm(x_op[3:7])
    x[3:7] = quat_multiply(q_op, quat_exp(dz[3:6]))
    return x


def _chart_matrices(x_op: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """E = dx/d(dz) and P = d(dz)/dx at the operating point (P E = I)."""
    nx = x_op.size
    ix, iz = _chart_indices(nx)
    q = x_op[3:7]
    lq = _left_matrix(q)
    e = np.zeros((nx, nx - 1))
    e[ix, iz] = 1.0
    e[3:7, 3:6] = 0.5 * lq[:, 1:]
    p = np.zeros((nx - 1, nx))
    p[iz, ix] = 1.0
    p[3:6, 3:7] = 2.0 * lq.T[1:, :]  # L(q^*) = L(q)^T for a unit quaternion
    return e, p


# ------------------------------------------------------------------- symbolic functions
def _dynamics_function(top: Topology) -> ca.Function:
    """``(x, u, p, a, seed) -> (values, J seed or J^T seed)``: values are the kinematic rates
    dq/dt (nq) and the residual r (6 + n_joints); J their Jacobian with respect to (x, u,
    a)."""
    from .compiled import analysis_graph

    sm = analysis_graph(top)
    acc = type(sm.x).sym("a", 6 + top.n_joints)
    values = sm.with_derived(ca.vertcat(sm.kinematic_rates, sm.full_residual(acc)))
    return _seeded("ropearm_linearize_dynamics", [sm.x, sm.u, sm.p, acc], values, [sm.x, sm.u, acc])


def _output_function(top: Topology, block: str) -> ca.Function:
    """``(x, u, p, seed) -> (y_block, J seed)`` of one output block (J with respect to
    (x, u)); ``group_bending_rate`` is the time derivative of ``group_bending``."""
    from .compiled import analysis_graph

    sm = analysis_graph(top)
    if block == "group_bending_rate":
        bending = sm.y[sm.y_layout.slice("group_bending")]
        xdot_q = ca.vertcat(sm.kinematic_rates, type(sm.x).zeros(top.nv, 1))
        expr = ca.jtimes(bending, sm.x, xdot_q)
    else:
        expr = sm.y[sm.y_layout.slice(block)]
    return _seeded(
        f"ropearm_linearize_{block}", [sm.x, sm.u, sm.p], sm.with_derived(expr), [sm.x, sm.u]
    )


def _seeded(name: str, args: list, expr: SX, wrt: list) -> ca.Function:
    """``(x, u, p[, a], seed) -> (expr, J seed)`` (forward mode) or ``(expr, J^T seed)`` (reverse
    mode, when expr has fewer entries than wrt): one Jacobian column or row per seed."""
    wrt = ca.vertcat(*wrt)
    reverse = expr.numel() < wrt.numel()
    seed = type(expr).sym("seed", expr.numel() if reverse else wrt.numel())
    return ca.Function(
        name,
        [*args, seed],
        [expr, ca.jtimes(expr, wrt, seed, reverse)],
        [*("x", "u", "p", "a")[: len(args)], "seed"],
        ["values", "reverse" if reverse else "forward"],
    )


_DIGEST = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:12]
_FUNCTIONS: dict[tuple[str, str], ca.Function] = {}
_LOCK = threading.Lock()


def linearization_function(model: Model, kind: str) -> ca.Function:
    """The AD function ``kind`` (``dynamics`` or an output block name) of the model's
    topology, mapped over the unit seeds (one evaluation per column of the Jacobian in
    forward mode, per row in reverse mode, whichever is fewer).

    Built once per topology and process; also serialised beside the compiled library
    (``analysis/linearize-<source digest>-<kind>.casadi``, a few MB), so a later process
    loads it (0.1 s for the paper preset) instead of building the expression graph again.
    """
    key = (model.built.key, kind)
    with _LOCK:
        if key in _FUNCTIONS:
            return _FUNCTIONS[key]
        path = model.built.directory / "analysis" / f"linearize-{_DIGEST}-{kind}.casadi"
        fun = None
        if path.is_file():
            try:
                fun = ca.Function.load(str(path))
            except RuntimeError:  # unreadable file: rebuild it
                fun = None
        if fun is None:
            top = model.topology
            fun = _dynamics_function(top) if kind == "dynamics" else _output_function(top, kind)
            try:
                path.parent.mkdir(exist_ok=True)
                atomic_write(path, fun.save)
            except OSError:  # a read-only cache: keep it in memory only
                pass
        mapped = fun.map(fun.size1_in(fun.n_in() - 1), "serial")
        _FUNCTIONS[key] = mapped
        return mapped


def _jacobian(fun: ca.Function, *args) -> tuple[np.ndarray, np.ndarray]:
    """Values and the dense Jacobian (every unit seed) of a mapped linearization function."""
    n = fun.size2_in(fun.n_in() - 1)
    values, jac = fun(*args, np.eye(n))
    jac = np.array(jac)
    return np.array(values)[:, 0], jac.T if fun.name_out(1) == "reverse" else jac


# ------------------------------------------------------------------------- state space
@dataclass
class StateSpace:
    """A continuous-time linear model ``d(dz)/dt = xdot_op + A dz + B du``,
    ``y = y_op + C dz + D du`` about an operating point.

    ``dz``: deviation of the local state (``state_names``, units ``state_units``, SI; the
    platform attitude as a rotation vector, see the module docstring); ``du``: deviation of
    the inputs ``input_names`` (model input layout; world frame wrenches); ``y``: the
    outputs ``output_names``. ``x_op`` (model state, nx, with the quaternion), ``u_op``
    (model input vector, every channel of the input layout) and ``y_op`` (the outputs) are
    the operating values; ``xdot_op`` is the local state derivative there (zero at an
    equilibrium). With ``rate_inputs="integrated"`` the reel-in values (``drive[i]``) are
    the last states and their rates the inputs.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    x_op: np.ndarray
    u_op: np.ndarray
    y_op: np.ndarray
    xdot_op: np.ndarray
    state_names: list[str]
    state_units: list[str]
    input_names: list[str]
    input_units: list[str]
    output_names: list[str]
    output_units: list[str]
    metadata: dict = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A (1/s), by decreasing real part."""
        lam = np.linalg.eigvals(self.A)
        return lam[np.lexsort((-lam.imag, -lam.real))]

    def _indices(self, names: list[str], block: str) -> np.ndarray:
        idx = [i for i, n in enumerate(names) if n == block or n.startswith(block + "[")]
        if not idx:
            raise KeyError(f"{block!r}: no such block")
        return np.array(idx)

    def state_index(self, block: str) -> np.ndarray:
        """Indices of the states of ``block`` (for example ``group_angles``)."""
        return self._indices(self.state_names, block)

    def input_index(self, block: str) -> np.ndarray:
        return self._indices(self.input_names, block)

    def output_index(self, block: str) -> np.ndarray:
        return self._indices(self.output_names, block)

    def to_local(self, x: np.ndarray) -> np.ndarray:
        """``dz`` of a model state (or a stack of them) about ``x_op`` (not with integrated
        drive states)."""
        return to_local(x, self.x_op)

    def from_local(self, dz: np.ndarray) -> np.ndarray:
        """The model state of ``dz`` (the first nx - 1 entries) about ``x_op``."""
        return from_local(np.asarray(dz)[: self.x_op.size - 1], self.x_op)

    def summary(self) -> dict:
        lam = self.eigenvalues()
        return {
            **self.metadata,
            "n_states": self.n_states,
            "n_inputs": self.n_inputs,
            "n_outputs": self.n_outputs,
            "max_real_eigenvalue_per_s": float(lam.real.max()) if lam.size else None,
            "n_unstable": int(np.sum(lam.real > 1e-9 * max(1.0, float(np.abs(lam).max())))),
            "equilibrium_residual": float(np.abs(self.xdot_op).max()),
        }

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict:
        """Plain lists and numbers (the JSON file)."""
        out: dict[str, Any] = {k: np.asarray(getattr(self, k)).tolist() for k in _ARRAYS}
        out.update({k: list(getattr(self, k)) for k in _NAMES})
        out["metadata"] = self.metadata
        return out

    def save(self, path: str | Path) -> Path:
        """Write ``.npz`` (numpy), ``.mat`` (MATLAB, scipy.io.savemat: names as cell arrays,
        metadata as a JSON string ``metadata_json``) or ``.json`` by the suffix."""
        path = Path(path)
        suffix = path.suffix.lower()
        arrays = {k: np.asarray(getattr(self, k), dtype=float) for k in _ARRAYS}
        meta = json.dumps(self.metadata)
        if suffix == ".npz":
            names = {k: np.array(getattr(self, k), dtype=str) for k in _NAMES}

            def write(tmp: str) -> None:
                with open(tmp, "wb") as fh:
                    np.savez(fh, **arrays, **names, metadata_json=np.array(meta))

        elif suffix == ".mat":
            import scipy.io

            cells = {k: _cell(getattr(self, k)) for k in _NAMES}

            def write(tmp: str) -> None:
                with open(tmp, "wb") as fh:
                    scipy.io.savemat(fh, {**arrays, **cells, "metadata_json": meta})

        elif suffix == ".json":

            def write(tmp: str) -> None:
                Path(tmp).write_text(json.dumps(self.to_dict()))

        else:
            raise ValueError(f"path: the suffix must be one of {list(FORMATS)}, got {path.name!r}")
        return atomic_write(path, write)

    @classmethod
    def load(cls, path: str | Path) -> StateSpace:
        """Read a file written by :meth:`save`."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".npz":
            with np.load(path, allow_pickle=False) as f:
                raw = {k: f[k] for k in f.files}
            names = {k: [str(s) for s in raw[k].reshape(-1)] for k in _NAMES}
            meta = json.loads(str(raw["metadata_json"]))
        elif suffix == ".mat":
            import scipy.io

            raw = scipy.io.loadmat(path, simplify_cells=True)
            names = {k: _from_cell(raw[k]) for k in _NAMES}
            meta = json.loads(str(raw["metadata_json"]))
        elif suffix == ".json":
            raw = json.loads(path.read_text())
            names = {k: list(raw[k]) for k in _NAMES}
            meta = raw["metadata"]
        else:
            raise ValueError(f"path: the suffix must be one of {list(FORMATS)}, got {path.name!r}")
        nz, nu, ny = (len(names[k]) for k in ("state_names", "input_names", "output_names"))
        shapes = {"A": (nz, nz), "B": (nz, nu), "C": (ny, nz), "D": (ny, nu)}
        arrays = {}
        for k in _ARRAYS:
            a = np.asarray(raw[k], dtype=float)
            arrays[k] = a.reshape(shapes[k]) if k in shapes else a.reshape(-1)
        return cls(**arrays, **names, metadata=meta)

    def to_control(self):
        """This state space as a python-control ``StateSpace`` (continuous time, with the
        state, input and output names). Needs the optional ``control`` package."""
        try:
            import control
        except ImportError as exc:
            raise ImportError(
                "StateSpace.to_control: needs the optional 'control' package "
                "(pip install control); the matrices are A, B, C, D of this object"
            ) from exc
        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            states=list(self.state_names),
            inputs=list(self.input_names),
            outputs=list(self.output_names),
            name=f"ropearm_{self.metadata.get('model', 'model')}",
            remove_useless_states=False,
        )


def _cell(names: list[str]) -> np.ndarray:
    out = np.empty((len(names), 1), dtype=object)
    for i, n in enumerate(names):
        out[i, 0] = n
    return out


def _from_cell(value) -> list[str]:
    if isinstance(value, str):
        return [value]
    return [str(v) for v in np.asarray(value, dtype=object).reshape(-1)]


# ------------------------------------------------------------------------- linearize
def _state_op(model: Model, x_op) -> np.ndarray:
    from .sim.state import check_state, initial_state

    try:
        if x_op is None:
            return initial_state(model)
        if isinstance(x_op, Mapping):
            return initial_state(model, x_op)
        return check_state(model, x_op)
    except ModelError as exc:
        raise ModelError(f"x_op{exc.field.removeprefix('initial_state')}", exc.reason) from None


def _input_op(model: Model, u_op) -> np.ndarray:
    lay = model.u_layout
    u = np.zeros(model.nu)
    if model.variant == "rigid":  # every motor tension at the rope's pretension T0
        u[lay.slice("drive")] = [r.pretension_n for r in model.description.driving_ropes]
    if u_op is None:
        return u
    if isinstance(u_op, Mapping):
        blocks = dict(lay.blocks)
        for key, value in u_op.items():
            name = INPUT_ALIASES.get(key, key)
            if name not in blocks:
                raise ModelError(f"u_op.{key}", f"unknown input; known: {sorted(blocks)}")
            arr = np.asarray(value, dtype=float).reshape(-1)
            sl = lay.slice(name)
            if arr.size != sl.stop - sl.start or not np.all(np.isfinite(arr)):
                raise ModelError(f"u_op.{key}", f"must be {sl.stop - sl.start} finite numbers")
            u[sl] = arr
        return u
    arr = np.asarray(u_op, dtype=float).reshape(-1)
    if arr.size != model.nu or not np.all(np.isfinite(arr)):
        raise ModelError("u_op", f"must be {model.nu} finite numbers, got {arr.size}")
    return arr


def available_outputs(model: Model) -> list[str]:
    """Output names ``linearize`` accepts: the output layout (smooth blocks), the extra
    outputs and the state blocks (``platform_attitude`` instead of the quaternion)."""
    out = [n for n, _ in model.y_layout.blocks if n not in NONSMOOTH_OUTPUTS]
    out += [n for n in EXTRA_OUTPUTS if n not in out]
    out += [n for n, _ in model.x_layout.blocks if n != "quaternion"]
    return out


def _acceleration_jacobian(model: Model, m: np.ndarray, r_xu: np.ndarray) -> np.ndarray:
    """d(state acceleration)/d(x, u) from the mass matrix and the residual Jacobian."""
    top = model.topology
    if top.formulation == "aba":
        return -np.linalg.solve(m, r_xu)
    if top.formulation == "reduced":
        t = group_matrix(top)
        return -np.linalg.solve(t.T @ m @ t, t.T @ r_xu)
    # expansion: M da = -r_xu dxu + G^T dlam, G da = dgamma (Baumgarte rows)
    g = constraint_matrix(top)
    lay = model.p_layout
    alpha = float(model.p[lay.slice("stabilization.alpha")][0])
    beta = float(model.p[lay.slice("stabilization.beta")][0])
    nq = top.nq
    gamma = np.zeros((g.shape[0], r_xu.shape[1]))
    gamma[:, 7:nq] = -beta * g[:, 6:]
    gamma[:, nq : nq + top.nv] = -alpha * g
    minv = np.linalg.solve(m, np.hstack([r_xu, g.T]))
    minv_r, minv_gt = minv[:, : r_xu.shape[1]], minv[:, r_xu.shape[1] :]
    dlam = np.linalg.solve(g @ minv_gt, gamma + g @ minv_r)
    return -minv_r + minv_gt @ dlam


def _attitude_jacobian(rot: np.ndarray, jrot: np.ndarray) -> np.ndarray:
    """Rows of the local rotation vector of a frame with rotation ``rot`` (3x3, to world)
    from the Jacobian ``jrot`` (9 x n) of its row-major rotation matrix: the axial vector
    of ``rot^T dR``."""
    n = jrot.shape[1]
    w = np.einsum("ki,kjn->ijn", rot, jrot.reshape(3, 3, n))
    return 0.5 * np.stack([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])


def linearize(
    model: Model,
    x_op: Any = None,
    u_op: Any = None,
    outputs: Sequence[str] = DEFAULT_OUTPUTS,
    *,
    rate_inputs: str = "tied",
    reduce: bool = False,
) -> StateSpace:
    """The continuous-time state space of ``model`` at an operating point (exact, by AD).

    ``x_op``: model state vector (nx), a mapping of :func:`ropearm.initial_state` fields, or
    None for the straight arm at rest. ``u_op``: model input vector (nu), a mapping by input
    block (``drive``, alias ``l_drive`` / ``motor_tension``; ``drive_rate``; wrenches), or None:
    zero input, and for the ``rigid`` variant every motor tension at its pretension T0 (N).

    ``outputs``: names from :func:`available_outputs`: the model's output blocks
    (``group_bending``, ``tip_position``, ``tension``, ...; world frame), ``tip_attitude``
    (rotation vector of the tip frame relative to its operating attitude, tip frame, rad),
    ``group_bending_rate`` (rad/s), ``platform_attitude`` and the state blocks
    (``position``, ``group_angles``, ...).

    ``rate_inputs``: the model has the drive (reel-in length l_drive in m, or the motor
    tension in N for ``rigid``) and its rate as separate inputs, the rate entering only
    through capstan friction.

    * ``tied`` (default): the inputs are the drive values and the wrenches; the rate channel
      is the drive's derivative and must not enter the dynamics (true without friction and
      for ``rigid``); refused, naming ``rate_inputs``, if it does;
    * ``integrated``: the inputs are the drive rates and the wrenches; the drive values are
      appended to the state as integrators (exact with friction);
    * ``separate``: both channels as independent inputs (the caller keeps them consistent).

    ``reduce`` (expansion formulation only): restrict the state space to the constraint
    manifold ``G q = 0, G v = 0`` (invariant under the Baumgarte-stabilised dynamics, which
    the inputs never leave), in group coordinates: the reduced formulation's linearization.
    Without it the expansion's state keeps the constraint-violating directions, with the
    stabilisation's eigenvalues ``-r`` (double, r = baumgarte_rate) per constraint.
    """
    if not isinstance(model, Model):
        raise TypeError("model: must be a ropearm Model")
    if rate_inputs not in RATE_INPUTS:
        raise ModelError("rate_inputs", f"must be one of {list(RATE_INPUTS)}, got {rate_inputs!r}")
    top = model.topology
    if reduce and top.formulation != "expansion":
        raise ModelError("reduce", "applies to the expansion formulation only")
    if isinstance(outputs, str):
        raise ModelError("outputs", "must be a list of output names, not a string")
    outputs = list(outputs)
    known = available_outputs(model)
    for name in outputs:
        if name in NONSMOOTH_OUTPUTS:
            raise ModelError("outputs", f"{name!r} is a max of absolute values: not smooth")
        if name not in known:
            raise ModelError("outputs", f"unknown output {name!r}; known: {known}")
    if len(set(outputs)) != len(outputs):
        raise ModelError("outputs", "names must not repeat")

    x = _state_op(model, x_op)
    u = _input_op(model, u_op)
    nx, nu, nq = top.nx, model.nu, top.nq
    xdot = np.asarray(model.ode(x, u), dtype=float)
    acc = xdot[nq:]
    if top.formulation == "reduced":
        acc = group_matrix(top) @ acc

    # the dynamics: kinematic rates and accelerations, d/d(x, u), model coordinates
    _, jac = _jacobian(linearization_function(model, "dynamics"), x, u, model.p, acc)
    nxu = nx + nu
    kin_xu, r_xu, m = jac[:nq, :nxu], jac[nq:, :nxu], jac[nq:, nxu:]
    m = 0.5 * (m + m.T)
    j_xu = np.vstack([kin_xu, _acceleration_jacobian(model, m, r_xu)])
    e, p = _chart_matrices(x)
    a_mat = p @ j_xu[:, :nx] @ e
    b_mat = p @ j_xu[:, nx:]

    # outputs
    y_parts, c_parts, d_parts, out_names, out_units = [], [], [], [], []
    state_names = _state_names(model)
    y_layout = dict(model.y_layout.blocks)
    for name in outputs:
        if name in STATE_UNITS:  # a state block: selection rows of the local state
            rows = np.array([i for i, n in enumerate(state_names) if n.startswith(name + "[")])
            c = np.zeros((rows.size, nx - 1))
            c[np.arange(rows.size), rows] = 1.0
            y_parts.append(np.zeros(3) if name == "platform_attitude" else _state_values(x, rows))
            c_parts.append(c)
            d_parts.append(np.zeros((rows.size, nu)))
            shape = (rows.size,)
        elif name == "tip_attitude":
            vals, jy = _jacobian(linearization_function(model, "tip_rotation"), x, u, model.p)
            jatt = _attitude_jacobian(vals.reshape(3, 3), jy)
            y_parts.append(np.zeros(3))
            c_parts.append(jatt[:, :nx] @ e)
            d_parts.append(jatt[:, nx:])
            shape = (3,)
        else:
            vals, jy = _jacobian(linearization_function(model, name), x, u, model.p)
            y_parts.append(vals)
            c_parts.append(jy[:, :nx] @ e)
            d_parts.append(jy[:, nx:])
            shape = y_layout.get(name, (top.n_groups, 2))  # group_bending_rate: as bending
        names = _scalar_names(name, shape)
        out_names += names
        out_units += [OUTPUT_UNITS[name]] * len(names)
    c_mat = np.vstack(c_parts) if c_parts else np.zeros((0, nx - 1))
    d_mat = np.vstack(d_parts) if d_parts else np.zeros((0, nu))
    y_op = np.concatenate(y_parts) if y_parts else np.zeros(0)

    # inputs
    units = _input_units(model.variant)
    in_names, in_units = [], []
    for name, shape in model.u_layout.blocks:
        in_names += _scalar_names(name, shape)
        in_units += [units[name]] * int(np.prod(shape))
    in_names, in_units = np.array(in_names), np.array(in_units)
    drive, rate = model.u_layout.slice("drive"), model.u_layout.slice("drive_rate")
    keep = np.ones(nu, dtype=bool)
    st_names, st_units = state_names, _state_units(model)
    zdot = p @ xdot
    if rate_inputs == "tied":
        if np.any(b_mat[:, rate] != 0.0) or np.any(d_mat[:, rate] != 0.0):
            raise ModelError(
                "rate_inputs",
                "the drive rate enters this model (capstan friction), so tying it to the "
                "drive's derivative is not a proper state space; use 'integrated' (drive "
                "values as states, rates as inputs) or 'separate'",
            )
        keep[rate] = False
    elif rate_inputs == "integrated":
        nr = top.n_ropes
        b_drive, d_drive = b_mat[:, drive], d_mat[:, drive]
        a_mat = np.block([[a_mat, b_drive], [np.zeros((nr, nx - 1 + nr))]])
        b_mat = np.vstack([b_mat, np.zeros((nr, nu))])
        b_mat[nx - 1 + np.arange(nr), np.arange(rate.start, rate.stop)] = 1.0
        c_mat = np.hstack([c_mat, d_drive])
        st_names = [*st_names, *(str(s) for s in in_names[drive])]
        st_units = [*st_units, *(str(s) for s in in_units[drive])]
        zdot = np.concatenate([zdot, u[rate]])
        keep[drive] = False
    b_mat, d_mat = b_mat[:, keep], d_mat[:, keep]
    in_names, in_units = [str(s) for s in in_names[keep]], [str(s) for s in in_units[keep]]

    if reduce:
        tz, st_names = _manifold_basis(model, x, st_names, rate_inputs == "integrated")
        left = np.linalg.pinv(tz)
        a_mat, b_mat, c_mat = left @ a_mat @ tz, left @ b_mat, c_mat @ tz
        zdot = left @ zdot
        st_units = [st_units[i] for i in np.argmax(np.abs(tz), axis=0)]
    meta = {
        "model": model.name,
        "variant": top.variant,
        "formulation": top.formulation,
        "library_key": model.built.key,
        "attitude": "rotation vector delta, quat = quat_op * exp(delta/2) (platform frame)",
        "rate_inputs": rate_inputs,
        "reduced_to_constraint_manifold": bool(reduce),
        "ropearm_version": __version__,
    }
    return StateSpace(
        A=a_mat,
        B=b_mat,
        C=c_mat,
        D=d_mat,
        x_op=x,
        u_op=u,
        y_op=y_op,
        xdot_op=zdot,
        state_names=list(st_names),
        state_units=list(st_units),
        input_names=in_names,
        input_units=in_units,
        output_names=out_names,
        output_units=out_units,
        metadata=meta,
    )


def _state_values(x: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Model-state values of local rows (not the attitude): local index j >= 6 is x[j + 1]."""
    return x[np.where(rows >= 6, rows + 1, rows)]


def _state_blocks(model: Model) -> list[tuple[str, tuple[int, ...]]]:
    return [
        ("platform_attitude", (3,)) if name == "quaternion" else (name, shape)
        for name, shape in model.x_layout.blocks
    ]


def _state_names(model: Model) -> list[str]:
    return [n for name, shape in _state_blocks(model) for n in _scalar_names(name, shape)]


def _state_units(model: Model) -> list[str]:
    return [
        STATE_UNITS[name]
        for name, shape in _state_blocks(model)
        for _ in range(int(np.prod(shape)))
    ]


def _manifold_basis(
    model: Model, x: np.ndarray, names: list[str], integrated: bool
) -> tuple[np.ndarray, list[str]]:
    """Basis T_z of the constraint manifold (group coordinates) in the local expansion state
    and the state names in group coordinates."""
    top = model.topology
    g = constraint_matrix(top)
    nq = top.nq
    scale = max(1.0, float(np.abs(x).max()))
    if (
        np.abs(g[:, 6:] @ x[7:nq]).max(initial=0.0) > 1e-9 * scale
        or np.abs(g @ x[nq:]).max(initial=0.0) > 1e-9 * scale
    ):
        raise ModelError("x_op", "reduce needs an operating point with every group's joints equal")
    tj = group_matrix(top)[6:, 6:]
    nj, ng2 = tj.shape
    blocks = [np.eye(6), tj, np.eye(6), tj]
    extra = len(names) - (12 + 2 * nj)
    if integrated:
        blocks.append(np.eye(extra))
    rows = sum(b.shape[0] for b in blocks)
    cols = sum(b.shape[1] for b in blocks)
    tz = np.zeros((rows, cols))
    r = c = 0
    for b in blocks:
        tz[r : r + b.shape[0], c : c + b.shape[1]] = b
        r, c = r + b.shape[0], c + b.shape[1]
    new = (
        names[:6]
        + _scalar_names("group_angles", (ng2,))
        + names[6 + nj : 12 + nj]
        + _scalar_names("group_rates", (ng2,))
        + names[12 + 2 * nj :]
    )
    return tz, new

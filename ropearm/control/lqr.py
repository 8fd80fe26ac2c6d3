"""LQR design of a motor feedback on the linearization with the platform free (issue 14).

``lqr(model, q_weights, r_weights, sensors=...)`` designs the linear feedback
``u_drive = u_ff(t) - K (y - y_op)`` on named sensor outputs (default the group bending angles
and their rates) that the compiled loop evaluates (``feedback`` in the inputs JSON).

**Shape subsystem.** The ropes' forces are internal: they cannot move the free-floating
system's centre of mass or change its momentum, and the dynamics do not depend on the
platform's position and attitude (cyclic coordinates). At an operating point at rest the
linearized state ``dz = [dr, delta, q_s, v_p, qd_s]`` (platform position and rotation vector,
shape coordinates, platform twist, shape rates) therefore has the invariant subspace of zero
momentum deviation, ``M_pp v_p + M_ps qd_s = 0``, on which

    v_p = -M_pp^-1 M_ps qd_s        (M the mass matrix: platform / shape blocks)

and the shape state ``s = [q_s, qd_s]`` evolves on its own: ``ds/dt = A_s s + B_s du`` with
``A_s = P_s A E_s``, ``B_s = P_s B_drive`` (E_s embeds s into dz with the eliminated platform
twist and zero pose, P_s selects the shape rows). The LQR is designed there; the full
linearization closed by the same gain has the shape poles plus zeros (the pose drift and the
conserved momentum).

**Sensors.** With group coordinates (rigid / rigid-connecting, the reduced formulation, or the
expansion reduced to its constraint manifold) the sensors group_bending and its rate are an
invertible map of s (``links per group x group angle``), so ``K_y = K_s C_s^-1`` is exact. In
full joint coordinates (elastic) they are not: ``K_y = K_s C_s^+`` (least squares, the closest
output feedback to the state feedback), whose closed loop is checked and refused if unstable.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg as sla

from ..compiled import Model
from ..dynamics.topology import group_matrix
from ..linearize import StateSpace, linearize
from ..model.errors import ModelError

#: the default sensors of a design
SENSORS = ("group_bending", "group_bending_rate")
#: the sensor blocks a design may use (:mod:`.sensors`, also outputs of the linearization)
DESIGN_SENSORS = ("group_bending", "group_bending_rate", "joint_angles", "joint_rates")
EXAMPLE2_MIN_TENSION_N = 10.0


@dataclass
class LqrDesign:
    """A feedback design. ``K`` (n_drive x n_y) acts on the sensors ``sensor_labels`` (units
    ``sensor_units``): ``du = -K (y - y_op)``; ``K_shape`` the state feedback on the shape
    state ``shape_state_names``. ``poles``: closed-loop poles of the shape subsystem (1/s;
    for a digital design the z-plane poles are in ``poles_z`` and ``poles = log(z)/T``);
    ``open_loop_unstable``: the open-loop poles with a positive real part; ``full_poles``: the
    eigenvalues of the full linearization closed by K (the shape poles plus
    ``n_zero_modes`` zeros). ``exact``: the sensors are an invertible map of the shape
    state (else output feedback through the least-squares map)."""

    K: np.ndarray
    sensors: tuple[str, ...]
    sensor_labels: list[str]
    sensor_units: list[str]
    input_labels: list[str]
    input_units: list[str]
    K_shape: np.ndarray
    shape_state_names: list[str]
    A_s: np.ndarray
    B_s: np.ndarray
    C_s: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    P: np.ndarray
    K0: np.ndarray
    poles: np.ndarray
    poles_z: np.ndarray | None
    open_loop_poles: np.ndarray
    full_poles: np.ndarray
    n_zero_modes: int
    exact: bool
    period_s: float | None
    drive_min: float | None
    u_drive_op: np.ndarray
    y_op: np.ndarray
    state_space: StateSpace
    embedding: np.ndarray
    method: str
    model_variant: str
    settings: dict = field(default_factory=dict)

    @property
    def open_loop_unstable(self) -> np.ndarray:
        ol = self.open_loop_poles
        return ol[ol.real > 1e-9 * max(1.0, float(np.max(np.abs(ol), initial=0.0)))]

    @property
    def max_pole_magnitude(self) -> float:
        return float(np.max(np.abs(self.poles)))

    @property
    def slowest_decay_per_s(self) -> float:
        return float(-np.max(self.poles.real))

    def closed_loop_full(self) -> np.ndarray:
        """A - B_drive K C_y of the full linearization (local state)."""
        ss = self.state_space
        return ss.A - ss.B[:, _drive_columns(ss)] @ self.K @ _sensor_rows(ss, self)

    def feedback_inputs(
        self,
        u_ff: float | Sequence[float] | None = None,
        drive_min: float | None = None,
        drive_max: float | None = None,
    ) -> dict:
        """The inputs JSON of the law: ``{"motor_tension" (rigid) or "l_drive": u_ff,
        "feedback": {...}}``. ``u_ff``: the feedforward drive (one number for every rope or
        one per rope; default the operating point's, T0 for the rigid model)."""
        n = self.K.shape[0]
        if u_ff is None:
            ff = self.u_drive_op.copy()
        else:
            ff = np.broadcast_to(np.asarray(u_ff, dtype=float), (n,)).copy()
        if not np.all(np.isfinite(ff)):
            raise ModelError("u_ff", "must be finite")
        lo = self.drive_min if drive_min is None else float(drive_min)
        key = "motor_tension" if self.model_variant == "rigid" else "l_drive"
        return {
            key: [float(v) for v in ff],
            "feedback": {
                "sensors": list(self.sensors),
                "gain": [[float(v) for v in row] for row in self.K],
                "y_op": None,
                "period_s": self.period_s,
                "drive_min": None if lo is None else float(lo),
                "drive_max": None if drive_max is None else float(drive_max),
            },
        }

    def simulate_linear(
        self, x0_disturbance: Any, t_end: float, dt: float | None = None
    ) -> dict[str, np.ndarray]:
        """The LINEAR closed loop (full linearization, unclamped) from a disturbance: a model
        state vector, a mapping of ``ropearm.initial_state`` fields, or a local state dz.
        Returns times, dz, sensors y (absolute) and the drive u_ff - K (y - y_op)."""
        ss = self.state_space
        dz0 = _disturbance(self, x0_disturbance)
        t_end = float(t_end)
        if not (np.isfinite(t_end) and t_end > 0):
            raise ModelError("t_end", f"must be > 0, got {t_end}")
        cy = _sensor_rows(ss, self)
        bd = ss.B[:, _drive_columns(ss)]
        if self.period_s is None:
            h = min(0.01, t_end / 100) if dt is None else float(dt)
            phi = sla.expm(self.closed_loop_full() * h)
            n = int(np.ceil(t_end / h - 1e-9))
            zs = np.empty((n + 1, dz0.size))
            zs[0] = dz0
            for k in range(n):
                zs[k + 1] = phi @ zs[k]
            du = -(self.K @ (cy @ zs.T)).T
        else:
            per = self.period_s
            sub = max(1, round(per / (0.01 if dt is None else float(dt))))
            h = per / sub
            phi, gam = _zoh(ss.A, bd, h)
            n = int(np.ceil(t_end / h - 1e-9))
            zs = np.empty((n + 1, dz0.size))
            du = np.empty((n + 1, bd.shape[1]))
            zs[0] = dz0
            hold = -self.K @ (cy @ dz0)
            for k in range(n):
                if k % sub == 0:
                    hold = -self.K @ (cy @ zs[k])
                du[k] = hold
                zs[k + 1] = phi @ zs[k] + gam @ hold
            du[n] = -self.K @ (cy @ zs[n]) if n % sub == 0 else hold
        t = h * np.arange(zs.shape[0])
        y = self.y_op + (cy @ zs.T).T
        return {"t": t, "dz": zs, "y": y, "u": self.u_drive_op + du}

    def tension_range(
        self, x0_disturbance: Any, t_end: float, dt: float | None = None, tol: float = 1e-6
    ) -> dict:
        """The drive range (N for the rigid model, m for the elastic) the law needs for the
        stated initial disturbance, from the LINEAR closed loop (unclamped): min/max of
        ``u_ff - K (y - y_op)`` over [0, t_end], with the largest |group bending| at the end
        and the time after which it stays below ``tol``. The nonlinear check is the compiled
        loop (``ropearm.simulate`` with :meth:`feedback_inputs`)."""
        run = self.simulate_linear(x0_disturbance, t_end, dt)
        u, t = run["u"], run["t"]
        labels = self.sensor_labels
        bend = np.array([i for i, s in enumerate(labels) if s.startswith("group_bending[")])
        out = {
            "min": float(u.min()),
            "max": float(u.max()),
            "min_per_rope": u.min(axis=0).tolist(),
            "max_per_rope": u.max(axis=0).tolist(),
            "units": self.input_units[0] if self.input_units else "",
            "t_end_s": float(t[-1]),
        }
        if bend.size:
            mag = np.max(np.abs(run["y"][:, bend] - self.y_op[bend]), axis=1)
            above = np.nonzero(mag >= tol)[0]
            out["max_group_bending_rad"] = float(mag.max())
            out["final_max_group_bending_rad"] = float(mag[-1])
            out["settling_time_s"] = float(t[above[-1] + 1]) if above.size else 0.0
            if above.size and above[-1] + 1 >= t.size:
                out["settling_time_s"] = float("inf")
        return out

    def summary(self) -> dict:
        return {
            "method": self.method,
            "sensors": list(self.sensors),
            "exact_sensor_map": self.exact,
            "period_s": self.period_s,
            "poles_max_abs_per_s": self.max_pole_magnitude,
            "slowest_decay_per_s": self.slowest_decay_per_s,
            "n_open_loop_unstable": int(self.open_loop_unstable.size),
            "fastest_open_loop_growth_per_s": float(
                np.max(self.open_loop_unstable.real, initial=0.0)
            ),
            **self.settings,
        }


# ------------------------------------------------------------------------------ helpers
def _drive_columns(ss: StateSpace) -> np.ndarray:
    return ss.input_index("drive")


def _sensor_rows(ss: StateSpace, design: LqrDesign) -> np.ndarray:
    return np.vstack([ss.C[ss.output_index(s)] for s in design.sensors])


def _disturbance(design: LqrDesign, x0: Any) -> np.ndarray:
    from ..sim.state import initial_state

    ss = design.state_space
    model_nx = ss.x_op.size
    if isinstance(x0, Mapping):
        return ss.to_local(initial_state(_model_of(design), dict(x0)))
    arr = np.asarray(x0, dtype=float).reshape(-1)
    if not np.all(np.isfinite(arr)):
        raise ModelError("x0_disturbance", "must be finite")
    if arr.size == model_nx:
        return ss.to_local(arr)
    if arr.size == ss.n_states:
        return arr
    raise ModelError(
        "x0_disturbance",
        f"must be a mapping of initial_state fields, a model state ({model_nx} values) or a "
        f"local state ({ss.n_states} values); got {arr.size} values",
    )


def _model_of(design: LqrDesign) -> Model:
    return design.settings["_model"]


def _zoh(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a * h, b * h
    e = sla.expm(big)
    return e[:n, :n], e[:n, n:]


def _weights(name: str, value: Any, n: int, labels: list[str], positive: bool) -> np.ndarray:
    """A diagonal weight: a scalar, one value per entry, or (q_weights) a mapping
    ``{"angles": .., "rates": ..}`` of scalars or per-coordinate lists."""
    if isinstance(value, Mapping):
        unknown = set(value) - {"angles", "rates"}
        if unknown or name != "q_weights":
            raise ModelError(name, f"mapping keys must be 'angles' and 'rates', got {list(value)}")
        half = n // 2
        parts = [
            _weights(
                f"{name}.{k}", value.get(k, 0.0), half, labels[i * half : (i + 1) * half], positive
            )
            for i, k in enumerate(("angles", "rates"))
        ]
        return np.concatenate(parts)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(name, f"must be a number or a list of numbers ({exc})") from None
    if arr.ndim == 2 and name == "q_weights":  # a full symmetric positive semidefinite matrix
        if arr.shape != (n, n):
            raise ModelError(name, f"a matrix must be {n} x {n}, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ModelError(name, "must be finite (no NaN or infinity)")
        if np.max(np.abs(arr - arr.T)) > 1e-12 * max(1.0, float(np.max(np.abs(arr)))):
            raise ModelError(name, "a matrix must be symmetric")
        if np.min(np.linalg.eigvalsh(arr)) < -1e-12 * max(1.0, float(np.max(np.abs(arr)))):
            raise ModelError(name, "a matrix must be positive semidefinite")
        return arr
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.ndim != 1 or arr.size != n:
        raise ModelError(
            name, f"must be a number or {n} numbers ({', '.join(labels)}), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ModelError(name, "must be finite (no NaN or infinity)")
    if positive and np.any(arr <= 0):
        raise ModelError(name, f"must be > 0 (R positive definite), got min {arr.min()}")
    if np.any(arr < 0):
        raise ModelError(name, f"must be >= 0, got min {arr.min()}")
    return arr


def _shape_indices(names: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Local-state indices: platform pose (6), shape angles, platform twist (6), shape rates."""
    idx = {
        k: [i for i, n in enumerate(names) if n.startswith(k + "[")]
        for k in (
            "position",
            "platform_attitude",
            "linear_velocity",
            "angular_velocity",
            "joint_angles",
            "group_angles",
            "joint_rates",
            "group_rates",
        )
    }
    pose = np.array(idx["position"] + idx["platform_attitude"])
    twist = np.array(idx["linear_velocity"] + idx["angular_velocity"])
    q = np.array(idx["group_angles"] or idx["joint_angles"])
    qd = np.array(idx["group_rates"] or idx["joint_rates"])
    if len(names) != pose.size + twist.size + q.size + qd.size:
        raise ModelError("model", f"unexpected linear state layout: {names}")
    return pose, q, twist, qd


def _mass_in_shape_coordinates(model: Model, x_op: np.ndarray, n_shape: int) -> np.ndarray:
    """The mass matrix (kg, kg m, kg m^2) at ``x_op`` on [platform twist (6), shape rates]:
    joint coordinates, or group coordinates ``T^T M T`` when the model has them."""
    from ..modal import mass_matrix

    mass = mass_matrix(
        model.with_variant("elastic") if model.variant != "elastic" else model,
        _full_state(model, x_op),
    )
    if n_shape != mass.shape[0] - 6:  # group coordinates
        t = group_matrix(model.topology)
        mass = t.T @ mass @ t
    return mass


def shape_subsystem(
    model: Model, sensors: Sequence[str] = SENSORS, *, x_op: Any = None, u_op: Any = None
) -> tuple[StateSpace, np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """The linearization ``ss`` (platform free; the expansion formulation reduced to its
    constraint manifold), the embedding ``E_s`` of the shape state into the local state (zero
    platform pose, platform twist ``-M_pp^-1 M_ps qd_s``: zero momentum), the shape system
    ``A_s = P_s A E_s``, ``B_s = P_s B_drive`` and the shape state names."""
    top = model.topology
    ss = linearize(model, x_op, u_op, outputs=sensors, reduce=top.formulation == "expansion")
    names = ss.state_names
    pose, iq, twist, iqd = _shape_indices(names)
    nz, ns2 = ss.n_states, iq.size
    scale = max(1.0, float(np.max(np.abs(ss.A))))
    if (
        np.max(np.abs(ss.x_op[top.nq :]), initial=0.0) > 0
        or np.max(np.abs(ss.xdot_op)) > 1e-9 * scale
    ):
        raise ModelError(
            "x_op",
            "the design needs an equilibrium at rest (zero velocities, zero acceleration): "
            f"largest state derivative {np.max(np.abs(ss.xdot_op)):.3g}; balance it with u_op",
        )
    if np.max(np.abs(ss.A[:, pose]), initial=0.0) > 1e-9 * scale:
        raise ModelError("model", "the platform pose is not cyclic here (external fields?)")

    mass = _mass_in_shape_coordinates(model, ss.x_op, ns2)
    m_pp, m_ps = mass[:6, :6], mass[:6, 6:]
    elim = -np.linalg.solve(m_pp, m_ps)  # v_p = elim qd_s
    e_s = np.zeros((nz, 2 * ns2))
    e_s[iq, np.arange(ns2)] = 1.0
    e_s[iqd, ns2 + np.arange(ns2)] = 1.0
    e_s[twist, ns2:] = elim
    rows = np.r_[iq, iqd]
    drive = _drive_columns(ss)
    a_s = ss.A[rows] @ e_s
    b_s = ss.B[rows][:, drive]
    return ss, e_s, a_s, b_s, [names[i] for i in rows]


def bandwidth_weights(
    model: Model, omega_rad_s: float, zeta: float = 0.7, r_weights: Any = 1.0, **kw: Any
) -> np.ndarray:
    """A full state weight that, with ``cancel_stiffness=True`` and the same ``r_weights``,
    closes every shape mode at the same poles ``s^2 + 2 zeta omega s + omega^2``:
    ``Q = blockdiag(omega^4 G, (4 zeta^2 - 2) omega^2 G)``, ``G = (B2 R^-1 B2^T)^-1`` (B2 the
    acceleration rows of B_s; needs every shape coordinate actuated, zeta >= 1/sqrt(2))."""
    omega, zeta = float(omega_rad_s), float(zeta)
    if not (np.isfinite(omega) and omega > 0):
        raise ModelError("omega_rad_s", f"must be > 0, got {omega}")
    if not (np.isfinite(zeta) and zeta >= 0.5**0.5):
        raise ModelError("zeta", f"must be >= 1/sqrt(2) (a non-negative rate weight), got {zeta}")
    _, _, a_s, b_s, _ = shape_subsystem(model, **kw)
    n = a_s.shape[0] // 2
    r = _weights(
        "r_weights", r_weights, b_s.shape[1], [f"drive[{i}]" for i in range(b_s.shape[1])], True
    )
    b2 = b_s[n:]
    gi = b2 @ np.diag(1.0 / r) @ b2.T
    if np.linalg.matrix_rank(gi) < n:
        raise ModelError("model", "bandwidth weights need every shape coordinate actuated")
    g = np.linalg.inv(gi)
    g = 0.5 * (g + g.T)
    q = np.zeros((2 * n, 2 * n))
    q[:n, :n] = omega**4 * g
    q[n:, n:] = (4.0 * zeta**2 - 2.0) * omega**2 * g
    return q


def _energy_matrix(model: Model, ss: StateSpace, a_s: np.ndarray) -> np.ndarray:
    """``Q = blockdiag(K_s, M_s)``: ``s^T Q s / 2`` is the mechanical energy (J) of a shape
    deviation ``s`` above the operating point with the platform free: ``M_s`` the mass matrix
    seen by the shape coordinates at zero momentum (``M_ss - M_sp M_pp^-1 M_ps``), ``K_s =
    -M_s A21`` the stiffness of the linearization. Refused (``q_weights``) when ``K_s`` is not
    positive semidefinite (an unstable operating point, as the rigid arm at constant
    tension: use :func:`bandwidth_weights` there)."""
    n = a_s.shape[0] // 2
    mass = _mass_in_shape_coordinates(model, ss.x_op, n)
    m_pp, m_ps, m_ss = mass[:6, :6], mass[:6, 6:], mass[6:, 6:]
    m_s = m_ss - m_ps.T @ np.linalg.solve(m_pp, m_ps)
    k_s = -m_s @ a_s[n:, :n]
    scale = float(np.max(np.abs(k_s)))
    if np.max(np.abs(k_s - k_s.T)) > 1e-6 * scale:
        raise ModelError(
            "q_weights",
            "'energy' needs a conservative linearization (a symmetric stiffness), "
            f"asymmetry {np.max(np.abs(k_s - k_s.T)) / scale:.2g} relative",
        )
    k_s = 0.5 * (k_s + k_s.T)
    low = float(np.min(np.linalg.eigvalsh(k_s)))
    if low < -1e-9 * scale:
        raise ModelError(
            "q_weights",
            f"'energy' needs a stable operating point: the stiffness has an eigenvalue {low:.4g}"
            " (buckling); use bandwidth_weights and cancel_stiffness for the rigid arm",
        )
    q = np.zeros((2 * n, 2 * n))
    q[:n, :n], q[n:, n:] = k_s, 0.5 * (m_s + m_s.T)
    return q


def energy_weights(model: Model, *, x_op: Any = None, u_op: Any = None) -> np.ndarray:
    """The state weight ``q_weights="energy"`` of :func:`lqr` (J per (rad^2, (rad/s)^2)):
    ``blockdiag(K_s, M_s)``, twice the mechanical energy of a shape deviation above the
    operating point (see :func:`_energy_matrix`)."""
    ss, _, a_s, _, _ = shape_subsystem(model, x_op=x_op, u_op=u_op)
    return _energy_matrix(model, ss, a_s)


# ------------------------------------------------------------------------------- design
def lqr(
    model: Model,
    q_weights: Any,
    r_weights: Any,
    sensors: Sequence[str] = SENSORS,
    *,
    x_op: Any = None,
    u_op: Any = None,
    period_s: float | None = None,
    drive_min: float | None = None,
    cancel_stiffness: bool = False,
) -> LqrDesign:
    """LQR motor feedback on the shape subsystem of the linearization with the platform free.

    ``q_weights``: state weight on the shape state ``[angles, rates]`` (group angles in rad
    and group rates in rad/s in group coordinates; joint angles / rates for the elastic
    model): weights on rad^2 and (rad/s)^2; a number, one per state, or
    ``{"angles": .., "rates": ..}``, a full matrix, or ``"energy"`` (:func:`energy_weights`:
    the cost is twice the vibration energy above the operating point, J; the natural choice
    for damping the elastic arm). ``r_weights``: on every drive input, N^2 (rigid: motor
    tension) or m^2 (elastic: reel-in length); a number or one per rope, > 0.
    ``sensors``: blocks of :data:`DESIGN_SENSORS`; ``["joint_rates"]`` with ``"energy"`` is a
    pure damping law (no angle feedback: it never fights a commanded manoeuvre).
    ``period_s``: None for a continuous law (``solve_continuous_are``), else a digital law
    with zero-order hold designed by ``solve_discrete_are`` on the ZOH-discretised shape
    system (cost ``sum (s^T Q s + u^T R u) period_s``, the continuous cost's Riemann sum).
    ``cancel_stiffness``: first cancel the linearized stiffness of the shape coordinates by a
    static gain ``K0 = B2^+ A21`` on the angles (needs B2 of full row rank: every shape
    coordinate actuated), then the LQR on the neutral plant; ``K = K0 + K_lqr``. An LQR alone
    cannot make the rigid arm's closed-loop poles slower than the mirror images of its
    unstable ones (``|det A_cl| >= |det A|``); this can (see docs/control.md).
    """
    if not isinstance(model, Model):
        raise TypeError("model: must be a ropearm Model")
    if isinstance(sensors, str):
        raise ModelError("sensors", "must be a list of output names, not a string")
    sensors = tuple(sensors)
    if not sensors or len(set(sensors)) != len(sensors):
        raise ModelError("sensors", "must be a non-empty list of distinct output names")
    for s in sensors:
        if s not in DESIGN_SENSORS:
            raise ModelError("sensors", f"unknown sensor {s!r}; known: {list(DESIGN_SENSORS)}")
    if period_s is not None:
        period_s = float(period_s)
        if not (np.isfinite(period_s) and period_s > 0):
            raise ModelError("period_s", f"must be None (continuous) or > 0, got {period_s}")
    if drive_min is not None and not np.isfinite(float(drive_min)):
        raise ModelError("drive_min", "must be finite")

    ss, e_s, a_s, b_s, shape_names = shape_subsystem(model, sensors, x_op=x_op, u_op=u_op)
    top = model.topology
    names = ss.state_names
    _, iq, _, _ = _shape_indices(names)
    ns2 = iq.size
    drive = _drive_columns(ss)
    n_s, n_u = a_s.shape[0], b_s.shape[1]
    if isinstance(q_weights, str):
        if q_weights != "energy":
            raise ModelError("q_weights", f"the only named weight is 'energy', got {q_weights!r}")
        q = _energy_matrix(model, ss, a_s)
    else:
        q = _weights("q_weights", q_weights, n_s, shape_names, positive=False)
    r = _weights("r_weights", r_weights, n_u, [ss.input_names[i] for i in drive], positive=True)
    qm, rm = (q if q.ndim == 2 else np.diag(q)), np.diag(r)

    k0 = np.zeros((n_u, n_s))
    if cancel_stiffness:
        b2, a21 = b_s[ns2:], a_s[ns2:, :ns2]
        if np.linalg.matrix_rank(b2) < ns2:
            raise ModelError(
                "cancel_stiffness",
                f"needs every shape coordinate actuated (rank B2 = {np.linalg.matrix_rank(b2)}"
                f" < {ns2}): use it with group coordinates (rigid variants)",
            )
        k0[:, :ns2] = np.linalg.pinv(b2) @ a21
    a_c = a_s - b_s @ k0
    try:
        if period_s is None:
            p = sla.solve_continuous_are(a_c, b_s, qm, rm)
            k_lqr = np.linalg.solve(rm, b_s.T @ p)
        else:
            phi, gam = _zoh(a_s, b_s, period_s)
            phi = phi - gam @ k0  # the cancellation is sampled and held too
            qd_, rd_ = qm * period_s, rm * period_s
            p = sla.solve_discrete_are(phi, gam, qd_, rd_)
            k_lqr = np.linalg.solve(rd_ + gam.T @ p @ gam, gam.T @ p @ phi)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ModelError(
            "q_weights",
            f"the Riccati equation has no stabilizing solution ({exc}): "
            "weight every unstable direction",
        ) from None
    k_s = k0 + k_lqr

    # the gain on the sensors
    c_s = np.vstack([ss.C[ss.output_index(s)] for s in sensors]) @ e_s
    exact = c_s.shape[0] == n_s and np.linalg.cond(c_s) < 1e10
    k_y = k_s @ (np.linalg.inv(c_s) if exact else np.linalg.pinv(c_s))
    a_cl = a_s - b_s @ k_y @ c_s
    if period_s is None:
        poles, poles_z = np.linalg.eigvals(a_cl), None
        stable = np.max(poles.real) < 0
    else:
        phi_s, gam_s = _zoh(a_s, b_s, period_s)
        poles_z = np.linalg.eigvals(phi_s - gam_s @ k_y @ c_s)
        poles = np.log(poles_z.astype(complex)) / period_s
        stable = np.max(np.abs(poles_z)) < 1
    if not stable:
        raise ModelError(
            "sensors",
            f"the output feedback on {list(sensors)} (least-squares map of the state feedback)"
            " does not stabilize the shape subsystem: largest pole real part "
            f"{np.max(poles.real):.4g} 1/s; change the weights or the sensors",
        )
    order = np.lexsort((poles.imag, poles.real))
    poles = poles[order]
    if poles_z is not None:
        poles_z = poles_z[order]
    bd = ss.B[:, drive]
    full = np.linalg.eigvals(
        ss.A - bd @ k_y @ np.vstack([ss.C[ss.output_index(s)] for s in sensors])
    )
    # the cyclic / momentum directions: the n_full - n_s eigenvalues nearest zero
    n_zero = full.size - n_s
    full = full[np.argsort(np.abs(full))]
    method = (
        (f"digital (DARE, ZOH {period_s:.4g} s)" if period_s else "continuous (CARE)")
        + (" after stiffness cancellation" if cancel_stiffness else "")
        + (", exact sensor map" if exact else ", output feedback by least squares")
    )
    return LqrDesign(
        K=k_y,
        sensors=sensors,
        sensor_labels=[ss.output_names[i] for s in sensors for i in ss.output_index(s)],
        sensor_units=[ss.output_units[i] for s in sensors for i in ss.output_index(s)],
        input_labels=[ss.input_names[i] for i in drive],
        input_units=[ss.input_units[i] for i in drive],
        K_shape=k_s,
        shape_state_names=shape_names,
        A_s=a_s,
        B_s=b_s,
        C_s=c_s,
        Q=qm,
        R=rm,
        P=p,
        K0=k0,
        poles=poles,
        poles_z=poles_z,
        open_loop_poles=np.sort_complex(np.linalg.eigvals(a_s)),
        full_poles=full,
        n_zero_modes=n_zero,
        exact=bool(exact),
        period_s=period_s,
        drive_min=None if drive_min is None else float(drive_min),
        u_drive_op=ss.u_op[model.u_layout.slice("drive")].copy(),
        y_op=ss.y_op.copy(),
        state_space=ss,
        embedding=e_s,
        method=method,
        model_variant=top.variant,
        settings={"_model": model, "cancel_stiffness": bool(cancel_stiffness)},
    )


def _full_state(model: Model, x: np.ndarray) -> np.ndarray:
    """The elastic (full joint) state of a model state (group coordinates expanded)."""
    top = model.topology
    if model.variant == "elastic":
        return x
    el = model.with_variant("elastic")
    nj = el.topology.n_joints
    if top.n_joints == nj and top.nq - 7 == nj:  # already full joint coordinates
        return x
    tj = group_matrix(top)[6:, 6:]
    ng2 = tj.shape[1]
    out = np.zeros(el.nx)
    out[:7] = x[:7]
    out[7 : 7 + nj] = tj @ x[7 : 7 + ng2]
    out[7 + nj : 13 + nj] = x[7 + ng2 : 13 + ng2]
    out[13 + nj :] = tj @ x[13 + ng2 :]
    return out


# --------------------------------------------------------------------- Example 2 design
EXAMPLE2_OMEGA_RAD_S = 4.0
EXAMPLE2_ZETA = 0.8
EXAMPLE2_R_WEIGHT = 1.0  # 1/N^2 on every motor tension


def example2_design(model: Model, t0: float | None = None) -> tuple[LqrDesign, dict]:
    """Numerical Example 2's gain (MODEL.md section 6) for a rigid model: a continuous law
    on group bending and its rate; stiffness cancellation, then the LQR with
    :func:`bandwidth_weights` (omega = 4 rad/s, zeta = 0.8: every pole at
    -3.2 +- 2.4i 1/s, |lambda| dt = 0.4 for RK4 at 0.1 s) and R = 1 N^-2; motor tensions
    clamped at 10 N. ``t0``: the feedforward tension (default each rope's pretension T0).
    Returns the design and its inputs JSON."""
    if model.variant != "rigid":
        raise ModelError("variant", f"Example 2 is the rigid variant, got {model.variant!r}")
    q = bandwidth_weights(model, EXAMPLE2_OMEGA_RAD_S, EXAMPLE2_ZETA, EXAMPLE2_R_WEIGHT)
    design = lqr(
        model, q, EXAMPLE2_R_WEIGHT, drive_min=EXAMPLE2_MIN_TENSION_N, cancel_stiffness=True
    )
    design.settings.update(
        omega_rad_s=EXAMPLE2_OMEGA_RAD_S, zeta=EXAMPLE2_ZETA, r_weight_per_n2=EXAMPLE2_R_WEIGHT
    )
    return design, design.feedback_inputs(t0, drive_min=EXAMPLE2_MIN_TENSION_N)

"""Vibration analysis (paper Sec. 3): natural frequencies and mode shapes at a rest state.

The paper's model: ``M_v = M(q*)`` and ``K_v = K_cv + K_dv`` with ``K_cv = J_theta^T K_c
J_theta`` (connecting ropes: J_theta maps the generalized velocities to the spring angle
differences) and ``K_dv = J_l^T K_d J_l`` (driving ropes: J_l = dl/dq of the rope path
lengths, ``K_d = diag(E_d A_d / l_d)`` with l_d the rope's path length at q*). Coordinates are
the generalized velocities (6 platform twist components in the platform frame, then the joint
rates), so the free-floating system has 6 zero frequencies.

The mass matrix comes from the composite-rigid-body algorithm on the symbolic model (exact,
no finite differences); the tests check it against Pinocchio's CRBA.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.linalg as sla

from .compiled import Model
from .dynamics.topology import Topology, constraint_matrix, group_matrix
from .enums import MODAL_VARIANTS
from .fileio import atomic_write

ZERO_FREQUENCY_HZ = 1e-6


def _build_functions(top: Topology, exact: bool) -> dict[str, ca.Function]:
    from .compiled import analysis_graph

    sm = analysis_graph(top)
    nq = top.nq
    x, u, p = sm.x, sm.u, sm.p
    xdot = sm.with_derived(sm.xdot)
    if exact:
        # exact linearization of the accelerations about a state (tangent coordinates)
        return {"A": ca.Function("A", [x, u, p], [ca.jacobian(xdot[nq:], x)[:, 7:nq], xdot[nq:]])}
    mass = sm.with_derived(sm.mass_matrix())
    lengths = sm.with_derived(sm.y[sm.y_layout.slice("rope_length")])
    return {
        "M": ca.Function("M", [x, p], [mass]),
        "Jl": ca.Function("Jl", [x, u, p], [ca.jacobian(lengths, x)[:, 7:nq], lengths, xdot[nq:]]),
    }


_FUNCTIONS: dict[tuple[str, bool], dict[str, ca.Function]] = {}
_FUNCTIONS_LOCK = threading.Lock()


def analysis_functions(model: Model, exact: bool = False) -> dict[str, ca.Function]:
    """CasADi functions of the vibration analysis for the model's topology.

    The mass-matrix and rope-length Jacobian functions are serialised beside the compiled
    library on first use, so a later process loads them instead of differentiating the graph
    again; the exact linearization (large) is built in memory when asked for.
    """
    key = (model.built.key, exact)
    with _FUNCTIONS_LOCK:
        if key in _FUNCTIONS:
            return _FUNCTIONS[key]
        folder = model.built.directory / "analysis"
        names = ("A",) if exact else ("M", "Jl")
        files = {n: folder / f"{n}.casadi" for n in names}
        if not exact and all(f.is_file() for f in files.values()):
            funcs = {n: ca.Function.load(str(f)) for n, f in files.items()}
        else:
            funcs = _build_functions(model.topology, exact)
            if not exact:
                folder.mkdir(exist_ok=True)
                for n, f in files.items():
                    atomic_write(f, funcs[n].save)
        _FUNCTIONS[key] = funcs
        return funcs


def spring_stiffnesses(model: Model) -> np.ndarray:
    """kc (N*m/rad) of every connecting spring, in the order of ``Topology.coupled_pairs``."""
    groups = model.description.groups
    return np.array(
        [
            groups[g].connecting_rope.stiffness_n_m_per_rad
            for g, _i0, _i1 in model.topology.coupled_pairs()
        ]
    )


@dataclass
class ModalResult:
    """Natural frequencies (Hz, ascending) and mass-normalised mode shapes (columns).

    ``n_zero_modes`` counts the frequencies below 1e-6 Hz; ``n_rigid_body_modes`` the rigid
    motions of the free-floating system among them (6 when the joints are fixed by the
    stiffness, fewer if the coordinates are reduced otherwise); ``rigid_body`` flags each
    mode that is a rigid motion (joint part zero). ``equilibrium_residual`` is the largest
    generalized force at the rest state (N or N*m), ``is_equilibrium`` whether it is below
    what a 1e-9 rad deflection of the stiffest coordinate would produce.
    """

    frequencies_hz: np.ndarray
    modes: np.ndarray
    mass_matrix: np.ndarray
    stiffness_matrix: np.ndarray
    n_zero_modes: int
    n_rigid_body_modes: int
    rigid_body: np.ndarray
    variant: str
    settings: dict = field(default_factory=dict)
    equilibrium_residual: float = 0.0
    is_equilibrium: bool = True
    reduced: ModalResult | None = None

    @property
    def f_max_hz(self) -> float:
        return float(self.frequencies_hz[-1])

    def summary(self) -> dict:
        f = self.frequencies_hz
        nz = self.n_zero_modes
        out = {
            "variant": self.variant,
            **self.settings,
            "frequencies_hz": [float(v) for v in f],
            "f_max_hz": self.f_max_hz,
            "f_min_nonzero_hz": float(f[nz]) if f.size > nz else None,
            "n_zero_modes": nz,
            "n_rigid_body_modes": self.n_rigid_body_modes,
            "n_dof": int(f.size),
            "equilibrium_residual": self.equilibrium_residual,
            "is_equilibrium": self.is_equilibrium,
        }
        if self.reduced is not None:
            out["reduced"] = {
                k: v
                for k, v in self.reduced.summary().items()
                if k not in ("kc_scale", "kd_scale", "exact")
            }
        return out


def _solve(
    mass: np.ndarray,
    stiff: np.ndarray,
    variant: str,
    settings: dict,
    residual: float,
    n_platform: int = 6,
) -> ModalResult:
    mass = 0.5 * (mass + mass.T)
    stiff = 0.5 * (stiff + stiff.T)
    lam, vec = sla.eigh(stiff, mass)
    # tiny eigenvalues of zero-stiffness modes are round-off: clip them before the sqrt
    scale = max(float(np.max(np.abs(lam))), 1.0)
    lam = np.where(np.abs(lam) < 1e-13 * scale, 0.0, lam)
    f = np.sign(lam) * np.sqrt(np.abs(lam)) / (2.0 * np.pi)
    zero = np.abs(f) < ZERO_FREQUENCY_HZ
    joint_part = np.linalg.norm(vec[n_platform:], axis=0)
    total = np.linalg.norm(vec, axis=0)
    rigid = zero & (joint_part <= 1e-8 * total)
    # a degenerate zero eigenspace may mix rigid motions with mechanisms: count its rank
    rigid_space = np.zeros((mass.shape[0], n_platform))
    rigid_space[:n_platform, :n_platform] = np.eye(n_platform)
    n_rigid = n_platform if np.max(np.abs(stiff @ rigid_space)) <= 1e-9 * scale else 0
    tol = 1e-9 * float(np.max(np.abs(np.diag(stiff)))) if stiff.size else 0.0
    return ModalResult(
        f,
        vec,
        mass,
        stiff,
        int(np.sum(zero)),
        n_rigid,
        rigid,
        variant,
        settings,
        residual,
        residual <= max(tol, 1e-12),
    )


def mass_matrix(model: Model, x: np.ndarray | None = None) -> np.ndarray:
    """M(q) (generalized velocity coordinates) at state ``x`` (default: straight, at rest)."""
    from .sim.state import initial_state

    x = initial_state(model) if x is None else np.asarray(x, dtype=float)
    return np.array(analysis_functions(model)["M"](x, model.p))


def stiffness_matrices(model: Model, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The paper's K_cv and K_dv (paper Eq. 29) at the rest state x, and the largest
    generalized force there (N or N*m; zero at an equilibrium)."""
    top = model.topology
    fun = analysis_functions(model)
    u = np.zeros(model.nu)
    jl_q, lengths, acc = (np.array(v) for v in fun["Jl"](x, u, model.p))
    residual = float(np.max(np.abs(mass_matrix(model, x) @ acc.ravel())))
    jt = constraint_matrix(top)
    kcv = jt.T @ np.diag(spring_stiffnesses(model)) @ jt
    jl = np.zeros((top.n_ropes, top.nv))
    jl[:, 6:] = jl_q
    ea = np.array([r.axial_stiffness_n for r in model.description.driving_ropes])
    kdv = jl.T @ np.diag(ea / lengths.ravel()) @ jl
    return kcv, kdv, residual


VARIANTS = MODAL_VARIANTS  # one definition, in ropearm/enums.py


def modal_analysis(
    model: Model,
    x: np.ndarray | None = None,
    *,
    kc_scale: float = 1.0,
    kd_scale: float = 1.0,
    exact: bool = False,
    variant: str = "elastic",
) -> ModalResult:
    """Natural frequencies of ``model`` at the rest state ``x`` (default: straight arm).

    ``variant``: ``elastic`` (``K_v = kc_scale K_cv + kd_scale K_dv``) or ``rigid-connecting``:
    the paper's figure, ``(M_v, K_dv)`` in the full coordinates (K_cv dropped), with the exact
    constrained spectrum in ``reduced`` (each group's joints equal, 6 + 2 n_groups
    coordinates). ``exact`` replaces the paper's K_v by the exact linearization of the
    implemented dynamics (automatic differentiation; it adds the geometric stiffness of the
    rope tensions); the scales do not apply then. Velocities in ``x`` are ignored (at rest).
    """
    from .model import checks as ck
    from .sim.state import check_state, initial_state

    if variant not in VARIANTS:
        raise ValueError(f"variant: must be one of {list(VARIANTS)}, got {variant!r}")
    if model.variant != "elastic":  # M_v and K_v live in the full elastic coordinates
        model = model.with_variant("elastic")
    kc_scale = ck.number("kc_scale", kc_scale, lo=0.0, hi=1e6)
    kd_scale = ck.number("kd_scale", kd_scale, lo=0.0, hi=1e6)
    top = model.topology
    x = initial_state(model) if x is None else check_state(model, x)
    x[top.nq :] = 0.0
    mass = mass_matrix(model, x)
    kcv, kdv, residual = stiffness_matrices(model, x)
    settings = {"kc_scale": kc_scale, "kd_scale": kd_scale, "exact": exact}
    if exact:
        if variant != "elastic":
            raise ValueError("exact: the exact linearization is of the elastic model only")
        da, _ = (
            np.array(v)
            for v in analysis_functions(model, exact=True)["A"](x, np.zeros(model.nu), model.p)
        )
        stiff = np.zeros((top.nv, top.nv))
        stiff[:, 6:] = -(mass @ da)
        out = _solve(mass, stiff, variant, settings, residual)
        paper = _solve(mass, kcv + kdv, variant, settings, residual)
        out.settings["paper_f_max_hz"] = paper.f_max_hz
        out.settings["exact_vs_paper_f_max_rel"] = out.f_max_hz / paper.f_max_hz - 1.0
        return out
    if variant == "elastic":
        return _solve(mass, kc_scale * kcv + kd_scale * kdv, variant, settings, residual)
    out = _solve(mass, kd_scale * kdv, variant, settings, residual)
    t = group_matrix(top)
    out.reduced = _solve(
        t.T @ mass @ t, t.T @ (kd_scale * kdv) @ t, "rigid-connecting-reduced", settings, residual
    )
    return out

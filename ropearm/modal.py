"""Vibration analysis (paper Sec. 3): natural frequencies and mode shapes at a rest state.

The paper's model: ``M_v = M(q*)`` and ``K_v = K_cv + K_dv`` with ``K_cv = J_theta^T K_c
J_theta`` (connecting ropes: J_theta maps the generalized velocities to the spring angle
differences) and ``K_dv = J_l^T K_d J_l`` (driving ropes: J_l = dl/dq of the rope path
lengths, ``K_d = diag(E_d A_d / l_d)`` with l_d the rope's path length at q*). Coordinates are
the generalized velocities (6 platform twist components in the platform frame, then the joint
rates), so the free-floating system has 6 zero frequencies.

The mass matrix is the Hessian of the kinetic energy with respect to the velocities, by
CasADi's automatic differentiation of the symbolic model (no finite differences).
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.linalg as sla

from .compiled import Model
from .dynamics.topology import Topology

RIGID_BODY_TOL_HZ = 1e-6


@functools.lru_cache(maxsize=8)
def _functions(top: Topology) -> dict[str, ca.Function]:
    from .compiled import symbolic_model

    sm = symbolic_model(top)
    nq = top.nq
    x, u, p = sm.x, sm.u, sm.p
    vel = x[nq:]
    ke = sm.with_derived(sm.kinetic_energy)
    y = sm.with_derived(sm.y)
    lengths = y[sm.y_layout.slice("rope_length")]
    angles = x[7:nq]
    xdot = sm.with_derived(sm.xdot)
    return {
        "M": ca.Function("M", [x, p], [ca.hessian(ke, vel)[0]]),
        "Jl": ca.Function("Jl", [x, u, p], [ca.jacobian(lengths, angles), lengths]),
        # exact linearization of the accelerations about a state (tangent coordinates)
        "A": ca.Function(
            "A", [x, u, p], [ca.jacobian(xdot[nq:], angles), ca.jacobian(xdot[nq:], vel), xdot[nq:]]
        ),
    }


def spring_jacobian(top: Topology) -> np.ndarray:
    """J_theta: rows = connecting springs (group, pair, axis), columns = generalized velocities."""
    rows = []
    for links in top.group_links():
        for k0, k1 in itertools.pairwise(links):
            for axis in (0, 1):
                r = np.zeros(top.nv)
                r[6 + 2 * k1 + axis] = 1.0
                r[6 + 2 * k0 + axis] = -1.0
                rows.append(r)
    return np.array(rows).reshape(-1, top.nv)


def spring_stiffnesses(model: Model) -> np.ndarray:
    """kc (N*m/rad) of every connecting spring, in the row order of :func:`spring_jacobian`."""
    out = []
    for g, links in enumerate(model.topology.group_links()):
        kc = model.description.groups[g].connecting_rope.stiffness_n_m_per_rad
        out += [kc] * (2 * (len(links) - 1))
    return np.array(out)


@dataclass
class ModalResult:
    """Natural frequencies (Hz, ascending) and mass-normalised mode shapes (columns)."""

    frequencies_hz: np.ndarray
    modes: np.ndarray
    mass_matrix: np.ndarray
    stiffness_matrix: np.ndarray
    n_rigid_body_modes: int
    variant: str
    settings: dict = field(default_factory=dict)
    equilibrium_residual: float = 0.0

    @property
    def f_max_hz(self) -> float:
        return float(self.frequencies_hz[-1])

    def summary(self) -> dict:
        f = self.frequencies_hz
        return {
            "variant": self.variant,
            **self.settings,
            "frequencies_hz": [float(v) for v in f],
            "f_max_hz": self.f_max_hz,
            "f_min_nonzero_hz": float(f[self.n_rigid_body_modes])
            if f.size > self.n_rigid_body_modes
            else None,
            "n_rigid_body_modes": self.n_rigid_body_modes,
            "n_dof": int(f.size),
            "equilibrium_residual": self.equilibrium_residual,
        }


def _solve(
    mass: np.ndarray, stiff: np.ndarray, variant: str, settings: dict, residual: float
) -> ModalResult:
    mass = 0.5 * (mass + mass.T)
    stiff = 0.5 * (stiff + stiff.T)
    lam, vec = sla.eigh(stiff, mass)
    order = np.argsort(lam)
    lam, vec = lam[order], vec[:, order]
    # tiny negative eigenvalues of rigid-body modes are round-off: clip before the sqrt
    scale = max(float(np.max(np.abs(lam))), 1.0)
    lam = np.where(np.abs(lam) < 1e-12 * scale, 0.0, lam)
    f = np.sign(lam) * np.sqrt(np.abs(lam)) / (2.0 * np.pi)
    n_rigid = int(np.sum(np.abs(f) < RIGID_BODY_TOL_HZ))
    return ModalResult(f, vec, mass, stiff, n_rigid, variant, settings, residual)


def mass_matrix(model: Model, x: np.ndarray | None = None) -> np.ndarray:
    """M(q) (generalized velocity coordinates) at state ``x`` (default: straight, at rest)."""
    from .sim.state import initial_state

    x = initial_state(model) if x is None else np.asarray(x, dtype=float)
    return np.array(_functions(model.topology)["M"](x, model.p))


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

    ``variant``: ``elastic`` (K_cv + K_dv), ``rigid-connecting`` as the paper reports it
    (K_dv alone, full coordinates) or ``rigid-connecting-reduced`` (each group's joints equal,
    reduced to 6 + 2 * n_groups coordinates, the exact constrained spectrum). ``exact`` uses
    the exact linearization of the implemented dynamics (adds the geometric stiffness of the
    pretension) instead of the paper's K_v; scales are not applied then.
    """
    from .sim.state import initial_state

    top = model.topology
    x = initial_state(model) if x is None else np.asarray(x, dtype=float)
    x = x.copy()
    x[top.nq :] = 0.0  # at rest
    fun = _functions(top)
    u = np.zeros(model.nu)
    mass = np.array(fun["M"](x, model.p))
    da, _dv, acc = (np.array(v) for v in fun["A"](x, u, model.p))
    residual = float(np.max(np.abs(mass @ acc.ravel())))
    settings = {"kc_scale": kc_scale, "kd_scale": kd_scale, "exact": exact}
    if exact:
        stiff = np.zeros((top.nv, top.nv))
        stiff[:, 6:] = -(mass @ da)
        if variant != "elastic":
            raise ValueError("variant: exact linearization is available for 'elastic' only")
        return _solve(mass, stiff, "elastic", settings, residual)
    jt = spring_jacobian(top)
    kcv = jt.T @ np.diag(spring_stiffnesses(model)) @ jt
    jl_q, lengths = (np.array(v) for v in fun["Jl"](x, u, model.p))
    jl = np.zeros((top.n_ropes, top.nv))
    jl[:, 6:] = jl_q
    ea = np.array([r.axial_stiffness_n for r in model.description.driving_ropes])
    kdv = jl.T @ np.diag(ea / lengths.ravel()) @ jl
    if variant == "elastic":
        return _solve(mass, kc_scale * kcv + kd_scale * kdv, variant, settings, residual)
    if variant == "rigid-connecting":
        return _solve(mass, kd_scale * kdv, variant, settings, residual)
    if variant == "rigid-connecting-reduced":
        t = group_reduction(top)
        return _solve(t.T @ mass @ t, t.T @ (kd_scale * kdv) @ t, variant, settings, residual)
    raise ValueError(
        "variant: must be 'elastic', 'rigid-connecting' or "
        f"'rigid-connecting-reduced', got {variant!r}"
    )


def group_reduction(top: Topology) -> np.ndarray:
    """T with v = T v_r: 6 platform coordinates, then per group (alpha rate, beta rate) shared
    by every joint of the group."""
    t = np.zeros((top.nv, 6 + 2 * top.n_groups))
    t[:6, :6] = np.eye(6)
    for g, links in enumerate(top.group_links()):
        for k in links:
            for axis in (0, 1):
                t[6 + 2 * k + axis, 6 + 2 * g + axis] = 1.0
    return t

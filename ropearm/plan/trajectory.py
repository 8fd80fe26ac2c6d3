"""The planned trajectory between grid points, its tensions and its drive schedule.

* :func:`interpolate`: the collocation polynomials of every interval evaluated at any time;
* :func:`tension_distribution`: for a motion without tension variables, the platform
  accelerations that conserve momentum and the motor tensions that produce the group
  accelerations with the least change from the pretensions (``min |T - T0|`` subject to
  the group rows of the dynamics; the ropes of a group have one more degree of freedom
  than its two coordinates);
* :func:`drive_tables`: the reel-in of every motor (``PlanningFunctions.reel_in``) on a fine
  grid, as the table signals that ``ropearm.simulate`` takes.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..sim.signals import InputSchedule, Table
from .planning_model import PlanningFunctions
from .transcription import DEGREE, Transcript, radau_matrices

SAMPLES_PER_INTERVAL = 8


def _lagrange(tau: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Values of the Lagrange basis on the points ``tau`` at ``s`` (len(s) x len(tau))."""
    out = np.ones((s.size, tau.size))
    for j in range(tau.size):
        for r in range(tau.size):
            if r != j:
                out[:, j] *= (s - tau[r]) / (tau[j] - tau[r])
    return out


def interpolate(tr: Transcript, times: np.ndarray) -> np.ndarray:
    """The augmented state at ``times`` (s) from the interval polynomials."""
    tau = radau_matrices(DEGREE)[0]
    n = tr.node_times.size - 1
    h = tr.node_times[1] - tr.node_times[0]
    times = np.clip(np.asarray(times, float), tr.node_times[0], tr.node_times[-1])
    k = np.minimum((times - tr.node_times[0]) // h, n - 1).astype(int)
    out = np.empty((times.size, tr.z_nodes.shape[1]))
    for i in np.unique(k):
        sel = k == i
        pts = np.vstack([tr.z_nodes[i], tr.z_col[i * DEGREE : (i + 1) * DEGREE]])
        s = (times[sel] - tr.node_times[i]) / h
        out[sel] = _lagrange(tau, s) @ pts
    return out


def fine_times(tr: Transcript, per_interval: int = SAMPLES_PER_INTERVAL) -> np.ndarray:
    """The grid of the schedule: ``per_interval`` equal steps per interval."""
    n = tr.node_times.size - 1
    return np.linspace(tr.node_times[0], tr.node_times[-1], n * per_interval + 1)


def tension_distribution(fns: PlanningFunctions) -> ca.Function:
    """``(x, qdd) -> (T, platform acceleration)``: momentum-conserving platform
    accelerations (linear m/s^2, angular rad/s^2, platform frame) and the least-change motor
    tensions (N) that produce the group accelerations ``qdd`` (rad/s^2) at state x."""
    x = ca.SX.sym("x", fns.nx)
    qdd = ca.SX.sym("qdd", 2 * fns.n_groups)
    ap = ca.SX.sym("ap", 6)
    tension = ca.SX.sym("T", fns.n_ropes)
    mom = fns.momentum_residual(x, ca.vertcat(ap, qdd))
    m_pp = ca.substitute(ca.jacobian(mom, ap), ap, ca.DM.zeros(6))
    ap_sol = -ca.solve(m_pp, ca.substitute(mom, ap, ca.DM.zeros(6)))
    res = fns.residual(x, tension, ca.vertcat(ap_sol, qdd))[6:]
    b = ca.substitute(ca.jacobian(res, tension), tension, ca.DM.zeros(fns.n_ropes))
    t0 = ca.DM(fns.pretension_n)
    r0 = ca.substitute(res, tension, t0)  # residual at the pretensions
    tens = t0 - ca.mtimes(b.T, ca.solve(ca.mtimes(b, b.T), r0))
    return ca.Function(
        "plan_tension_distribution", [x, qdd], [tens, ap_sol], ["x", "qdd"], ["T", "ap"]
    )


def tensions_at(fns: PlanningFunctions, tr: Transcript, z: np.ndarray) -> np.ndarray:
    """Motor tensions (N) at the augmented states ``z`` (rows): the plan's own where it has
    tension variables, else the least-change distribution."""
    nx, ng2 = fns.nx, 2 * fns.n_groups
    if z.shape[1] > nx + ng2:
        return z[:, nx + ng2 :]
    dist = tension_distribution(fns).map(z.shape[0])
    return np.array(dist(z[:, :nx].T, z[:, nx : nx + ng2].T)[0]).T


def drive_tables(fns: PlanningFunctions, times: np.ndarray, z: np.ndarray, tension: np.ndarray):
    """The reel-in (m) of every motor at ``times`` and the schedule of table signals."""
    reel = fns.reel_in.map(times.size)
    l_drive = np.array(reel(z[:, : fns.nx].T, tension.T)).T
    l_drive[0] = 0.0  # exactly the straight, pretensioned start
    schedule = InputSchedule(
        drive=tuple(
            Table(tuple(float(t) for t in times), tuple(float(v) for v in l_drive[:, r]))
            for r in range(fns.n_ropes)
        ),
        drive_key="l_drive",
    )
    return l_drive, schedule

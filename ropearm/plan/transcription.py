"""Direct collocation of a manoeuvre on the planning model, solved by IPOPT.

The time is cut into ``n`` equal intervals; inside each a degree-3 Radau polynomial
(stiffly accurate) interpolates the augmented state ``z = (x, qdd[, T])``: the planning
state, the group accelerations (rad/s^2) and, with tensions, the motor tensions (N). The
group jerks (rad/s^3) are constant per interval, so the group angles are C2 in time; the
tension rates (N/s) are free at every point. At every collocation point the platform
accelerations are free variables and the dynamics residual is zero: its 6 momentum rows
for the motion alone (``with_tensions`` False: the ropes are internal forces), all its
6 + 2 n_groups rows when the tensions are variables (they produce the motion).

Variables are scaled by the warm start's magnitudes (with floors per kind of quantity) so
that IPOPT works with numbers of order one.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .planning_model import PlanningFunctions

DEGREE = 3
ATTITUDE_FLOOR_RAD = 1e-6  # attitude references never below this
ENERGY_REF_J = 1e-6
TENSION_REF_N = 100.0
THREADS = 2


def radau_matrices(degree: int = DEGREE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points ``tau`` on [0, 1] (0 and the Radau points), the derivative matrix ``C`` (row j:
    the derivative at point j+1 from the values at all points) and the quadrature weights
    ``B`` (at the Radau points) of the Lagrange basis."""
    tau = np.array([0.0, *ca.collocation_points(degree, "radau")])
    c = np.zeros((degree, degree + 1))
    b = np.zeros(degree + 1)
    for j in range(degree + 1):
        poly = np.poly1d([1.0])
        for r in range(degree + 1):
            if r != j:
                poly *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        dp = np.polyder(poly)
        c[:, j] = [dp(t) for t in tau[1:]]
        b[j] = np.polyint(poly)(1.0)
    return tau, c, b[1:]


@dataclass(frozen=True)
class Weights:
    """Objective weights (dimensionless: every term is divided by its reference).

    ``attitude_end``: squared platform rotation at the end / that of the naive path (the
    warm start); ``attitude_path``: its time mean / the naive path's; ``vibration``: kinetic
    energy at the end / 1 uJ; ``effort``: time mean of the squared tension change from the
    pretension / (100 N)^2; ``rate``: time mean of the squared tension rate / (100 N /
    duration)^2; ``jerk``: time mean of the squared group jerk / (the naive path's peak
    jerk)^2. So the naive path scores about 1 in every motion term, and a weight says what a
    relative gain in one term is worth against another.
    """

    attitude_end: float = 1.0
    attitude_path: float = 0.1
    vibration: float = 1.0
    effort: float = 1e-3
    rate: float = 1e-2
    jerk: float = 1.0


@dataclass(frozen=True)
class Limits:
    """Tension (N), motor speed (m/s) and motor acceleration (m/s^2) limits."""

    tension_min_n: float
    tension_max_n: float
    motor_speed_m_s: float
    motor_accel_m_s2: float


@dataclass
class Problem:
    """What the transcription needs besides the planning functions."""

    duration_s: float
    intervals: int
    warm_z: Callable[[np.ndarray], np.ndarray]  # times (s) -> (len, nz) warm-start states
    goal_residual: Callable[[ca.MX], ca.MX]  # final group angles -> zero at the goal
    limits: Limits
    weights: Weights
    jerk_ref: float  # rad/s^3
    attitude_ref_rad: float = 1e-3  # the naive path's rotation at the end
    attitude_path_ref_rad: float = 1e-3  # its root mean square along the way
    with_tensions: bool = True  # False: the motion only (momentum rows, no tension variables)
    angle_bound: np.ndarray | None = None  # |group coordinate| bound (rad per joint)
    max_iter: int = 500
    tol: float = 1e-6


@dataclass
class Transcript:
    """The solved NLP on its grid."""

    node_times: np.ndarray  # (n + 1,) s
    z_nodes: np.ndarray  # (n + 1, nz)
    col_times: np.ndarray  # (n * d,) s
    z_col: np.ndarray  # (n * d, nz)
    platform_acc: np.ndarray  # (n * d, 6)
    jerk: np.ndarray  # (n, 2 n_groups) rad/s^3
    tension_rate: np.ndarray  # (n * d, n_ropes) N/s at the collocation points
    status: str
    success: bool
    iterations: int
    objective: float
    constraint_violation: float
    terms: dict = field(default_factory=dict)
    violations: dict = field(default_factory=dict)
    solve_s: float = 0.0


IterationFn = Callable[[int, float, float], None]


class _Progress(ca.Callback):
    """IPOPT's iterations (number, objective, constraint violation) to a Python function."""

    def __init__(self, nw: int, ng: int, lbg: np.ndarray, ubg: np.ndarray, fn: IterationFn):
        ca.Callback.__init__(self)
        self.nw, self.ng, self.fn = nw, ng, fn
        self.lbg, self.ubg = lbg, ubg
        self.iteration = 0
        self.construct("ropearm_plan_progress", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nw)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        g = np.array(arg[2]).ravel()
        self.fn(self.iteration, float(arg[1]), violation(g, self.lbg, self.ubg))
        self.iteration += 1
        return [0]


def violation(g: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """The largest violation of ``lo <= g <= hi`` (0 when met)."""
    return float(max(np.max(lo - g, initial=0.0), np.max(g - hi, initial=0.0)))


class _Constraints:
    """The constraint rows, their bounds and the name of each row's kind."""

    def __init__(self) -> None:
        self.rows, self.lo, self.hi, self.names = [], [], [], []

    def add(self, name: str, expr, lo, hi) -> None:
        expr = ca.vec(expr)
        n = expr.shape[0]
        self.rows.append(expr)
        self.lo.append(np.broadcast_to(np.asarray(lo, float), (n,)).copy())
        self.hi.append(np.broadcast_to(np.asarray(hi, float), (n,)).copy())
        self.names += [name] * n

    def arrays(self) -> tuple[ca.MX, np.ndarray, np.ndarray, np.ndarray]:
        return (
            ca.vertcat(*self.rows),
            np.concatenate(self.lo),
            np.concatenate(self.hi),
            np.array(self.names),
        )


def state_scales(fns: PlanningFunctions, warm: np.ndarray, nt: int) -> np.ndarray:
    """Scale of every augmented-state component: the warm start's largest magnitude, at
    least a floor per kind of quantity."""
    lay = fns.model.x_layout
    nx, ng2 = fns.nx, 2 * fns.n_groups
    floors = {
        "position": 1e-3,
        "quaternion": 1.0,
        "group_angles": 1e-2,
        "linear_velocity": 1e-4,
        "angular_velocity": 1e-4,
        "group_rates": 1e-3,
    }
    floor = np.empty(nx + ng2 + nt)
    for name, _shape in lay.blocks:
        floor[lay.slice(name)] = floors[name]
    floor[nx : nx + ng2] = 1e-4
    floor[nx + ng2 :] = TENSION_REF_N
    return np.maximum(np.max(np.abs(warm), axis=0), floor)


@dataclass
class _Grid:
    """Sizes, times and scales of one transcription."""

    nx: int
    ng2: int  # group coordinates
    nr: int  # tension variables per point (0 in the motion stage)
    n: int  # intervals
    h: float  # interval length (s)
    node_t: np.ndarray
    col_t: np.ndarray
    warm_nodes: np.ndarray
    warm_col: np.ndarray
    scale: np.ndarray  # of the augmented state
    jerk_s: float
    tdot_s: float
    acc_s: float = 1e-4  # platform accelerations (m/s^2, rad/s^2)

    @property
    def nz(self) -> int:
        return self.nx + self.ng2 + self.nr

    @property
    def npts(self) -> int:
        return self.n * DEGREE


def _grid(fns: PlanningFunctions, prob: Problem) -> _Grid:
    nx, ng2 = fns.nx, 2 * fns.n_groups
    nr = fns.n_ropes if prob.with_tensions else 0
    n, h = prob.intervals, prob.duration_s / prob.intervals
    tau = radau_matrices(DEGREE)[0]
    node_t = np.linspace(0.0, prob.duration_s, n + 1)
    col_t = (node_t[:-1, None] + h * tau[None, 1:]).ravel()
    nz = nx + ng2 + nr
    warm_nodes, warm_col = prob.warm_z(node_t)[:, :nz], prob.warm_z(col_t)[:, :nz]
    return _Grid(
        nx, ng2, nr, n, h, node_t, col_t, warm_nodes, warm_col,
        state_scales(fns, np.vstack([warm_nodes, warm_col]), nr),
        max(prob.jerk_ref, 1e-9), TENSION_REF_N / prob.duration_s,
    )  # fmt: skip


class _Variables:
    """The NLP's variables (scaled symbols) and the physical quantities they stand for."""

    def __init__(self, gr: _Grid) -> None:
        nz, npts = gr.nz, gr.npts
        self.zn_s = ca.MX.sym("zn", nz, gr.n + 1)  # node states
        self.zc_s = ca.MX.sym("zc", nz, npts)  # collocation states
        self.ap_s = ca.MX.sym("ap", 6, npts)  # platform accelerations
        self.jerk_s = ca.MX.sym("jerk", gr.ng2, gr.n)
        self.tdot_s = ca.MX.sym("tdot", gr.nr, npts)
        self.blocks = (self.zn_s, self.zc_s, self.ap_s, self.jerk_s, self.tdot_s)
        self.sizes = [int(b.numel()) for b in self.blocks]
        self.offsets = np.cumsum([0, *self.sizes])
        self.w = ca.vertcat(*(ca.vec(b) for b in self.blocks))
        scale = ca.DM(gr.scale)
        self.zn = self.zn_s * ca.repmat(scale, 1, gr.n + 1)
        zc = self.zc_s * ca.repmat(scale, 1, npts)
        nx, ng2 = gr.nx, gr.ng2
        self.xc, self.qddc, self.tc = zc[:nx, :], zc[nx : nx + ng2, :], zc[nx + ng2 :, :]
        self.acc_c = ca.vertcat(self.ap_s * gr.acc_s, self.qddc)
        self.jerk = self.jerk_s * gr.jerk_s
        self.jerk_c = ca.kron(self.jerk, ca.DM.ones(1, DEGREE))
        self.tdot_c = self.tdot_s * gr.tdot_s
        self.x_end = self.zn[:nx, gr.n]

    def unpack(self, wopt: np.ndarray, gr: _Grid) -> list[np.ndarray]:
        """The solution's blocks in physical units, one row per node / point / interval."""
        part = [wopt[self.offsets[i] : self.offsets[i + 1]] for i in range(5)]
        return [
            part[0].reshape(gr.n + 1, gr.nz) * gr.scale,
            part[1].reshape(gr.npts, gr.nz) * gr.scale,
            part[2].reshape(gr.npts, 6) * gr.acc_s,
            part[3].reshape(gr.n, gr.ng2) * gr.jerk_s,
            part[4].reshape(gr.npts, gr.nr) * gr.tdot_s,
        ]


def _collocation(con: _Constraints, fns: PlanningFunctions, gr: _Grid, v: _Variables) -> None:
    """``sum_r C[j, r] z_r = h dz/dt(t_j)`` at every point, and continuity at the nodes."""
    cmat = radau_matrices(DEGREE)[1]
    kin = fns.kinematics.map(gr.npts)(v.xc)
    zdot = ca.vertcat(kin, v.acc_c, v.jerk_c, v.tdot_c) / ca.DM(gr.scale)
    d = DEGREE
    for k in range(gr.n):
        pts = [v.zn_s[:, k]] + [v.zc_s[:, k * d + j] for j in range(d)]
        for j in range(d):
            lhs = sum(cmat[j, r] * pts[r] for r in range(d + 1))
            con.add("collocation", lhs - gr.h * zdot[:, k * d + j], 0.0, 0.0)
        con.add("continuity", v.zn_s[:, k + 1] - v.zc_s[:, k * d + d - 1], 0.0, 0.0)


def _path(con: _Constraints, fns: PlanningFunctions, prob: Problem, gr: _Grid, v) -> None:
    """The dynamics at every point; with tensions also the motor and capstan limits."""
    npts, lim = gr.npts, prob.limits
    if not prob.with_tensions:
        mom = fns.momentum_residual.map(npts, "thread", THREADS)(v.xc, v.acc_c)
        con.add("dynamics", mom, 0.0, 0.0)
        return
    res = fns.residual.map(npts, "thread", THREADS)(v.xc, v.tc, v.acc_c)
    con.add("dynamics", res, 0.0, 0.0)
    if fns.model.topology.capstan:
        div = fns.division_tension.map(npts, "thread", THREADS)(v.xc, v.tc) / TENSION_REF_N
        con.add(
            "tension", div, lim.tension_min_n / TENSION_REF_N, lim.tension_max_n / TENSION_REF_N
        )
    speed, accel = fns.motor.map(npts, "thread", THREADS)(v.xc, v.tc, v.qddc, v.tdot_c)
    con.add("motor_speed", speed / lim.motor_speed_m_s, -1.0, 1.0)
    con.add("motor_accel", accel / lim.motor_accel_m_s2, -1.0, 1.0)


def _end(con: _Constraints, fns: PlanningFunctions, prob: Problem, gr: _Grid, v) -> None:
    """At the goal and at rest: group rates and accelerations zero."""
    con.add("goal", prob.goal_residual(v.x_end[fns.angle_slice]), 0.0, 0.0)
    con.add("rest", v.zn_s[fns.rate_slice, gr.n], 0.0, 0.0)
    con.add("rest", v.zn_s[gr.nx : gr.nx + gr.ng2, gr.n], 0.0, 0.0)


def _objective_terms(fns: PlanningFunctions, prob: Problem, gr: _Grid, v) -> dict[str, ca.MX]:
    """The dimensionless objective terms (:class:`Weights`)."""
    bq = radau_matrices(DEGREE)[2]
    quad = ca.DM(np.tile(bq, gr.n) * gr.h / prob.duration_s).T  # time mean over the points

    def mean(sq):
        return ca.mtimes(quad, ca.sum1(sq).T)

    att = fns.attitude.map(gr.npts)(v.xc)
    terms = {
        "attitude_end": ca.sumsqr(fns.attitude(v.x_end)) / prob.attitude_ref_rad**2,
        "attitude_path": mean(att**2) / prob.attitude_path_ref_rad**2,
        "vibration": fns.kinetic(v.x_end) / ENERGY_REF_J,
        "effort": ca.MX(0.0),
        "rate": ca.MX(0.0),
        "jerk": ca.sumsqr(v.jerk_s) / gr.n,
    }
    if gr.nr:
        t0 = ca.repmat(ca.DM(fns.pretension_n), 1, gr.npts)
        terms["effort"] = mean((v.tc - t0) ** 2) / TENSION_REF_N**2
        terms["rate"] = mean(v.tdot_s**2)
    return terms


def _bounds(fns: PlanningFunctions, prob: Problem, gr: _Grid, v) -> tuple[np.ndarray, np.ndarray]:
    """The start fixed (straight, at rest, pretensioned); tension and bending bounds; the
    tensions settled at the end."""
    s, nz, offs, lim = gr.scale, gr.nz, v.offsets, prob.limits
    lbw = np.full(offs[-1], -np.inf)
    ubw = np.full(offs[-1], np.inf)
    t_idx = np.arange(gr.nx + gr.ng2, nz)
    a_idx = np.arange(nz)[fns.angle_slice]
    for block, first, count in ((0, 1, gr.n + 1), (1, 0, gr.npts)):
        for k in range(first, count):
            base = offs[block] + k * nz
            lbw[base + t_idx] = lim.tension_min_n / s[t_idx]
            ubw[base + t_idx] = lim.tension_max_n / s[t_idx]
            if prob.angle_bound is not None:
                lbw[base + a_idx] = -prob.angle_bound / s[a_idx]
                ubw[base + a_idx] = prob.angle_bound / s[a_idx]
    lbw[:nz] = ubw[:nz] = gr.warm_nodes[0] / s
    last_tdot = offs[4] + (gr.npts - 1) * gr.nr + np.arange(gr.nr)
    lbw[last_tdot] = ubw[last_tdot] = 0.0
    return lbw, ubw


def _ipopt_options(prob: Problem) -> dict:
    return {
        "ipopt": {
            "hessian_approximation": "exact",
            "max_iter": int(prob.max_iter),
            "tol": float(prob.tol),
            "acceptable_iter": 0,  # converged to tol, or not: no "acceptable" stop
            "print_level": 0,
            "sb": "yes",
            "mu_strategy": "adaptive",
        },
        "print_time": False,
    }


def solve(fns: PlanningFunctions, prob: Problem, progress: IterationFn | None = None) -> Transcript:
    """Transcribe ``prob`` on the planning functions and solve it with IPOPT."""
    gr = _grid(fns, prob)
    v = _Variables(gr)
    con = _Constraints()
    _collocation(con, fns, gr, v)
    _path(con, fns, prob, gr, v)
    _end(con, fns, prob, gr, v)
    terms = _objective_terms(fns, prob, gr, v)
    objective = sum(getattr(prob.weights, k) * t for k, t in terms.items())
    lbw, ubw = _bounds(fns, prob, gr, v)
    g, lbg, ubg, names = con.arrays()
    w0 = np.concatenate(
        [(gr.warm_nodes / gr.scale).ravel(), (gr.warm_col / gr.scale).ravel(),
         np.zeros(sum(v.sizes[2:]))]
    )  # fmt: skip
    opts = _ipopt_options(prob)
    if progress is not None:
        opts["iteration_callback"] = _Progress(v.offsets[-1], g.shape[0], lbg, ubg, progress)
    solver = ca.nlpsol("ropearm_plan", "ipopt", {"x": v.w, "f": objective, "g": g}, opts)
    start = time.perf_counter()
    sol = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
    solve_s = time.perf_counter() - start
    stats = solver.stats()
    wopt, gopt = np.array(sol["x"]).ravel(), np.array(sol["g"]).ravel()
    z_nodes, z_col, platform_acc, jerk, tension_rate = v.unpack(wopt, gr)
    values = ca.Function("terms", [v.w], list(terms.values()))(wopt)
    return Transcript(
        node_times=gr.node_t,
        z_nodes=z_nodes,
        col_times=gr.col_t,
        z_col=z_col,
        platform_acc=platform_acc,
        jerk=jerk,
        tension_rate=tension_rate,
        status=str(stats["return_status"]),
        success=bool(stats["success"]),
        iterations=int(stats["iter_count"]),
        objective=float(sol["f"]),
        constraint_violation=violation(gopt, lbg, ubg),
        terms={k: float(x) for k, x in zip(terms, values, strict=True)},
        violations={
            k: violation(gopt[names == k], lbg[names == k], ubg[names == k])
            for k in dict.fromkeys(names.tolist())
        },
        solve_s=solve_s,
    )

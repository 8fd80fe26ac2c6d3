"""Contact between the arm's capsules and the obstacles (MODEL.md section 7), written once.

One capsule-obstacle pair (:func:`pair_contact`): the signed distance, normal and witness
points of :mod:`.distance`, the relative velocity of the two bodies at the contact point, and
the contact law

* penetration ``delta = -distance`` (m), ``d(delta)/dt = -v_rel . normal`` (m/s);
* normal force ``f_n = max(0, k delta^n (1 + 1.5 c d(delta)/dt))`` (N) for ``delta > 0``,
  else 0: the contact never pulls;
* friction ``f_t = -mu f_n tanh(|v_t| / v_eps) v_t / |v_t|`` (N) with ``v_t`` the tangential
  relative velocity (the capstan law's regularisation);
* potential ``k delta^(n+1) / (n+1)`` (J) for ``delta > 0``, else 0.

The force ``F = f_n normal + f_t`` acts on the arm's body at the contact point (world
frame), half way between the two witness points; a platform-fixed obstacle takes ``-F`` at
the same point, so the pair's wrench is internal and momentum is kept exactly. The normal
force is exactly minus the potential's gradient: the material velocity of the arm's body
along the normal is the same at its witness point and at the contact point (they differ
along the normal).

The last link carries two capsules (its own and the tip's): per obstacle only the deeper of
the two is in contact (:func:`kept_pairs`), so that one body never counts one penetration
twice; the potential is then ``k max(delta_1, delta_2)^(n+1) / (n+1)``, the force still
minus its gradient.

Both graphs (:class:`~.contact_graph.ContactGraph` for the unrolled code,
:class:`~.looped.model.LoopedModel`) map the kernels over the capsules, one call per
obstacle (:func:`capsule_pairs`, :func:`capsule_wrenches`): :func:`pair_kernel` (every pair
exactly: the outputs, the analyses) and, for the exported right-hand side, the same behind
two broad phases with real branches in the C (:func:`obstacle_wrench_kernel`: an obstacle
every capsule's :func:`broad_bound` clears costs one branch, a pair whose bound is positive
one more), so that what cannot touch costs a few flops. The work is O(capsules x
obstacles), the generated code O(kinds of obstacle); the kernels are built once per shape
and frame (cached: a CasADi function is immutable).

Conventions: an obstacle's pose parameters are its local origin and rotation (local to its
frame, row major in the parameter vector), its ``size`` 3-vector that of
:attr:`~ropearm.model.environment.Obstacle.size_vector`; the arm capsule's axis is the
segment ``[a, b]`` given in its body's coordinates.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import casadi as ca

from . import distance as dist
from .spatial import force_to_child

SX = ca.SX

#: the contact law's parameters of one obstacle, in this order (the ``obstacles.*`` blocks
#: of the parameter vector)
LAW = ("stiffness", "exponent", "damping", "friction", "velocity_eps")


class BodyMotion(NamedTuple):
    """A body's pose and twist: rotation body to world, origin (world, m), angular velocity
    (rad/s) and origin velocity (m/s), both in body coordinates."""

    rot: SX
    pos: SX
    w: SX
    v: SX

    def point_velocity(self, x: SX) -> SX:
        """The velocity (world, m/s) of the body's material point at ``x`` (world, m)."""
        return ca.mtimes(self.rot, self.v + ca.cross(self.w, ca.mtimes(self.rot.T, x - self.pos)))

    def wrench_at(self, force: SX, x: SX) -> tuple[SX, SX]:
        """A world force (N) at the world point ``x`` as the body's moment about its origin
        (N*m) and force (N), body coordinates."""
        n, f = force_to_child(SX.zeros(3, 1), force, self.rot)
        return n + ca.cross(ca.mtimes(self.rot.T, x - self.pos), f), f


class PairContact(NamedTuple):
    """One capsule-obstacle pair: signed distance (m), unit normal (obstacle to arm, world),
    contact point (world, m), force on the arm (world, N), its normal part f_n (N) and the
    contact potential (J)."""

    distance: SX
    normal: SX
    point: SX
    force: SX
    normal_force: SX
    energy: SX


def obstacle_in_world(frame: str, pos: SX, rot: SX, platform: BodyMotion) -> tuple[SX, SX]:
    """An obstacle's local origin and rotation (local to world) from its parameters (local to
    its frame: the world or the platform)."""
    if frame == "world":
        return pos, rot
    return platform.pos + ca.mtimes(platform.rot, pos), ca.mtimes(platform.rot, rot)


def proximity(shape: str, a: SX, b: SX, r: SX, c: SX, rot: SX, size: SX) -> dist.Proximity:
    """:mod:`.distance`'s pair function for ``shape`` (world frame) at an obstacle whose local
    origin is ``c`` and rotation ``rot`` (local to world)."""
    ez = rot[:, 2]
    if shape == "halfspace":
        return dist.capsule_halfspace(a, b, r, c, ez)
    if shape == "sphere":
        return dist.capsule_sphere(a, b, r, c, size[0])
    if shape == "capsule":
        return dist.capsule_capsule(a, b, r, c - size[1] * ez, c + size[1] * ez, size[0])
    if shape == "box":
        return dist.capsule_box(a, b, r, c, rot, size)
    raise ValueError(f"shape: must be one of halfspace, sphere, capsule, box, got {shape!r}")


def positive_power(x: SX, n: SX) -> SX:
    """``x^n`` for ``x > 0``, else 0, with finite derivatives in ``x`` and ``n`` everywhere."""
    pos = x > 0
    return ca.if_else(pos, ca.exp(n * ca.log(ca.if_else(pos, x, 1))), 0)


def friction_gain(speed: SX, v_eps: SX) -> SX:
    """``tanh(speed / v_eps) / speed`` (s/m), its limit ``1 / v_eps`` at zero speed."""
    x = speed / v_eps
    small = x < 1e-4
    return ca.if_else(small, (1 - x * x / 3) / v_eps, ca.tanh(x) / ca.if_else(small, 1, speed))


def contact_law(delta: SX, delta_rate: SX, v_t: SX, law: dict) -> tuple[SX, SX, SX]:
    """``(f_n, f_t, energy)``: the normal force (N, >= 0), the friction force (world, N) and
    the potential (J) at the penetration ``delta`` (m), its rate (m/s) and the tangential
    relative velocity ``v_t`` (world, m/s)."""
    k, n = law["stiffness"], law["exponent"]
    f_n = ca.fmax(0, k * positive_power(delta, n) * (1 + 1.5 * law["damping"] * delta_rate))
    f_t = -law["friction"] * f_n * friction_gain(dist.norm(v_t), law["velocity_eps"]) * v_t
    energy = k * positive_power(delta, n + 1) / (n + 1)
    return f_n, f_t, energy


def pair_contact(
    shape: str,
    frame: str,
    body: BodyMotion,
    a: SX,
    b: SX,
    r: SX,
    obstacle: dict,
    platform: BodyMotion,
) -> PairContact:
    """The contact of the capsule ``[a, b]`` (body coordinates, m) of radius ``r`` (m) on
    ``body`` with one obstacle (``shape``, ``frame``; its parameters ``obstacle``:
    ``position``, ``rotation`` (3 x 3, local to its frame), ``size`` and the :data:`LAW`
    entries)."""
    c, rot = obstacle_in_world(frame, obstacle["position"], obstacle["rotation"], platform)
    aw = body.pos + ca.mtimes(body.rot, a)
    bw = body.pos + ca.mtimes(body.rot, b)
    prox = proximity(shape, aw, bw, r, c, rot, obstacle["size"])
    point = 0.5 * (prox.point_arm + prox.point_obstacle)
    v_rel = body.point_velocity(point)
    if frame == "platform":
        v_rel = v_rel - platform.point_velocity(point)
    v_n = ca.dot(v_rel, prox.normal)
    f_n, f_t, energy = contact_law(-prox.distance, -v_n, v_rel - v_n * prox.normal, obstacle)
    force = f_n * prox.normal + f_t
    return PairContact(prox.distance, prox.normal, point, force, f_n, energy)


# --- the looped graph's kernel -----------------------------------------------------------

#: the kernel's per-obstacle parameter column: position (3), rotation (9, row major), size
#: (3) and the law (5)
OBSTACLE_COLUMN = 3 + 9 + 3 + len(LAW)


def obstacle_columns(par: dict, n_obstacles: int):
    """Every obstacle's :data:`OBSTACLE_COLUMN` (one column each, SX or MX) from the
    parameter blocks ``obstacles.*`` (as :meth:`Layout.unpack` gives them)."""
    return ca.horzcat(*[
        ca.vertcat(
            par["obstacles.position"][3 * o : 3 * o + 3],
            par["obstacles.rotation"][9 * o : 9 * o + 9],
            par["obstacles.size"][3 * o : 3 * o + 3],
            *(par[f"obstacles.{law}"][o] for law in LAW),
        )
        for o in range(n_obstacles)
    ])  # fmt: skip


def obstacle_of_column(col: SX) -> dict:
    """The obstacle parameters of :func:`pair_contact` from a :data:`OBSTACLE_COLUMN`."""
    out = {
        "position": col[0:3],
        "rotation": ca.reshape(col[3:12], 3, 3).T,
        "size": col[12:15],
    }
    out.update({name: col[15 + i] for i, name in enumerate(LAW)})
    return out


@functools.cache
def pair_kernel(shape: str, frame: str) -> ca.Function:
    """:func:`pair_contact` as a function of one capsule (its body's rotation, column major,
    origin, twist; the capsule's ends in body coordinates and its radius), the obstacle's
    :data:`OBSTACLE_COLUMN` and the platform's motion, to the arm body's wrench (moment,
    force; body coordinates), the platform's reaction wrench (platform coordinates; zero for
    a world-fixed obstacle), the distance, contact point, force, normal force and energy."""
    args, body, a, b, r, col, platform = _kernel_inputs()
    pc = pair_contact(shape, frame, body, a, b, r, obstacle_of_column(col), platform)
    wrench = ca.vertcat(*body.wrench_at(pc.force, pc.point))
    reaction = (
        ca.vertcat(*platform.wrench_at(-pc.force, pc.point))
        if frame == "platform"
        else SX.zeros(6, 1)
    )
    return ca.Function(
        f"ropearm_k_contact_{shape}_{frame}",
        args,
        [wrench, reaction, pc.distance, pc.point, pc.force, pc.normal_force, pc.energy],
    )


# --- the right-hand side's kernel: a broad phase with a real branch ----------------------


def select_max(x, y):
    """``max(x, y)`` (elementwise) as a comparison and selects: the generated C inlines it,
    where ``fmax`` is a call into libm (NaN rules), which the right-hand side's broad phase
    would make a thousand times per evaluation."""
    return ca.if_else(x > y, x, y)


def select_min(x, y):
    """``min(x, y)`` (elementwise), as :func:`select_max`."""
    return ca.if_else(x < y, x, y)


def broad_bound(shape: str, a: SX, b: SX, r: SX, c: SX, rot: SX, size: SX) -> SX:
    """A lower bound (m) on the signed distance of the capsule ``[a, b]`` (world) of radius
    ``r`` to an obstacle (local origin ``c``, rotation ``rot``, ``size``), a few flops:

    * half-space: exact (the nearer end's height above the plane, less ``r``);
    * sphere: exact (the segment's distance to the centre, less both radii);
    * capsule: the distance between bounding spheres (the segment's about its midpoint, the
      obstacle's about its origin);
    * box: the distance between the box and the segment's bounding box in the box's frame
      (the per-axis gaps of the two intervals; the segment lies in its bounding box), less
      ``r``: tight for an arm beside a face, where the bounding sphere is not.
    """
    if shape == "halfspace":
        n = rot[:, 2]
        return select_min(ca.dot(a - c, n), ca.dot(b - c, n)) - r
    if shape == "sphere":
        t = dist.closest_parameter_on_segment(c, a, b)
        return dist.norm(dist.point_on(a, b, t) - c) - r - size[0]
    if shape == "capsule":
        return dist.norm(0.5 * (a + b) - c) - 0.5 * dist.norm(b - a) - r - size[0] - size[1]
    x0, x1 = ca.mtimes(rot.T, a - c), ca.mtimes(rot.T, b - c)
    gap = select_max(0, select_max(select_min(x0, x1) - size, -size - select_max(x0, x1)))
    return dist.norm(gap) - r


def capsule_margins_at(
    shape: str, points: list[SX], capsules: list[tuple[int, int, SX]], c: SX, rot: SX, size: SX
) -> list[SX]:
    """For every capsule ``(i, j, r)`` (its axis from ``points[i]`` to ``points[j]``, world;
    radius ``r``) a number that is positive only when it cannot touch the obstacle (local
    origin ``c``, rotation ``rot``, ``size``), at a few flops per capsule: the points are
    transformed into the obstacle's frame once (neighbouring links share their joint's), and
    the comparisons are selects (inlined), not ``fmax`` calls. Its sign is all it carries:

    * half-space: the lower end's height above the plane less ``r`` (m, exact);
    * sphere: the squared distance of the axis to the centre less ``(R + r)^2`` (exact sign);
    * capsule: the squared distance of the bounding spheres' centres less the squared sum of
      their radii;
    * box: the squared distance between the box and the axis' bounding box in the box's
      frame less ``r^2`` (the axis lies in its bounding box).
    """
    if shape == "halfspace":
        n = rot[:, 2]
        heights = [ca.dot(p - c, n) for p in points]
        return [select_min(heights[i], heights[j]) - r for i, j, r in capsules]
    if shape == "sphere":
        out = []
        for i, j, r in capsules:
            t = dist.closest_parameter_on_segment(c, points[i], points[j])
            gap = dist.point_on(points[i], points[j], t) - c
            out.append(ca.dot(gap, gap) - (size[0] + r) ** 2)
        return out
    if shape == "capsule":
        out = []
        for i, j, r in capsules:
            mid, axis = 0.5 * (points[i] + points[j]), points[j] - points[i]
            gap = mid - c
            reach = size[0] + size[1] + r + 0.5 * dist.norm(axis)
            out.append(ca.dot(gap, gap) - reach * reach)
        return out
    local = [ca.mtimes(rot.T, p - c) for p in points]
    out = []
    for i, j, r in capsules:
        # per axis: the interval's half sum and half width, the gap max(q, 0) = (q + |q|) / 2
        # (exact: q or 0), no select
        q = 0.5 * (ca.fabs(local[i] + local[j]) - ca.fabs(local[i] - local[j])) - size
        gap = 0.5 * (q + ca.fabs(q))
        out.append(ca.dot(gap, gap) - r * r)
    return out


def _kernel_inputs() -> tuple[list[SX], BodyMotion, SX, SX, SX, SX, BodyMotion]:
    """The symbols of one capsule-obstacle pair's kernel (see :func:`pair_kernel`)."""
    rot, pos, w, v = SX.sym("rot", 9), SX.sym("pos", 3), SX.sym("w", 3), SX.sym("v", 3)
    a, b, r = SX.sym("a", 3), SX.sym("b", 3), SX.sym("r")
    col = SX.sym("obstacle", OBSTACLE_COLUMN)
    prot, ppos, pw, pv = SX.sym("prot", 9), SX.sym("ppos", 3), SX.sym("pw", 3), SX.sym("pv", 3)
    args = [rot, pos, w, v, a, b, r, col, prot, ppos, pw, pv]
    body = BodyMotion(ca.reshape(rot, 3, 3), pos, w, v)
    platform = BodyMotion(ca.reshape(prot, 3, 3), ppos, pw, pv)
    return args, body, a, b, r, col, platform


@functools.cache
def bound_kernel(shape: str, frame: str) -> ca.Function:
    """:func:`broad_bound` of one pair as a function of the kernel inputs (those of
    :func:`pair_kernel`)."""
    args, body, a, b, r, col, platform = _kernel_inputs()
    obstacle = obstacle_of_column(col)
    c, rot = obstacle_in_world(frame, obstacle["position"], obstacle["rotation"], platform)
    aw, bw = body.pos + ca.mtimes(body.rot, a), body.pos + ca.mtimes(body.rot, b)
    bound = broad_bound(shape, aw, bw, r, c, rot, obstacle["size"])
    return ca.Function(f"ropearm_k_contact_bound_{shape}_{frame}", args, [bound])


@functools.cache
def flagged_pair_kernel(shape: str, frame: str) -> ca.Function:
    """The right-hand side's kernel of one pair: ``(bound, inputs of pair_kernel) -> (the
    arm body's wrench, the platform's reaction, a distance)``, a real branch in the
    generated C on the pair's :func:`broad_bound`: where it is positive the pair cannot
    touch, the wrenches are zero (as the law gives them there) and the distance is the bound;
    else the exact kernel runs and the distance is exact. So ``distance < 0`` exactly when
    the pair penetrates, which is all the merge of the last link's and the tip's pairs
    (:func:`kept_pairs`) needs."""
    args = _kernel_inputs()[0]
    wrench, reaction, distance = pair_kernel(shape, frame)(*args)[:3]
    tag = f"{shape}_{frame}"
    bound = SX.sym("bound")
    near = ca.Function(f"ropearm_k_contact_near_{tag}", [bound, *args],
                       [wrench, reaction, distance])  # fmt: skip
    far = ca.Function(f"ropearm_k_contact_far_{tag}", [bound, *args],
                      [SX.zeros(6, 1), SX.zeros(6, 1), bound])  # fmt: skip
    branch = ca.Function.if_else(f"ropearm_k_contact_branch_{tag}", far, near)
    mx = [ca.MX.sym(f"i{i}", s.sparsity()) for i, s in enumerate([bound, *args])]
    return ca.Function(f"ropearm_k_contact_rhs_{tag}", mx, branch(mx[0] > 0, *mx))


# --- assembly over the capsules (MX; both graphs) -----------------------------------------


class CapsuleColumns(NamedTuple):
    """The kernels' inputs for every capsule (one column each: the links, then the tip):
    body rotation (9, column major), origin, twist (angular, linear; body coordinates),
    axis ends (body coordinates) and radius; the obstacles' :data:`OBSTACLE_COLUMN` (one
    column each); the platform's rotation, origin and twist."""

    rot: ca.MX
    pos: ca.MX
    w: ca.MX
    v: ca.MX
    a: ca.MX
    b: ca.MX
    r: ca.MX
    obstacles: ca.MX
    platform: tuple

    @classmethod
    def of_kinematics(cls, bodies, ends, obstacles, platform) -> CapsuleColumns:
        """From :meth:`SymbolicModel.contact_kinematics`'s outputs: the capsules' bodies (18
        x capsules), their ends and radii (7 x capsules), the obstacle columns and the
        platform's motion (18)."""
        return cls(
            bodies[0:9, :], bodies[9:12, :], bodies[12:15, :], bodies[15:18, :],
            ends[0:3, :], ends[3:6, :], ends[6, :], obstacles,
            (platform[0:9], platform[9:12], platform[12:15], platform[15:18]),
        )  # fmt: skip

    def kernel_args(self, o: int) -> list:
        return [self.rot, self.pos, self.w, self.v, self.a, self.b, self.r,
                self.obstacles[:, o], *self.platform]  # fmt: skip


def kept_pairs(distance, n_capsules: int):
    """1 for every capsule's pair with one obstacle (``distance``: 1 x capsules), but of the
    last link's and the tip's only the deeper one: the other keeps its distance but loses its
    force and potential."""
    tip_deeper = distance[n_capsules - 1] < distance[n_capsules - 2]
    return ca.horzcat(ca.MX.ones(1, n_capsules - 2), ca.logic_not(tip_deeper), tip_deeper)


@functools.cache
def obstacle_wrench_kernel(shape: str, frame: str, n_capsules: int) -> ca.Function:
    """One obstacle's contact with every capsule: ``(apart, bounds 1 x capsules, inputs of
    pair_kernel with one column per capsule) -> (wrenches on the capsules' bodies 6 x
    capsules, the platform's reaction 6)``, behind two broad phases with real branches in
    the C: with ``apart`` true (every capsule's :func:`broad_bound` positive, the usual case)
    the obstacle costs one branch; else every pair runs :func:`flagged_pair_kernel` on its
    bound. The last link's and the tip's pairs are merged (:func:`kept_pairs`)."""
    sym = _kernel_inputs()[0]
    args = [ca.MX.sym(f"i{i}", s.size1(), n_capsules if i < 7 else s.size2())
            for i, s in enumerate(sym)]  # fmt: skip
    bounds = ca.MX.sym("bounds", 1, n_capsules)
    wrench, reaction, d = flagged_pair_kernel(shape, frame).map(n_capsules)(bounds, *args)
    kept = ca.repmat(kept_pairs(d, n_capsules), 6, 1)
    tag = f"{shape}_{frame}_{n_capsules}"
    near = ca.Function(f"ropearm_contact_near_{tag}", [bounds, *args],
                       [wrench * kept, ca.sum2(reaction * kept)])  # fmt: skip
    far = ca.Function(f"ropearm_contact_far_{tag}", [bounds, *args],
                      [ca.MX.zeros(6, n_capsules), ca.MX.zeros(6, 1)])  # fmt: skip
    return ca.Function.if_else(f"ropearm_contact_obstacle_{tag}", far, near)


def capsule_bounds(obstacles: tuple, cols: CapsuleColumns) -> ca.MX:
    """:func:`broad_bound` of every pair (one row per obstacle, one column per capsule) by
    :func:`bound_kernel` mapped over the capsules."""
    nc = cols.rot.shape[1]
    return ca.vertcat(*[bound_kernel(shape, frame).map(nc)(*cols.kernel_args(o))
                        for o, (shape, frame) in enumerate(obstacles)])  # fmt: skip


def capsule_wrenches(obstacles: tuple, cols: CapsuleColumns, bounds: ca.MX) -> tuple[ca.MX, ca.MX]:
    """The contact wrench on every capsule's body (6 x capsules: moment about the body
    origin, force; body coordinates) and the platform's reaction (6): one
    :func:`obstacle_wrench_kernel` per obstacle (``obstacles``: the topology's ``(shape,
    frame)``; ``bounds``: every pair's :func:`broad_bound`, one row per obstacle)."""
    nc = cols.rot.shape[1]
    on_capsules, on_platform = ca.MX.zeros(6, nc), ca.MX.zeros(6, 1)
    for o, (shape, frame) in enumerate(obstacles):
        apart = ca.mmin(bounds[o, :]) > 0
        wrench, reaction = obstacle_wrench_kernel(shape, frame, nc)(
            apart, bounds[o, :], *cols.kernel_args(o)
        )
        on_capsules = on_capsules + wrench
        on_platform = on_platform + reaction
    return on_capsules, on_platform


def capsule_pairs(obstacles: tuple, cols: CapsuleColumns) -> dict[str, ca.MX]:
    """Every pair exactly (the outputs): :func:`pair_kernel` mapped over the capsules, once
    per obstacle, the last link's and the tip's merged. One row per obstacle and one column
    per capsule: ``distance``, ``normal`` (force), ``energy``; three rows per obstacle:
    ``point``, ``force``; and the exact wrenches summed over the obstacles,
    ``capsule_wrench`` (6 x capsules) and ``platform_wrench`` (6), as
    :func:`capsule_wrenches` gives them behind its broad phases."""
    nc = cols.rot.shape[1]
    rows = {k: [] for k in ("distance", "point", "force", "normal", "energy")}
    on_capsules, on_platform = ca.MX.zeros(6, nc), ca.MX.zeros(6, 1)
    for o, (shape, frame) in enumerate(obstacles):
        wrench, reaction, d, point, force, normal, energy = pair_kernel(shape, frame).map(nc)(
            *cols.kernel_args(o)
        )
        kept = kept_pairs(d, nc)
        on_capsules = on_capsules + wrench * ca.repmat(kept, 6, 1)
        on_platform = on_platform + ca.sum2(reaction * ca.repmat(kept, 6, 1))
        rows["distance"].append(d)
        rows["point"].append(point)
        rows["force"].append(force * ca.repmat(kept, 3, 1))
        rows["normal"].append(normal * kept)
        rows["energy"].append(energy * kept)
    return {
        **{k: ca.vertcat(*v) for k, v in rows.items()},
        "capsule_wrench": on_capsules,
        "platform_wrench": on_platform,
    }


def contact_outputs(obstacles: tuple, rows: dict[str, ca.MX]) -> dict[str, ca.MX]:
    """The contact output blocks (:data:`~ropearm.dynamics.outputs.OUTPUTS`) from
    :func:`capsule_pairs`."""
    no = len(obstacles)
    distances = ca.vec(rows["distance"])
    dmin, pair = closest(distances, no)
    body_min = rows["distance"][0, :]
    for o in range(1, no):
        body_min = ca.fmin(body_min, rows["distance"][o, :])
    world = [o for o, (_shape, frame) in enumerate(obstacles) if frame == "world"]
    force = ca.MX.zeros(3, 1)
    moment = ca.MX.zeros(3, 1)
    for o in world:
        f, x = rows["force"][3 * o : 3 * o + 3, :], rows["point"][3 * o : 3 * o + 3, :]
        force = force + ca.sum2(f)
        moment = moment + ca.sum2(ca.cross(x, f))
    normal = ca.vec(rows["normal"])
    return {
        "clearance": distances,
        "body_clearance": ca.vec(body_min),
        "min_clearance": dmin,
        "closest_pair": pair,
        "contact_normal_force": normal,
        "contact_force": ca.vec(rows["force"]),
        "contact_point": ca.vec(rows["point"]),
        "max_contact_force": ca.mmax(normal),
        "contact_energy": ca.sum1(ca.sum2(rows["energy"])),
        "world_contact_force": force,
        "world_contact_moment": moment,
    }


def closest(distances, n_obstacles: int):
    """``(minimum, [capsule, obstacle])`` of the pair distances (capsule-major vector, SX or
    MX): the first pair at the minimum."""
    dmin = ca.mmin(distances)
    n = distances.numel()
    index = ca.mmin(ca.if_else(distances <= dmin, ca.DM(range(n)), n))
    capsule = ca.floor(index / n_obstacles)
    return dmin, ca.vertcat(capsule, index - capsule * n_obstacles)


__all__ = [
    "LAW",
    "OBSTACLE_COLUMN",
    "BodyMotion",
    "CapsuleColumns",
    "PairContact",
    "bound_kernel",
    "broad_bound",
    "capsule_bounds",
    "capsule_margins_at",
    "capsule_pairs",
    "capsule_wrenches",
    "closest",
    "contact_law",
    "contact_outputs",
    "flagged_pair_kernel",
    "friction_gain",
    "kept_pairs",
    "obstacle_columns",
    "obstacle_in_world",
    "obstacle_wrench_kernel",
    "pair_contact",
    "pair_kernel",
    "positive_power",
    "proximity",
]

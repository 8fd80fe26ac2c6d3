"""Closed-form signed distances between an arm capsule and obstacle primitives (CasADi SX).

Every quantity is in the world frame, in metres. The arm's contact geometry is a capsule: the
axis segment ``[a, b]`` (3-vectors) swept by a sphere of radius ``r``. The obstacles are:

* half-space: a point ``p`` on its plane and its outward unit normal ``n``; the solid is on the
  ``-n`` side;
* sphere: centre ``c``, radius ``R``;
* capsule: axis segment ``[c0, c1]``, radius ``R``;
* box: centre ``c``, rotation ``Rb`` (box frame to world, columns are the box axes) and half
  extents ``h``.

Each pair function returns a :class:`Proximity`:

* ``distance``: the signed distance between the surfaces, positive when separated, negative
  when penetrating; the penetration is ``delta = -distance``;
* ``normal``: unit, world frame, pointing from the obstacle toward the arm;
* ``point_arm``, ``point_obstacle``: witness points on the arm capsule's surface and on the
  obstacle's surface, with ``point_arm - point_obstacle = distance * normal`` in every case.

Penetration is measured at the deepest point (MODEL.md section 7): with ``SD`` the obstacle's
signed distance function (negative inside), ``distance = min_{t in [0, 1]} SD(a + t (b - a)) - r``.
The minimiser ``q`` on the arm's axis is the deepest point; ``point_arm = q - r normal`` and
``point_obstacle = q - SD(q) normal`` (its projection onto the obstacle's surface). Separated,
this is the ordinary closest-point distance between the two convex solids.

The expressions have no Python branching on symbolic values (``ca.if_else``, ``ca.fmin``,
``ca.fmax``), so they evaluate through ``ca.Function`` and go unchanged into the generated C.
Every division and square root is guarded: the code never divides by zero nor takes the square
root of a negative number, and no ``NaN`` or ``inf`` reaches an output or its derivatives
(``if_else`` discards the branch not taken). Where a normal is undefined (the arm's axis
through a sphere's centre or crossing a capsule's axis) a deterministic unit vector is used.
The cost is O(1) per pair.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import casadi as ca

SX = ca.SX

EPS = 1e-12
"""Length (m) below which a vector counts as zero for normalisation."""

PARALLEL_EPS = 1e-14
"""Relative size of ``|d1 x d2|^2 / (|d1|^2 |d2|^2)`` below which two segments are parallel."""


class Proximity(NamedTuple):
    """Signed distance, unit normal (obstacle -> arm) and the two witness points (world, m)."""

    distance: SX
    normal: SX
    point_arm: SX
    point_obstacle: SX


# --- scalar and vector helpers -----------------------------------------------------------


def clamp01(x: SX) -> SX:
    """``x`` clamped to ``[0, 1]``."""
    return ca.fmin(ca.fmax(x, 0), 1)


def safe_div(num: SX, den: SX, fallback: SX | float = 0.0, tol: float = EPS**2) -> SX:
    """``num / den`` where ``|den| > tol``, else ``fallback``; the quotient is never formed
    with a zero denominator."""
    big = ca.fabs(den) > tol
    return ca.if_else(big, num / ca.if_else(big, den, 1), fallback)


def norm(v: SX) -> SX:
    """Euclidean norm with a finite derivative everywhere (0 at the zero vector)."""
    vv = ca.dot(v, v)
    return ca.if_else(vv > EPS**2, ca.sqrt(ca.if_else(vv > EPS**2, vv, 1)), 0)


def unit_or(v: SX, fallback: SX) -> SX:
    """``v / |v|``, or ``fallback`` (assumed unit) when ``|v| <= EPS``."""
    n = norm(v)
    return ca.if_else(n > EPS, v / ca.if_else(n > EPS, n, 1), fallback)


def any_perpendicular(u: SX) -> SX:
    """A unit vector perpendicular to ``u`` (``e_z`` if ``u`` is zero); deterministic.

    Crosses ``u`` with the world axis least aligned with it, so the cross product is never
    small relative to ``|u|``.
    """
    ax, ay, az = ca.fabs(u[0]), ca.fabs(u[1]), ca.fabs(u[2])
    ex, ey, ez = (SX(ca.DM([1 if i == k else 0 for i in range(3)])) for k in range(3))
    axis = ca.if_else(ca.logic_and(ax <= ay, ax <= az), ex, ca.if_else(ay <= az, ey, ez))
    return unit_or(ca.cross(u, axis), ez)


def point_on(a: SX, b: SX, t: SX) -> SX:
    """The point ``a + t (b - a)``."""
    return a + t * (b - a)


def closest_parameter_on_segment(p: SX, a: SX, b: SX) -> SX:
    """Parameter ``t in [0, 1]`` of the point of ``[a, b]`` closest to ``p`` (0 if degenerate)."""
    d = b - a
    return clamp01(safe_div(ca.dot(p - a, d), ca.dot(d, d)))


def witnesses(q: SX, sd_q: SX, normal: SX, r: SX) -> Proximity:
    """The proximity of an arm capsule whose axis point ``q`` (the deepest point, or the
    closest one) has obstacle signed distance ``sd_q`` and obstacle normal ``normal`` there."""
    return Proximity(sd_q - r, normal, q - r * normal, q - sd_q * normal)


# --- segment-segment (Ericson, Real-Time Collision Detection, 5.1.9) -----------------------


def closest_parameters_segments(p1: SX, q1: SX, p2: SX, q2: SX) -> tuple[SX, SX]:
    """Parameters ``(s, t)`` of the closest points ``p1 + s (q1 - p1)``, ``p2 + t (q2 - p2)``.

    Ericson's algorithm with every branch an ``if_else``; degenerate segments (points) are
    handled. For parallel segments (``|d1 x d2|^2 <= PARALLEL_EPS |d1|^2 |d2|^2``) the line
    solution is undefined, so ``s = 0`` is taken: ``t`` is then the exact projection and ``s``
    is recomputed from the clamped ``t``, which yields a closest pair (for parallel segments
    the distance is attained at an end of the overlap). Nearly parallel segments below the
    guard (angle < 1e-7 rad) can miss the minimum by at most ``angle * length``, and only
    when their axes nearly cross.
    """
    d1, d2, w = q1 - p1, q2 - p2, p1 - p2
    a, e = ca.dot(d1, d1), ca.dot(d2, d2)
    b, c, f = ca.dot(d1, d2), ca.dot(d1, w), ca.dot(d2, w)
    denom = a * e - b * b
    parallel = denom <= PARALLEL_EPS * a * e
    s_line = ca.if_else(parallel, 0, clamp01(safe_div(b * f - c * e, denom)))
    t_line = safe_div(b * s_line + f, e)
    s_general = ca.if_else(
        t_line < 0,
        clamp01(safe_div(-c, a)),
        ca.if_else(t_line > 1, clamp01(safe_div(b - c, a)), s_line),
    )
    t_general = clamp01(t_line)
    point1 = a <= EPS**2
    point2 = e <= EPS**2
    s = ca.if_else(point1, 0, ca.if_else(point2, clamp01(safe_div(-c, a)), s_general))
    t = ca.if_else(
        point1, ca.if_else(point2, 0, clamp01(safe_div(f, e))), ca.if_else(point2, 0, t_general)
    )
    return s, t


# --- pairs -------------------------------------------------------------------------------


def capsule_halfspace(a: SX, b: SX, r: SX, p: SX, n: SX) -> Proximity:
    """Arm capsule against the half-space ``{x : n . (x - p) <= 0}``.

    ``SD(x) = n . (x - p)`` is linear, so its minimum on the axis is at the lower endpoint
    (``a`` on a tie, e.g. an axis parallel to the plane).
    """
    sa, sb = ca.dot(n, a - p), ca.dot(n, b - p)
    lower_a = sa <= sb
    q = ca.if_else(lower_a, a, b)
    return witnesses(q, ca.if_else(lower_a, sa, sb), n, r)


def capsule_sphere(a: SX, b: SX, r: SX, c: SX, radius: SX) -> Proximity:
    """Arm capsule against a sphere: ``SD(x) = |x - c| - R`` is least at the axis point
    closest to ``c`` (the clamped projection)."""
    q = point_on(a, b, closest_parameter_on_segment(c, a, b))
    v = q - c
    normal = unit_or(v, any_perpendicular(b - a))
    return witnesses(q, norm(v) - radius, normal, r)


def capsule_capsule(a: SX, b: SX, r: SX, c0: SX, c1: SX, radius: SX) -> Proximity:
    """Arm capsule against a capsule: ``SD(x) = dist(x, [c0, c1]) - R``, whose minimum on the
    axis is the segment-segment closest distance."""
    s, t = closest_parameters_segments(a, b, c0, c1)
    q, q_obs = point_on(a, b, s), point_on(c0, c1, t)
    v = q - q_obs
    # Axes crossing: the common perpendicular (or any perpendicular if they are parallel).
    fallback = unit_or(ca.cross(b - a, c1 - c0), any_perpendicular(b - a))
    normal = unit_or(v, fallback)
    return witnesses(q, norm(v) - radius, normal, r)


# --- box ---------------------------------------------------------------------------------


def box_sd(x: SX, h: SX) -> SX:
    """Signed distance of the point ``x`` (box frame) to the box ``|x_i| <= h_i``."""
    excess = ca.fabs(x) - h
    outside = norm(ca.fmax(excess, 0))
    inside = ca.fmin(ca.fmax(ca.fmax(excess[0], excess[1]), excess[2]), 0)
    return outside + inside


def box_normal(x: SX, h: SX) -> SX:
    """Outward unit normal of the box's signed distance at ``x`` (box frame).

    Outside: from the closest surface point to ``x``. Inside or on the surface: the normal of
    the face of the largest ``|x_i| - h_i`` (ties to the lowest index, ``x_i = 0`` to ``+e_i``).
    """
    excess = ca.fabs(x) - h
    face_axis = ca.if_else(
        ca.logic_and(excess[0] >= excess[1], excess[0] >= excess[2]),
        0,
        ca.if_else(excess[1] >= excess[2], 1, 2),
    )
    face = SX.zeros(3)
    for i in range(3):
        sign = ca.if_else(x[i] < 0, -1, 1)
        face[i] = ca.if_else(face_axis == i, sign, 0)
    return unit_or(x - ca.fmin(ca.fmax(x, -h), h), face)


def box_edges(h: SX) -> list[tuple[SX, SX]]:
    """The box's 12 edges (box frame) as segment endpoint pairs."""
    edges = []
    for axis in range(3):
        j, k = (axis + 1) % 3, (axis + 2) % 3
        for sj in (-1, 1):
            for sk in (-1, 1):
                lo, hi = SX.zeros(3), SX.zeros(3)
                lo[axis], hi[axis] = -h[axis], h[axis]
                lo[j] = hi[j] = sj * h[j]
                lo[k] = hi[k] = sk * h[k]
                edges.append((lo, hi))
    return edges


def box_interior_kinks(x0: SX, u: SX, h: SX) -> list[SX]:
    """Parameters of the kinks of ``max_i(|x_i(t)| - h_i)`` along ``x(t) = x0 + t u``.

    Zero crossings of each ``x_i(t)`` and, for every pair ``i < j`` and sign combination, the
    crossing of ``s_i x_i(t) - h_i`` with ``s_j x_j(t) - h_j``. Unclamped; a parallel pair gives
    0 (an endpoint, harmless).
    """
    ts = [safe_div(-x0[i], u[i]) for i in range(3)]
    for i in range(3):
        for j in range(i + 1, 3):
            for si in (-1, 1):
                for sj in (-1, 1):
                    num = h[i] - h[j] - si * x0[i] + sj * x0[j]
                    ts.append(safe_div(num, si * u[i] - sj * u[j]))
    return ts


def box_candidate_parameters(x0: SX, x1: SX, h: SX) -> list[SX]:
    """Parameters along the box-frame axis ``[x0, x1]`` among which ``SD`` is least.

    ``SD`` of a box is convex, so its minimum over the segment is attained at one of finitely
    many parameters:

    * separated (minimum > 0): the closest pair between the segment and the box has the
      segment point at an endpoint, or the box point on an edge (a face-interior box point
      with an interior segment point means the segment is parallel to that face; sliding along
      the segment keeps the distance until an endpoint or an edge is reached), so the
      endpoints and the closest points to each of the 12 edges suffice;
    * penetrating (minimum < 0): inside, ``SD = max_i(|x_i(t)| - h_i)`` is piecewise linear
      and convex in ``t``, so its minimum is at an endpoint or a kink
      (:func:`box_interior_kinks`).

    All are clamped to ``[0, 1]``; every candidate is evaluated exactly, so a spurious one
    can never lower the result.
    """
    ts: list[SX] = [SX(0), SX(1)]
    ts += [closest_parameters_segments(x0, x1, lo, hi)[0] for lo, hi in box_edges(h)]
    ts += [clamp01(t) for t in box_interior_kinks(x0, x1 - x0, h)]
    return ts


def least_parameter(ts: list[SX], f: Callable[[SX], SX]) -> tuple[SX, SX]:
    """``(t, f(t))`` with the least ``f`` among ``ts`` (the first on a tie)."""
    best_t, best_f = ts[0], f(ts[0])
    for t in ts[1:]:
        ft = f(t)
        better = ft < best_f
        best_t = ca.if_else(better, t, best_t)
        best_f = ca.if_else(better, ft, best_f)
    return best_t, best_f


def capsule_box(a: SX, b: SX, r: SX, c: SX, rot: SX, h: SX) -> Proximity:
    """Arm capsule against a box (centre ``c``, rotation ``rot`` box -> world, half extents
    ``h``): the least ``SD`` among :func:`box_candidate_parameters`."""
    x0, x1 = rot.T @ (a - c), rot.T @ (b - c)
    t, sd = least_parameter(
        box_candidate_parameters(x0, x1, h), lambda t: box_sd(point_on(x0, x1, t), h)
    )
    normal = rot @ box_normal(point_on(x0, x1, t), h)
    return witnesses(point_on(a, b, t), sd, normal, r)


# --- numeric functions -------------------------------------------------------------------

PAIRS: dict[str, tuple[Callable[..., Proximity], tuple[tuple[str, tuple[int, int]], ...]]] = {
    "halfspace": (capsule_halfspace, (("p", (3, 1)), ("n", (3, 1)))),
    "sphere": (capsule_sphere, (("c", (3, 1)), ("R", (1, 1)))),
    "capsule": (capsule_capsule, (("c0", (3, 1)), ("c1", (3, 1)), ("R", (1, 1)))),
    "box": (capsule_box, (("c", (3, 1)), ("Rb", (3, 3)), ("h", (3, 1)))),
}
"""Obstacle kind -> (pair function, obstacle parameters by name and shape)."""


def proximity_function(kind: str) -> ca.Function:
    """A ``ca.Function`` ``(a, b, r, *obstacle) -> (distance, normal, point_arm,
    point_obstacle)`` for the obstacle ``kind`` (a key of :data:`PAIRS`)."""
    pair, params = PAIRS[kind]
    arm = [SX.sym("a", 3), SX.sym("b", 3), SX.sym("r")]
    obstacle = [SX.sym(name, *shape) for name, shape in params]
    out = pair(*arm, *obstacle)
    return ca.Function(
        f"capsule_{kind}",
        [*arm, *obstacle],
        list(out),
        ["a", "b", "r", *(name for name, _ in params)],
        list(Proximity._fields),
    )

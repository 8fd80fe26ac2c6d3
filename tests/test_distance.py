"""Closed-form capsule-obstacle signed distances against coal and a brute-force reference.

Every pair (arm capsule against half-space, sphere, capsule, box) is evaluated at random poses
(fixed seed) in five families: generic, touching (distance exactly 0, made by translating a
separated arm by ``-distance * normal``), deep (the arm's axis inside the obstacle), parallel
(the axis parallel to the plane, to the other capsule's axis, to a box face or edge) and
degenerate (a zero-length arm segment, i.e. a sphere).

coal (3.x, shipped with the ``pin`` wheel) conventions, as used here:

* ``coal.Capsule(radius, length)`` takes the full length (``halfLength = length / 2``), along
  its local z, centred at its frame origin; ``coal.Box(x, y, z)`` takes full sizes;
* ``coal.Halfspace(n, d)`` is the solid ``{x : n . x <= d}``, so ours (point ``p``, outward
  ``n``) is ``Halfspace(n, n . p)``;
* ``coal.distance`` with ``enable_signed_distance`` returns a negative distance when the shapes
  overlap: the analytic pair solvers (capsule against half-space, sphere, capsule) give the
  penetration at the deepest point, which is ours; for a box it runs GJK/EPA, whose
  penetration depth (the minimal translation) is not ours, so box penetration is checked
  against a brute-force reference instead (dense sampling plus a bounded scalar minimisation
  of the exact point-box signed distance, in numpy);
* coal's ``normal`` points from the first shape (the arm) to the second, ours the other way.

The GJK tolerance is set to 1e-14 so coal's separated box distances are good to ~1e-10.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import coal
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from ropearm.dynamics.distance import PAIRS, capsule_sphere, proximity_function

KINDS = tuple(PAIRS)
TOL_DISTANCE = 1e-9
TOL_IDENTITY = 1e-12
TOL_GRADIENT = 1e-6
N_GENERIC = 200
N_FAMILY = 40


# --- cases -------------------------------------------------------------------------------


@dataclass
class Cases:
    """Arm capsules ``[a, b]``, radii ``r`` and obstacle parameters, with a family label."""

    kind: str
    a: list[np.ndarray] = field(default_factory=list)
    b: list[np.ndarray] = field(default_factory=list)
    r: list[float] = field(default_factory=list)
    obstacle: list[tuple] = field(default_factory=list)
    family: list[str] = field(default_factory=list)

    def add(self, a, b, r, obstacle, family) -> None:
        self.a.append(np.asarray(a, float))
        self.b.append(np.asarray(b, float))
        self.r.append(float(r))
        self.obstacle.append(tuple(np.asarray(o, float) for o in obstacle))
        self.family.append(family)

    def __len__(self) -> int:
        return len(self.a)


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, rr = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(rr))
    return q if np.linalg.det(q) > 0 else -q


def random_obstacle(kind: str, rng: np.random.Generator) -> tuple:
    centre = rng.uniform(-0.3, 0.3, 3)
    if kind == "halfspace":
        return centre, unit(rng.normal(size=3))
    if kind == "sphere":
        return centre, rng.uniform(0.05, 0.6)
    if kind == "capsule":
        half = unit(rng.normal(size=3)) * rng.uniform(0.0, 0.5)
        return centre - half, centre + half, rng.uniform(0.02, 0.4)
    return centre, random_rotation(rng), rng.uniform(0.05, 0.6, 3)


def random_arm(rng: np.random.Generator, centre=None, length=None) -> tuple:
    centre = rng.uniform(-1.0, 1.0, 3) if centre is None else centre
    length = rng.uniform(0.05, 1.2) if length is None else length
    half = unit(rng.normal(size=3)) * length / 2
    return centre - half, centre + half, rng.uniform(0.01, 0.2)


def interior_point(kind: str, obstacle: tuple, rng: np.random.Generator) -> np.ndarray:
    """A random point inside the obstacle's solid."""
    if kind == "halfspace":
        p, n = obstacle
        return p - rng.uniform(0.05, 0.5) * n + rng.normal(size=3)
    if kind == "sphere":
        c, radius = obstacle
        return c + unit(rng.normal(size=3)) * radius * rng.uniform(0, 0.9)
    if kind == "capsule":
        c0, c1, radius = obstacle
        return (
            c0 + rng.uniform() * (c1 - c0) + unit(rng.normal(size=3)) * radius * 0.9 * rng.uniform()
        )
    c, rot, h = obstacle
    return c + rot @ (h * rng.uniform(-0.95, 0.95, 3))


def parallel_direction(kind: str, obstacle: tuple, rng: np.random.Generator) -> np.ndarray:
    """A direction parallel to the plane, the capsule's axis, or a box face (or edge)."""
    if kind == "halfspace":
        n = obstacle[1]
        return unit(np.cross(n, rng.normal(size=3)))
    if kind == "capsule":
        return unit(obstacle[1] - obstacle[0]) * rng.choice([-1, 1])
    if kind == "box":
        rot = obstacle[1]
        i, j = rng.choice(3, 2, replace=False)
        w = rng.uniform(0, 2 * np.pi) if rng.uniform() < 0.7 else 0.0
        return np.cos(w) * rot[:, i] + np.sin(w) * rot[:, j]
    return unit(rng.normal(size=3))


def make_cases(kind: str, seed: int) -> Cases:
    """Generic, deep, parallel and degenerate cases (touching ones are derived later)."""
    rng = np.random.default_rng(seed)
    cases = Cases(kind)
    for _ in range(N_GENERIC):
        obstacle = random_obstacle(kind, rng)
        cases.add(*random_arm(rng), obstacle, "generic")
    for _ in range(N_FAMILY):
        obstacle = random_obstacle(kind, rng)
        cases.add(*random_arm(rng, centre=interior_point(kind, obstacle, rng)), obstacle, "deep")
    for _ in range(N_FAMILY):
        obstacle = random_obstacle(kind, rng)
        centre = interior_point(kind, obstacle, rng) if rng.uniform() < 0.5 else None
        a, _, r = random_arm(rng, centre=centre)
        length = rng.uniform(0.05, 1.2)
        d = parallel_direction(kind, obstacle, rng) * length
        if kind == "capsule" and rng.uniform() < 0.3:  # collinear, possibly overlapping
            a = obstacle[0] + rng.uniform(-0.5, 0.5) * (obstacle[1] - obstacle[0])
            a = a + rng.uniform(0, 0.05) * unit(np.cross(d, rng.normal(size=3)))
        cases.add(a, a + d, r, obstacle, "parallel")
    for _ in range(N_FAMILY):
        obstacle = random_obstacle(kind, rng)
        centre = interior_point(kind, obstacle, rng) if rng.uniform() < 0.5 else None
        a, _, r = random_arm(rng, centre=centre)
        if kind == "capsule" and rng.uniform() < 0.3:  # the obstacle a sphere too
            obstacle = (obstacle[0], obstacle[0].copy(), obstacle[2])
        cases.add(a, a.copy(), r, obstacle, "degenerate")
    add_exactly_parallel(cases, rng)
    return cases


def add_exactly_parallel(cases: Cases, rng: np.random.Generator) -> None:
    """Axis-aligned arms along x, exactly parallel in floating point (``|d1 x d2| = 0``) to
    the plane, the capsule's axis or a box face, at offsets multiple of 1/8 (exact), so
    many end exactly on a feature boundary (family ``exact``)."""
    kind = cases.kind
    obstacle = {
        "halfspace": (np.zeros(3), np.array([0.0, 0, 1])),
        "sphere": (np.zeros(3), 0.5),
        "capsule": (np.array([-0.5, 0, 0]), np.array([0.5, 0, 0]), 0.25),
        "box": (np.zeros(3), np.eye(3), np.array([0.5, 0.25, 0.375])),
    }[kind]
    for _ in range(N_FAMILY // 2):
        start = rng.integers(-12, 9) / 8
        offset = np.array([0, rng.integers(-6, 7) / 8, rng.integers(-6, 7) / 8])
        a = offset + np.array([start, 0, 0])
        b = a + np.array([rng.integers(1, 13) / 8, 0, 0])
        cases.add(a, b, 0.125, obstacle, "exact")


# --- ours, evaluated in batch ------------------------------------------------------------


FUNCTIONS: dict[str, ca.Function] = {}


def as_column_block(value: np.ndarray) -> np.ndarray:
    """A scalar or 3-vector as a column, a 3x3 matrix as it is (``Function.map``'s layout)."""
    return value if value.ndim == 2 else value.reshape(-1, 1)


def ours(cases: Cases) -> dict[str, np.ndarray]:
    """The proximity outputs for every case, as arrays with one row per case."""
    if cases.kind not in FUNCTIONS:
        FUNCTIONS[cases.kind] = proximity_function(cases.kind)
    f = FUNCTIONS[cases.kind]
    n = len(cases)
    args = [np.column_stack(cases.a), np.column_stack(cases.b), np.array([cases.r])]
    for k in range(len(cases.obstacle[0])):
        args.append(np.hstack([as_column_block(o[k]) for o in cases.obstacle]))
    out = f.map(n)(*args)
    return {name: np.array(v).T.reshape(n, -1) for name, v in zip(f.name_out(), out, strict=True)}


def with_touching(cases: Cases, seed: int) -> Cases:
    """``cases`` plus touching ones: separated cases (not ``exact`` ones, already on feature
    boundaries) moved along the normal by ``-distance``, which puts the closest points
    together (distance exactly 0)."""
    prox = ours(cases)
    rng = np.random.default_rng(seed)
    separated = [
        i for i in range(len(cases)) if prox["distance"][i, 0] > 1e-3 and cases.family[i] != "exact"
    ]
    out = Cases(
        cases.kind,
        list(cases.a),
        list(cases.b),
        list(cases.r),
        list(cases.obstacle),
        list(cases.family),
    )
    for i in rng.choice(separated, min(N_FAMILY, len(separated)), replace=False):
        shift = -prox["distance"][i, 0] * prox["normal"][i]
        out.add(cases.a[i] + shift, cases.b[i] + shift, cases.r[i], cases.obstacle[i], "touching")
    return out


# --- references ----------------------------------------------------------------------------


def segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of the points ``x`` (shape ``(..., 3)``) to the segment ``[a, b]``."""
    d = b - a
    dd = d @ d
    t = np.zeros(x.shape[:-1]) if dd == 0 else np.clip((x - a) @ d / dd, 0, 1)
    return np.linalg.norm(x - a - t[..., None] * d, axis=-1)


def box_sd(x: np.ndarray, c: np.ndarray, rot: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Exact signed distance of the points ``x`` (shape ``(..., 3)``) to a box."""
    q = np.abs((x - c) @ rot) - h
    return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


def obstacle_sd(kind: str, obstacle: tuple) -> Callable[[np.ndarray], np.ndarray]:
    """The obstacle's exact signed distance function (numpy, on points ``(..., 3)``)."""
    if kind == "halfspace":
        p, n = obstacle
        return lambda x: (x - p) @ n
    if kind == "sphere":
        c, radius = obstacle
        return lambda x: np.linalg.norm(x - c, axis=-1) - radius
    if kind == "capsule":
        c0, c1, radius = obstacle
        return lambda x: segment_distance(x, c0, c1) - radius
    return lambda x: box_sd(x, *obstacle)


def brute_force_distance(kind: str, a, b, r, obstacle) -> float:
    """``min_t SD(a + t (b - a)) - r`` by dense sampling, then a bounded minimisation of the
    convex 1-D function between the best sample's neighbours.

    The minimisation runs on ``t - t_best`` (near 0), because the bounded method's tolerance
    has a term relative to ``|t|`` (~1.5e-8 |t|) that would limit the value to ~1e-8.
    """
    sd = obstacle_sd(kind, obstacle)
    ts = np.linspace(0, 1, 1001)
    values = sd(a + ts[:, None] * (b - a))
    k = int(np.argmin(values))
    lo, hi = ts[max(k - 1, 0)] - ts[k], ts[min(k + 1, len(ts) - 1)] - ts[k]
    res = minimize_scalar(
        lambda dt: float(sd(a + (ts[k] + dt) * (b - a))),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-13},
    )
    return min(values[k], float(res.fun)) - r


def coal_arm(a, b, r) -> tuple[coal.CollisionGeometry, coal.Transform3s]:
    length = np.linalg.norm(b - a)
    if length == 0:
        return coal.Sphere(r), coal.Transform3s(np.eye(3), a)
    z = (b - a) / length
    x = unit(np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0]))
    rot = np.column_stack([x, np.cross(z, x), z])
    return coal.Capsule(r, length), coal.Transform3s(rot, (a + b) / 2)


def coal_obstacle(kind: str, obstacle: tuple) -> tuple[coal.CollisionGeometry, coal.Transform3s]:
    if kind == "halfspace":
        p, n = obstacle
        return coal.Halfspace(n, float(n @ p)), coal.Transform3s()
    if kind == "sphere":
        c, radius = obstacle
        return coal.Sphere(float(radius)), coal.Transform3s(np.eye(3), c)
    if kind == "capsule":
        c0, c1, radius = obstacle
        return coal_arm(c0, c1, float(radius))
    c, rot, h = obstacle
    return coal.Box(*(2 * h)), coal.Transform3s(rot, c)


def coal_distance(kind: str, a, b, r, obstacle) -> tuple[float, np.ndarray]:
    """coal's signed distance and its normal turned to ours (obstacle -> arm)."""
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    request.gjk_tolerance = 1e-14
    request.epa_tolerance = 1e-14
    result = coal.DistanceResult()
    d = coal.distance(*coal_arm(a, b, r), *coal_obstacle(kind, obstacle), request, result)
    return d, -np.asarray(result.normal)


# --- fixtures ------------------------------------------------------------------------------


@pytest.fixture(scope="module", params=KINDS)
def evaluated(request) -> tuple[Cases, dict[str, np.ndarray]]:
    seed = 1000 + KINDS.index(request.param)
    cases = with_touching(make_cases(request.param, seed), seed + 1)
    return cases, ours(cases)


# --- tests ---------------------------------------------------------------------------------


def test_families_present(evaluated):
    cases, prox = evaluated
    assert {"generic", "touching", "deep", "parallel", "exact", "degenerate"} <= set(cases.family)
    d = prox["distance"][:, 0]
    assert (d > 0.01).sum() > 30 and (d < -0.01).sum() > 30, "both separated and penetrating"


def test_distance_against_coal(evaluated):
    """Every case where coal's distance is ours: all separated cases, and penetrating ones
    except against a box. The normals agree where the closest points are distinct (clearly
    separated, or penetrating with the deepest point off the obstacle's axis or centre)."""
    cases, prox = evaluated
    worst = worst_normal = 0.0
    compared = 0
    for i in range(len(cases)):
        d = prox["distance"][i, 0]
        if cases.kind == "box" and d < 0:
            continue
        ref, ref_normal = coal_distance(
            cases.kind, cases.a[i], cases.b[i], cases.r[i], cases.obstacle[i]
        )
        worst = max(worst, abs(d - ref))
        compared += 1
        assert abs(d - ref) < TOL_DISTANCE, (cases.family[i], i, d, ref)
        q = prox["point_arm"][i] + cases.r[i] * prox["normal"][i]
        sd_q = obstacle_sd(cases.kind, cases.obstacle[i])(q)
        if d > 1e-3 or (
            cases.kind != "box" and sd_q + radius(cases.kind, cases.obstacle[i]) > 1e-3
        ):
            error = np.abs(prox["normal"][i] - ref_normal).max()
            worst_normal = max(worst_normal, error)
            assert error < TOL_GRADIENT, (cases.family[i], i, prox["normal"][i], ref_normal)
    assert compared > 150
    print(
        f"{cases.kind}: {compared} cases against coal, max |error| {worst:.2e} m,"
        f" normal {worst_normal:.1e}"
    )


def radius(kind: str, obstacle: tuple) -> float:
    """The obstacle's radius (sphere, capsule), 0 otherwise: ``SD + radius`` is the distance
    to its centre or axis, where its normal is undefined."""
    return float(obstacle[-1]) if kind in ("sphere", "capsule") else 0.0


def test_distance_against_brute_force(evaluated):
    """Penetrating box cases (and, as a cross-check, every penetrating case) against the dense
    sampling + bounded minimisation of the exact signed distance function."""
    cases, prox = evaluated
    worst = 0.0
    compared = 0
    for i in range(len(cases)):
        d = prox["distance"][i, 0]
        if d >= 0:
            continue
        ref = brute_force_distance(
            cases.kind, cases.a[i], cases.b[i], cases.r[i], cases.obstacle[i]
        )
        worst = max(worst, abs(d - ref))
        compared += 1
        assert abs(d - ref) < TOL_DISTANCE, (cases.family[i], i, d, ref)
    assert compared > 30
    print(f"{cases.kind}: {compared} penetrating cases against brute force, max {worst:.2e} m")


def test_normal_and_witnesses(evaluated):
    """Unit normal; ``point_arm - point_obstacle = distance * normal``; the obstacle witness on
    the obstacle's surface, the arm witness within ``r`` of the arm's axis (on its surface
    except at a box kink, where the face normal is not orthogonal to the axis)."""
    cases, prox = evaluated
    normal, pa, po = prox["normal"], prox["point_arm"], prox["point_obstacle"]
    assert np.abs(np.linalg.norm(normal, axis=1) - 1).max() < TOL_IDENTITY
    gap = pa - po - prox["distance"] * normal
    assert np.abs(gap).max() < TOL_IDENTITY
    for i in range(len(cases)):
        sd = obstacle_sd(cases.kind, cases.obstacle[i])
        assert abs(sd(po[i])) < TOL_IDENTITY, (cases.family[i], i, sd(po[i]))
        arm = segment_distance(pa[i], cases.a[i], cases.b[i])
        assert arm < cases.r[i] + TOL_IDENTITY
        if cases.kind != "box" or prox["distance"][i, 0] > 0:
            assert abs(arm - cases.r[i]) < TOL_IDENTITY, (cases.family[i], i, arm)


def smooth_at_deepest_point(kind: str, obstacle, q: np.ndarray) -> bool:
    """Whether the obstacle's signed distance is differentiable, with a unique supporting
    face, at the axis point ``q`` (so that the distance's translation gradient is defined)."""
    if kind == "sphere":
        return np.linalg.norm(q - obstacle[0]) > 1e-4
    if kind == "capsule":
        return segment_distance(q, obstacle[0], obstacle[1]) > 1e-4
    if kind == "box":
        c, rot, h = obstacle
        x = rot.T @ (q - c)
        if box_sd(q, c, rot, h) > 1e-4:
            return True
        faces = np.sort(np.concatenate([x - h, -x - h]))
        return faces[-1] - faces[-2] > 1e-4
    return True


def smooth_cases(cases: Cases, prox: dict[str, np.ndarray]) -> list[int]:
    """Cases whose distance is smooth in the arm's pose: not the ``exact`` family (built on
    feature boundaries) and with a differentiable obstacle distance at the deepest point."""
    out = []
    for i in range(len(cases)):
        q = prox["point_arm"][i] + cases.r[i] * prox["normal"][i]
        if cases.family[i] != "exact" and smooth_at_deepest_point(cases.kind, cases.obstacle[i], q):
            out.append(i)
    return out


FD_STEP = 1e-6


def differences(cases: Cases, checked: list[int], move_b: bool) -> np.ndarray:
    """Distances with ``a`` (and ``b`` if ``move_b``) moved by ``+-FD_STEP`` along each world
    axis: shape ``(len(checked), 3, 2)``, ``[..., 0]`` forward, ``[..., 1]`` backward."""
    shifted = Cases(cases.kind)
    for i in checked:
        for e in np.eye(3):
            for s in (FD_STEP, -FD_STEP):
                b = cases.b[i] + s * e if move_b else cases.b[i]
                shifted.add(cases.a[i] + s * e, b, cases.r[i], cases.obstacle[i], "")
    return ours(shifted)["distance"][:, 0].reshape(len(checked), 3, 2)


def test_translation_gradient_is_normal(evaluated):
    """Translating the whole arm by ``e`` changes the distance at the rate ``normal . e``
    (envelope theorem), wherever the distance is smooth."""
    cases, prox = evaluated
    checked = smooth_cases(cases, prox)
    d = differences(cases, checked, move_b=True)
    gradient = (d[:, :, 0] - d[:, :, 1]) / (2 * FD_STEP)
    error = np.abs(gradient - prox["normal"][checked])
    assert len(checked) > 0.8 * len(cases)
    assert error.max() < TOL_GRADIENT, (checked[error.max(axis=1).argmax()], error.max())
    print(f"{cases.kind}: translation gradient on {len(checked)} cases, max {error.max():.1e}")


def test_endpoint_gradient(evaluated):
    """Moving the endpoint ``a`` alone changes the distance at the rate ``(1 - t) normal``,
    ``t`` the deepest point's parameter, where the distance is smooth in ``a`` (cases where
    the one-sided differences disagree, a kink, are left out). Generic and deep cases only:
    moving ``a`` alone turns a parallel case non-parallel (the minimiser jumps, a kink) and a
    zero-length arm into a segment."""
    cases, prox = evaluated
    checked = [i for i in smooth_cases(cases, prox) if cases.family[i] in ("generic", "deep")]
    d = differences(cases, checked, move_b=False)
    d0 = prox["distance"][checked, 0][:, None]
    forward, backward = (d[:, :, 0] - d0) / FD_STEP, (d0 - d[:, :, 1]) / FD_STEP
    smooth = np.abs(forward - backward).max(axis=1) < 1e-3
    gradient = (d[:, :, 0] - d[:, :, 1]) / (2 * FD_STEP)
    expected = []
    for i in checked:
        q = prox["point_arm"][i] + cases.r[i] * prox["normal"][i]
        u = cases.b[i] - cases.a[i]
        expected.append((1 - (q - cases.a[i]) @ u / (u @ u)) * prox["normal"][i])
    error = np.abs(gradient - np.array(expected))[smooth]
    assert smooth.sum() > 0.8 * len(checked)
    assert error.max() < TOL_GRADIENT, error.max()
    print(f"{cases.kind}: endpoint gradient on {smooth.sum()} cases, max {error.max():.1e}")


@pytest.mark.parametrize("kind", KINDS)
def test_derivatives_finite_at_singular_configurations(kind):
    """No NaN or inf in the outputs or their Jacobians where normals are undefined: zero-length
    arm, axis through a sphere centre / crossing a capsule axis / through a box centre,
    exactly touching."""
    f = proximity_function(kind)
    sym = [ca.SX.sym(n, f.size_in(k)) for k, n in enumerate(f.name_in())]
    outs = f(*sym)
    jac = ca.Function(
        "j",
        sym,
        [
            ca.jacobian(
                ca.vertcat(*[ca.vec(o) for o in outs]), ca.vertcat(*[ca.vec(s) for s in sym])
            )
        ],
    )
    obstacles = {
        "halfspace": ([0.0, 0, 0], [0.0, 0, 1]),
        "sphere": ([0.0, 0, 0], 0.5),
        "capsule": ([0.0, 0, -1], [0.0, 0, 1], 0.3),
        "box": ([0.0, 0, 0], np.eye(3), [0.5, 0.5, 0.5]),
    }
    arms = [
        ([0.0, 0, 0], [0.0, 0, 0], 0.1),
        ([-1.0, 0, 0], [1.0, 0, 0], 0.1),
        ([0.0, 0, 0.5], [0.0, 0, 0.5], 0.0),
        ([0.0, 0, -1], [0.0, 0, 1], 0.1),
        ([0.5, 0.5, 0.5], [1.0, 1.0, 1.0], 0.0),
    ]
    for arm in arms:
        args = [*arm, *obstacles[kind]]
        for value in [*f(*args), jac(*args)]:
            assert np.all(np.isfinite(np.array(value))), (kind, arm)
        distance, normal, pa, po = (np.array(v).ravel() for v in f(*args))
        assert abs(np.linalg.norm(normal) - 1) < TOL_IDENTITY
        assert np.abs(pa - po - distance * normal).max() < TOL_IDENTITY


def test_symbolic_use():
    """The pair functions are pure SX: they accept symbols and keep no Python branch."""
    a, b, c = ca.SX.sym("a", 3), ca.SX.sym("b", 3), ca.SX.sym("c", 3)
    prox = capsule_sphere(a, b, 0.1, c, 0.5)
    assert all(isinstance(v, ca.SX) for v in prox)
    assert ca.depends_on(prox.distance, ca.vertcat(a, b, c))


def test_parallel_capsules_have_a_consistent_jacobian():
    """For parallel axes (parallel in exact arithmetic, not in floating point) the guard
    keeps the ill-conditioned line solution out: the Jacobian of the distance is then a
    gradient of the closest pair, ``d/da = (1 - s) n``, ``d/dc0 = -(1 - t) n``, ... and
    ``-1`` for the radii, so no entry exceeds 1 (a rounding-noise ``s`` would add
    ``dd/ds * ds/dx`` with ``ds/dx ~ 1 / |d1 x d2|^2``)."""
    rng = np.random.default_rng(7)
    f = proximity_function("capsule")
    sym = [ca.SX.sym(n, f.size_in(k)) for k, n in enumerate(f.name_in())]
    jac = ca.Function("j", sym, [ca.jacobian(f(*sym)[0], ca.vertcat(*sym))])
    worst = 0.0
    for _ in range(300):
        d = unit(rng.normal(size=3))
        c0 = rng.normal(size=3) * 0.2
        offset = unit(np.cross(d, rng.normal(size=3))) * rng.uniform(0.0, 0.3)
        a = c0 + offset + rng.uniform(-0.5, 0.5) * d
        args = [a, a + d * rng.uniform(0.2, 1) * rng.choice([-1, 1]), 0.05]
        args += [c0, c0 + d * rng.uniform(0.2, 1), 0.05]
        worst = max(worst, np.abs(np.array(jac(*args))).max())
    assert worst < 1 + 1e-9, worst

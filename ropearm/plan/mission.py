"""The panel-release mission (MODEL.md section 7): its scene's geometry and the naive schedule.

:func:`mission_scene` reads the gap, its offset from the straight arm and the latch's depth
off a description's obstacles named ``satellite``, ``panel`` and ``latch`` (world-fixed,
axis-aligned boxes; the gap runs along +z, as in the ``panel-release`` preset,
:mod:`ropearm.model.scenes`) and checks them against MODEL.md's bounds and the arm. The
naive schedule (:func:`naive_schedule`) is what the mission must beat: the servicer drifts
towards the latch while the arm ramps to the shape that puts its tip on the latch, blind to
the obstacles.

World frame, SI units; the straight arm's axis is the world's z axis through the origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..commands import bending_schedule, bent_state
from ..compiled import Model
from ..model.description import ModelDescription
from ..model.errors import ModelError
from ..sim.signals import InputSchedule

#: MODEL.md section 7's bounds on the scene
MAX_GAP_DIAMETERS = 4.0  # the gap's clear width at most 4 link diameters
MIN_ENTRANCE_OFFSET_M = 0.2  # the entrance at least 0.2 m off the straight arm's axis
MIN_LATCH_DEPTH_M = 0.3  # the latch at least 0.3 m inside the gap
ROLES = ("satellite", "panel", "latch")


@dataclass(frozen=True)
class MissionScene:
    """The gap between the panel's inner face (``near_wall_x_m``) and the satellite's
    (``far_wall_x_m``): its clear width and centre line (x, m), its entrance (z of the two
    boxes' near faces, m), the latch's face towards the arm (z, m) and the x of its middle,
    where the tip pushes; the depth of the latch inside the gap (m) and the offset of the
    gap's centre line from the straight arm's axis (m)."""

    near_wall_x_m: float
    far_wall_x_m: float
    entrance_z_m: float
    latch_face_z_m: float
    latch_x_m: float

    @property
    def gap_width_m(self) -> float:
        return self.far_wall_x_m - self.near_wall_x_m

    @property
    def gap_centre_x_m(self) -> float:
        return 0.5 * (self.near_wall_x_m + self.far_wall_x_m)

    @property
    def entrance_offset_m(self) -> float:
        return abs(self.gap_centre_x_m)

    @property
    def latch_depth_m(self) -> float:
        return self.latch_face_z_m - self.entrance_z_m


def _box_of(desc: ModelDescription, role: str) -> tuple[int, np.ndarray, np.ndarray]:
    """Index, lower and upper corner (world, m) of the obstacle named ``role``."""
    for i, o in enumerate(desc.obstacles):
        if o.name != role:
            continue
        field = f"environment.obstacles[{i}]"
        if o.shape != "box" or o.frame != "world" or o.quaternion_wxyz != (1.0, 0.0, 0.0, 0.0):
            raise ModelError(
                field, f"the mission's {role!r} must be a world-fixed, axis-aligned box"
            )
        c, h = np.array(o.position_m), np.array(o.half_extents_m)
        return i, c - h, c + h
    raise ModelError(
        "environment.obstacles",
        f"the mission needs obstacles named {list(ROLES)}; {role!r} is missing",
    )


def mission_scene(desc: ModelDescription) -> MissionScene:
    """The mission's geometry (:class:`MissionScene`), checked: the gap's width against
    MODEL.md's 4 link diameters and against the arm (a gap no wider than the thickest link
    is refused naming the panel and the width), the entrance's offset and the latch's depth
    against their bounds, the latch inside the gap (ModelError naming the field)."""
    i_panel, panel_lo, panel_hi = _box_of(desc, "panel")
    _i_body, body_lo, _body_hi = _box_of(desc, "satellite")
    i_latch, latch_lo, latch_hi = _box_of(desc, "latch")
    scene = MissionScene(
        near_wall_x_m=float(panel_hi[0]),
        far_wall_x_m=float(body_lo[0]),
        entrance_z_m=float(min(panel_lo[2], body_lo[2])),
        latch_face_z_m=float(latch_lo[2]),
        latch_x_m=float(0.5 * (latch_lo[0] + latch_hi[0])),
    )
    diameter = 2.0 * max(desc.contact_radii_m()[:-1])
    width = scene.gap_width_m
    panel = f"environment.obstacles[{i_panel}]"
    if width <= diameter:
        raise ModelError(
            panel,
            f"the gap between 'panel' and 'satellite' is {width:.4g} m wide, no wider than the "
            f"arm ({diameter:.4g} m): the arm cannot enter it",
        )
    if width > MAX_GAP_DIAMETERS * diameter + 1e-12:
        raise ModelError(
            panel,
            f"the gap is {width:.4g} m wide; MODEL.md's mission allows at most "
            f"{MAX_GAP_DIAMETERS:g} link diameters ({MAX_GAP_DIAMETERS * diameter:.4g} m)",
        )
    if scene.entrance_offset_m < MIN_ENTRANCE_OFFSET_M - 1e-12:
        raise ModelError(
            panel,
            f"the gap's centre line is {scene.entrance_offset_m:.4g} m off the straight arm's "
            f"axis; the mission needs at least {MIN_ENTRANCE_OFFSET_M:g} m",
        )
    latch = f"environment.obstacles[{i_latch}]"
    if scene.latch_depth_m < MIN_LATCH_DEPTH_M - 1e-12:
        raise ModelError(
            latch,
            f"the latch is {scene.latch_depth_m:.4g} m inside the gap; the mission needs at "
            f"least {MIN_LATCH_DEPTH_M:g} m",
        )
    if not scene.near_wall_x_m < scene.latch_x_m < scene.far_wall_x_m:
        raise ModelError(latch, "the latch's middle must lie inside the gap")
    return scene


def entry_bending(model: Model, scene: MissionScene) -> np.ndarray:
    """Group bending (n_groups x 2, rad) of an S-bend that puts the tip over the latch,
    heading +z: group 0 bends by +B about y, group 1 by -B, the others stay straight; B
    solved for the tip's x (the straight arm's frame: platform at the origin)."""
    g = model.topology.n_groups
    if g < 2:
        raise ModelError("model.groups", "the mission's S-bend needs at least two groups")

    def bending(b: float) -> np.ndarray:
        out = np.zeros((g, 2))
        out[0, 1], out[1, 1] = b, -b
        return out

    def tip_x(b: float) -> float:
        return float(model.outputs(bent_state(model, bending(b)))["tip_position"][0])

    target = scene.latch_x_m
    if tip_x(1.4) < target:
        raise ModelError(
            "environment.obstacles",
            f"the latch at x = {target:.4g} m is out of the S-bend's reach (the tip reaches "
            f"x = {tip_x(1.4):.4g} m at most)",
        )
    return bending(brentq(lambda b: tip_x(b) - target, 0.0, 1.4, xtol=1e-12))


def naive_schedule(
    model: Model, scene: MissionScene, duration_s: float
) -> tuple[np.ndarray, InputSchedule, np.ndarray]:
    """The naive mission: the arm ramps linearly to :func:`entry_bending` over
    ``duration_s`` while the servicer drifts along +z at the speed that brings the tip to
    the latch's face (the tip sphere touching it) at the end. Returns the initial state
    (straight, the platform drifting), the drive schedule and the final bending."""
    final = entry_bending(model, scene)
    bent = model.outputs(bent_state(model, final))
    tip_z = float(bent["tip_position"][2])
    travel = scene.latch_face_z_m - model.description.contact_radii_m()[-1] - tip_z
    x0 = np.zeros(model.nx)
    x0[3] = 1.0
    x0[model.x_layout.slice("linear_velocity")] = [0.0, 0.0, travel / duration_s]
    zero = np.zeros_like(final)
    return x0, bending_schedule(model, [(0.0, zero), (duration_s, final)]), final


__all__ = ["MissionScene", "entry_bending", "mission_scene", "naive_schedule"]

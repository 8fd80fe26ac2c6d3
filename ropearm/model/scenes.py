"""Scenes: arms with an environment. ``panel-release`` is MODEL.md section 7's mission.

The target satellite's body and its folded solar panel leave a straight gap; the pressing
device that holds the panel (the latch) sits inside it. The servicer (the paper arm on its
free-floating platform) starts straight, clear of everything, its axis along the world's z
axis through the origin; the gap runs along +z beside it. World frame, SI units:

* gap: clear width 0.12 m (3 link diameters: MODEL.md allows at most 4, 0.16 m), centre line
  x = 0.30 m, y = 0 (0.30 m off the straight arm's axis: at least 0.2 m, so the arm must bend
  to enter), entrance at z = 2.60 m (the straight tip's sphere ends at 2.42 m: 0.18 m clear);
* satellite body: a 1.2 m cube whose face x = 0.36 m is the gap's far wall (world-fixed);
* panel: 0.04 m thick, 1.0 m wide, 1.2 m long, its inner face x = 0.24 m the gap's near wall
  (world-fixed; folded against the body, as a failed deployment leaves it);
* latch: a 0.06 m cube on the body's wall inside the gap, its face towards the arm at
  z = 3.00 m (0.40 m inside: at least 0.3 m), spanning x = 0.30 .. 0.36 m (half the gap: the
  tip, on x = 0.33 m, pushes its face along +z).

The numbers are of the size the paper's task implies (a 1.8 m arm of 0.02 m radius reaching
past a panel edge into a slot a few arm diameters wide); the contact law is the default of
:class:`~ropearm.model.environment.ContactParameters` (a hard, lightly damped metal contact).
:func:`ropearm.plan.mission.mission_geometry` recovers the gap, the offset and the latch's
depth from the obstacles and checks them against MODEL.md's bounds.
"""

from __future__ import annotations

from .description import ModelDescription
from .environment import Environment, Obstacle

GAP_CENTRE_X_M = 0.30
GAP_WIDTH_M = 0.12
ENTRANCE_Z_M = 2.60
LATCH_FACE_Z_M = 3.00
LATCH_CENTRE_X_M = 0.33
BODY_SIZE_M = 1.2
PANEL_THICKNESS_M = 0.04


def _box(name: str, centre, half) -> Obstacle:
    return Obstacle.parse(
        {"name": name, "shape": "box", "position_m": list(centre), "half_extents_m": list(half)},
        f"scene.{name}",
    )


def panel_release_obstacles() -> tuple[Obstacle, Obstacle, Obstacle]:
    """The satellite body, the folded panel and the latch (see the module docstring)."""
    far_wall = GAP_CENTRE_X_M + 0.5 * GAP_WIDTH_M
    near_wall = GAP_CENTRE_X_M - 0.5 * GAP_WIDTH_M
    half_body = 0.5 * BODY_SIZE_M
    z_mid = ENTRANCE_Z_M + half_body
    body = _box("satellite", (far_wall + half_body, 0.0, z_mid), (half_body, half_body, half_body))
    panel = _box(
        "panel",
        (near_wall - 0.5 * PANEL_THICKNESS_M, 0.0, z_mid),
        (0.5 * PANEL_THICKNESS_M, 0.5, half_body),
    )
    latch_half = 0.5 * (far_wall - GAP_CENTRE_X_M)
    latch = _box(
        "latch",
        (far_wall - latch_half, 0.0, LATCH_FACE_Z_M + latch_half),
        (latch_half, latch_half, latch_half),
    )
    return body, panel, latch


def panel_release(arm: ModelDescription) -> ModelDescription:
    """``arm`` (the paper preset) before the satellite's gap (MODEL.md section 7; the module
    docstring)."""
    data = arm.to_dict()
    data["name"] = "panel-release"
    data["description"] = (
        "MODEL.md section 7's mission: the paper arm, straight, before the 0.12 m gap between "
        "a satellite's body and its folded panel, 0.30 m off its axis; the latch 0.40 m inside"
    )
    data["environment"] = Environment(panel_release_obstacles()).to_dict()
    return ModelDescription.from_dict(data)


__all__ = ["panel_release", "panel_release_obstacles"]

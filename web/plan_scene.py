"""The second arm of a plan: the naive replay, a translucent magenta ghost of the arm.

Layouts (:data:`LAYOUTS`, the Plan tab's "Naive arm" choice):

* ``"side by side"`` (the default): moved along world x by :func:`side_offset` (the arm's
  span and a quarter), with a label over each arm; its platform is shown only if that
  clears the plan's platform (the platforms' attitude change, a fraction of a
  milliradian, is in the Plan tab's chart rather than in the picture); the camera presets
  then frame both arms (:meth:`NaiveArm.framing`);
* ``"ghost"``: on the same spot as the plan's arm, so that the two shapes are compared
  directly (where they part, the magenta one shows; where they agree, the plan's opaque arm
  hides it); its platform is hidden (it would coincide with the plan's);
* ``"hidden"``.

The arm's handles live under one scene frame (``/naive``), so a layout is one assignment
to that frame's position or visibility; a frame update sets the arm's pose like the plan
arm's (:meth:`~ropearm.web.scene.ArmScene.show_frame`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .run import LoadedRun
from .scene import ArmScene

NAIVE_RGB = (214, 39, 160)  # magenta: no group colour (scene.GROUP_RGB), no tension colour
NAIVE_HEX = "#d627a0"  # the same, for the naive series of the charts
LAYOUTS = ("side by side", "ghost", "hidden")


def side_offset(plan: LoadedRun, naive: LoadedRun) -> np.ndarray:
    """World offset (m) of the naive arm beside the plan's: along x, by the arms' span
    (the diameter of the larger sphere around either over its whole run) plus a quarter."""
    reach = 2.0 * max(plan.centre_and_radius()[1], naive.centre_and_radius()[1])
    return np.array([1.25 * reach, 0.0, 0.0])


class NaiveArm:
    """The naive replay's arm in ``scene`` under ``prefix``, beside ``plan``'s arm."""

    def __init__(
        self, scene: Any, naive: LoadedRun, plan: LoadedRun, prefix: str = "/naive"
    ) -> None:
        self.prefix = prefix
        self.offset = side_offset(plan, naive)
        # the naive platform, side by side, only where it does not cut into the plan's
        self.platform_clear = float(self.offset[0]) >= float(np.max(plan.geometry.platform_box[:2]))
        self.layout = LAYOUTS[0]
        self.node = scene.add_frame(prefix, show_axes=False)
        self.arm = ArmScene(scene, naive, prefix, tint=NAIVE_RGB)
        top = max(float(plan.bounds[1][2]), float(naive.bounds[1][2]))
        above = 0.15 * plan.centre_and_radius()[1]
        self.labels = [
            scene.add_label(
                f"{prefix}_plan_label",
                "plan",
                position=(*_xy(plan), top + above),
                anchor="bottom-center",
                visible=False,
            ),
            scene.add_label(
                f"{prefix}/label",
                "naive",
                position=(*_xy(naive), top + above),
                anchor="bottom-center",
                visible=False,
            ),
        ]
        self.set_layout(self.layout)

    @property
    def run(self) -> LoadedRun:
        return self.arm.run

    def set_run(self, naive: LoadedRun) -> None:
        """New frames of the same model (a reloaded plan): the same handles."""
        self.arm.run = naive

    def set_layout(self, layout: str) -> None:
        """One of :data:`LAYOUTS`; anything else is a :class:`ValueError`."""
        if layout not in LAYOUTS:
            raise ValueError(f"layout: must be one of {LAYOUTS}, got {layout!r}")
        self.layout = layout
        side = layout == "side by side"
        self.node.position = tuple(float(v) for v in (self.offset if side else np.zeros(3)))
        self.node.visible = layout != "hidden"
        self.arm.platform.visible = side and self.platform_clear
        for label in self.labels:
            label.visible = side

    def show_frame(self, i: int) -> None:
        """Set the arm to its frame ``i`` (inside the session's ``atomic()`` block)."""
        self.arm.show_frame(i)

    def framing(self, centre: np.ndarray, radius: float) -> tuple[np.ndarray, float]:
        """Centre (world, m) and radius (m) of a sphere holding the plan's arm (``centre``,
        ``radius``) and, side by side, this one too."""
        if self.layout != "side by side":
            return centre, radius
        other, r_other = self.run.centre_and_radius()
        other = other + self.offset
        mid = 0.5 * (centre + other)
        return mid, 0.5 * float(np.linalg.norm(other - centre)) + max(radius, r_other)

    def remove(self) -> None:
        self.arm.remove()
        for label in self.labels:
            label.remove()
        self.node.remove()


def _xy(run: LoadedRun) -> tuple[float, float]:
    centre, _ = run.centre_and_radius()
    return float(centre[0]), float(centre[1])

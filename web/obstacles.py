"""The obstacles of a run and its contact forces in the 3D scene (docs/contact.md).

Every obstacle is one translucent mesh in its local frame (a half-space as a thin square
slab below its plane, 2 m across): a world-fixed one placed once, a platform-fixed one under
a frame that follows the platform in every frame update. The contact forces on the arm are
one line-segment set, an arrow shaft per capsule-obstacle pair from its contact point along
its force, scaled so that the run's largest force is :data:`ARROW_M` long (a pair out of
contact has a zero-length arrow). The arm's contact capsules are drawn as a translucent
sleeve over every link (one batched mesh), coloured by that capsule's least clearance:
red in contact, through yellow, to green at :data:`CLEAR_M` and beyond.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .scene import box_mesh, cylinder_mesh, merge, sphere_mesh

CLEAR_M = 0.05  # m: a capsule this far from every obstacle is drawn fully green
SLEEVE_OPACITY = 0.3

OBSTACLE_RGB = (205, 80, 80)
OBSTACLE_OPACITY = 0.45
FORCE_RGB = (250, 200, 30)
ARROW_M = 0.15  # m: the drawn length of the run's largest contact force
HALFSPACE_SIZE_M = 2.0
HALFSPACE_THICKNESS_M = 0.01


def clearance_rgb(clearance: np.ndarray) -> np.ndarray:
    """RGB uint8 (..., 3) of clearances (m): red at <= 0, yellow at CLEAR_M / 2, green at
    CLEAR_M and beyond."""
    s = np.clip(np.asarray(clearance, dtype=float) / CLEAR_M, 0.0, 1.0)[..., None]
    red, yellow, green = (np.array(c, dtype=float) for c in ((220, 40, 40), (240, 200, 40),
                                                               (60, 170, 80)))  # fmt: skip
    rgb = np.where(s < 0.5, red + (yellow - red) * 2 * s, yellow + (green - yellow) * (2 * s - 1))
    return np.round(rgb).astype(np.uint8)


def obstacle_mesh(obstacle) -> tuple[np.ndarray, np.ndarray]:
    """The mesh of an obstacle in its local frame: vertices (V, 3), faces (F, 3)."""
    if obstacle.shape == "sphere":
        v, f = sphere_mesh(obstacle.radius_m, 12, 20)
        return v.astype(np.float32), f.astype(np.uint32)
    if obstacle.shape == "capsule":
        r, h = obstacle.radius_m, 0.5 * obstacle.length_m
        top, bottom = sphere_mesh(r, 12, 20), sphere_mesh(r, 12, 20)
        return merge(
            cylinder_mesh(r, -h, h, n=24),
            (top[0] + [0, 0, h], top[1]),
            (bottom[0] - [0, 0, h], bottom[1]),
        )
    if obstacle.shape == "box":
        return merge(box_mesh(2.0 * np.asarray(obstacle.half_extents_m), np.zeros(3)))
    size = [HALFSPACE_SIZE_M, HALFSPACE_SIZE_M, HALFSPACE_THICKNESS_M]
    return merge(box_mesh(np.array(size), np.array([0, 0, -0.5 * HALFSPACE_THICKNESS_M])))


class ObstacleScene:
    """The obstacles and contact-force arrows of one run in ``scene`` under ``prefix``."""

    def __init__(self, scene: Any, run: Any, prefix: str) -> None:
        self.run = run
        self.handles: list[Any] = []
        desc = run.description
        self.platform = scene.add_frame(
            f"{prefix}/platform_frame",
            show_axes=False,
            wxyz=run.body_wxyz[0, 0],
            position=run.body_pos[0, 0],
        )
        self.handles.append(self.platform)
        for obstacle in desc.obstacles:
            parent = prefix if obstacle.frame == "world" else f"{prefix}/platform_frame"
            v, f = obstacle_mesh(obstacle)
            self.handles.append(
                scene.add_mesh_simple(
                    f"{parent}/{obstacle.name}", v, f, color=OBSTACLE_RGB,
                    opacity=OBSTACLE_OPACITY, wxyz=obstacle.quaternion_wxyz,
                    position=obstacle.position_m, cast_shadow=False, receive_shadow=False,
                )
            )  # fmt: skip
        self.scale = self._scale(run)
        contact = run.contact
        self.sleeves = self._sleeves(scene, run, prefix) if contact is not None else None
        self.arrows = None
        if contact is not None and contact.points.shape[1]:
            self.arrows = scene.add_line_segments(
                f"{prefix}/contact_forces", self._segments(0),
                np.tile(np.array(FORCE_RGB, dtype=np.uint8), (contact.points.shape[1], 2, 1)),
                thickness=4.0, thickness_units="screen",
            )  # fmt: skip
            self.handles.append(self.arrows)

    def _sleeves(self, scene: Any, run: Any, prefix: str) -> Any:
        """The links' contact capsules (radius and length by instance scale; the tip's
        sphere is left to the tip marker), coloured by clearance."""
        geom = run.geometry
        radii = np.asarray(run.description.contact_radii_m()[:-1], dtype=np.float32)
        v, f = merge(cylinder_mesh(1.0, 0.0, 1.0, n=20))
        scales = np.stack([radii, radii, geom.link_lengths.astype(np.float32)], axis=1)
        handle = scene.add_batched_meshes_simple(
            f"{prefix}/arm_clearance", v, f,
            batched_wxyzs=run.body_wxyz[0, 1:], batched_positions=run.body_pos[0, 1:],
            batched_scales=scales, batched_colors=self._sleeve_rgb(run, 0),
            opacity=SLEEVE_OPACITY, cast_shadow=False, receive_shadow=False,
        )  # fmt: skip
        self.handles.append(handle)
        return handle

    @staticmethod
    def _sleeve_rgb(run: Any, i: int) -> np.ndarray:
        return clearance_rgb(run.contact.body_clearance[i, :-1])

    @staticmethod
    def _scale(run: Any) -> float:
        """m per N: the run's largest contact force drawn :data:`ARROW_M` long."""
        c = run.contact
        largest = float(np.max(np.linalg.norm(c.forces, axis=2))) if c is not None else 0.0
        return ARROW_M / largest if largest > 0 else 0.0

    def set_run(self, run: Any) -> None:
        """Another run of the same model: the same handles, its frames."""
        self.run = run
        self.scale = self._scale(run)

    def _segments(self, i: int) -> np.ndarray:
        """The arrow shafts of frame ``i``: (P, 2, 3), contact point to point + scaled force."""
        c = self.run.contact
        return np.stack([c.points[i], c.points[i] + self.scale * c.forces[i]], axis=1)

    def show_frame(self, i: int) -> None:
        """Follow the platform and redraw the forces of frame ``i`` (inside ``atomic()``)."""
        self.platform.wxyz = self.run.body_wxyz[i, 0]
        self.platform.position = self.run.body_pos[i, 0]
        if self.arrows is not None:
            self.arrows.points = self._segments(i)
        if self.sleeves is not None:
            self.sleeves.batched_wxyzs = self.run.body_wxyz[i, 1:]
            self.sleeves.batched_positions = self.run.body_pos[i, 1:]
            self.sleeves.batched_colors = self._sleeve_rgb(self.run, i)

    def remove(self) -> None:
        for h in reversed(self.handles):  # children before the platform frame
            h.remove()

"""The 3D scene of one run in a Viser scene (a client's own, or the server's for exports).

Handles (all in the world frame): the platform (a batched mesh of its equivalent solid
box), the links (ONE batched mesh, an instance per link in its link frame: a spine with a
guide disc at every rope-hole plane), the joints and the tip (one batched mesh of spheres),
the driving ropes (ONE line-segment set, a segment per division, coloured by tension),
platform and tip axes, and a ghost of the rest shape for the mode view. A frame update
assigns the few arrays of these handles inside one ``atomic()`` block, so links and ropes
are applied together by the browser and never drift apart.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import Any

import numpy as np

from .kinematics import ArmGeometry
from .run import LoadedRun

GROUP_RGB = np.array(
    [[66, 110, 180], [200, 110, 60], [70, 150, 90], [150, 80, 160], [180, 150, 40],
     [60, 150, 170], [170, 70, 90], [110, 110, 110]],
    dtype=np.uint8,
)  # fmt: skip
PLATFORM_RGB = (150, 156, 166)
JOINT_RGB = (60, 60, 60)
TIP_RGB = (220, 40, 40)
GHOST_RGB = (120, 120, 120)
ROPE_THICKNESS_PX = 3.0
TINTED_OPACITY = 0.5  # a tinted arm (the naive replay beside a plan's)
TINTED_ROPE_PX = 1.5


# ---------------------------------------------------------------------- meshes (numpy)
def _orient(vertices: np.ndarray, faces: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Faces of a convex piece wound counter-clockwise seen from outside (normals out)."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    normal = np.cross(b - a, c - a)
    inward = np.sum(normal * ((a + b + c) / 3.0 - centre), axis=1) < 0
    faces = faces.copy()
    faces[inward] = faces[inward][:, ::-1]
    return faces


def cylinder_mesh(radius: float, z0: float, z1: float, n: int = 18):
    """A closed cylinder along z from z0 to z1 (m): vertices (V, 3), faces (F, 3)."""
    th = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    ring = np.stack([radius * np.cos(th), radius * np.sin(th), np.zeros(n)], axis=1)
    bottom, top = ring + np.array([0.0, 0.0, z0]), ring + np.array([0.0, 0.0, z1])
    # side and caps get their own vertices (sharp edges)
    v = np.concatenate([bottom, top, bottom, top, [[0, 0, z0], [0, 0, z1]]])
    i = np.arange(n)
    j = (i + 1) % n
    side = np.concatenate([np.stack([i, j, n + i], 1), np.stack([j, n + j, n + i], 1)])
    cb, ct = 4 * n, 4 * n + 1
    caps = np.concatenate(
        [
            np.stack([np.full(n, cb), 2 * n + j, 2 * n + i], 1),
            np.stack([np.full(n, ct), 3 * n + i, 3 * n + j], 1),
        ]
    )
    faces = np.concatenate([side, caps])
    return v, _orient(v, faces, np.array([0.0, 0.0, 0.5 * (z0 + z1)]))


def sphere_mesh(radius: float, n_lat: int = 8, n_lon: int = 14):
    """A UV sphere about the origin: vertices (V, 3), faces (F, 3)."""
    lat = np.linspace(0.0, np.pi, n_lat + 1)[1:-1]
    lon = np.linspace(0.0, 2.0 * np.pi, n_lon, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    ring = np.stack([np.sin(la) * np.cos(lo), np.sin(la) * np.sin(lo), np.cos(la)], -1)
    v = np.concatenate([[[0, 0, 1.0]], ring.reshape(-1, 3), [[0, 0, -1.0]]]) * radius
    faces = []
    idx = 1 + np.arange((n_lat - 1) * n_lon).reshape(n_lat - 1, n_lon)
    j = (np.arange(n_lon) + 1) % n_lon
    faces.append(np.stack([np.zeros(n_lon, int), idx[0], idx[0, j]], 1))
    for r in range(n_lat - 2):
        a, b = idx[r], idx[r + 1]
        faces += [np.stack([a, b, b[j]], 1), np.stack([a, b[j], a[j]], 1)]
    south = len(v) - 1
    faces.append(np.stack([np.full(n_lon, south), idx[-1, j], idx[-1]], 1))
    f = np.concatenate(faces)
    return v, _orient(v, f, np.zeros(3))


def box_mesh(edges: np.ndarray, centre: np.ndarray):
    """A box with ``edges`` (3,) (m) about ``centre`` (3,): vertices (24, 3), faces (12, 3)."""
    h = 0.5 * np.asarray(edges, dtype=float)
    verts, faces = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, w = [a for a in range(3) if a != axis]
            quad = []
            for su, sw in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis], p[u], p[w] = sign * h[axis], su * h[u], sw * h[w]
                quad.append(p)
            k = len(verts)
            verts += quad
            faces += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
    v = np.array(verts) + centre
    return v, _orient(v, np.array(faces), np.asarray(centre, dtype=float))


def merge(*meshes):
    vs, fs, k = [], [], 0
    for v, f in meshes:
        vs.append(v)
        fs.append(f + k)
        k += len(v)
    return np.concatenate(vs).astype(np.float32), np.concatenate(fs).astype(np.uint32)


def link_mesh(geom: ArmGeometry) -> tuple[np.ndarray, np.ndarray, float]:
    """The mesh of link 1 in its frame (spine + guide discs at its rope holes) and its
    length (m); other links are instances scaled along z by their length ratio."""
    length = float(geom.link_lengths[0])
    hole = geom.hole_radius() or 0.5 * geom.joint_radius
    spine = 0.45 * hole
    pieces = [cylinder_mesh(spine, 0.0, length)]
    zs = np.unique(np.round(geom.rope_local[geom.rope_body == 1, 2], 6))
    disc = max(0.04 * length, 0.1 * hole)
    for z in zs:
        pieces.append(cylinder_mesh(1.25 * hole, z - 0.5 * disc, z + 0.5 * disc, n=24))
    v, f = merge(*pieces)
    return v, f, length


# ---------------------------------------------------------------------- the scene
class ArmScene:
    """The handles of one run's arm in ``scene`` (a ``viser`` SceneApi), under ``prefix``.

    With ``tint`` (RGB), the arm is drawn as a translucent ghost of that colour (links,
    joints, platform at ``TINTED_OPACITY``; thin ropes, still coloured by tension; no body
    frames and no rest-shape ghost): the second arm of a plan, beside the opaque one."""

    def __init__(
        self,
        scene: Any,
        run: LoadedRun,
        prefix: str = "/arm",
        *,
        tint: tuple[int, int, int] | None = None,
    ) -> None:
        self.scene = scene
        self.run = run
        self.prefix = prefix
        self.tint = tint
        look: dict[str, Any] = {} if tint is None else {"opacity": TINTED_OPACITY}
        geom = run.geometry
        n = geom.n_links
        i0 = 0
        lv, lf, lref = link_mesh(geom)
        scales = np.ones((n, 3), dtype=np.float32)
        scales[:, 2] = geom.link_lengths / lref
        self._link_scales = scales
        link_rgb = GROUP_RGB[geom.link_group % len(GROUP_RGB)]
        if tint is not None:
            link_rgb = np.tile(np.array(tint, dtype=np.uint8), (n, 1))

        def link_batch(name: str, colors: np.ndarray, **kwargs: Any):
            return scene.add_batched_meshes_simple(
                f"{prefix}/{name}",
                lv,
                lf,
                batched_wxyzs=run.body_wxyz[i0, 1:],
                batched_positions=run.body_pos[i0, 1:],
                batched_scales=scales,
                batched_colors=colors,
                cast_shadow=False,
                receive_shadow=False,
                **kwargs,
            )

        self.links = link_batch("links", link_rgb, **look)
        self.ghost = None
        if tint is None:
            self.ghost = link_batch(
                "ghost",
                GHOST_RGB,
                opacity=0.25,
                visible=False,
            )
        r_joint = 0.35 * geom.joint_radius
        sv, sf = sphere_mesh(1.0)
        ball_scale = np.full(n + 1, r_joint, dtype=np.float32)
        ball_scale[-1] = 1.6 * r_joint
        ball_rgb = np.tile(np.array(JOINT_RGB, dtype=np.uint8), (n + 1, 1))
        ball_rgb[-1] = TIP_RGB
        if tint is not None:
            ball_rgb[:-1] = tint
        unit = np.tile(np.array([1.0, 0, 0, 0], dtype=np.float32), (n + 1, 1))
        self.balls = scene.add_batched_meshes_simple(
            f"{prefix}/joints",
            sv.astype(np.float32),
            sf.astype(np.uint32),
            batched_wxyzs=unit,
            batched_positions=run.ball_pos[i0],
            batched_scales=ball_scale,
            batched_colors=ball_rgb,
            cast_shadow=False,
            receive_shadow=False,
            **look,
        )
        bv, bf = box_mesh(geom.platform_box, geom.platform_com)
        self.platform = scene.add_batched_meshes_simple(
            f"{prefix}/platform",
            bv.astype(np.float32),
            bf.astype(np.uint32),
            batched_wxyzs=run.body_wxyz[i0, :1],
            batched_positions=run.body_pos[i0, :1],
            batched_colors=PLATFORM_RGB,
            flat_shading=True,
            cast_shadow=False,
            receive_shadow=False,
            **look,
        )
        axes_len = 0.55 * float(np.max(geom.platform_box))  # just out of the platform
        tip_scale = min(1.0, 0.1 * float(np.sum(geom.link_lengths)) / axes_len)
        self.axes = scene.add_batched_axes(
            f"{prefix}/axes",
            batched_wxyzs=self._axes_wxyz(run.body_wxyz[i0], run.tip_wxyz[i0]),
            batched_positions=self._axes_pos(run.body_pos[i0], run.ball_pos[i0]),
            batched_scales=np.array([1.0, tip_scale], dtype=np.float32),
            axes_length=axes_len,
            axes_radius=0.01 * axes_len,
            visible=tint is None,
        )
        self.ropes = None
        if run.segments.shape[1]:
            self.ropes = scene.add_line_segments(
                f"{prefix}/ropes",
                run.segments[i0],
                run.segment_rgb[i0],
                thickness=ROPE_THICKNESS_PX if tint is None else TINTED_ROPE_PX,
                thickness_units="screen",
            )
        self.frame = i0

    @staticmethod
    def _axes_wxyz(body_wxyz: np.ndarray, tip_wxyz: np.ndarray) -> np.ndarray:
        return np.stack([body_wxyz[0], tip_wxyz])

    @staticmethod
    def _axes_pos(body_pos: np.ndarray, ball_pos: np.ndarray) -> np.ndarray:
        return np.stack([body_pos[0], ball_pos[-1]])

    # ------------------------------------------------------------------ updates
    def show_frame(self, i: int) -> None:
        """Set every moving handle to frame ``i`` of the run (call inside ``atomic()``)."""
        run = self.run
        self.show_pose(
            run.body_wxyz[i],
            run.body_pos[i],
            run.ball_pos[i],
            run.tip_wxyz[i],
            run.segments[i],
            run.segment_rgb[i],
        )
        self.frame = i

    def show_pose(
        self,
        body_wxyz: np.ndarray,
        body_pos: np.ndarray,
        ball_pos: np.ndarray,
        tip_wxyz: np.ndarray | None,
        segments: np.ndarray,
        segment_rgb: np.ndarray | None = None,
    ) -> None:
        """Set the arm to one pose (world frame arrays of one frame)."""
        self.links.batched_wxyzs = body_wxyz[1:]
        self.links.batched_positions = body_pos[1:]
        self.platform.batched_wxyzs = body_wxyz[:1]
        self.platform.batched_positions = body_pos[:1]
        self.balls.batched_positions = ball_pos
        if tip_wxyz is None:
            tip_wxyz = body_wxyz[-1]
        self.axes.batched_wxyzs = self._axes_wxyz(body_wxyz, tip_wxyz)
        self.axes.batched_positions = self._axes_pos(body_pos, ball_pos)
        if self.ropes is not None:
            self.ropes.points = segments
            if segment_rgb is not None:
                self.ropes.colors = segment_rgb

    def show_ghost(self, body_wxyz: np.ndarray | None, body_pos: np.ndarray | None) -> None:
        """Show the rest shape as a transparent ghost (None hides it; a tinted arm has
        none)."""
        if self.ghost is None:
            return
        if body_wxyz is None or body_pos is None:
            self.ghost.visible = False
            return
        self.ghost.batched_wxyzs = body_wxyz[1:]
        self.ghost.batched_positions = body_pos[1:]
        self.ghost.visible = True

    def set_axes_visible(self, visible: bool) -> None:
        self.axes.visible = visible and self.tint is None

    def remove(self) -> None:
        for h in (self.links, self.ghost, self.balls, self.platform, self.axes, self.ropes):
            if h is not None:
                h.remove()


def add_reference(scene: Any, run: LoadedRun, prefix: str = "/reference") -> list[Any]:
    """World frame axes at the origin and a grid under the run's lowest point."""
    centre, radius = run.centre_and_radius()
    box = float(np.max(run.geometry.platform_box))
    z = float(run.platform_bounds[0][2] - 0.6 * box)
    size = max(float(np.ceil(4.0 * max(radius, box))), 1.0)
    return [
        scene.add_frame(f"{prefix}/world", axes_length=0.55 * box, axes_radius=0.005 * box),
        scene.add_grid(
            f"{prefix}/grid",
            width=size,
            height=size,
            cell_size=size / 20.0,
            section_size=size / 4.0,
            position=(float(centre[0]), float(centre[1]), z),
        ),
    ]


AtomicFactory = Callable[[], AbstractContextManager[None]]

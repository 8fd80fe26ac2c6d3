"""Ready-made models: ``paper`` (MODEL.md, 5 x 6 links, 15 ropes), ``small`` (2 x 3 links) and
``panel-release`` (the paper arm before MODEL.md section 7's gap, :mod:`.scenes`).

:func:`rope_arm` generates the reference layout for any size: groups of identical links,
connecting ropes inside every group, and ``ropes_per_group`` driving ropes per group, rope
(g, j) at the angle ``2*pi*(g + n_groups*j) / (n_groups*ropes_per_group)`` around the link
axis, threaded from the base exit hole through both holes of every link of groups 0..g and
fixed at the distal hole of group g's last link.

The two rope stiffnesses of ``paper`` (``E_c * A_c`` and ``E_d * A_d``) are calibrated to the
paper's highest natural frequencies (1217 Hz elastic, 223 Hz with the driving ropes alone);
``python -m ropearm.calibration`` reruns that calibration (see ``docs/calibration.md``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from . import scenes
from .description import (
    ConnectingRope,
    DrivingRope,
    Group,
    Link,
    ModelDescription,
    Mount,
    Platform,
    RopePoint,
    Tip,
)

ROPE_AREA_M2 = math.pi * 0.0005**2  # 1 mm diameter ropes

# Calibrated Young's moduli (Pa) for ROPE_AREA_M2; see ropearm/calibration.py.
PAPER_CONNECTING_E_PA = 1.6304600679879786e10
PAPER_DRIVING_E_PA = 2.6662877832428528e11


def solid_cylinder_inertia(mass_kg: float, radius_m: float, length_m: float):
    """Inertia (kg*m^2) of a solid cylinder about its centre, axis along z."""
    ixx = mass_kg * (3.0 * radius_m**2 + length_m**2) / 12.0
    izz = 0.5 * mass_kg * radius_m**2
    return ((ixx, 0.0, 0.0), (0.0, ixx, 0.0), (0.0, 0.0, izz))


def solid_box_inertia(mass_kg: float, a_m: float, b_m: float, c_m: float):
    """Inertia (kg*m^2) of a solid box with edges a, b, c along x, y, z, about its centre."""
    return (
        (mass_kg * (b_m**2 + c_m**2) / 12.0, 0.0, 0.0),
        (0.0, mass_kg * (a_m**2 + c_m**2) / 12.0, 0.0),
        (0.0, 0.0, mass_kg * (a_m**2 + b_m**2) / 12.0),
    )


def rope_arm(
    *,
    name: str,
    n_groups: int,
    links_per_group: int,
    ropes_per_group: int = 3,
    platform_mass_kg: float = 200.0,
    platform_size_m: float = 1.0,
    mount_z_m: float = 0.6,
    link_length_m: float = 0.06,
    link_radius_m: float = 0.02,
    link_mass_kg: float = 0.1,
    tip_mass_kg: float = 0.2,
    tip_length_m: float = 0.05,
    tip_radius_m: float = 0.02,
    joint_radius_m: float = 0.02,
    connecting_area_m2: float = ROPE_AREA_M2,
    connecting_e_pa: float = PAPER_CONNECTING_E_PA,
    connecting_damping_s: float = 0.0,
    rope_radius_m: float = 0.015,
    hole_offset_m: float = 0.005,
    driving_area_m2: float = ROPE_AREA_M2,
    driving_e_pa: float = PAPER_DRIVING_E_PA,
    pretension_n: float = 200.0,
    friction: float = 0.0,
    law: str = "paper",
    description: str = "",
) -> ModelDescription:
    """The reference layout of MODEL.md for any number of groups and links (SI units)."""
    h, ell, rd = hole_offset_m, link_length_m, rope_radius_m
    link = Link(
        length_m=ell,
        mass_kg=link_mass_kg,
        com_m=(0.0, 0.0, 0.5 * ell),
        inertia_kg_m2=solid_cylinder_inertia(link_mass_kg, link_radius_m, ell),
    )
    conn = ConnectingRope(
        area_m2=connecting_area_m2,
        youngs_modulus_pa=connecting_e_pa,
        joint_radius_m=joint_radius_m,
        length_m=ell,
        damping_s=connecting_damping_s,
    )
    groups = tuple(
        Group(links=(link,) * links_per_group, connecting_rope=conn) for _ in range(n_groups)
    )
    mount = (0.0, 0.0, mount_z_m)
    n_ropes = n_groups * ropes_per_group
    ropes = []
    for j in range(ropes_per_group):
        for g in range(n_groups):
            phi = 2.0 * math.pi * (g + n_groups * j) / n_ropes
            cx, cy = rd * math.cos(phi), rd * math.sin(phi)
            pts = [RopePoint(0, (cx, cy, mount_z_m - h))]
            for k in range(1, (g + 1) * links_per_group + 1):
                pts.append(RopePoint(k, (cx, cy, h)))
                pts.append(RopePoint(k, (cx, cy, ell - h)))
            ropes.append(
                DrivingRope(
                    name=f"rope[{g},{j}]",
                    points=tuple(pts),
                    youngs_modulus_pa=driving_e_pa,
                    area_m2=driving_area_m2,
                    pretension_n=pretension_n,
                    friction=(friction,) * (len(pts) - 2),
                    law=law,
                )
            )
    ropes.sort(key=lambda r: r.name)
    return ModelDescription(
        name=name,
        description=description,
        platform=Platform(
            mass_kg=platform_mass_kg,
            com_m=(0.0, 0.0, 0.0),
            inertia_kg_m2=solid_box_inertia(
                platform_mass_kg, platform_size_m, platform_size_m, platform_size_m
            ),
        ),
        mount=Mount(position_m=mount),
        groups=groups,
        tip=Tip(
            mass_kg=tip_mass_kg,
            com_m=(0.0, 0.0, 0.5 * tip_length_m),
            inertia_kg_m2=solid_cylinder_inertia(tip_mass_kg, tip_radius_m, tip_length_m),
        ),
        driving_ropes=tuple(ropes),
    )


def paper() -> ModelDescription:
    """The paper's manipulator: 5 groups x 6 links, 50 connecting springs, 15 driving ropes."""
    return rope_arm(
        name="paper",
        n_groups=5,
        links_per_group=6,
        description="Ma, Liang, Wang (2020) reference manipulator, MODEL.md geometry, "
        "rope stiffnesses calibrated to the paper's natural frequencies",
    )


def small() -> ModelDescription:
    """A 2 x 3 link version of the paper's arm (6 ropes) for fast tests."""
    return rope_arm(
        name="small",
        n_groups=2,
        links_per_group=3,
        description="2 groups x 3 links, paper geometry, for fast tests",
    )


def panel_release() -> ModelDescription:
    """MODEL.md section 7's mission scene: the paper arm before the satellite's gap
    (:mod:`ropearm.model.scenes`)."""
    return scenes.panel_release(paper())


PRESETS: dict[str, Callable[[], ModelDescription]] = {
    "paper": paper,
    "small": small,
    "panel-release": panel_release,
}


def preset(name: str) -> ModelDescription:
    """A preset by name; raises :class:`ValueError` listing the known names."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ValueError(
            f"preset: unknown name {name!r}; known presets are {sorted(PRESETS)}"
        ) from None

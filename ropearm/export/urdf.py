"""URDF export of a model description: kinematics, inertias and display for ROS tools.

* ``platform`` is the root (base) link. The real platform floats freely; URDF has no
  free joint at its root, so a ROS tool shows the arm relative to the platform (a user adds
  a ``floating`` joint or a ``world`` link if the tool needs one).
* Universal joint k is two ``revolute`` joints through one centre: ``alpha_k`` (about x of
  the predecessor, parent ``link{k-1}`` or ``platform``, child the massless ``cross{k}``) and
  ``beta_k`` (about y of the cross, child ``link{k}``), so a link's rotation is
  ``Rx(alpha_k) Ry(beta_k)`` as in ropearm. Joint 1's origin is the mount (position and
  orientation as roll-pitch-yaw).
* The tip is a ``fixed`` child link of the last link.
* Inertials are the description's (about the centre of mass, body axes); visuals are a box
  and cylinders of the bodies' equivalent sizes. The ropes are not in URDF.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from ..model.description import ModelDescription
from . import geometry as geo

#: ropearm has no joint limits; URDF's revolute joints need some (+-pi, no effort/velocity
#: limit modelled: the joints are passive, driven by the ropes)
JOINT_LIMIT_RAD = math.pi


def _inertial(link: ET.Element, mass: float, com, inertia) -> None:
    el = ET.SubElement(link, "inertial")
    ET.SubElement(el, "origin", xyz=geo.fmt(com), rpy="0 0 0")
    ET.SubElement(el, "mass", value=geo.fmt(mass))
    i = inertia
    ET.SubElement(
        el,
        "inertia",
        ixx=geo.fmt(i[0][0]),
        ixy=geo.fmt(i[0][1]),
        ixz=geo.fmt(i[0][2]),
        iyy=geo.fmt(i[1][1]),
        iyz=geo.fmt(i[1][2]),
        izz=geo.fmt(i[2][2]),
    )


def _visual(link: ET.Element, xyz, shape: str, material: str, **size: str) -> None:
    vis = ET.SubElement(link, "visual")
    ET.SubElement(vis, "origin", xyz=geo.fmt(xyz), rpy="0 0 0")
    geom = ET.SubElement(vis, "geometry")
    ET.SubElement(geom, shape, **size)
    ET.SubElement(vis, "material", name=material)


def _collision_capsule(link: ET.Element, capsule) -> None:
    """An arm contact capsule as URDF collision elements: a cylinder along the axis (link z)
    and a sphere at each end (URDF has no capsule; the union is exactly the capsule)."""
    (x, y, z0), z1, r = capsule.start_m, capsule.end_m[2], capsule.radius_m
    parts = [((x, y, z0), "sphere", {"radius": geo.fmt(r)})]
    if z1 > z0:
        parts.append(((x, y, 0.5 * (z0 + z1)), "cylinder",
                      {"radius": geo.fmt(r), "length": geo.fmt(z1 - z0)}))  # fmt: skip
        parts.append(((x, y, z1), "sphere", {"radius": geo.fmt(r)}))
    for i, (xyz, shape, size) in enumerate(parts):
        col = ET.SubElement(link, "collision", name=f"{capsule.name}_{i}")
        ET.SubElement(col, "origin", xyz=geo.fmt(xyz), rpy="0 0 0")
        ET.SubElement(ET.SubElement(col, "geometry"), shape, **size)


def _joint(
    robot: ET.Element, name: str, kind: str, parent: str, child: str, xyz, rpy, axis=None
) -> None:
    j = ET.SubElement(robot, "joint", name=name, type=kind)
    ET.SubElement(j, "origin", xyz=geo.fmt(xyz), rpy=geo.fmt(rpy))
    ET.SubElement(j, "parent", link=parent)
    ET.SubElement(j, "child", link=child)
    if axis is not None:
        ET.SubElement(j, "axis", xyz=axis)
        ET.SubElement(
            j,
            "limit",
            lower=geo.fmt(-JOINT_LIMIT_RAD),
            upper=geo.fmt(JOINT_LIMIT_RAD),
            effort="0",
            velocity="0",
        )


def _materials(robot: ET.Element) -> None:
    for name, rgba in (("platform", "0.45 0.5 0.6 1"), ("link", "0.75 0.75 0.8 1")):
        mat = ET.SubElement(robot, "material", name=name)
        ET.SubElement(mat, "color", rgba=rgba)


def _platform(robot: ET.Element, model: ModelDescription) -> None:
    pl = model.platform
    link = ET.SubElement(robot, "link", name="platform")
    _inertial(link, pl.mass_kg, pl.com_m, pl.inertia_kg_m2)
    size = geo.equivalent_box_m(pl.mass_kg, pl.inertia_kg_m2)
    _visual(link, pl.com_m, "box", "platform", size=geo.fmt(size))


def _universal_joint(robot: ET.Element, model: ModelDescription, k: int, place) -> None:
    """Links ``cross{k}`` (massless) and ``link{k}`` and joints ``alpha_k``, ``beta_k``."""
    parent = "platform" if k == 1 else f"link{k - 1}"
    alpha, beta = geo.joint_names(k)
    ET.SubElement(robot, "link", name=f"cross{k}")
    _joint(
        robot,
        alpha,
        "revolute",
        parent,
        f"cross{k}",
        place.position_m,
        geo.quat_to_rpy(place.quaternion_wxyz),
        "1 0 0",
    )
    link = model.links[k - 1]
    el = ET.SubElement(robot, "link", name=f"link{k}")
    _inertial(el, link.mass_kg, link.com_m, link.inertia_kg_m2)
    radius = geo.equivalent_radius_m(link.mass_kg, link.inertia_kg_m2, link.length_m)
    _visual(
        el,
        (0.0, 0.0, 0.5 * link.length_m),
        "cylinder",
        "link",
        radius=geo.fmt(radius),
        length=geo.fmt(link.length_m),
    )
    if model.obstacles:
        for capsule in geo.contact_capsules(model):
            if capsule.link == k:
                _collision_capsule(el, capsule)
    _joint(robot, beta, "revolute", f"cross{k}", f"link{k}", (0, 0, 0), (0, 0, 0), "0 1 0")


def _tip(robot: ET.Element, model: ModelDescription) -> None:
    tip = ET.SubElement(robot, "link", name="tip")
    if model.tip.mass_kg > 0.0:
        _inertial(tip, model.tip.mass_kg, model.tip.com_m, model.tip.inertia_kg_m2)
    n = model.n_links
    _joint(robot, "tip_joint", "fixed", f"link{n}", "tip", geo.tip_origin(model), (0, 0, 0))


def to_urdf(model: ModelDescription) -> str:
    """The URDF text of ``model`` (kinematics, inertias, display; no ropes); with obstacles,
    the arm's contact capsules as collision elements (the obstacles are not part of a
    robot description: the MJCF export has them)."""
    robot = ET.Element("robot", name=model.name)
    robot.append(
        ET.Comment(
            " exported by ropearm (ropearm export, format urdf); SI units. The platform is "
            "free floating in ropearm: here it is the base link. "
        )
    )
    _materials(robot)
    _platform(robot, model)
    for k, place in enumerate(geo.placements(model), start=1):
        _universal_joint(robot, model, k, place)
    _tip(robot, model)
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"

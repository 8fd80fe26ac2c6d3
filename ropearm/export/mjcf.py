"""MuJoCo MJCF export of a model description (the elastic model, frictionless Hooke ropes).

What is exported, in ropearm's frames and units (SI; see ``docs/export.md``):

* ``platform``: a body with a free joint at its frame origin, ``<inertial pos mass
  fullinertia>`` exactly the description's (about the centre of mass, platform frame);
* ``link1`` .. ``linkN``: one body per link, two hinge joints through the joint centre,
  ``alpha_k`` about x then ``beta_k`` about the new y (MuJoCo composes the joints of a body in
  order, so the link's rotation is ``Rx(alpha_k) Ry(beta_k)`` as in ropearm); joint 1 carries
  the mount orientation as the body's ``quat``;
* ``tip``: a body without joints fixed to the last link (its own inertial);
* connecting ropes: one ``<fixed>`` tendon per spring, length ``theta_i1 - theta_i0``,
  ``stiffness`` kc, ``springlength 0``, ``damping`` kc * damping_s (a joint stiffness would
  pull every joint to its own zero instead of its neighbour's angle);
* driving ropes: one ``<spatial>`` tendon through a ``<site>`` at every hole (motor exit
  hole ... anchor) with ``springlength="0 l0"`` (a MuJoCo cable: pull only) and
  ``stiffness`` E A / l0, l0 from the pretension with Hooke's law;
* RK4, no gravity, visual geoms that do not collide (``contype``/``conaffinity`` 0);
* with obstacles (``environment``): the arm's contact capsules (``link{k}_contact``,
  ``tip_contact``; contype 1, conaffinity 0) and every obstacle as a geom of its shape
  (a half-space as a ``plane``; contype 0, conaffinity 1, so that the arm collides with the
  obstacles only, as in ropearm), in the world body or the platform's by its frame. MuJoCo's
  own contact model (soft constraints) is not ropearm's Hunt-Crossley law: the scene gives
  the same geometry and distances, not the same contact forces.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from ..model.description import ModelDescription
from . import geometry as geo

DEFAULT_TIMESTEP_S = 3e-4  # Numerical Example 1's step, below the paper preset's RK4 bound
LINK_RGBA = "0.75 0.75 0.8 1"
PLATFORM_RGBA = "0.45 0.5 0.6 1"
ROPE_RGBA = "0.9 0.5 0.1 1"


def _inertial(parent: ET.Element, mass: float, com, inertia) -> None:
    """``<inertial>`` about the centre of mass ``com`` (body frame), inertia tensor
    (kg*m^2) in the body's axes as ``fullinertia = ixx iyy izz ixy ixz iyz``."""
    i = inertia
    ET.SubElement(
        parent,
        "inertial",
        pos=geo.fmt(com),
        mass=geo.fmt(mass),
        fullinertia=geo.fmt([i[0][0], i[1][1], i[2][2], i[0][1], i[0][2], i[1][2]]),
    )


def _header(root: ET.Element, timestep: float) -> None:
    ET.SubElement(
        root,
        "compiler",
        angle="radian",
        inertiafromgeom="false",
        balanceinertia="false",
        fusestatic="false",
        boundmass="0",
        boundinertia="0",
        autolimits="true",
    )
    option = ET.SubElement(
        root, "option", timestep=geo.fmt(timestep), integrator="RK4", gravity="0 0 0"
    )
    ET.SubElement(option, "flag", energy="enable")
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "joint", type="hinge", damping="0", armature="0", stiffness="0")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", group="1")
    ET.SubElement(default, "site", size="0.001", group="2", rgba=ROPE_RGBA)
    ET.SubElement(default, "tendon", width="0.0005", rgba=ROPE_RGBA)


def _platform(world: ET.Element, model: ModelDescription) -> ET.Element:
    pl = model.platform
    body = ET.SubElement(world, "body", name="platform", pos="0 0 0", quat="1 0 0 0")
    ET.SubElement(body, "freejoint", name="platform")
    _inertial(body, pl.mass_kg, pl.com_m, pl.inertia_kg_m2)
    half = [0.5 * e for e in geo.equivalent_box_m(pl.mass_kg, pl.inertia_kg_m2)]
    ET.SubElement(
        body,
        "geom",
        name="platform",
        type="box",
        size=geo.fmt(half),
        pos=geo.fmt(pl.com_m),
        rgba=PLATFORM_RGBA,
    )
    return body


def _link(parent: ET.Element, model: ModelDescription, k: int, place) -> ET.Element:
    """Body of link k (1..N) with its universal joint, inertial and a visual cylinder."""
    link = model.links[k - 1]
    body = ET.SubElement(
        parent,
        "body",
        name=f"link{k}",
        pos=geo.fmt(place.position_m),
        quat=geo.fmt(place.quaternion_wxyz),
    )
    a, b = geo.joint_names(k)
    ET.SubElement(body, "joint", name=a, axis="1 0 0", pos="0 0 0")
    ET.SubElement(body, "joint", name=b, axis="0 1 0", pos="0 0 0")
    _inertial(body, link.mass_kg, link.com_m, link.inertia_kg_m2)
    radius = geo.equivalent_radius_m(link.mass_kg, link.inertia_kg_m2, link.length_m)
    ET.SubElement(
        body,
        "geom",
        name=f"link{k}",
        type="cylinder",
        size=geo.fmt(radius),
        fromto=geo.fmt([0.0, 0.0, 0.0, 0.0, 0.0, link.length_m]),
        rgba=LINK_RGBA,
    )
    return body


#: MuJoCo's geom type of every obstacle shape
MJCF_SHAPE = {"halfspace": "plane", "sphere": "sphere", "capsule": "capsule", "box": "box"}
OBSTACLE_RGBA = "0.8 0.3 0.3 0.5"


def _obstacle_size(obstacle) -> list[float]:
    """MuJoCo's ``size`` of an obstacle (a plane's: its drawn half extents and grid)."""
    if obstacle.shape == "halfspace":
        return [1.0, 1.0, 0.05]
    if obstacle.shape == "sphere":
        return [obstacle.radius_m]
    if obstacle.shape == "capsule":
        return [obstacle.radius_m, 0.5 * obstacle.length_m]
    return list(obstacle.half_extents_m)


def _obstacles(world: ET.Element, platform: ET.Element, model: ModelDescription) -> None:
    """Every obstacle as a colliding geom, in the world or the platform body."""
    for obstacle in model.obstacles:
        ET.SubElement(
            world if obstacle.frame == "world" else platform,
            "geom",
            name=obstacle.name,
            type=MJCF_SHAPE[obstacle.shape],
            size=geo.fmt(_obstacle_size(obstacle)),
            pos=geo.fmt(obstacle.position_m),
            quat=geo.fmt(obstacle.quaternion_wxyz),
            contype="0",
            conaffinity="1",
            rgba=OBSTACLE_RGBA,
        )


def _contact_capsule(body: ET.Element, capsule: geo.ContactCapsule) -> None:
    """An arm contact capsule (a sphere when its axis has no length)."""
    common = {"name": capsule.name, "contype": "1", "conaffinity": "0", "group": "3",
              "rgba": "0.2 0.6 0.9 0.3"}  # fmt: skip
    if capsule.start_m == capsule.end_m:
        ET.SubElement(body, "geom", type="sphere", size=geo.fmt([capsule.radius_m]),
                      pos=geo.fmt(capsule.start_m), **common)  # fmt: skip
        return
    ET.SubElement(body, "geom", type="capsule", size=geo.fmt([capsule.radius_m]),
                  fromto=geo.fmt([*capsule.start_m, *capsule.end_m]), **common)  # fmt: skip


def _tip(last: ET.Element, model: ModelDescription) -> None:
    origin = geo.tip_origin(model)
    tip = model.tip
    if tip.mass_kg == 0.0:
        ET.SubElement(last, "site", name="tip", pos=geo.fmt(origin), size="0.002")
        return
    body = ET.SubElement(last, "body", name="tip", pos=geo.fmt(origin), quat="1 0 0 0")
    _inertial(body, tip.mass_kg, tip.com_m, tip.inertia_kg_m2)
    ET.SubElement(body, "site", name="tip", pos="0 0 0", size="0.002")


def _sites(body: ET.Element, b: int, ropes: list[geo.HookeRope]) -> None:
    """A site at every hole of the driving ropes in body ``b`` (0 platform, k link k), at
    the hole's position in that body's frame; named ``rope{r}_{j}`` (rope r, point j from
    the motor exit hole)."""
    for rope in ropes:
        for j, (body_index, pos) in enumerate(rope.points):
            if body_index == b:
                ET.SubElement(body, "site", name=f"rope{rope.index}_{j}", pos=geo.fmt(pos))


def _tendons(root: ET.Element, model: ModelDescription, ropes: list[geo.HookeRope]) -> None:
    tendon = ET.SubElement(root, "tendon")
    names = geo.all_joint_names(model)
    for s in geo.springs(model):
        fixed = ET.SubElement(
            tendon,
            "fixed",
            name=f"connecting_{names[s.i0]}_{names[s.i1]}",
            stiffness=geo.fmt(s.stiffness_n_m_per_rad),
            damping=geo.fmt(s.damping_n_m_s),
            springlength="0",
        )
        ET.SubElement(fixed, "joint", joint=names[s.i0], coef="-1")
        ET.SubElement(fixed, "joint", joint=names[s.i1], coef="1")
    for rope in ropes:
        tendon.append(
            ET.Comment(
                f" driving rope {rope.name!r}: T = {rope.stiffness_n_per_m:.6g} N/m * "
                f"(L - {rope.rest_length_m:.9g} m) when taut; straight length "
                f"{rope.straight_length_m:.9g} m "
            )
        )
        spatial = ET.SubElement(
            tendon,
            "spatial",
            name=f"rope{rope.index}",
            stiffness=geo.fmt(rope.stiffness_n_per_m),
            damping="0",
            springlength=geo.fmt([0.0, rope.rest_length_m]),
        )
        for j in range(len(rope.points)):
            ET.SubElement(spatial, "site", site=f"rope{rope.index}_{j}")


def to_mjcf(model: ModelDescription, *, timestep_s: float = DEFAULT_TIMESTEP_S) -> str:
    """The MJCF text (MuJoCo XML) of ``model``: the elastic model with frictionless Hooke
    driving ropes (see the module docstring and ``docs/export.md``); ``timestep_s`` is the
    RK4 step (s) of ``<option>``."""
    if not timestep_s > 0.0:
        raise ValueError(f"timestep_s: must be > 0, got {timestep_s!r}")
    root = ET.Element("mujoco", model=model.name)
    root.append(ET.Comment(" exported by ropearm (ropearm export, format mjcf); SI units "))
    for note in geo.approximations(model):
        root.append(ET.Comment(f" approximation: {note} "))
    _header(root, timestep_s)
    world = ET.SubElement(root, "worldbody")
    ropes = geo.hooke_ropes(model)
    body = platform = _platform(world, model)
    _sites(body, 0, ropes)
    capsules = geo.contact_capsules(model) if model.obstacles else []
    for k, place in enumerate(geo.placements(model), start=1):
        body = _link(body, model, k, place)
        _sites(body, k, ropes)
        for capsule in capsules:
            if capsule.link == k:
                _contact_capsule(body, capsule)
    _tip(body, model)
    _obstacles(world, platform, model)
    _tendons(root, model, ropes)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"

"""The arm's environment: obstacles, their contact parameters and the arm's contact geometry.

Part of :class:`~ropearm.model.description.ModelDescription` as ``environment`` (MODEL.md
section 7). Every obstacle is a rigid primitive fixed in the world frame (the target
satellite: momentum is exchanged with the world) or in the platform frame (the servicer's own
body: the reaction acts on the platform). Its local frame has its origin at ``position_m`` and
the orientation ``quaternion_wxyz`` (local to the world or platform frame; scalar first, unit
norm); in it:

* ``halfspace``: the plane z = 0 with the solid on z < 0 (the outward normal is local +z);
* ``sphere``: centred at the origin, radius ``radius_m``;
* ``capsule``: the axis segment from z = -length_m/2 to +length_m/2, radius ``radius_m``;
* ``box``: centred at the origin, half extents ``half_extents_m`` along x, y, z.

The arm's contact geometry (:class:`ArmGeometry`): link k is a capsule of radius
``link_radius_m[k]`` along its axis from joint k's centre to joint k+1's; the tip body is a
capsule of ``tip_radius_m`` along the tip frame's z axis from ``tip_length_m`` behind the tip
frame origin to the origin (``tip_length_m = 0``: a sphere at the tip frame origin). By
default every link's radius is its group's ``connecting_rope.joint_radius_m`` (the joint
radius, 0.02 m for the paper arm) and the tip is a sphere of the last link's radius. The
platform does not collide, and neighbouring links touch at their joint by construction: no
self-contact is modelled.

The contact law (:class:`ContactParameters`, per obstacle) is MODEL.md section 7's:
penetration ``delta`` (m) at the deepest point, normal force ``f_n = k delta^n (1 + 1.5 c
d(delta)/dt)`` clamped at >= 0, friction ``-mu f_n tanh(|v_t| / v_eps) v_t / |v_t|``, potential
``k delta^(n+1) / (n+1)``; see ``docs/contact.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..enums import OBSTACLE_FRAMES, OBSTACLE_SHAPES
from . import checks as ck
from .errors import ModelError

#: how far from 1 the norm of an obstacle's quaternion may be
UNIT_QUATERNION_TOL = 1e-6


def unit_quaternion(field: str, value: Any) -> tuple[float, float, float, float]:
    """Four finite numbers (w, x, y, z) of unit norm (to :data:`UNIT_QUATERNION_TOL`)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)) or len(value) != 4:
        raise ModelError(field, f"must be a list of 4 numbers (w, x, y, z), got {value!r}")
    q = np.array([ck.number(f"{field}[{i}]", v) for i, v in enumerate(value)])
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > UNIT_QUATERNION_TOL:
        raise ModelError(
            field, f"must have unit norm (within {UNIT_QUATERNION_TOL:g}), got norm {norm!r}"
        )
    return tuple(float(v) for v in q / norm)  # type: ignore[return-value]


#: every contact parameter's allowed range: (lower bound, lower bound excluded, upper bound)
CONTACT_BOUNDS: dict[str, tuple[float, bool, float]] = {
    "stiffness_n_per_m_n": (0.0, True, 1e15),
    "exponent": (1.0, False, 3.0),
    "damping_s_per_m": (0.0, False, 1e4),
    "friction": (0.0, False, 10.0),
    "velocity_eps_m_s": (0.0, True, 10.0),
    "reference_force_n": (0.0, True, 1e9),
}


@dataclass(frozen=True, slots=True)
class ContactParameters:
    """The contact law of one obstacle with the arm (MODEL.md section 7).

    ``stiffness_n_per_m_n``: k (N/m^n); ``exponent``: n (>= 1; 1.5 Hertz-like);
    ``damping_s_per_m``: Hunt-Crossley c (s/m; at a low impact speed v0 the restitution is
    about ``1 - c v0``); ``friction``: mu (Coulomb, dimensionless); ``velocity_eps_m_s``: the
    tangential speed of the tanh regularisation (sticking creeps at below it);
    ``reference_force_n``: the largest contact force expected, at which the automatic time
    step resolves the contact's linearised stiffness ``n k^(1/n) F^((n-1)/n)``.
    """

    stiffness_n_per_m_n: float = 1e8
    exponent: float = 1.5
    damping_s_per_m: float = 1.0
    friction: float = 0.3
    velocity_eps_m_s: float = 1e-3
    reference_force_n: float = 10.0

    FIELDS = tuple(CONTACT_BOUNDS)

    @classmethod
    def parse(cls, d: Any, path: str) -> ContactParameters:
        d = ck.mapping(path, d, [], cls.FIELDS)
        default = cls()
        return cls(**{
            name: ck.number(f"{path}.{name}", d.get(name, getattr(default, name)), lo=lo,
                            lo_open=lo_open, hi=hi)
            for name, (lo, lo_open, hi) in CONTACT_BOUNDS.items()
        })  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in self.FIELDS}

    def linearised_stiffness_n_per_m(self) -> float:
        """dF/d(delta) (N/m) at the penetration where the force is ``reference_force_n``."""
        k, n, f = self.stiffness_n_per_m_n, self.exponent, self.reference_force_n
        return n * k ** (1.0 / n) * f ** ((n - 1.0) / n)


#: the size fields every shape needs, with their lower bounds (open: > 0)
SHAPE_SIZES: dict[str, tuple[str, ...]] = {
    "halfspace": (),
    "sphere": ("radius_m",),
    "capsule": ("radius_m", "length_m"),
    "box": ("half_extents_m",),
}
SIZE_FIELDS = ("radius_m", "length_m", "half_extents_m")
#: the largest obstacle size (m): a guard against overflowing distances, not a physical limit
MAX_SIZE_M = 1e6


@dataclass(frozen=True, slots=True)
class Obstacle:
    """A rigid primitive (see the module docstring for each shape's local geometry).

    ``size_vector`` packs the shape's sizes for the generated code: sphere (R, 0, 0), capsule
    (R, length/2, 0), box (hx, hy, hz), half-space (0, 0, 0)."""

    name: str
    shape: str
    frame: str
    position_m: ck.Vec3
    quaternion_wxyz: tuple[float, float, float, float]
    radius_m: float = 0.0
    length_m: float = 0.0
    half_extents_m: ck.Vec3 = (0.0, 0.0, 0.0)
    contact: ContactParameters = ContactParameters()

    @classmethod
    def parse(cls, d: Any, path: str) -> Obstacle:
        if not isinstance(d, dict):
            raise ModelError(path, f"must be an object, got {type(d).__name__}")
        shape = ck.choice(f"{path}.shape", d.get("shape"), OBSTACLE_SHAPES)
        sizes = SHAPE_SIZES[shape]
        d = ck.mapping(
            path,
            d,
            ["name", "shape", "position_m", *sizes],
            ["frame", "quaternion_wxyz", "contact"],
        )
        name = d["name"]
        if not isinstance(name, str) or not name or len(name) > 64:
            raise ModelError(
                f"{path}.name", f"must be a string of 1 to 64 characters, got {name!r}"
            )
        values: dict[str, Any] = {}
        for size in sizes:
            if size == "half_extents_m":
                h = ck.vec3(f"{path}.half_extents_m", d[size])
                for i, v in enumerate(h):
                    ck.number(f"{path}.half_extents_m[{i}]", v, lo=0.0, lo_open=True, hi=MAX_SIZE_M)
                values[size] = h
            else:
                lo_open = size == "radius_m"
                values[size] = ck.number(
                    f"{path}.{size}", d[size], lo=0.0, lo_open=lo_open, hi=MAX_SIZE_M
                )
        position = ck.vec3(f"{path}.position_m", d["position_m"])
        for i, v in enumerate(position):
            ck.number(f"{path}.position_m[{i}]", v, lo=-MAX_SIZE_M, hi=MAX_SIZE_M)
        return cls(
            name=name,
            shape=shape,
            frame=ck.choice(f"{path}.frame", d.get("frame", "world"), OBSTACLE_FRAMES),
            position_m=position,
            quaternion_wxyz=unit_quaternion(
                f"{path}.quaternion_wxyz", d.get("quaternion_wxyz", [1.0, 0.0, 0.0, 0.0])
            ),
            contact=ContactParameters.parse(d.get("contact", {}), f"{path}.contact"),
            **values,
        )

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "shape": self.shape,
            "frame": self.frame,
            "position_m": list(self.position_m),
            "quaternion_wxyz": list(self.quaternion_wxyz),
        }
        for size in SHAPE_SIZES[self.shape]:
            value = getattr(self, size)
            out[size] = list(value) if isinstance(value, tuple) else value
        out["contact"] = self.contact.to_dict()
        return out

    @property
    def size_vector(self) -> tuple[float, float, float]:
        if self.shape == "sphere":
            return (self.radius_m, 0.0, 0.0)
        if self.shape == "capsule":
            return (self.radius_m, 0.5 * self.length_m, 0.0)
        if self.shape == "box":
            return tuple(self.half_extents_m)  # type: ignore[return-value]
        return (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class ArmGeometry:
    """The arm's contact capsules: one radius per link (m), the tip capsule's radius and
    length (m). None: the defaults (the module docstring)."""

    link_radius_m: tuple[float, ...] | None = None
    tip_radius_m: float | None = None
    tip_length_m: float = 0.0

    @classmethod
    def parse(cls, d: Any, path: str, n_links: int) -> ArmGeometry:
        d = ck.mapping(path, d, [], ["link_radius_m", "tip_radius_m", "tip_length_m"])
        radius = d.get("link_radius_m")
        links = None
        if radius is not None:
            links = ck.number_or_list(
                f"{path}.link_radius_m", radius, n_links, f"one radius per link ({n_links})",
                lo=0.0, lo_open=True, hi=10.0,
            )  # fmt: skip
        tip = d.get("tip_radius_m")
        return cls(
            link_radius_m=links,
            tip_radius_m=None
            if tip is None
            else ck.number(f"{path}.tip_radius_m", tip, lo=0.0, lo_open=True, hi=10.0),
            tip_length_m=ck.number(
                f"{path}.tip_length_m", d.get("tip_length_m", 0.0), lo=0.0, hi=100.0
            ),
        )

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"tip_length_m": self.tip_length_m}
        if self.link_radius_m is not None:
            out["link_radius_m"] = list(self.link_radius_m)
        if self.tip_radius_m is not None:
            out["tip_radius_m"] = self.tip_radius_m
        return out

    @property
    def is_default(self) -> bool:
        return self.link_radius_m is None and self.tip_radius_m is None and self.tip_length_m == 0


#: the most obstacles a model may have (each adds O(links) work to every right-hand side)
MAX_OBSTACLES = 64


@dataclass(frozen=True, slots=True)
class Environment:
    """Obstacles (unique names) and the arm's contact geometry."""

    obstacles: tuple[Obstacle, ...] = ()
    arm: ArmGeometry = ArmGeometry()

    @classmethod
    def parse(cls, d: Any, path: str, n_links: int) -> Environment:
        d = ck.mapping(path, d, [], ["obstacles", "arm"])
        items = ck.sequence(f"{path}.obstacles", d.get("obstacles", []))
        if len(items) > MAX_OBSTACLES:
            raise ModelError(
                f"{path}.obstacles", f"must have at most {MAX_OBSTACLES} items, got {len(items)}"
            )
        obstacles = tuple(Obstacle.parse(o, f"{path}.obstacles[{i}]") for i, o in enumerate(items))
        seen: dict[str, int] = {}
        for i, o in enumerate(obstacles):
            if o.name in seen:
                raise ModelError(
                    f"{path}.obstacles[{i}].name",
                    f"must be unique; {o.name!r} is also obstacles[{seen[o.name]}]",
                )
            seen[o.name] = i
        return cls(obstacles, ArmGeometry.parse(d.get("arm", {}), f"{path}.arm", n_links))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"obstacles": [o.to_dict() for o in self.obstacles]}
        if not self.arm.is_default:
            out["arm"] = self.arm.to_dict()
        return out

    @property
    def is_empty(self) -> bool:
        """No obstacle and the default arm geometry: the model is as without an environment."""
        return not self.obstacles and self.arm.is_default


__all__ = [
    "MAX_OBSTACLES",
    "ArmGeometry",
    "ContactParameters",
    "Environment",
    "Obstacle",
    "unit_quaternion",
]

"""Typed, validated, immutable description of a rope-driven manipulator (JSON in and out).

Conventions (see ``docs/conventions.md``):

* SI units; every field name carries its unit suffix.
* Body 0 is the platform; body k (k = 1..N) is link k, counted from the platform.
* Link frame k: origin at joint k's centre, z along the link axis; joint k+1's centre is at
  ``(0, 0, length_m)`` of link k. Joint k rotates link k relative to its predecessor by
  ``Rx(alpha_k) @ Ry(beta_k)``.
* Inertia tensors are about the body's centre of mass, in the body's frame.
* The tip body is rigidly fixed to the last link; the tip frame has the last link's
  orientation and its origin at the last link's distal joint point plus ``offset_m``.
* Quaternions are scalar first: (w, x, y, z).
"""

from __future__ import annotations

import contextvars
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

# the rope laws: one definition, in ropearm/enums.py (re-exported here)
from ..enums import ELASTICITY_LAWS as ELASTICITY_LAWS
from ..enums import ElasticityLaw as ElasticityLaw
from . import checks as ck
from .environment import Environment
from .errors import ModelError

FORMAT = "ropearm.model/1"
# set while from_dict constructs a description from parts it has just parsed
_PARTS_PARSED: contextvars.ContextVar[bool] = contextvars.ContextVar(
    "ropearm_parts_parsed", default=False
)


def _inertia_to_json(m: ck.Mat3) -> list[list[float]]:
    return [list(row) for row in m]


@dataclass(frozen=True, slots=True)
class Platform:
    """The free-floating platform with the manipulator's base section (rigid)."""

    mass_kg: float
    com_m: ck.Vec3
    inertia_kg_m2: ck.Mat3

    @classmethod
    def parse(cls, d: Any, path: str) -> Platform:
        d = ck.mapping(path, d, ["mass_kg", "com_m", "inertia_kg_m2"])
        return cls(
            mass_kg=ck.number(f"{path}.mass_kg", d["mass_kg"], lo=0.0, lo_open=True),
            com_m=ck.vec3(f"{path}.com_m", d["com_m"]),
            inertia_kg_m2=ck.inertia(f"{path}.inertia_kg_m2", d["inertia_kg_m2"]),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "mass_kg": self.mass_kg,
            "com_m": list(self.com_m),
            "inertia_kg_m2": _inertia_to_json(self.inertia_kg_m2),
        }


@dataclass(frozen=True, slots=True)
class Mount:
    """Placement of joint 1's centre in the platform frame (position and orientation)."""

    position_m: ck.Vec3
    quaternion_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    @classmethod
    def parse(cls, d: Any, path: str) -> Mount:
        d = ck.mapping(path, d, ["position_m"], ["quaternion_wxyz"])
        return cls(
            position_m=ck.vec3(f"{path}.position_m", d["position_m"]),
            quaternion_wxyz=ck.quaternion(
                f"{path}.quaternion_wxyz", d.get("quaternion_wxyz", [1.0, 0.0, 0.0, 0.0])
            ),
        )

    def to_dict(self) -> dict[str, Any]:
        return {"position_m": list(self.position_m), "quaternion_wxyz": list(self.quaternion_wxyz)}


@dataclass(frozen=True, slots=True)
class Link:
    """One rigid link of the middle section, on a universal joint at its proximal end."""

    length_m: float
    mass_kg: float
    com_m: ck.Vec3
    inertia_kg_m2: ck.Mat3

    @classmethod
    def parse(cls, d: Any, path: str) -> Link:
        d = ck.mapping(path, d, ["length_m", "mass_kg", "com_m", "inertia_kg_m2"])
        return cls(
            length_m=ck.number(f"{path}.length_m", d["length_m"], lo=0.0, lo_open=True),
            mass_kg=ck.number(f"{path}.mass_kg", d["mass_kg"], lo=0.0, lo_open=True),
            com_m=ck.vec3(f"{path}.com_m", d["com_m"]),
            inertia_kg_m2=ck.inertia(f"{path}.inertia_kg_m2", d["inertia_kg_m2"]),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "length_m": self.length_m,
            "mass_kg": self.mass_kg,
            "com_m": list(self.com_m),
            "inertia_kg_m2": _inertia_to_json(self.inertia_kg_m2),
        }


@dataclass(frozen=True, slots=True)
class ConnectingRope:
    """Connecting ropes of one group: a torsion spring per neighbouring joint pair and axis.

    Stiffness ``kc = 2 * area * E * joint_radius**2 / length`` in N*m/rad; damping torque
    ``damping_s * kc * d_dot`` (``damping_s`` in seconds).
    """

    area_m2: float
    youngs_modulus_pa: float
    joint_radius_m: float
    length_m: float
    damping_s: float = 0.0

    @classmethod
    def parse(cls, d: Any, path: str) -> ConnectingRope:
        d = ck.mapping(
            path, d, ["area_m2", "youngs_modulus_pa", "joint_radius_m", "length_m"], ["damping_s"]
        )
        return cls(
            area_m2=ck.number(f"{path}.area_m2", d["area_m2"], lo=0.0, lo_open=True),
            youngs_modulus_pa=ck.number(
                f"{path}.youngs_modulus_pa", d["youngs_modulus_pa"], lo=0.0
            ),
            joint_radius_m=ck.number(
                f"{path}.joint_radius_m", d["joint_radius_m"], lo=0.0, lo_open=True
            ),
            length_m=ck.number(f"{path}.length_m", d["length_m"], lo=0.0, lo_open=True),
            damping_s=ck.number(f"{path}.damping_s", d.get("damping_s", 0.0), lo=0.0),
        )

    @property
    def stiffness_n_m_per_rad(self) -> float:
        return 2.0 * self.area_m2 * self.youngs_modulus_pa * self.joint_radius_m**2 / self.length_m

    def to_dict(self) -> dict[str, Any]:
        return {
            "area_m2": self.area_m2,
            "youngs_modulus_pa": self.youngs_modulus_pa,
            "joint_radius_m": self.joint_radius_m,
            "length_m": self.length_m,
            "damping_s": self.damping_s,
        }


@dataclass(frozen=True, slots=True)
class Group:
    """A group of links that the connecting ropes keep at (nearly) equal joint angles."""

    links: tuple[Link, ...]
    connecting_rope: ConnectingRope

    @classmethod
    def parse(cls, d: Any, path: str) -> Group:
        d = ck.mapping(path, d, ["links", "connecting_rope"])
        links = ck.sequence(f"{path}.links", d["links"], min_len=1)
        return cls(
            links=tuple(Link.parse(x, f"{path}.links[{i}]") for i, x in enumerate(links)),
            connecting_rope=ConnectingRope.parse(d["connecting_rope"], f"{path}.connecting_rope"),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "links": [x.to_dict() for x in self.links],
            "connecting_rope": self.connecting_rope.to_dict(),
        }


@dataclass(frozen=True, slots=True)
class Tip:
    """The end effector, rigidly fixed to the last link (mass 0 means no tip body)."""

    mass_kg: float
    com_m: ck.Vec3
    inertia_kg_m2: ck.Mat3
    offset_m: ck.Vec3 = (0.0, 0.0, 0.0)

    @classmethod
    def parse(cls, d: Any, path: str) -> Tip:
        d = ck.mapping(path, d, ["mass_kg", "com_m", "inertia_kg_m2"], ["offset_m"])
        mass = ck.number(f"{path}.mass_kg", d["mass_kg"], lo=0.0)
        if mass == 0.0:
            inertia = tuple(tuple(float(v) for v in row) for row in d["inertia_kg_m2"])
            if any(v != 0.0 for row in inertia for v in row):
                raise ModelError(f"{path}.inertia_kg_m2", "must be all zero when mass_kg is 0")
        else:
            inertia = ck.inertia(f"{path}.inertia_kg_m2", d["inertia_kg_m2"])
        return cls(
            mass_kg=mass,
            com_m=ck.vec3(f"{path}.com_m", d["com_m"]),
            inertia_kg_m2=inertia,  # type: ignore[arg-type]
            offset_m=ck.vec3(f"{path}.offset_m", d.get("offset_m", [0.0, 0.0, 0.0])),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "mass_kg": self.mass_kg,
            "com_m": list(self.com_m),
            "inertia_kg_m2": _inertia_to_json(self.inertia_kg_m2),
            "offset_m": list(self.offset_m),
        }


@dataclass(frozen=True, slots=True)
class RopePoint:
    """A contact point of a driving rope: a hole fixed in a body, coordinates in its frame."""

    body: int
    position_m: ck.Vec3

    @classmethod
    def parse(cls, d: Any, path: str, n_bodies: int) -> RopePoint:
        d = ck.mapping(path, d, ["body", "position_m"])
        return cls(
            body=ck.integer(f"{path}.body", d["body"], lo=0, hi=n_bodies - 1),
            position_m=ck.vec3(f"{path}.position_m", d["position_m"]),
        )

    def to_dict(self) -> dict[str, Any]:
        return {"body": self.body, "position_m": list(self.position_m)}


@dataclass(frozen=True, slots=True)
class DrivingRope:
    """A driving rope: ordered contact points from the motor exit hole to the anchor.

    ``friction[j]`` is the capstan coefficient of interior point j+1 (between divisions j+1
    and j+2, counted from the motor); there are ``len(points) - 2`` of them.
    ``pretension_n`` is the tension at the straight configuration with zero reel-in; the
    unstretched length follows from it. ``law`` is ``"paper"`` (paper Eq. 15-18, default) or
    ``"hooke"`` (Hooke's law on the unstretched length). ``velocity_eps_m_s`` regularises the
    sign of the sliding velocity: ``sgn(v) ~ tanh(v / velocity_eps_m_s)``.
    """

    name: str
    points: tuple[RopePoint, ...]
    youngs_modulus_pa: float
    area_m2: float
    pretension_n: float
    friction: tuple[float, ...]
    law: str = "paper"
    velocity_eps_m_s: float = 1e-4

    @property
    def axial_stiffness_n(self) -> float:
        return self.youngs_modulus_pa * self.area_m2

    @classmethod
    def parse(cls, d: Any, path: str, n_bodies: int) -> DrivingRope:
        d = ck.mapping(
            path,
            d,
            ["points", "youngs_modulus_pa", "area_m2", "pretension_n"],
            ["name", "friction", "law", "velocity_eps_m_s"],
        )
        pts = ck.sequence(f"{path}.points", d["points"], min_len=2)
        points = tuple(
            RopePoint.parse(p, f"{path}.points[{i}]", n_bodies) for i, p in enumerate(pts)
        )
        n_int = len(points) - 2
        friction = ck.number_or_list(
            f"{path}.friction", d.get("friction", 0.0), n_int,
            f"len(points) - 2 = {n_int} numbers", lo=0.0,
        )  # fmt: skip
        youngs = ck.number(
            f"{path}.youngs_modulus_pa", d["youngs_modulus_pa"], lo=0.0, lo_open=True
        )
        area = ck.number(f"{path}.area_m2", d["area_m2"], lo=0.0, lo_open=True)
        ea = youngs * area
        pre = ck.number(f"{path}.pretension_n", d["pretension_n"], lo=0.0, hi=0.5 * ea)
        name = d.get("name", path)
        if not isinstance(name, str) or not name:
            raise ModelError(f"{path}.name", f"must be a non-empty string, got {name!r}")
        return cls(
            name=name,
            points=points,
            youngs_modulus_pa=youngs,
            area_m2=area,
            pretension_n=pre,
            friction=friction,
            law=ck.choice(f"{path}.law", d.get("law", "paper"), ELASTICITY_LAWS),
            velocity_eps_m_s=ck.number(
                f"{path}.velocity_eps_m_s", d.get("velocity_eps_m_s", 1e-4), lo=0.0, lo_open=True
            ),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "points": [p.to_dict() for p in self.points],
            "youngs_modulus_pa": self.youngs_modulus_pa,
            "area_m2": self.area_m2,
            "pretension_n": self.pretension_n,
            "friction": list(self.friction),
            "law": self.law,
            "velocity_eps_m_s": self.velocity_eps_m_s,
        }


@dataclass(frozen=True, slots=True)
class ModelDescription:
    """A whole manipulator: platform, groups of links, tip, connecting and driving ropes.

    Construct it with :meth:`from_dict`, :meth:`load` or a preset; all of them validate.
    ``angle_eps_rad`` regularises the angle between two nearly collinear rope divisions
    (``theta = atan2(sqrt(|u x w|^2 + eps^2) - eps, u . w)``) so that its derivatives stay
    finite at the straight configuration; the bias it adds is at most ``eps`` per hole.
    """

    name: str
    platform: Platform
    mount: Mount
    groups: tuple[Group, ...]
    tip: Tip
    driving_ropes: tuple[DrivingRope, ...]
    angle_eps_rad: float = 1e-12
    description: str = field(default="", compare=False)
    environment: Environment = field(default_factory=Environment)

    # --- derived sizes -------------------------------------------------------------------
    @property
    def links(self) -> tuple[Link, ...]:
        return tuple(link for g in self.groups for link in g.links)

    @property
    def n_links(self) -> int:
        return sum(len(g.links) for g in self.groups)

    @property
    def n_bodies(self) -> int:
        """Platform plus links (the tip is part of the last link)."""
        return self.n_links + 1

    @property
    def n_joints(self) -> int:
        """Joint angles: two per universal joint."""
        return 2 * self.n_links

    @property
    def n_ropes(self) -> int:
        return len(self.driving_ropes)

    def group_of_link(self) -> tuple[int, ...]:
        """Group index of each link (0-based link index)."""
        return tuple(g for g, grp in enumerate(self.groups) for _ in grp.links)

    @property
    def obstacles(self):
        """The environment's obstacles (:class:`~ropearm.model.environment.Obstacle`)."""
        return self.environment.obstacles

    def contact_radii_m(self) -> tuple[float, ...]:
        """The radius (m) of every arm contact capsule: each link's, then the tip's
        (defaults: the group's joint radius; the tip, the last link's)."""
        arm = self.environment.arm
        links = arm.link_radius_m or tuple(
            g.connecting_rope.joint_radius_m for g in self.groups for _ in g.links
        )
        return (*links, links[-1] if arm.tip_radius_m is None else arm.tip_radius_m)

    # --- JSON -----------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, d: Any) -> ModelDescription:
        d = ck.mapping(
            "",
            d,
            ["name", "platform", "mount", "groups", "tip", "driving_ropes"],
            ["format", "angle_eps_rad", "description", "environment"],
        )
        if d.get("format", FORMAT) != FORMAT:
            raise ModelError("format", f"must be {FORMAT!r}, got {d.get('format')!r}")
        groups = tuple(
            Group.parse(g, f"groups[{i}]")
            for i, g in enumerate(ck.sequence("groups", d["groups"], min_len=1))
        )
        n_bodies = 1 + sum(len(g.links) for g in groups)
        ropes = tuple(
            DrivingRope.parse(r, f"driving_ropes[{i}]", n_bodies)
            for i, r in enumerate(ck.sequence("driving_ropes", d["driving_ropes"]))
        )
        name = d["name"]
        if not isinstance(name, str) or not name:
            raise ModelError("name", f"must be a non-empty string, got {name!r}")
        parts = dict(
            name=name,
            platform=Platform.parse(d["platform"], "platform"),
            mount=Mount.parse(d["mount"], "mount"),
            groups=groups,
            tip=Tip.parse(d["tip"], "tip"),
            driving_ropes=ropes,
            angle_eps_rad=ck.number(
                "angle_eps_rad", d.get("angle_eps_rad", 1e-12), lo=0.0, lo_open=True, hi=1e-3
            ),
            description=str(d.get("description", "")),
            environment=Environment.parse(
                d.get("environment", {}), "environment", sum(len(g.links) for g in groups)
            ),
        )
        token = _PARTS_PARSED.set(True)
        try:
            return cls(**parts)
        finally:
            _PARTS_PARSED.reset(token)

    def to_dict(self) -> dict[str, Any]:
        out = {
            "format": FORMAT,
            "name": self.name,
            "description": self.description,
            "platform": self.platform.to_dict(),
            "mount": self.mount.to_dict(),
            "groups": [g.to_dict() for g in self.groups],
            "tip": self.tip.to_dict(),
            "driving_ropes": [r.to_dict() for r in self.driving_ropes],
            "angle_eps_rad": self.angle_eps_rad,
        }
        if not self.environment.is_empty:  # a model without one keeps its JSON (and hash)
            out["environment"] = self.environment.to_dict()
        return out

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_json(cls, text: str) -> ModelDescription:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ModelError("", f"is not valid JSON: {exc}") from exc
        return cls.from_dict(data)

    @classmethod
    def load(cls, path: str | Path) -> ModelDescription:
        return cls.from_json(Path(path).read_text())

    def save(self, path: str | Path) -> None:
        Path(path).write_text(self.to_json() + "\n")

    def replace_values(self, changes: Mapping[str, Any]) -> ModelDescription:
        """A new, validated description with values changed by JSON path.

        Paths use the field names, for example ``{"groups[0].links[2].mass_kg": 0.2,
        "driving_ropes[*].youngs_modulus_pa": 1e9}``; ``[*]`` applies to every item.
        """
        data = self.to_dict()
        for path, value in changes.items():
            _set_path(data, path, value)
        return ModelDescription.from_dict(data)

    def __post_init__(self) -> None:
        # direct construction is validated like from_dict; from_dict has parsed the parts
        # already (half the cost of a description in a sweep task), so only the checks
        # across parts run then
        if _PARTS_PARSED.get():
            _check_rope_geometry(self)
            return
        if not isinstance(self.name, str) or not self.name:
            raise ModelError("name", f"must be a non-empty string, got {self.name!r}")
        Platform.parse(self.platform.to_dict(), "platform")
        Mount.parse(self.mount.to_dict(), "mount")
        if not self.groups:
            raise ModelError("groups", "must have at least 1 items, got 0")
        for i, g in enumerate(self.groups):
            Group.parse(g.to_dict(), f"groups[{i}]")
        Tip.parse(self.tip.to_dict(), "tip")
        for i, r in enumerate(self.driving_ropes):
            DrivingRope.parse(r.to_dict(), f"driving_ropes[{i}]", self.n_bodies)
        ck.number("angle_eps_rad", self.angle_eps_rad, lo=0.0, lo_open=True, hi=1e-3)
        if not isinstance(self.environment, Environment):
            raise ModelError("environment", "must be an Environment")
        Environment.parse(self.environment.to_dict(), "environment", self.n_links)
        _check_rope_geometry(self)


def _set_path(data: Any, path: str, value: Any) -> None:
    import re

    tokens = re.findall(r"[^.\[\]]+|\[\*\]|\[\d+\]", path)
    if not tokens or "".join(t if t.startswith("[") else "." + t for t in tokens).lstrip(
        "."
    ) != path.replace(" ", ""):
        raise ModelError(path, "is not a valid field path (use a.b[2].c or a[*].c)")

    def walk(node: Any, toks: list[str], where: str) -> None:
        tok, rest = toks[0], toks[1:]
        if tok.startswith("["):
            if not isinstance(node, list):
                raise ModelError(where, "is not a list")
            idx = range(len(node)) if tok == "[*]" else [int(tok[1:-1])]
            for i in idx:
                if i >= len(node):
                    raise ModelError(f"{where}[{i}]", f"index out of range (0..{len(node) - 1})")
                if rest:
                    walk(node[i], rest, f"{where}[{i}]")
                else:
                    node[i] = value
        else:
            key_path = f"{where}.{tok}" if where else tok
            if not isinstance(node, dict) or tok not in node:
                raise ModelError(key_path, "no such field in the model description")
            if rest:
                walk(node[tok], rest, key_path)
            else:
                node[tok] = value

    walk(data, tokens, "")


def straight_body_poses(model: ModelDescription) -> list[tuple[np.ndarray, np.ndarray]]:
    """World (= platform) frame rotation and origin of every body at the straight configuration
    with the platform at the origin (used for validation and pretension)."""
    from ..dynamics.rotations import quat_to_matrix

    r_mount = quat_to_matrix(np.array(model.mount.quaternion_wxyz))
    poses = [(np.eye(3), np.zeros(3))]
    origin = np.array(model.mount.position_m, dtype=float)
    for link in model.links:
        poses.append((r_mount, origin.copy()))
        origin = origin + r_mount @ np.array([0.0, 0.0, link.length_m])
    return poses


def _check_rope_geometry(model: ModelDescription) -> None:
    poses = straight_body_poses(model)
    for i, rope in enumerate(model.driving_ropes):
        pts = [poses[p.body][1] + poses[p.body][0] @ np.array(p.position_m) for p in rope.points]
        for j in range(len(pts) - 1):
            length = float(np.linalg.norm(pts[j + 1] - pts[j]))
            if length < 1e-9:
                raise ModelError(
                    f"driving_ropes[{i}].points[{j + 1}]",
                    f"division {j + 1} (points {j} to {j + 1}) has zero length at the straight "
                    "configuration; consecutive contact points must be >= 1e-9 m apart",
                )

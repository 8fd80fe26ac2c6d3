"""Rope forces are exactly the negative gradient of the elastic energy (frictionless).

The generalized force of all ropes is recovered from the dynamics: at zero velocity,
``Q = M(q) qdd``. It must equal ``-dV/dq`` by central finite differences of the elastic
energy output (connecting plus driving ropes), in the tangent coordinates of the generalized
velocities (platform twist in the platform frame, joint angles). The platform part is zero
(internal forces), which checks that every rope force acts on both of its bodies.
"""

from __future__ import annotations

import numpy as np
import pytest

from ropearm.dynamics.layout import parameter_layout
from ropearm.dynamics.rotations import quat_to_matrix
from ropearm.dynamics.topology import Topology
from ropearm.modal import mass_matrix
from ropearm.model.description import ElasticityLaw

H = 1e-6


def _quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def perturb(x: np.ndarray, i: int, h: float, nq: int) -> np.ndarray:
    """Move state x by h along tangent direction i (0-2 body-frame translation, 3-5
    body-frame rotation, then joint angles)."""
    y = x.copy()
    if i < 3:
        y[0:3] += quat_to_matrix(x[3:7])[:, i] * h
    elif i < 6:
        e = np.zeros(3)
        e[i - 3] = 0.5 * h
        dq = np.concatenate([[np.cos(0.5 * h)], np.sin(0.5 * h) * e / (0.5 * h)])
        y[3:7] = _quat_mul(x[3:7], dq)
    else:
        y[7 + i - 6] += h
    return y


def energy(model, x, u) -> float:
    out = model.outputs(x, u)
    return float(out["spring_energy"] + out["rope_energy"])


def skipping_route(model):
    """``model`` with rope 0's second point moved one body outwards, so that a division
    spans two joints (unrolled code only): the pull on its end body then comes from
    :func:`~ropearm.dynamics.rope_network.add_joint_pulls` across a body pair that is not a
    joint."""
    desc = model.description
    body = desc.to_dict()["driving_ropes"][0]["points"][1]["body"]
    return model.with_description(
        desc.replace_values({"driving_ropes[0].points[1].body": body + 1})
    )


@pytest.mark.parametrize("law", ["paper", "hooke", "paper, a route that skips a body"])
def test_generalized_force_is_minus_energy_gradient(small_model, law):
    desc = small_model.description.replace_values({"driving_ropes[*].law": law[:5]})
    model = small_model.with_description(desc)
    # the law is part of the topology: the preset's paper law reuses the library, Hooke's not
    assert (model.built is small_model.built) == (law[:5] == "paper")
    if law.endswith("skips a body"):
        model = skipping_route(model)
        assert model.topology.rope_bodies[0][1] == small_model.topology.rope_bodies[0][1] + 1
    top = model.topology
    rng = np.random.default_rng(3)
    u = np.zeros(model.nu)
    u[: top.n_ropes] = rng.uniform(-2e-4, 2e-4, top.n_ropes)  # different reel-in per rope
    u[0] = -0.05  # and one rope slack
    for _ in range(4):
        x = np.zeros(top.nx)
        x[0:3] = rng.normal(size=3)
        x[3:7] = rng.normal(size=4)
        x[3:7] /= np.linalg.norm(x[3:7])
        x[7 : top.nq] = rng.uniform(-0.1, 0.1, top.n_joints)
        assert model.outputs(x, u)["tension"][0] == 0.0
        q_dyn = mass_matrix(model, x) @ model.ode(x, u)[top.nq :]
        q_fd = np.array(
            [
                -(
                    energy(model, perturb(x, i, H, top.nq), u)
                    - energy(model, perturb(x, i, -H, top.nq), u)
                )
                / (2 * H)
                for i in range(top.nv)
            ]
        )
        scale = np.max(np.abs(q_fd))
        assert scale > 1.0
        assert np.max(np.abs(q_dyn - q_fd)) <= 1e-6 * scale
        assert np.max(np.abs(q_dyn[:6])) <= 1e-6 * scale  # internal forces only


def test_law_is_part_of_the_topology(small_model):
    """Every rope's law is in the topology (its digest is the cache key), not a parameter."""
    desc = small_model.description
    top = Topology.of(desc)
    assert top.laws == (ElasticityLaw.PAPER,) * top.n_ropes
    hooke = Topology.of(desc.replace_values({"driving_ropes[0].law": "hooke"}))
    assert hooke.laws[0] is ElasticityLaw.HOOKE and hooke.laws[1:] == top.laws[1:]
    assert hooke.digest() != top.digest()
    assert hooke.to_dict()["laws"][0] == "hooke"
    names = hooke.to_dict()["laws"]  # JSON round trip: names back to the enum
    assert Topology(hooke.group_sizes, hooke.rope_bodies, laws=names) == hooke
    heavier = desc.replace_values({"driving_ropes[*].pretension_n": 321.0})
    assert Topology.of(heavier).digest() == top.digest()  # numbers never regenerate C
    assert not any("law" in name for name, _ in parameter_layout(top).blocks)
    with pytest.raises(ValueError, match="laws"):
        Topology(top.group_sizes, top.rope_bodies, laws=("linear",) * top.n_ropes)

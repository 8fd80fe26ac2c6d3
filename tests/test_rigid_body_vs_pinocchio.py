"""Mass matrix and forward dynamics against Pinocchio, an independent implementation.

The Pinocchio chain is built here from the same model description: a free flyer for the
platform, one ``JointModelUniversal(x, y)`` per link (rotation Rx(alpha) Ry(beta), the
convention of MODEL.md), the tip appended to the last link, gravity off. Convention mapping:
Pinocchio's configuration stores the quaternion as (x, y, z, w), ropearm as (w, x, y, z);
both use the platform-frame linear and angular velocity [v, w] as the free-flyer velocity
and its time derivative as acceleration, so velocities and accelerations map one to one.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_state

from ropearm.dynamics.rotations import quat_to_matrix
from ropearm.modal import mass_matrix
from ropearm.model import ModelDescription

TOL = 1e-9


def pinocchio_model(desc: ModelDescription) -> pin.Model:
    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    pl = desc.platform
    parent = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "platform")
    model.appendBodyToJoint(
        parent,
        pin.Inertia(pl.mass_kg, np.array(pl.com_m), np.array(pl.inertia_kg_m2)),
        pin.SE3.Identity(),
    )
    links = desc.links
    for k, link in enumerate(links):
        if k == 0:
            placement = pin.SE3(
                quat_to_matrix(np.array(desc.mount.quaternion_wxyz)),
                np.array(desc.mount.position_m),
            )
        else:
            placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, links[k - 1].length_m]))
        joint = pin.JointModelUniversal(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
        parent = model.addJoint(parent, joint, placement, f"joint{k + 1}")
        model.appendBodyToJoint(
            parent,
            pin.Inertia(link.mass_kg, np.array(link.com_m), np.array(link.inertia_kg_m2)),
            pin.SE3.Identity(),
        )
    tip = desc.tip
    origin = np.array([0.0, 0.0, links[-1].length_m]) + np.array(tip.offset_m)
    model.appendBodyToJoint(
        parent,
        pin.Inertia(tip.mass_kg, origin + np.array(tip.com_m), np.array(tip.inertia_kg_m2)),
        pin.SE3.Identity(),
    )
    return model


def to_pinocchio(x: np.ndarray, nq: int) -> tuple[np.ndarray, np.ndarray]:
    q = np.concatenate([x[0:3], x[[4, 5, 6, 3]], x[7:nq]])
    return q, x[nq:]


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def ropes_off(desc: ModelDescription) -> ModelDescription:
    return desc.replace_values({"groups[*].connecting_rope.youngs_modulus_pa": 0.0})


@pytest.mark.parametrize("name,n_states", [("small", 20), ("paper", 5)])
def test_mass_matrix_and_free_dynamics(name, n_states, small_model, paper_model):
    base = small_model if name == "small" else paper_model
    model = base.with_description(ropes_off(base.description))
    pm = pinocchio_model(model.description)
    pd = pm.createData()
    top = model.topology
    u = np.zeros(model.nu)
    u[: top.n_ropes] = -1.0  # reel out 1 m: every driving rope slack, no rope force at all
    rng = np.random.default_rng(7)
    for _ in range(n_states):
        x = random_state(model, rng)
        q, v = to_pinocchio(x, top.nq)
        m_ref = pin.crba(pm, pd, q)
        m_ref = np.triu(m_ref) + np.triu(m_ref, 1).T
        assert rel_err(mass_matrix(model, x), m_ref) <= TOL
        assert np.all(model.outputs(x, u)["tension"] == 0.0)
        a_ref = pin.aba(pm, pd, q, v, np.zeros(pm.nv))
        assert rel_err(model.ode(x, u)[top.nq :], a_ref) <= TOL


@pytest.mark.parametrize("name,n_states", [("small", 20), ("paper", 5)])
def test_dynamics_with_rope_forces_as_external_wrenches(name, n_states, small_model, paper_model):
    """ropearm's ABA applies the rope forces as body wrenches inside the recursion; Pinocchio
    gets the same wrenches (and the connecting-rope joint torques) as external forces."""
    model = small_model if name == "small" else paper_model
    pm = pinocchio_model(model.description)
    pd = pm.createData()
    top = model.topology
    funcs = model.symbolic().analysis_functions()
    rng = np.random.default_rng(11)
    u = np.zeros(model.nu)
    for _ in range(n_states):
        x = random_state(model, rng, angle=0.1, speed=0.3)
        q, v = to_pinocchio(x, top.nq)
        wrenches = np.array(funcs["rope_wrenches"](x, u, model.p)).reshape(-1, 6)
        tau = np.array(funcs["joint_forces"](x, u, model.p)).ravel()
        assert np.max(np.abs(wrenches)) > 1.0  # the ropes do pull
        fext = [pin.Force.Zero() for _ in range(pm.njoints)]
        for body in range(top.n_links + 1):
            fext[body + 1] = pin.Force(wrenches[body, :3], wrenches[body, 3:])
        a_ref = pin.aba(pm, pd, q, v, np.concatenate([np.zeros(6), tau]), fext)
        assert rel_err(model.ode(x, u)[top.nq :], a_ref) <= TOL

"""The per-node steps of the chain recursions, written once for both expression graphs.

A chain node turns about one axis (``axis``: 0 x, 1 y) of its own frame, whose orientation
in the parent frame is ``rot`` and whose origin is ``offset`` (parent coordinates); a
universal joint is two nodes (the massless cross about x, the link about y).

* outward: :func:`node_twist` and :func:`node_velocity` (the node's twist and its
  velocity-product accelerations ``c = v x (S qdot)``), :func:`body_bias` (``v x* I v -
  f_ext``);
* the articulated-body algorithm: :func:`aba_inward` (the node's projection and what it hands
  its parent: articulated inertia and bias force), :func:`aba_root` (the platform's
  acceleration), :func:`aba_outward` (the node's acceleration and joint acceleration);
* recursive Newton-Euler: :func:`rnea_outward` (the node's acceleration),
  :func:`rnea_inward` (its joint force and the force it hands its parent).

The unrolled code (:mod:`.chain`, :mod:`.algorithms`) calls them on SX in a Python loop over
the nodes; the looped code (:mod:`.looped.chain_kernels`) calls them inside its kernels of one
universal joint (two nodes), which ``mapaccum`` runs along the chain. Both therefore build
the same SX expressions per node, and the generated arithmetic is the same.
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca

from . import spatial as sp

SX = ca.SX


class Projection(NamedTuple):
    """What the ABA's inward pass keeps of a node for the outward pass: ``U = I_a S``
    (``ua`` angular, ``ub`` linear), ``D = S^T U`` and ``u = tau - S^T p``."""

    ua: SX
    ub: SX
    dd: SX
    uu: SX


def axis_vector(axis: int, value) -> SX:
    """The 3-vector with ``value`` on ``axis`` and structural zeros elsewhere."""
    e = SX.zeros(3, 1)
    e[axis] = value
    return e


def node_twist(w, v, rot, offset, axis: int, rate) -> tuple[SX, SX]:
    """The twist (angular rad/s, linear m/s of the origin; node coordinates) of a node whose
    parent has the twist ``(w, v)`` and whose joint turns at ``rate`` (rad/s)."""
    wi, vi = sp.motion_to_child(w, v, rot, offset)
    return wi + axis_vector(axis, rate), vi


def node_velocity(w, v, rot, offset, axis: int, rate) -> tuple[SX, SX, SX, SX]:
    """:func:`node_twist` and the node's velocity-product accelerations ``(cw, cv) = (w, v)
    x (e_axis rate)`` (rad/s^2, m/s^2)."""
    wi, vi = node_twist(w, v, rot, offset, axis, rate)
    e = axis_vector(axis, rate)
    return wi, vi, ca.cross(wi, e), ca.cross(vi, e)


def body_bias(body: sp.SpatialInertia | None, w, v, fn, ff) -> tuple[SX, SX]:
    """``v x* I v - f_ext`` of a node (moment about its origin, force; node coordinates) with
    the twist ``(w, v)`` and the applied wrench ``(fn, ff)``; ``body`` None: massless."""
    if body is None:
        return -fn, -ff
    hn, hf = body.times(w, v)
    bn, bf = sp.cross_force(w, v, hn, hf)
    return bn - fn, bf - ff


def aba_inward(
    ia: sp.ArticulatedInertia, pn, pf, axis: int, tau, cw, cv, rot, offset
) -> tuple[Projection, sp.ArticulatedInertia, SX, SX]:
    """One node of the ABA's inward pass: from its articulated inertia ``ia`` and bias force
    ``(pn, pf)`` (its own and its children's, node coordinates), the joint force ``tau``
    (N*m) and its velocity products ``(cw, cv)``: its :class:`Projection` and the
    articulated inertia and bias force it adds to its parent's (parent coordinates)."""
    ua, ub = ia.times_axis(axis)
    dd = ua[axis]
    uu = tau - pn[axis]
    inv_d = 1.0 / dd
    projected = ia.minus_outer(ua, ub, inv_d)
    gain = uu * inv_d
    cn, cf = projected.times(cw, cv)
    n2 = pn + cn + ua * gain
    f2 = pf + cf + ub * gain
    n_up, f_up = sp.force_to_parent(n2, f2, rot, offset)
    return Projection(ua, ub, dd, uu), projected.to_parent(rot, offset), n_up, f_up


def aba_root(ia: sp.ArticulatedInertia, pn, pf) -> tuple[SX, SX]:
    """The platform's acceleration (angular rad/s^2, linear m/s^2; platform frame) from its
    articulated inertia and bias force with the whole chain's."""
    return ia.solve(-pn, -pf)


def aba_outward(aw, av, rot, offset, cw, cv, projection: Projection, axis: int):
    """One node of the ABA's outward pass: its acceleration (angular, linear; node
    coordinates) and its joint acceleration (rad/s^2), from the parent's ``(aw, av)``."""
    ua, ub, dd, uu = projection
    wi, vi = sp.motion_to_child(aw, av, rot, offset)
    wi, vi = wi + cw, vi + cv
    qi = (uu - ca.dot(ua, wi) - ca.dot(ub, vi)) / dd
    return wi + axis_vector(axis, qi), vi, qi


def rnea_outward(aw, av, rot, offset, cw, cv, axis: int, qdd=None) -> tuple[SX, SX]:
    """One node of Newton-Euler's outward pass: its acceleration from the parent's
    ``(aw, av)`` and the joint acceleration ``qdd`` (rad/s^2; None: zero, left out)."""
    wi, vi = sp.motion_to_child(aw, av, rot, offset)
    wi = wi + cw
    if qdd is not None:
        wi = wi + axis_vector(axis, qdd)
    return wi, vi + cv


def rnea_inward(pn, pf, axis: int, rot, offset) -> tuple[SX, SX, SX]:
    """One node of Newton-Euler's inward pass: from the node's total force ``(pn, pf)``
    (its own ``I a + v x* I v - f_ext`` and its children's; node coordinates), its joint
    force (N*m) and the force it adds to its parent's (parent coordinates)."""
    n_up, f_up = sp.force_to_parent(pn, pf, rot, offset)
    return pn[axis], n_up, f_up


__all__ = [
    "Projection",
    "aba_inward",
    "aba_outward",
    "aba_root",
    "axis_vector",
    "body_bias",
    "node_twist",
    "node_velocity",
    "rnea_inward",
    "rnea_outward",
]

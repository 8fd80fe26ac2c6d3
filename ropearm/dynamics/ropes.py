"""Rope force laws on CasADi SX: connecting ropes (torsion springs) and driving ropes.

Driving rope (MODEL.md section 3), points X_0 (motor exit hole) .. X_n (anchor), division j
from X_(j-1) to X_j with length l_j and unit vector u_j:

* angle at interior point j: ``theta_j = atan2(sqrt(|u_j x u_(j+1)|^2 + eps^2) - eps,
  u_j . u_(j+1))`` (eps = ``angle_eps``, keeps derivatives finite when collinear);
* sliding velocity through hole j, positive towards the motor: ``v_j = l_drive_rate +
  sum_(i<=j) dl_i/dt`` (rope material speed seen from the motor side; strain rates neglected);
* capstan: ``T_(j+1) = T_j exp(s_j theta_j)``, ``s_j = -mu_j tanh(v_j / v_eps)``, so
  ``T_j = c_j T_1``;
* the elasticity law (:class:`~ropearm.model.description.ElasticityLaw`) is fixed by the
  topology, so the graph holds the chosen law only;
* paper law: ``sum_j T_j l_j / (E A) = l + l_drive - l0`` so ``T_1 = E A max(D, 0) / sum_j
  c_j l_j``, D = l + l_drive - l0; Hooke's law: the unstretched division lengths are
  ``l_j l0 / l`` which gives ``T_1 = E A max(D, 0) l / (l0 sum_j c_j l_j)`` (``T = E A D /
  l0`` without friction);
* unstretched length from the pretension T0 at the straight configuration (length l_s):
  paper ``l0 = l_s (1 - T0 / (E A))``, Hooke ``l0 = l_s / (1 + T0 / (E A))``;
* elastic energy, the exact potential of the frictionless law with a = l0 - l_drive: paper
  ``E A ((l - a) - a ln(l / a))``, Hooke ``E A (l - a)^2 / (2 l0)``, both 0 when l <= a.

The force of division j on its end points is ``T_j u_j`` at X_(j-1) and ``-T_j u_j`` at X_j
(virtual work ``-T_j dl_j``); the caller turns them into body wrenches.
"""

from __future__ import annotations

import casadi as ca

from ..model.description import ElasticityLaw

SX = ca.SX


def regularised_angle(u: SX, w: SX, eps) -> SX:
    """Angle (rad) between unit vectors u and w, smooth at 0 (bias at most ``eps``)."""
    cr = ca.cross(u, w)
    return ca.atan2(ca.sqrt(ca.dot(cr, cr) + eps * eps) - eps, ca.dot(u, w))


def unstretched_length(straight_length, ea, pretension, law: ElasticityLaw) -> SX:
    """l0 (m) from the pretension T0 (N) at the straight configuration of path length
    ``straight_length`` (m); ``ea`` the axial stiffness E A (N)."""
    strain0 = pretension / ea
    if law is ElasticityLaw.HOOKE:
        return straight_length / (1.0 + strain0)
    return straight_length * (1.0 - strain0)


def capstan_coefficients(n: int, angles, slides, friction, v_eps) -> list:
    """``c_j = T_j / T_1`` (from the motor) of a rope with ``n`` divisions: the capstan law at
    every interior point, with the sign of the sliding speed regularised by tanh; all 1
    without friction (``angles`` None)."""
    if angles is None:
        return [SX(1.0)] * n
    coeff = [SX(1.0)]
    for j in range(n - 1):
        s = -friction[j] * ca.tanh(slides[j] / v_eps)
        coeff.append(coeff[-1] * ca.exp(s * angles[j]))
    return coeff


def elastic_energy(law: ElasticityLaw, *, ea, l0, length, l_drive, stretch) -> SX:
    """Elastic energy (J) of a driving rope of path length ``length`` (m) and ``stretch =
    length + l_drive - l0`` (m): the exact potential of the frictionless ``law``, zero when the
    rope is slack."""
    if law is ElasticityLaw.HOOKE:
        energy = ea * stretch * stretch / (2.0 * l0)
    else:
        a = l0 - l_drive
        energy = ea * (stretch - a * ca.log(length / a))
    return ca.if_else(stretch > 0, energy, 0.0)


def rope_tensions(
    lengths,
    *,
    ea,
    l0,
    law: ElasticityLaw,
    l_drive,
    angles=None,
    slides=None,
    friction=None,
    v_eps=None,
) -> tuple[list, SX, SX]:
    """Division tensions (N, from the motor), path length (m) and elastic energy (J) of one
    driving rope with division lengths ``lengths`` (m), axial stiffness ``ea`` (N),
    unstretched length ``l0`` (m) and motor reel-in ``l_drive`` (m).

    ``angles[j]``/``slides[j]``/``friction[j]`` belong to interior point j+1; without them the
    rope is frictionless and every division carries the same tension.
    """
    n = len(lengths)
    length = sum(lengths[1:], lengths[0])
    coeff = capstan_coefficients(n, angles, slides, friction, v_eps)
    weighted = (
        length if angles is None else sum((coeff[j] * lengths[j] for j in range(1, n)), lengths[0])
    )
    t1, stretch = motor_tension(
        law, ea=ea, l0=l0, length=length, weighted=weighted, l_drive=l_drive
    )
    tensions = [coeff[j] * t1 for j in range(n)]
    energy = elastic_energy(law, ea=ea, l0=l0, length=length, l_drive=l_drive, stretch=stretch)
    return tensions, length, energy


def connecting_stiffness(area, youngs_modulus, joint_radius, spring_length):
    """Torsion stiffness (N*m/rad) of a group's connecting ropes: two ropes of axial
    stiffness E A / L at the joint radius, ``2 A E r^2 / L``."""
    return 2.0 * area * youngs_modulus * joint_radius**2 / spring_length


def motor_tension(law: ElasticityLaw, *, ea, l0, length, weighted, l_drive) -> tuple:
    """T_1 (N) at the motor and the stretch ``l + l_drive - l0`` (m) of an elastic rope of
    path length ``length`` and capstan-weighted length ``weighted = sum_j c_j l_j`` (m)."""
    stretch = length + l_drive - l0
    t1 = ea * ca.fmax(stretch, 0.0) / weighted
    if law is ElasticityLaw.HOOKE:  # unstretched division lengths l_j l0 / l
        t1 = t1 * (length / l0)
    return t1, stretch


def prescribed_motor_tension(t_motor, length) -> tuple:
    """T_1 = max(t_motor, 0) (N) of a rigid rope (it only pulls) and its potential
    ``T_1 l`` (J)."""
    t1 = ca.fmax(t_motor, 0.0)
    return t1, t1 * length


def connecting_springs(pairs, angles, rates, kc, damping):
    """Joint torques (N*m) and elastic energy (J) of the connecting ropes.

    ``pairs`` lists (group, i0, i1) per spring (``Topology.coupled_pairs``); ``angles`` and
    ``rates`` are the joint angle and rate lists; ``kc[g]`` the spring stiffness (N*m/rad)
    and ``damping[g]`` the damping coefficient (s) of group g.
    """
    tau = [SX(0.0) for _ in angles]
    energy = SX(0.0)
    for g, i0, i1 in pairs:
        d = angles[i1] - angles[i0]
        t = kc[g] * (d + damping[g] * (rates[i1] - rates[i0]))
        tau[i1] = tau[i1] - t
        tau[i0] = tau[i0] + t
        energy = energy + 0.5 * kc[g] * d * d
    return tau, energy

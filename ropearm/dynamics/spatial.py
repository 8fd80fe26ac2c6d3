"""Spatial algebra on CasADi SX in 3x3 blocks (Featherstone's notation, angular part first).

Motion vectors are ``(w, v)`` (angular, linear velocity of the frame origin), force vectors
``(n, f)`` (moment about the frame origin, force), both in the coordinates of one frame.
Inertias are typed:

* :class:`SpatialInertia`: a rigid body (or a rigid composite of bodies), by its mass, first
  moment and rotational inertia about a frame origin (10 numbers);
* :class:`ArticulatedInertia`: a general symmetric 6x6 ``[[A, B], [B^T, C]]`` (the
  articulated-body inertias of the ABA).

Symmetric blocks are built from their upper triangle only, so the generated code computes each
distinct entry once.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

SX = ca.SX


def sym_from_upper(m: SX) -> SX:
    """A symmetric 3x3 whose lower triangle reuses the upper triangle's expressions."""
    out = SX(3, 3)
    for i in range(3):
        for j in range(i, 3):
            out[i, j] = m[i, j]
            out[j, i] = m[i, j]
    return out


def sym_from6(v) -> SX:
    """Symmetric 3x3 from (xx, yy, zz, xy, xz, yz)."""
    xx, yy, zz, xy, xz, yz = (v[i] for i in range(6))
    return ca.vertcat(ca.horzcat(xx, xy, xz), ca.horzcat(xy, yy, yz), ca.horzcat(xz, yz, zz))


def skew(r: SX) -> SX:
    """The cross-product matrix ``[r]x`` of a 3-vector (``[r]x w = r x w``)."""
    return ca.vertcat(
        ca.horzcat(0, -r[2], r[1]), ca.horzcat(r[2], 0, -r[0]), ca.horzcat(-r[1], r[0], 0)
    )


def rot_axis(axis: int, c, s) -> SX:
    """Rotation about the x (axis 0) or y (axis 1) axis by the angle with cosine c, sine s."""
    if axis == 0:
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if axis == 1:
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def quat_to_matrix(q: SX) -> SX:
    """Rotation (body to world) of a quaternion (w, x, y, z), exact for any non-zero norm."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    s = 2.0 / (w * w + x * x + y * y + z * z)
    return ca.vertcat(
        ca.horzcat(1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)),
        ca.horzcat(s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)),
        ca.horzcat(s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)),
    )


def force_to_parent(n: SX, f: SX, rot: SX, r: SX) -> tuple[SX, SX]:
    """A force vector (moment about the child origin, force; child coordinates) in parent
    coordinates about the parent origin: ``rot`` is the child's orientation in the parent
    frame, ``r`` the child's origin in parent coordinates."""
    fp = ca.mtimes(rot, f)
    return ca.mtimes(rot, n) + ca.cross(r, fp), fp


def force_to_child(n: SX, f: SX, rot: SX) -> tuple[SX, SX]:
    """A force vector (moment, force; parent coordinates) in child coordinates about the same
    point: ``rot`` is the child's orientation in the parent frame."""
    return ca.mtimes(rot.T, n), ca.mtimes(rot.T, f)


def motion_to_child(w: SX, v: SX, rot: SX, r: SX) -> tuple[SX, SX]:
    """A motion vector of the parent frame (parent coordinates, velocity of the parent origin)
    as seen at the child origin in child coordinates (``rot``, ``r`` as in
    :func:`force_to_parent`)."""
    return ca.mtimes(rot.T, w), ca.mtimes(rot.T, v + ca.cross(w, r))


def cross_force(w: SX, v: SX, n: SX, f: SX) -> tuple[SX, SX]:
    """Spatial force cross product ``(w, v) x* (n, f)``."""
    return ca.cross(w, n) + ca.cross(v, f), ca.cross(w, f)


def fill_symmetric_blocks(m: list[list], top_left, top_right, bottom_right) -> None:
    """Write the symmetric 6 x 6 matrix ``[[A, B], [B^T, C]]`` (3 x 3 blocks) into the first
    six rows and columns of ``m`` (a list of rows of scalars)."""
    for i in range(3):
        for j in range(3):
            m[i][j] = top_left[i, j]
            m[i][j + 3] = top_right[i, j]
            m[i + 3][j] = top_right[j, i]
            m[i + 3][j + 3] = bottom_right[i, j]


def cholesky_solve(mat: list[list], rhs: list) -> list:
    """Solve ``mat x = rhs`` (symmetric positive definite, lists of SX scalars) by an unrolled
    Cholesky factorisation (no pivoting needed)."""
    n = len(rhs)
    lo = [[None] * n for _ in range(n)]
    for j in range(n):
        s = mat[j][j]
        for k in range(j):
            s = s - lo[j][k] * lo[j][k]
        lo[j][j] = ca.sqrt(s)
        inv = 1.0 / lo[j][j]
        for i in range(j + 1, n):
            s = mat[i][j]
            for k in range(j):
                s = s - lo[i][k] * lo[j][k]
            lo[i][j] = s * inv
    y = [None] * n
    for i in range(n):
        s = rhs[i]
        for k in range(i):
            s = s - lo[i][k] * y[k]
        y[i] = s / lo[i][i]
    x = [None] * n
    for i in reversed(range(n)):
        s = y[i]
        for k in range(i + 1, n):
            s = s - lo[k][i] * x[k]
        x[i] = s / lo[i][i]
    return x


def _unit(axis: int) -> SX:
    e = SX.zeros(3, 1)
    e[axis] = 1.0
    return e


@dataclass(frozen=True, slots=True)
class SpatialInertia:
    """Spatial inertia of a rigid body about the origin of a frame, in that frame's coordinates.

    ``mass`` (kg, 1x1); ``first_moment`` ``h = m c`` (kg*m, 3x1), c the centre of mass in the
    frame; ``rotational`` (kg*m^2, 3x3 symmetric) the inertia tensor about the frame origin,
    ``I_o = I_c - m [c]x [c]x``. As a 6x6 matrix (angular part first):
    ``[[I_o, [h]x], [[h]x^T, m 1]]``.
    """

    mass: SX
    first_moment: SX
    rotational: SX

    @classmethod
    def from_com(cls, mass, com: SX, inertia_com: SX) -> SpatialInertia:
        """A body of ``mass`` (kg) with its centre of mass at ``com`` (m) and inertia tensor
        ``inertia_com`` (kg*m^2) about the centre of mass, all in the frame's coordinates."""
        cx = skew(com)
        return cls(SX(mass), mass * com, sym_from_upper(inertia_com - mass * ca.mtimes(cx, cx)))

    @classmethod
    def zero(cls) -> SpatialInertia:
        return cls(SX(0.0), SX.zeros(3, 1), SX.zeros(3, 3))

    @property
    def com(self) -> SX:
        """Centre of mass (m) in the frame."""
        return self.first_moment / self.mass

    def blocks(self) -> tuple[SX, SX, SX]:
        """The 3x3 blocks ``(I_o, [h]x, m 1)`` of the 6x6 matrix."""
        return self.rotational, skew(self.first_moment), ca.densify(self.mass * SX.eye(3))

    def times(self, w: SX, v: SX) -> tuple[SX, SX]:
        """``I (w, v)``: the momentum (moment about the origin, linear; kg*m^2/s, kg*m/s) of
        the body moving with angular velocity ``w`` and origin velocity ``v``."""
        h = self.first_moment
        return ca.mtimes(self.rotational, w) + ca.cross(h, v), self.mass * v + ca.cross(w, h)

    def times_axis(self, axis: int) -> tuple[SX, SX]:
        """``I S`` for the motion subspace ``S = (e_axis, 0)`` of a revolute joint."""
        return self.rotational[:, axis], ca.cross(_unit(axis), self.first_moment)

    def to_parent(self, rot: SX, r: SX) -> SpatialInertia:
        """This inertia about the parent frame's origin in parent coordinates: ``rot`` is this
        frame's orientation in the parent frame, ``r`` (m) its origin in parent coordinates."""
        hr = ca.mtimes(rot, self.first_moment)
        rx, hx = skew(r), skew(hr)
        rotational = (
            ca.mtimes([rot, self.rotational, rot.T])
            - ca.mtimes(rx, hx)
            - ca.mtimes(hx, rx)
            - self.mass * ca.mtimes(rx, rx)
        )
        return SpatialInertia(self.mass, hr + self.mass * r, sym_from_upper(rotational))

    def __add__(self, other: SpatialInertia) -> SpatialInertia:
        return SpatialInertia(
            self.mass + other.mass,
            self.first_moment + other.first_moment,
            sym_from_upper(self.rotational + other.rotational),
        )


@dataclass(frozen=True, slots=True)
class ArticulatedInertia:
    """A symmetric 6x6 inertia ``[[angular, coupling], [coupling^T, linear]]`` about a frame
    origin, in that frame's coordinates (3x3 blocks; kg*m^2, kg*m, kg): the articulated-body
    inertia of the ABA, which is not a rigid body's."""

    angular: SX
    coupling: SX
    linear: SX

    @classmethod
    def zero(cls) -> ArticulatedInertia:
        z = SX.zeros(3, 3)
        return cls(z, z, z)

    @classmethod
    def of_body(cls, body: SpatialInertia | None) -> ArticulatedInertia:
        """The articulated inertia of a lone rigid body (zero for a massless node)."""
        return cls.zero() if body is None else cls(*body.blocks())

    def times(self, w: SX, v: SX) -> tuple[SX, SX]:
        """``I (w, v)`` (a force vector)."""
        a, b, c = self.angular, self.coupling, self.linear
        return ca.mtimes(a, w) + ca.mtimes(b, v), ca.mtimes(b.T, w) + ca.mtimes(c, v)

    def times_axis(self, axis: int) -> tuple[SX, SX]:
        """``U = I S`` for the motion subspace ``S = (e_axis, 0)`` of a revolute joint."""
        return self.angular[:, axis], self.coupling[axis, :].T

    def minus_outer(self, un: SX, uf: SX, scale) -> ArticulatedInertia:
        """``I - scale U U^T`` with ``U = (un, uf)`` (the ABA's projection ``I - U U^T / D``)."""
        return ArticulatedInertia(
            sym_from_upper(self.angular - scale * ca.mtimes(un, un.T)),
            self.coupling - scale * ca.mtimes(un, uf.T),
            sym_from_upper(self.linear - scale * ca.mtimes(uf, uf.T)),
        )

    def to_parent(self, rot: SX, r: SX) -> ArticulatedInertia:
        """``X^T I X`` for X = child coordinates from parent: ``rot`` is the child's orientation
        in the parent frame, ``r`` (m) the child's origin in parent coordinates."""
        a1 = sym_from_upper(ca.mtimes([rot, self.angular, rot.T]))
        b1 = ca.mtimes([rot, self.coupling, rot.T])
        c1 = sym_from_upper(ca.mtimes([rot, self.linear, rot.T]))
        rx = skew(r)
        rc = ca.mtimes(rx, c1)
        a2 = sym_from_upper(a1 + ca.mtimes(rx, b1.T) - ca.mtimes(b1, rx) - ca.mtimes(rc, rx))
        return ArticulatedInertia(a2, b1 + rc, c1)

    def __add__(self, other: ArticulatedInertia) -> ArticulatedInertia:
        return ArticulatedInertia(
            sym_from_upper(self.angular + other.angular),
            self.coupling + other.coupling,
            sym_from_upper(self.linear + other.linear),
        )

    def solve(self, rhs_n: SX, rhs_f: SX) -> tuple[SX, SX]:
        """``(w, v)`` with ``I (w, v) = (rhs_n, rhs_f)`` (I positive definite), by an unrolled
        Cholesky factorisation."""
        m = [[None] * 6 for _ in range(6)]
        fill_symmetric_blocks(m, self.angular, self.coupling, self.linear)
        x = cholesky_solve(m, [rhs_n[0], rhs_n[1], rhs_n[2], rhs_f[0], rhs_f[1], rhs_f[2]])
        return ca.vertcat(*x[:3]), ca.vertcat(*x[3:])


Inertia = SpatialInertia | ArticulatedInertia


def inertia_times(inertia: Inertia, w: SX, v: SX) -> tuple[SX, SX]:
    """``I (w, v)`` for either kind of inertia (see their ``times``)."""
    return inertia.times(w, v)


def inertia_to_parent(inertia: Inertia, rot: SX, r: SX) -> Inertia:
    """``inertia`` about the parent origin in parent coordinates (see their ``to_parent``)."""
    return inertia.to_parent(rot, r)

"""Spatial algebra on CasADi SX in 3x3 blocks (Featherstone's notation, angular part first).

A spatial inertia or articulated inertia is kept as ``(A, B, C)`` with the 6x6 matrix
``[[A, B], [B^T, C]]`` (A, C symmetric); motion vectors as ``(w, v)``; force vectors as
``(n, f)``. Symmetric blocks are built from their upper triangle only, so the generated code
computes each distinct entry once.
"""

from __future__ import annotations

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


def rigid_inertia(mass, com: SX, inertia_com: SX) -> tuple[SX, SX, SX]:
    """Spatial inertia about the body origin of a body with CoM ``com`` (body frame)."""
    cx = skew(com)
    a = sym_from_upper(inertia_com - mass * ca.mtimes(cx, cx))
    return a, mass * cx, mass * SX.eye(3)


def add_inertia(i1, i2):
    return (sym_from_upper(i1[0] + i2[0]), i1[1] + i2[1], sym_from_upper(i1[2] + i2[2]))


def inertia_to_parent(i, rot: SX, r: SX):
    """``X^T I X`` for X = child coordinates from parent: ``rot`` is the child's orientation in
    the parent frame, ``r`` the child's origin in parent coordinates."""
    a, b, c = i
    a1 = sym_from_upper(ca.mtimes([rot, a, rot.T]))
    b1 = ca.mtimes([rot, b, rot.T])
    c1 = sym_from_upper(ca.mtimes([rot, c, rot.T]))
    rx = skew(r)
    rc = ca.mtimes(rx, c1)
    a2 = sym_from_upper(a1 + ca.mtimes(rx, b1.T) - ca.mtimes(b1, rx) - ca.mtimes(rc, rx))
    return a2, b1 + rc, c1


def force_to_parent(n: SX, f: SX, rot: SX, r: SX) -> tuple[SX, SX]:
    fp = ca.mtimes(rot, f)
    return ca.mtimes(rot, n) + ca.cross(r, fp), fp


def motion_to_child(w: SX, v: SX, rot: SX, r: SX) -> tuple[SX, SX]:
    return ca.mtimes(rot.T, w), ca.mtimes(rot.T, v + ca.cross(w, r))


def inertia_times(i, w: SX, v: SX) -> tuple[SX, SX]:
    a, b, c = i
    return ca.mtimes(a, w) + ca.mtimes(b, v), ca.mtimes(b.T, w) + ca.mtimes(c, v)


def cross_force(w: SX, v: SX, n: SX, f: SX) -> tuple[SX, SX]:
    """Spatial force cross product ``(w, v) x* (n, f)``."""
    return ca.cross(w, n) + ca.cross(v, f), ca.cross(w, f)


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


def cholesky_solve6(a, b, c, rhs_n: SX, rhs_f: SX) -> tuple[SX, SX]:
    """Solve ``[[A, B], [B^T, C]] x = rhs`` for a symmetric positive definite 6x6 matrix."""
    m = [[None] * 6 for _ in range(6)]
    for i in range(3):
        for j in range(3):
            m[i][j] = a[i, j]
            m[i][j + 3] = b[i, j]
            m[i + 3][j] = b[j, i]
            m[i + 3][j + 3] = c[i, j]
    x = cholesky_solve(m, [rhs_n[0], rhs_n[1], rhs_n[2], rhs_f[0], rhs_f[1], rhs_f[2]])
    return ca.vertcat(*x[:3]), ca.vertcat(*x[3:])

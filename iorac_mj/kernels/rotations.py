"""Quaternion and yaw-pitch-roll kernels (numba): the compiled forms of
:mod:`iorac_mj.rotations` (its NumPy functions are the oracle the tests check these
against), written into caller-provided arrays. Quaternions are (w, x, y, z), Hamilton
convention; the YPR triple is the one of :func:`iorac_mj.rotations.quat_to_ypr`."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def quat_mul(p: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """Hamilton product ``p ⊗ q``."""
    pw, px, py, pz = p[0], p[1], p[2], p[3]
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    out[0] = pw * qw - px * qx - py * qy - pz * qz
    out[1] = pw * qx + px * qw + py * qz - pz * qy
    out[2] = pw * qy - px * qz + py * qw + pz * qx
    out[3] = pw * qz + px * qy - py * qx + pz * qw


@njit(cache=True)
def left_matrix(p: np.ndarray, L: np.ndarray) -> None:
    """``L(p)`` (4 × 4) with ``p ⊗ q = L(p) q``."""
    w, x, y, z = p[0], p[1], p[2], p[3]
    L[0, 0], L[0, 1], L[0, 2], L[0, 3] = w, -x, -y, -z
    L[1, 0], L[1, 1], L[1, 2], L[1, 3] = x, w, -z, y
    L[2, 0], L[2, 1], L[2, 2], L[2, 3] = y, z, w, -x
    L[3, 0], L[3, 1], L[3, 2], L[3, 3] = z, -y, x, w


@njit(cache=True)
def right_matrix(q: np.ndarray, Rm: np.ndarray) -> None:
    """``R(q)`` (4 × 4) with ``p ⊗ q = R(q) p``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    Rm[0, 0], Rm[0, 1], Rm[0, 2], Rm[0, 3] = w, -x, -y, -z
    Rm[1, 0], Rm[1, 1], Rm[1, 2], Rm[1, 3] = x, w, z, -y
    Rm[2, 0], Rm[2, 1], Rm[2, 2], Rm[2, 3] = y, -z, w, x
    Rm[3, 0], Rm[3, 1], Rm[3, 2], Rm[3, 3] = z, y, -x, w


@njit(cache=True)
def normalize_jacobian(q: np.ndarray, N: np.ndarray) -> None:
    """``∂(q/|q|)/∂q = (I − n nᵀ)/|q|`` (4 × 4)."""
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for i in range(4):
        for j in range(4):
            N[i, j] = ((1.0 if i == j else 0.0) - (q[i] / norm) * (q[j] / norm)) / norm


@njit(cache=True)
def quat_to_mat(q: np.ndarray, R: np.ndarray) -> None:
    """Rotation matrix of a unit quaternion, homogeneous form (``R_00 = w² + x² − y² − z²``...)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = w * w + x * x - y * y - z * z
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = w * w - x * x + y * y - z * z
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = w * w - x * x - y * y + z * z


@njit(cache=True)
def rotate_jacobian(q: np.ndarray, v: np.ndarray, D: np.ndarray) -> None:
    """``∂(R(q) v)/∂q`` (3 × 4) of :func:`quat_to_mat`'s homogeneous form."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    a, b, c = v[0], v[1], v[2]
    D[0, 0], D[0, 1] = 2.0 * (w * a - z * b + y * c), 2.0 * (x * a + y * b + z * c)
    D[0, 2], D[0, 3] = 2.0 * (-y * a + x * b + w * c), 2.0 * (-z * a - w * b + x * c)
    D[1, 0], D[1, 1] = 2.0 * (z * a + w * b - x * c), 2.0 * (y * a - x * b - w * c)
    D[1, 2], D[1, 3] = 2.0 * (x * a + y * b + z * c), 2.0 * (w * a - z * b + y * c)
    D[2, 0], D[2, 1] = 2.0 * (-y * a + x * b + w * c), 2.0 * (z * a + w * b - x * c)
    D[2, 2], D[2, 3] = 2.0 * (-w * a + z * b - y * c), 2.0 * (x * a + y * b + z * c)


@njit(cache=True)
def quat_to_ypr(q: np.ndarray, ypr: np.ndarray, J: np.ndarray) -> None:
    """YPR triple of a unit quaternion and its derivative ``J`` (3 × 4) with respect to
    the components (of the same formula, off the unit sphere too): from the quadratic forms
    ``f = [2(wx+yz), w²−x²−y²+z², 2(wy−xz), 2(wz+xy), w²+x²−y²−z²]``, ``v1 = atan2(f0, f1)``,
    ``v2 = asin(f2)``, ``v3 = atan2(f3, f4)``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    f0 = 2.0 * (w * x + y * z)
    f1 = w * w - x * x - y * y + z * z
    f2 = 2.0 * (w * y - x * z)
    f3 = 2.0 * (w * z + x * y)
    f4 = w * w + x * x - y * y - z * z
    ypr[0] = math.atan2(f0, f1)
    ypr[1] = math.asin(min(1.0, max(-1.0, f2)))
    ypr[2] = math.atan2(f3, f4)
    # gradients of the forms (w, x, y, z)
    g0 = (2.0 * x, 2.0 * w, 2.0 * z, 2.0 * y)
    g1 = (2.0 * w, -2.0 * x, -2.0 * y, 2.0 * z)
    g2 = (2.0 * y, -2.0 * z, 2.0 * w, -2.0 * x)
    g3 = (2.0 * z, 2.0 * y, 2.0 * x, 2.0 * w)
    g4 = (2.0 * w, 2.0 * x, -2.0 * y, -2.0 * z)
    d01 = f0 * f0 + f1 * f1
    d34 = f3 * f3 + f4 * f4
    root = math.sqrt(1.0 - f2 * f2)
    for k in range(4):
        J[0, k] = (f1 * g0[k] - f0 * g1[k]) / d01
        J[1, k] = g2[k] / root
        J[2, k] = (f4 * g3[k] - f3 * g4[k]) / d34


@njit(cache=True)
def ypr_to_quat(v: np.ndarray, q: np.ndarray, dq: np.ndarray) -> None:
    """Quaternion of a YPR triple, ``q_z(v3) ⊗ q_y(v2) ⊗ q_x(v1)``, and its derivative
    ``dq`` (4 × 3)."""
    c = np.empty(3)
    s = np.empty(3)
    for k in range(3):
        c[k] = math.cos(0.5 * v[k])
        s[k] = math.sin(0.5 * v[k])
    # (cos, sin) of each half angle and their derivatives (−sin/2, cos/2)
    for col in range(4):  # col 3: the value; col k < 3: ∂/∂v_k
        c1, s1, c2, s2, c3, s3 = c[0], s[0], c[1], s[1], c[2], s[2]
        if col == 0:
            c1, s1 = -0.5 * s[0], 0.5 * c[0]
        elif col == 1:
            c2, s2 = -0.5 * s[1], 0.5 * c[1]
        elif col == 2:
            c3, s3 = -0.5 * s[2], 0.5 * c[2]
        a = c1 * c2 * c3 + s1 * s2 * s3
        b = s1 * c2 * c3 - c1 * s2 * s3
        cc = c1 * s2 * c3 + s1 * c2 * s3
        d = c1 * c2 * s3 - s1 * s2 * c3
        if col == 3:
            q[0], q[1], q[2], q[3] = a, b, cc, d
        else:
            dq[0, col], dq[1, col], dq[2, col], dq[3, col] = a, b, cc, d

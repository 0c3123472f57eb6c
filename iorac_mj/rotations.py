"""Quaternion and Euler-angle helpers in the spec's conventions, written for numpy arrays.

Conventions (spec tawe.md §1):

* quaternions are ``[w, x, y, z]`` (w first), Hamilton product;
* a "YPR" triple ``v = [v1, v2, v3]`` means ``R = R_z(v3) · R_y(v2) · R_x(v1)`` (v1 about x,
  v2 about y, v3 about z; intrinsic z-y'-x''). Converting back returns the same order.

Why not only ``mujoco.mju_*``: those take one real quaternion at a time. The wrist EKF
(:mod:`iorac_mj.estimation.wki`) differentiates its model by the complex-step method on a
batch of perturbed states, so every function here

* accepts arrays with any leading (batch) dimensions, the component axis last, and
* is analytic in its arguments (no ``abs``, ``conj`` or real-only branches on the value), so
  a complex input ``x + i h e`` returns ``f(x) + i h f'(x) e`` to machine precision.

Real single-quaternion work elsewhere (measurements from MuJoCo poses) uses
``mujoco.mju_mulQuat``/``mju_negQuat``/``mju_quat2Mat``/``mju_euler2Quat`` directly; the tests
check these numpy versions against them.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "atan2_cs",
    "arcsin_cs",
    "quat_mul",
    "quat_conj",
    "quat_normalize",
    "quat_to_mat",
    "ypr_to_quat",
    "ypr_to_mat",
    "quat_to_ypr",
    "euler_rate_matrix",
    "complex_step_jacobian",
]


# ---------------------------------------------------------------------------------------
# complex-step-safe scalar functions
# ---------------------------------------------------------------------------------------
def atan2_cs(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``atan2(y, x)`` [rad] that also propagates a complex-step perturbation.

    numpy's ``arctan2`` rejects complex input. For complex arguments the real part is the
    real ``atan2`` (correct quadrant) and the imaginary part is its first-order
    perturbation ``(x Im y - y Im x) / (x² + y²)``, which is all the complex-step method
    needs (the perturbation size h ~ 1e-30 makes the O(h²) terms vanish).
    """
    if not (np.iscomplexobj(y) or np.iscomplexobj(x)):
        return np.arctan2(y, x)
    y = y if np.iscomplexobj(y) else np.asarray(y, dtype=complex)
    x = x if np.iscomplexobj(x) else np.asarray(x, dtype=complex)
    yr, yi, xr, xi = y.real, y.imag, x.real, x.imag
    return np.arctan2(yr, xr) + 1j * ((xr * yi - yr * xi) / (xr * xr + yr * yr))


def arcsin_cs(s: np.ndarray) -> np.ndarray:
    """``asin(s)`` [rad]; real input is clipped to [-1, 1] (rounding can push a unit
    quaternion's ``2(wy - xz)`` just past 1), complex input uses numpy's analytic
    continuation (valid for a real part strictly inside (-1, 1))."""
    if np.iscomplexobj(s):
        return np.arcsin(s)
    return np.arcsin(np.clip(s, -1.0, 1.0))


# ---------------------------------------------------------------------------------------
# multilinear forms
#
# Quaternion products, rotation matrices and the YPR conversions are bi-/tri-linear forms
# in their (half-angle) components. Each form is built once, below, by evaluating the
# textbook scalar formula on basis vectors; the array functions then contract with it in a
# single matmul. This keeps one readable definition per formula and is several times faster
# than component-wise numpy on the small batches the EKF differentiates.
# ---------------------------------------------------------------------------------------
def _hamilton_scalar(p, q):
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


def _rotation_scalar(q, r):
    """Rotation matrix of a unit quaternion written as the homogeneous quadratic form
    ``R_ab = Σ q_i q_j T_ij,ab``, polarised: ``B(q, r)`` with ``B(q, q) = R(q)``."""
    (w, x, y, z), (W, X, Y, Z) = q, r
    return (
        (w * W + x * X - y * Y - z * Z, x * Y + y * X - w * Z - z * W, x * Z + z * X + w * Y + y * W),
        (x * Y + y * X + w * Z + z * W, w * W - x * X + y * Y - z * Z, y * Z + z * Y - w * X - x * W),
        (x * Z + z * X - w * Y - y * W, y * Z + z * Y + w * X + x * W, w * W - x * X - y * Y + z * Z),
    )


def _ypr_angle_forms_scalar(q, r):
    """The five quadratic forms whose atan2/asin give the YPR triple (polarised):
    ``[2(wx+yz), w²−x²−y²+z², 2(wy−xz), 2(wz+xy), w²+x²−y²−z²]``."""
    (w, x, y, z), (W, X, Y, Z) = q, r
    return (
        w * X + x * W + y * Z + z * Y,
        w * W - x * X - y * Y + z * Z,
        w * Y + y * W - x * Z - z * X,
        w * Z + z * W + x * Y + y * X,
        w * W + x * X - y * Y - z * Z,
    )


def _ypr_quat_scalar(e1, e2, e3):
    """Quaternion of ``R_z(v3) R_y(v2) R_x(v1)`` from ``e_k = (cos(v_k/2), sin(v_k/2))``."""
    (c1, s1), (c2, s2), (c3, s3) = e1, e2, e3
    return (
        c1 * c2 * c3 + s1 * s2 * s3,
        s1 * c2 * c3 - c1 * s2 * s3,
        c1 * s2 * c3 + s1 * c2 * s3,
        c1 * c2 * s3 - s1 * s2 * c3,
    )


def _bilinear_tensor(func, n: int, m: int) -> np.ndarray:
    eye = np.eye(n)
    return np.array(
        [np.ravel(func(eye[i], eye[j])) for i in range(n) for j in range(n)]
    ).reshape(n * n, m)


_HAMILTON = _bilinear_tensor(_hamilton_scalar, 4, 4)  # [16, 4]
_ROTATION = _bilinear_tensor(_rotation_scalar, 4, 9)  # [16, 9]
_YPR_FORMS = _bilinear_tensor(_ypr_angle_forms_scalar, 4, 5)  # [16, 5]
_YPR_QUAT = np.array(
    [
        _ypr_quat_scalar(np.eye(2)[i], np.eye(2)[j], np.eye(2)[k])
        for i in range(2)
        for j in range(2)
        for k in range(2)
    ]
)  # [8, 4]


def _form(tensor: np.ndarray, operand: np.ndarray) -> np.ndarray:
    """The tensor in the operand's dtype (complex copies cached: complex @ complex runs
    through BLAS, mixed dtypes do not)."""
    if np.iscomplexobj(operand):
        cached = _COMPLEX_FORMS.get(id(tensor))
        if cached is None:
            cached = _COMPLEX_FORMS[id(tensor)] = tensor.astype(complex)
        return cached
    return tensor


_COMPLEX_FORMS: dict[int, np.ndarray] = {}


def _outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise outer product flattened over the last two axes: ``[..., n·m]``."""
    if a.ndim == 2:
        return (a[:, :, None] * b[:, None, :]).reshape(a.shape[0], -1)
    return (a[..., :, None] * b[..., None, :]).reshape(*a.shape[:-1], a.shape[-1] * b.shape[-1])


# ---------------------------------------------------------------------------------------
# quaternions
# ---------------------------------------------------------------------------------------
def quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` of ``[..., 4]`` arrays (w first); ``R(p⊗q) = R(p) R(q)``."""
    p, q = np.asarray(p), np.asarray(q)
    o = _outer(p, q)
    return o @ _form(_HAMILTON, o)


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate ``[w, -x, -y, -z]`` (the inverse rotation for a unit quaternion)."""
    return np.asarray(q) * _CONJ


_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """``q / sqrt(q·q)`` (analytic: ``sqrt`` of the plain sum of squares, no modulus)."""
    q = np.asarray(q)
    return q / np.sqrt((q * q) @ _form(_ONES4, q))[..., None]


_ONES4 = np.ones(4)


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix ``[..., 3, 3]`` of a *unit* quaternion ``[..., 4]`` (w first).

    Homogeneous form (``R_11 = w² + x² − y² − z²`` ...), equal to the usual
    ``1 − 2(y² + z²)`` form on unit quaternions."""
    q = np.asarray(q)
    o = _outer(q, q)
    return (o @ _form(_ROTATION, o)).reshape(*q.shape[:-1], 3, 3)


# ---------------------------------------------------------------------------------------
# YPR triples  (R = R_z(v3) R_y(v2) R_x(v1))
# ---------------------------------------------------------------------------------------
def ypr_to_quat(v: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[..., 4]`` of the YPR triple ``[..., 3]`` = ``q_z(v3)⊗q_y(v2)⊗q_x(v1)``
    (w >= 0 for angles in (-π, π))."""
    v = np.asarray(v)
    half = 0.5 * v
    c, s = np.cos(half), np.sin(half)
    e = np.stack((c, s), axis=-1)  # [..., 3, 2]
    o = _outer(_outer(e[..., 0, :], e[..., 1, :]), e[..., 2, :])
    return o @ _form(_YPR_QUAT, o)


def ypr_to_mat(v: np.ndarray) -> np.ndarray:
    """Rotation matrix ``R_z(v3) R_y(v2) R_x(v1)`` ``[..., 3, 3]`` of a YPR triple ``[..., 3]``."""
    return quat_to_mat(ypr_to_quat(v))


def quat_to_ypr(q: np.ndarray) -> np.ndarray:
    """YPR triple ``[x-angle, y-angle, z-angle]`` [rad] of a *unit* quaternion ``[..., 4]``.

    x and z angles via ``atan2`` (range (-π, π]), the y angle via ``asin`` (range
    [-π/2, π/2]); inverse of :func:`ypr_to_quat` away from the gimbal lock |v2| = π/2.
    """
    q = np.asarray(q)
    o = _outer(q, q)
    f = o @ _form(_YPR_FORMS, o)
    out = np.empty(q.shape[:-1] + (3,), dtype=f.dtype)
    # both atan2 angles in one call: forms 0/1 give the x angle, 3/4 the z angle
    out[..., ::2] = atan2_cs(f[..., 0::3], f[..., 1::3])
    out[..., 1] = arcsin_cs(f[..., 2])
    return out


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """Map from the body angular velocity (in the rotated frame) to the YPR rates.

    For ``R = R_z(ψ) R_y(θ) R_x(φ)`` with body rate ``ω_b`` (angular velocity of the rotated
    frame relative to the reference frame, expressed in the rotated frame):
    ``[φ̇, θ̇, ψ̇] = E(φ, θ) ω_b`` (spec tawe.md §11). Singular at cos θ = 0.
    """
    sp, cp = np.sin(phi), np.cos(phi)
    tt, ct = np.tan(theta), np.cos(theta)
    return np.array(
        [
            [1.0, sp * tt, cp * tt],
            [0.0, cp, -sp],
            [0.0, sp / ct, cp / ct],
        ]
    )


# ---------------------------------------------------------------------------------------
# complex-step differentiation
# ---------------------------------------------------------------------------------------
COMPLEX_STEP = 1e-30


def complex_step_jacobian(
    func, x: np.ndarray, directions: np.ndarray | None = None, h: float = COMPLEX_STEP
) -> tuple[np.ndarray, np.ndarray]:
    """Value and Jacobian of a batched analytic function by the complex-step method.

    Args:
        func: maps a ``[B, n]`` array (real or complex) to ``[B, m]``, row by row.
        x: ``[n]`` real evaluation point.
        directions: indices of the components to differentiate (default: all ``n``).
        h: imaginary step (tiny: there is no subtractive cancellation).

    Returns:
        ``(f(x) [m], J [m, len(directions)])`` with ``J[:, j] = ∂f/∂x[directions[j]]``, exact
        to rounding.
    """
    x = np.asarray(x, dtype=float)
    steps = _step_matrix(x.size, h) if directions is None else _step_matrix(x.size, h)[directions]
    out = func(x + steps)
    return out[0].real.copy(), (out.imag / h).T


_STEP_MATRICES: dict[tuple[int, float], np.ndarray] = {}


def _step_matrix(n: int, h: float) -> np.ndarray:
    """``i h I_n`` (cached: the EKF differentiates the same sizes every step)."""
    key = (n, h)
    if key not in _STEP_MATRICES:
        _STEP_MATRICES[key] = 1j * h * np.eye(n)
    return _STEP_MATRICES[key]

"""Compiled kernels of the wrist-kinematics EKF (:mod:`iorac_mj.estimation.wki`,
docs/tawe.md T11): the prediction and observation models with their Jacobians, the filter
step, the IMU input and the controller-side state.

State ``x`` (17) = [quat0 (4, w first), c_w, dd0 (3), dd1 (3), κ = (FE, SP, RUD) (3),
κ_int (3)], input ``u`` (7) = [Q_meas (4), d_meas (3)]. Quaternions are w first, Hamilton
product; a YPR triple v means ``R = R_z(v3) R_y(v2) R_x(v1)`` (docs/tawe.md T1).

Prediction: ``κ⁻ = YPR(conj(n(quat0)) ⊗ n(Q_meas))``, ``κ_int⁻ = κ_int + Δt κ⁻``, the rest
constant (n: normalisation). Observation (true value 0, 8 rows):
``y1 = −Q_y(quat(κ)) + c_w sin(κ1/2) sin(κ3/2)``, ``y2:4 = dd0 + R(n(quat0) ⊗ quat(κ)) dd1 −
d_meas``, ``y5 = |quat0|² − 1``, ``y6:8 = w ∘ κ_int``. Jacobians by the chain rule through
the quaternion products (L(p) q = p ⊗ q = R(q) p), the normalisation ``(I − n nᵀ)/|q|`` and
the YPR conversions.

The filter step is filterpy's ``ExtendedKalmanFilter`` algebra (the tests' oracle):
``P⁻ = F P Fᵀ + Q`` with ``Q = q F_v F_vᵀ + Q_b``; ``S = H P⁻ Hᵀ + R`` with
``R = r H_w H_wᵀ + R_b``; ``K = P⁻ Hᵀ S⁻¹``; ``x = x⁻ + K (0 − y(x⁻))``; Joseph form
``P = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ``; then quat0 is renormalised.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from iorac_mj.kernels.rotations import (
    left_matrix,
    normalize_jacobian,
    quat_mul,
    quat_to_mat,
    quat_to_ypr,
    right_matrix,
    rotate_jacobian,
    ypr_to_quat,
)
from iorac_mj.kernels.tawe_reduced import lu_factor, lu_solve

OK = 0
SINGULAR = 1

NX = 17
NU = 7
NY = 8
# the state layout (estimation/wki.py derives its slices from these offsets): the first
# quaternion (4), c_w, the two wrist offsets (3 + 3), kappa and its integral (3 + 3)
Q0 = 0
CW = 4
DD0 = 5
DD1 = 8
KAPPA = 11
KAPPA_INT = 14


@njit(cache=True)
def _matmul(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """``out = A B``, each entry summed over k in increasing order. Exact zeros of A are
    skipped (F and F_v are mostly zeros; adding 0·b changes no sum), and the loop over j
    is innermost so that it vectorises."""
    out[:, :] = 0.0
    for i in range(A.shape[0]):
        for k in range(A.shape[1]):
            a = A[i, k]
            if a == 0.0:
                continue
            for j in range(B.shape[1]):
                out[i, j] += a * B[k, j]


@njit(cache=True)
def _matmul_t(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """``out = A Bᵀ``, each entry summed over k in increasing order; exact zeros of B are
    skipped."""
    out[:, :] = 0.0
    for j in range(B.shape[0]):
        for k in range(B.shape[1]):
            b = B[j, k]
            if b == 0.0:
                continue
            for i in range(A.shape[0]):
                out[i, j] += A[i, k] * b


# ---------------------------------------------------------------------------------------
# the model and its Jacobians
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def predict(
    x: np.ndarray, u: np.ndarray, dt: float, x_prior: np.ndarray, F: np.ndarray, F_v: np.ndarray
) -> None:
    """Prior state ``x⁻`` (17) and the Jacobians ``F = ∂x⁻/∂x`` (17 × 17), ``F_v = ∂x⁻/∂u``
    (17 × 7): ``∂κ⁻/∂quat0 = J_YPR R(n_m) C N_0``, ``∂κ⁻/∂Q_meas = J_YPR L(C n_0) N_m``
    (C: conjugation, N: normalisation Jacobians)."""
    quat0 = x[0:4]
    q_meas = u[0:4]
    norm0 = math.sqrt(quat0[0] ** 2 + quat0[1] ** 2 + quat0[2] ** 2 + quat0[3] ** 2)
    normm = math.sqrt(q_meas[0] ** 2 + q_meas[1] ** 2 + q_meas[2] ** 2 + q_meas[3] ** 2)
    conj0 = np.empty(4)
    nm = np.empty(4)
    for k in range(4):
        conj0[k] = (quat0[k] if k == 0 else -quat0[k]) / norm0
        nm[k] = q_meas[k] / normm
    q_rel = np.empty(4)
    quat_mul(conj0, nm, q_rel)
    kappa = np.empty(3)
    J_ypr = np.empty((3, 4))
    quat_to_ypr(q_rel, kappa, J_ypr)
    # ∂κ/∂quat0 = J_YPR R(n_m) C N_0
    Rm = np.empty((4, 4))
    right_matrix(nm, Rm)
    for i in range(4):
        for j in range(1, 4):
            Rm[i, j] = -Rm[i, j]  # R(n_m) C
    N = np.empty((4, 4))
    normalize_jacobian(quat0, N)
    T = np.empty((4, 4))
    _matmul(Rm, N, T)
    d_quat0 = np.empty((3, 4))
    _matmul(J_ypr, T, d_quat0)
    # ∂κ/∂Q_meas = J_YPR L(C n_0) N_m
    L = np.empty((4, 4))
    left_matrix(conj0, L)
    normalize_jacobian(q_meas, N)
    _matmul(L, N, T)
    d_qmeas = np.empty((3, 4))
    _matmul(J_ypr, T, d_qmeas)
    x_prior[:] = x
    F[:, :] = 0.0
    F_v[:, :] = 0.0
    for i in range(NX):
        F[i, i] = 1.0
    for i in range(3):
        x_prior[KAPPA + i] = kappa[i]
        x_prior[KAPPA_INT + i] = x[KAPPA_INT + i] + dt * kappa[i]
        F[KAPPA + i, KAPPA + i] = 0.0
        for j in range(4):
            F[KAPPA + i, Q0 + j] = d_quat0[i, j]
            F[KAPPA_INT + i, Q0 + j] = dt * d_quat0[i, j]
            F_v[KAPPA + i, j] = d_qmeas[i, j]
            F_v[KAPPA_INT + i, j] = dt * d_qmeas[i, j]


@njit(cache=True)
def observe(
    x: np.ndarray, u: np.ndarray, weights: np.ndarray, y: np.ndarray, H: np.ndarray, H_w: np.ndarray
) -> None:
    """Observation ``y`` (8) at state ``x`` and input ``u``, ``H = ∂y/∂x`` (8 × 17) and
    ``H_w = ∂y/∂u`` (8 × 7; only d_meas enters, with −I). With ``q_κ = quat(κ)`` and
    ``q_t = n(quat0) ⊗ q_κ``: rows 2–4 ``∂(R(q_t) dd1)/∂q_t`` times ``R(q_κ) N_0`` (quat0)
    or ``L(n_0) ∂q_κ/∂κ`` (κ), I (dd0), ``R(q_t)`` (dd1)."""
    quat0 = x[0:4]
    kappa = x[KAPPA : KAPPA + 3]
    dd1 = x[DD1 : DD1 + 3]
    norm0 = math.sqrt(quat0[0] ** 2 + quat0[1] ** 2 + quat0[2] ** 2 + quat0[3] ** 2)
    n0 = np.empty(4)
    for k in range(4):
        n0[k] = quat0[k] / norm0
    q_kappa = np.empty(4)
    dq_kappa = np.empty((4, 3))
    ypr_to_quat(kappa, q_kappa, dq_kappa)
    q_total = np.empty(4)
    quat_mul(n0, q_kappa, q_total)
    rotation = np.empty((3, 3))
    quat_to_mat(q_total, rotation)
    d_rot = np.empty((3, 4))
    rotate_jacobian(q_total, dd1, d_rot)
    s1, c1 = math.sin(0.5 * kappa[0]), math.cos(0.5 * kappa[0])
    s3, c3 = math.sin(0.5 * kappa[2]), math.cos(0.5 * kappa[2])
    c_w = x[CW]
    y[0] = -q_kappa[2] + c_w * s1 * s3
    for i in range(3):
        y[1 + i] = (
            x[DD0 + i]
            + rotation[i, 0] * dd1[0]
            + rotation[i, 1] * dd1[1]
            + rotation[i, 2] * dd1[2]
            - u[4 + i]
        )
    y[4] = norm0 * norm0 - 1.0
    for i in range(3):
        y[5 + i] = weights[i] * x[KAPPA_INT + i]
    H[:, :] = 0.0
    H_w[:, :] = 0.0
    for k in range(3):
        H[0, KAPPA + k] = -dq_kappa[2, k]
    H[0, KAPPA] += c_w * 0.5 * c1 * s3
    H[0, KAPPA + 2] += c_w * 0.5 * s1 * c3
    H[0, CW] = s1 * s3
    Rk = np.empty((4, 4))
    right_matrix(q_kappa, Rk)
    N = np.empty((4, 4))
    normalize_jacobian(quat0, N)
    T = np.empty((4, 4))
    _matmul(Rk, N, T)
    A = np.empty((3, 4))
    _matmul(d_rot, T, A)
    L = np.empty((4, 4))
    left_matrix(n0, L)
    T3 = np.empty((4, 3))
    _matmul(L, dq_kappa, T3)
    Bk = np.empty((3, 3))
    _matmul(d_rot, T3, Bk)
    for i in range(3):
        for j in range(4):
            H[1 + i, Q0 + j] = A[i, j]
        H[1 + i, DD0 + i] = 1.0
        for j in range(3):
            H[1 + i, DD1 + j] = rotation[i, j]
            H[1 + i, KAPPA + j] = Bk[i, j]
        H_w[1 + i, 4 + i] = -1.0
    for j in range(4):
        H[4, Q0 + j] = 2.0 * quat0[j]
    for i in range(3):
        H[5 + i, KAPPA_INT + i] = weights[i]


# ---------------------------------------------------------------------------------------
# the filter step
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def ekf_step(
    x: np.ndarray,
    P: np.ndarray,
    u: np.ndarray,
    dt: float,
    weights: np.ndarray,
    input_noise: float,
    observation_input_noise: float,
    process_base: np.ndarray,
    observation_base: np.ndarray,
    x_prior: np.ndarray,
    P_prior: np.ndarray,
) -> int:
    """One filter step in place: ``x`` (17) and ``P`` (17 × 17) from the posterior of the
    last step to that of this one, with the prior written to ``x_prior``, ``P_prior``.
    ``process_base``/``observation_base``: the diagonals of Q_b (17) and R_b (8); Q and R
    are ``input_noise``/``observation_input_noise`` times I₇. Returns 1 if S is singular."""
    F = np.empty((NX, NX))
    F_v = np.empty((NX, NU))
    predict(x, u, dt, x_prior, F, F_v)
    # P⁻ = (F P) Fᵀ + Q,  Q = q F_v F_vᵀ + Q_b
    FP = np.empty((NX, NX))
    _matmul(F, P, FP)
    _matmul_t(FP, F, P_prior)
    FvFv = np.empty((NX, NX))
    _matmul_t(F_v, F_v, FvFv)
    for i in range(NX):
        for j in range(NX):
            P_prior[i, j] += input_noise * FvFv[i, j] + (process_base[i] if i == j else 0.0)
    y = np.empty(NY)
    H = np.empty((NY, NX))
    H_w = np.empty((NY, NU))
    observe(x_prior, u, weights, y, H, H_w)
    # R = r H_w H_wᵀ + R_b
    R = np.empty((NY, NY))
    _matmul_t(H_w, H_w, R)
    for i in range(NY):
        for j in range(NY):
            R[i, j] = observation_input_noise * R[i, j] + (observation_base[i] if i == j else 0.0)
    # S = H (P⁻ Hᵀ) + R,  K = P⁻ Hᵀ S⁻¹
    PHT = np.empty((NX, NY))
    _matmul_t(P_prior, H, PHT)
    S = np.empty((NY, NY))
    _matmul(H, PHT, S)
    for i in range(NY):
        for j in range(NY):
            S[i, j] += R[i, j]
    SI = np.zeros((NY, NY))
    for i in range(NY):
        SI[i, i] = 1.0
    piv = np.empty(NY, np.int64)
    if lu_factor(S, piv) != OK:
        return SINGULAR
    lu_solve(S, piv, SI)
    K = np.empty((NX, NY))
    _matmul(PHT, SI, K)
    # x = x⁻ + K (0 − y)
    for i in range(NX):
        acc = 0.0
        for j in range(NY):
            acc += K[i, j] * (0.0 - y[j])
        x[i] = x_prior[i] + acc
    # Joseph form: P = (I − K H) P⁻ (I − K H)ᵀ + (K R) Kᵀ
    I_KH = np.empty((NX, NX))
    _matmul(K, H, I_KH)
    for i in range(NX):
        for j in range(NX):
            I_KH[i, j] = (1.0 if i == j else 0.0) - I_KH[i, j]
    _matmul(I_KH, P_prior, FP)
    _matmul_t(FP, I_KH, P)
    KR = np.empty((NX, NY))
    _matmul(K, R, KR)
    KRK = np.empty((NX, NX))
    _matmul_t(KR, K, KRK)
    for i in range(NX):
        for j in range(NX):
            P[i, j] += KRK[i, j]
    # quat0 back onto the unit sphere
    norm = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3])
    for k in range(4):
        x[k] /= norm
    return OK


# ---------------------------------------------------------------------------------------
# the filter's input and the controller-side state
# ---------------------------------------------------------------------------------------
@njit(cache=True)
def imu_input(
    imu1_pos: np.ndarray,
    imu1_quat: np.ndarray,
    imu2_pos: np.ndarray,
    imu2_quat: np.ndarray,
    position_noise: np.ndarray,
    angle_noise: np.ndarray,
    with_angle_noise: bool,
    u: np.ndarray,
) -> None:
    """The EKF input ``u = [Q_meas, d_meas]`` from the two IMU poses (world; unit
    quaternions): ``d_meas = R_1ᵀ (p_2 − p_1) + n_d`` and ``Q_meas = quat(YPR(conj(Q_1) ⊗
    Q_2) + n_θ)`` (``with_angle_noise``), else the normalised ``conj(Q_1) ⊗ Q_2``."""
    conj1 = np.empty(4)
    conj1[0] = imu1_quat[0]
    for k in range(1, 4):
        conj1[k] = -imu1_quat[k]
    relative = np.empty(4)
    quat_mul(conj1, imu2_quat, relative)
    R1 = np.empty((3, 3))
    quat_to_mat(imu1_quat, R1)
    for i in range(3):
        acc = 0.0
        for k in range(3):
            acc += R1[k, i] * (imu2_pos[k] - imu1_pos[k])
        u[4 + i] = acc + position_noise[i]
    if not with_angle_noise:
        norm = math.sqrt(relative[0] ** 2 + relative[1] ** 2 + relative[2] ** 2 + relative[3] ** 2)
        for k in range(4):
            u[k] = relative[k] / norm
        return
    ypr = np.empty(3)
    J = np.empty((3, 4))
    quat_to_ypr(relative, ypr, J)
    for k in range(3):
        ypr[k] += angle_noise[k]
    q = np.empty(4)
    dq = np.empty((4, 3))
    ypr_to_quat(ypr, q, dq)
    u[0:4] = q


@njit(cache=True)
def controller_state(x: np.ndarray, gyro: np.ndarray, c_w: float, out: np.ndarray) -> None:
    """What the controller takes from the posterior ``x`` and the IMU2 gyro ``ω_b`` [rad/s],
    ``out`` (16): q_wrist = (κ3, κ1, κ2) (0:3); q̇_wrist (3:6) from ``E(κ1, κ2) ω_b``
    reordered the same way; the YPR triple of n(quat0) (6:9); n(quat0) (9:13); the wrist
    constraint gradient ``∂r_w/∂(q_RUD, q_FE, q_SP)`` at ``c_w`` (13:16)."""
    phi, theta = x[KAPPA], x[KAPPA + 1]
    sp, cp = math.sin(phi), math.cos(phi)
    tt, ct = math.tan(theta), math.cos(theta)
    wx, wy, wz = gyro[0], gyro[1], gyro[2]
    rate_x = wx + sp * tt * wy + cp * tt * wz
    rate_y = cp * wy - sp * wz
    rate_z = (sp / ct) * wy + (cp / ct) * wz
    out[0], out[1], out[2] = x[KAPPA + 2], x[KAPPA], x[KAPPA + 1]
    out[3], out[4], out[5] = rate_z, rate_x, rate_y
    norm = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3])
    quat0 = np.empty(4)
    for k in range(4):
        quat0[k] = x[k] / norm
        out[9 + k] = quat0[k]
    ypr = np.empty(3)
    J = np.empty((3, 4))
    quat_to_ypr(quat0, ypr, J)
    out[6], out[7], out[8] = ypr[0], ypr[1], ypr[2]
    constraint_gradient(out[0], out[1], out[2], c_w, out[13:16])


@njit(cache=True)
def constraint_gradient(q_rud: float, q_fe: float, q_sp: float, c_w: float, out: np.ndarray) -> None:
    """``∂r_w/∂[q_RUD, q_FE, q_SP]`` of ``r_w = −Q_y(quat(κ)) + c_w sin(κ1/2) sin(κ3/2)`` with
    κ = (q_FE, q_SP, q_RUD); ``Q_y = c1 s2 c3 + s1 c2 s3`` in the half-angle cosines/sines."""
    c1, s1 = math.cos(0.5 * q_fe), math.sin(0.5 * q_fe)
    c2, s2 = math.cos(0.5 * q_sp), math.sin(0.5 * q_sp)
    c3, s3 = math.cos(0.5 * q_rud), math.sin(0.5 * q_rud)
    d_fe = -0.5 * (-s1 * s2 * c3 + c1 * c2 * s3) + c_w * 0.5 * c1 * s3
    d_sp = -0.5 * (c1 * c2 * c3 - s1 * s2 * s3)
    d_rud = -0.5 * (-c1 * s2 * s3 + s1 * c2 * c3) + c_w * 0.5 * s1 * c3
    out[0], out[1], out[2] = d_rud, d_fe, d_sp


NON_FINITE = 2


@njit(cache=True)
def observer_step(
    sensordata: np.ndarray,
    sensor_adr: np.ndarray,
    position_noise: np.ndarray,
    angle_noise: np.ndarray,
    with_angle_noise: bool,
    x: np.ndarray,
    P: np.ndarray,
    u: np.ndarray,
    settings: np.ndarray,
    process_base: np.ndarray,
    observation_base: np.ndarray,
    x_prior: np.ndarray,
    P_prior: np.ndarray,
    c_w: float,
    out: np.ndarray,
) -> int:
    """One tick of the WKI observer: the input ``u`` from the IMU readings in
    ``sensordata`` (:func:`imu_input`; ``sensor_adr`` = start addresses of imu1_pos,
    imu1_quat, imu2_pos, imu2_quat, imu2_gyro), the filter step (:func:`ekf_step`;
    ``settings`` = (dt, input noise, observation input noise, the three κ_int weights))
    and the controller state into ``out`` (:func:`controller_state`, with ``c_w``, or the
    estimate x[4] when ``c_w`` is NaN). Returns 2 (nothing changed) for a non-finite input."""
    a = sensor_adr
    imu_input(
        sensordata[a[0] : a[0] + 3],
        sensordata[a[1] : a[1] + 4],
        sensordata[a[2] : a[2] + 3],
        sensordata[a[3] : a[3] + 4],
        position_noise,
        angle_noise,
        with_angle_noise,
        u,
    )
    for k in range(NU):
        if not math.isfinite(u[k]):
            return NON_FINITE
    status = ekf_step(
        x,
        P,
        u,
        settings[0],
        settings[3:6],
        settings[1],
        settings[2],
        process_base,
        observation_base,
        x_prior,
        P_prior,
    )
    if status != OK:
        return status
    controller_state(x, sensordata[a[4] : a[4] + 3], x[CW] if math.isnan(c_w) else c_w, out)
    return OK

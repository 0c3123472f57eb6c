"""Wrist kinematics identification (WKI): an extended Kalman filter on two IMUs.

docs/tawe.md T11. The forearm IMU1 (frame 2, = world) and the hand IMU2 (frame 5) give, at
250 Hz, the relative orientation ``Q_meas`` and the relative position ``d_meas`` (in IMU1's
frame). The filter estimates the wrist's kinematic parameters and its angles:

======  =====  =================================================================
index   name   meaning
======  =====  =================================================================
0:4     quat0  orientation of the wrist base (socket) frame 3 in IMU1, w-first
4       c_w    coefficient of the wrist model ``r_w`` below (0.5: two-joint wrist,
               1: single z-then-x universal joint)
5:8     dd0    IMU1 → wrist centre translation [m], in IMU1 axes (spec's l11)
8:11    dd1    wrist centre → IMU2 translation [m], in the rotated wrist frame 4 (l12)
11:14   κ      wrist angles ``[FE, SP, RUD]`` [rad] (YPR triple of the wrist rotation)
14:17   κ_int  their time integrals [rad s] (a weak pseudo-measurement keeps their
               mean near zero, which stops quat0 from drifting)
======  =====  =================================================================

Input ``u = [Q_meas (4); d_meas (3)]``.

* prediction: parameters constant, ``κ⁻ = YPR(conj(quat0) ⊗ Q_meas)``,
  ``κ_int⁻ = κ_int + Δt κ⁻``;
* observation (true value 0, 8 rows): ``y1 = −Q_y(quat(κ)) + c_w sin(κ1/2) sin(κ3/2)``,
  ``y2:4 = dd0 + R(quat0) R(κ) dd1 − d_meas``, ``y5 = |quat0|² − 1``, ``y6:8 = w ∘ κ_int``;
* ``P⁻ = F P Fᵀ + F_v Q F_vᵀ + Q_b``, ``S = H P⁻ Hᵀ + H_w R H_wᵀ + R_b``, ``x = x⁻ − K y(x⁻)``,
  then quat0 is renormalised.

Implementation notes:

* The model, its Jacobians and the filter step run as one compiled kernel
  (:func:`iorac_mj.kernels.wki_ekf.ekf_step`); the algebra is filterpy's
  :class:`~filterpy.kalman.ExtendedKalmanFilter` (the tests' oracle) with the per-step process
  covariance ``F_v Q F_vᵀ + Q_b`` and observation covariance ``H_w R H_wᵀ + R_b``, the
  covariance updated in Joseph form (algebraically equal to the spec's ``P⁻ − K S Kᵀ`` for
  the optimal gain and better conditioned), then quat0 renormalised.
* ``F, F_v`` (at the previous posterior and the current input) and ``H, H_w`` (at the
  prior) come from the chain rule through the quaternion products, the normalisation and
  the YPR conversions (:func:`predict_with_jacobians`, :func:`observe_with_jacobians`). The
  tests check them against complex-step differentiation of a NumPy version of the model
  (1e-13) and against central differences.
* Inside the model, quat0 and Q_meas are used through their normalised rotations, so the
  Jacobians have no component along the quaternion's radial direction; only ``y5``
  constrains the norm. (quat0 is renormalised after every update, so the values equal the
  un-normalised formulas.)

Behaviour worth knowing (measured in tests/test_wki.py and on the TAWE plant):

* Exactness: on a wrist of the model family (``r_w = 0`` exactly, e.g. a universal joint
  with c_w = 1), without noise and from the true state, the estimate stays on the truth to
  rounding *only with the κ_int rows off*: those rows pull the mean wrist angle towards 0
  and move a true start by up to ~5e-3 rad over a few seconds of the protocol's motion.
  The plant's two-joint wrist is only approximated by ``r_w`` with c_w = 0.5 (full Euler
  angles vs. half-rotation angles agree to second order), so even then κ departs from
  the true angles by ~1e-3 rad.
* Convergence from the spec's x₀ with the spec's noise: the alignment and both
  displacements converge within seconds (≈ 1° and ≈ 1 mm after 10 s); c_w moves slowly
  (Q_b = 1e-8): ≈ 0.15 after 30 s, ≈ 0.5 after ≈ 80 s of motion. With the original's
  frozen noise the constant position offset ends up in dd0 (≈ 0.7 mm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from iorac_mj.errors import ConfigError, SimulationError
from iorac_mj.kernels import wki_ekf
from iorac_mj.rotations import ypr_to_quat

__all__ = [
    "STATE_SIZE",
    "INPUT_SIZE",
    "OBSERVATION_SIZE",
    "STATE_NAMES",
    "QUAT0",
    "CW",
    "DD0",
    "DD1",
    "KAPPA",
    "KAPPA_INT",
    "CW_SOURCES",
    "predict_with_jacobians",
    "observe_with_jacobians",
    "WkiSettings",
    "WkiSnapshot",
    "WristKinematicsEKF",
    "WristEstimate",
    "initial_state",
    "imu_measurement",
    "wrist_constraint",
    "wrist_constraint_gradient",
    "controller_wrist_state",
    "IMU_SENSORS",
    "ImuReadings",
    "ImuSensorLayout",
    "WkiObserver",
]

# the state layout, defined once by the compiled filter (its offsets are compile-time
# constants there); the slices of the same entries
STATE_SIZE = wki_ekf.NX
INPUT_SIZE = wki_ekf.NU
OBSERVATION_SIZE = wki_ekf.NY

QUAT0 = slice(wki_ekf.Q0, wki_ekf.Q0 + 4)
CW = wki_ekf.CW
DD0 = slice(wki_ekf.DD0, wki_ekf.DD0 + 3)
DD1 = slice(wki_ekf.DD1, wki_ekf.DD1 + 3)
KAPPA = slice(wki_ekf.KAPPA, wki_ekf.KAPPA + 3)
KAPPA_INT = slice(wki_ekf.KAPPA_INT, wki_ekf.KAPPA_INT + 3)

STATE_NAMES: tuple[str, ...] = (
    "quat0_w", "quat0_x", "quat0_y", "quat0_z",
    "c_w",
    "dd0_x", "dd0_y", "dd0_z",
    "dd1_x", "dd1_y", "dd1_z",
    "kappa_FE", "kappa_SP", "kappa_RUD",
    "kappa_int_FE", "kappa_int_SP", "kappa_int_RUD",
)  # fmt: skip

#: where the wrist-model coefficient of the controller's constraint row comes from:
#: "estimate" = the EKF state x[4]; "original" = the EKF step size pp(5) = Δt, which is
#: what the original passes (docs/tawe.md T14.4)
CW_SOURCES = ("estimate", "original")


# ---------------------------------------------------------------------------------------
# settings
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class WkiSettings:
    """Step size and covariances of the WKI filter (defaults: docs/tawe.md T11).

    Attributes:
        dt: filter step [s] (= control period, 1/250 s).
        integral_weights: ``pp(1:3)``, weights of the κ_int pseudo-measurement rows
            (0 switches that row off).
        initial_covariance: ``P₀ = p0 I₁₇``.
        input_noise: ``Q = q I₇``, covariance of the input (measurement) noise entering the
            prediction through ``F_v``.
        observation_input_noise: ``R = r I₇``, the same input noise entering the
            observation through ``H_w``.
        process_base: ``Q_b`` diagonal for the displacements, angles and integrals.
        process_base_parameters: ``Q_b`` diagonal for quat0 and c_w (entries 1–5).
        observation_base: ``R_b`` diagonal for rows 1–5.
        observation_base_integral: ``R_b`` diagonal for the κ_int rows 6–8.
    """

    dt: float = 1.0 / 250.0
    integral_weights: tuple[float, float, float] = (1.0, 1.0, 1.0)
    initial_covariance: float = 1e-6
    input_noise: float = 1e-6
    observation_input_noise: float = 1e-6
    process_base: float = 1e-10
    process_base_parameters: float = 1e-8
    observation_base: float = 1e-6
    observation_base_integral: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ConfigError(f"WKI settings: dt must be a positive number of seconds, got {self.dt}")
        if len(self.integral_weights) != 3 or not all(math.isfinite(w) for w in self.integral_weights):
            raise ConfigError(
                f"WKI settings: integral_weights must be 3 finite numbers, got {self.integral_weights}"
            )
        for name in (
            "initial_covariance", "input_noise", "observation_input_noise", "process_base",
            "process_base_parameters", "observation_base", "observation_base_integral",
        ):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"WKI settings: {name} must be a positive variance, got {value}")

    # the matrices of docs/tawe.md T11
    def P0(self) -> np.ndarray:
        return self.initial_covariance * np.eye(STATE_SIZE)

    def Q(self) -> np.ndarray:
        return self.input_noise * np.eye(INPUT_SIZE)

    def R(self) -> np.ndarray:
        return self.observation_input_noise * np.eye(INPUT_SIZE)

    def Q_b(self) -> np.ndarray:
        diag = np.full(STATE_SIZE, self.process_base)
        diag[:5] = self.process_base_parameters
        return np.diag(diag)

    def R_b(self) -> np.ndarray:
        diag = np.full(OBSERVATION_SIZE, self.observation_base)
        diag[5:] = self.observation_base_integral
        return np.diag(diag)


def initial_state() -> np.ndarray:
    """The spec's x₀: identity alignment, c_w = 0, zero displacements, angles, integrals."""
    x0 = np.zeros(STATE_SIZE)
    x0[0] = 1.0
    return x0


# ---------------------------------------------------------------------------------------
# model functions
# ---------------------------------------------------------------------------------------
def predict_with_jacobians(
    x: np.ndarray, u: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x⁻, F, F_v)``: prior state (17) and its Jacobians with respect to the state
    (17 × 17) and the input (17 × 7) (module docstring; compiled:
    :func:`iorac_mj.kernels.wki_ekf.predict`).

    ``κ⁻ = YPR(q_rel)``, ``q_rel = conj(n(quat0)) ⊗ n(Q_meas)``: ``∂κ⁻/∂quat0 =
    J_YPR R(n_m) C N_0`` and ``∂κ⁻/∂Q_meas = J_YPR L(C n_0) N_m`` (L, R: quaternion
    product matrices, C: conjugation, N: normalisation Jacobians); κ_int⁻ adds Δt times
    the same rows; everything else passes through.
    """
    x_prior = np.empty(STATE_SIZE)
    F = np.empty((STATE_SIZE, STATE_SIZE))
    F_v = np.empty((STATE_SIZE, INPUT_SIZE))
    wki_ekf.predict(np.asarray(x, dtype=float), np.asarray(u, dtype=float), float(dt), x_prior, F, F_v)
    return x_prior, F, F_v


def observe_with_jacobians(
    x: np.ndarray, u: np.ndarray, integral_weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(y, H, H_w)``: the observation (8, true value 0) and its Jacobians with respect to
    the state (8 × 17) and the input (8 × 7) (compiled: :func:`iorac_mj.kernels.wki_ekf.observe`).

    With ``q_κ = quat(κ)`` and ``q_t = n(quat0) ⊗ q_κ``: row 1 from the half-angle form of
    :func:`wrist_constraint`; rows 2–4 ``∂(R(q_t) dd1)/∂q_t`` times ``R(q_κ) N_0`` (quat0)
    or ``L(n_0) ∂q_κ/∂κ`` (κ), ``I`` (dd0), ``R(q_t)`` (dd1); row 5 ``2 quat0ᵀ``; rows 6–8
    the weights on κ_int. Only ``d_meas`` enters, with ``−I`` (constant ``H_w``).
    """
    y = np.empty(OBSERVATION_SIZE)
    H = np.empty((OBSERVATION_SIZE, STATE_SIZE))
    H_w = np.empty((OBSERVATION_SIZE, INPUT_SIZE))
    wki_ekf.observe(
        np.asarray(x, dtype=float),
        np.asarray(u, dtype=float),
        np.asarray(integral_weights, dtype=float),
        y,
        H,
        H_w,
    )
    return y, H, H_w


def wrist_constraint(kappa: np.ndarray, c_w) -> np.ndarray:
    """WKI wrist model ``r_w = −Q_y(quat(κ)) + c_w sin(κ1/2) sin(κ3/2)`` (0 on the model).

    ``kappa = [..., (FE, SP, RUD)]`` [rad]. The y-component of the YPR quaternion is
    ``cos(κ1/2) sin(κ2/2) cos(κ3/2) + sin(κ1/2) cos(κ2/2) sin(κ3/2)``.
    """
    kappa = np.asarray(kappa)
    return -ypr_to_quat(kappa)[..., 2] + c_w * np.sin(0.5 * kappa[..., 0]) * np.sin(0.5 * kappa[..., 2])


def wrist_constraint_gradient(q_wrist: np.ndarray, c_w: float) -> np.ndarray:
    """``∂r_w/∂[q_RUD, q_FE, q_SP]`` at ``q_wrist = [q_RUD, q_FE, q_SP]`` [rad] (controller
    coordinate order, docs/tawe.md T2.1), for the controller's constraint row 7 (docs/tawe.md T11).

    Computed analytically from :func:`wrist_constraint` (half-angle products; compiled:
    :func:`iorac_mj.kernels.wki_ekf.constraint_gradient`).
    """
    q_rud, q_fe, q_sp = (float(v) for v in q_wrist)
    out = np.empty(3)
    wki_ekf.constraint_gradient(q_rud, q_fe, q_sp, float(c_w), out)
    return out


# ---------------------------------------------------------------------------------------
# the filter
# ---------------------------------------------------------------------------------------
@dataclass
class WkiSnapshot:
    """Filter state that seeds a later run (docs/tawe.md T12.2: the 120-s runs start from the
    EKF state at the end of the identification phase)."""

    x: np.ndarray
    P: np.ndarray
    u: np.ndarray
    steps: int


class WristKinematicsEKF:
    """The WKI filter of docs/tawe.md T11 (the algebra of filterpy's ExtendedKalmanFilter,
    compiled with the model: :func:`iorac_mj.kernels.wki_ekf.ekf_step`).

    Call :meth:`step` once per control tick with the IMU measurement
    (:func:`imu_measurement`). ``x``/``P`` are the posterior after the last step,
    ``x_prior``/``P_prior`` the prior of that step.

    Args:
        settings: step size and covariances (default: the spec's).
        x0: initial state (default :func:`initial_state`).
    """

    def __init__(self, settings: WkiSettings | None = None, x0: np.ndarray | None = None):
        self.settings = settings if settings is not None else WkiSettings()
        s = self.settings
        self._weights = np.asarray(s.integral_weights, dtype=float)
        #: diagonals of Q_b (17) and R_b (8)
        self.process_base = np.ascontiguousarray(np.diag(s.Q_b()))
        self.observation_base = np.ascontiguousarray(np.diag(s.R_b()))
        self.reset(x0)

    # -- state handling -------------------------------------------------------------
    def reset(self, x0: np.ndarray | None = None, P0: np.ndarray | None = None) -> None:
        """Back to the initial state (spec: x₀, u₀ = [1,0,0,0,0,0,0], P₀)."""
        x = initial_state() if x0 is None else np.array(x0, dtype=float).reshape(-1)
        if x.shape != (STATE_SIZE,) or not np.all(np.isfinite(x)):
            raise ConfigError(f"WKI: initial state must be {STATE_SIZE} finite numbers, got shape {x.shape}")
        if np.dot(x[QUAT0], x[QUAT0]) <= 0:
            raise ConfigError("WKI: the initial alignment quaternion x0[0:4] must be non-zero")
        P = self.settings.P0() if P0 is None else np.array(P0, dtype=float)
        if P.shape != (STATE_SIZE, STATE_SIZE):
            raise ConfigError(f"WKI: initial covariance must be {STATE_SIZE}x{STATE_SIZE}, got {P.shape}")
        self.x = x
        self.P = np.ascontiguousarray(P)
        self.u = np.array([1.0, 0, 0, 0, 0, 0, 0])
        self.steps = 0
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()

    @property
    def x_post(self) -> np.ndarray:
        """The posterior state (a copy of ``x``)."""
        return self.x.copy()

    @property
    def P_post(self) -> np.ndarray:
        """The posterior covariance (a copy of ``P``)."""
        return self.P.copy()

    def snapshot(self) -> WkiSnapshot:
        """A copy of the filter state."""
        return WkiSnapshot(self.x.copy(), self.P.copy(), self.u.copy(), self.steps)

    def restore(self, snap: WkiSnapshot) -> None:
        """Continue from a :meth:`snapshot`."""
        self.x, self.P, self.u, self.steps = snap.x.copy(), snap.P.copy(), snap.u.copy(), snap.steps

    # -- model derivatives ----------------------------------------------------------
    def prediction_jacobians(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x⁻, F, F_v)`` at state ``x`` and input ``u`` (:func:`predict_with_jacobians`)."""
        return predict_with_jacobians(x, u, self.settings.dt)

    def observation_jacobians(
        self, x: np.ndarray, u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(y, H, H_w)`` at state ``x`` and input ``u`` (:func:`observe_with_jacobians`)."""
        return observe_with_jacobians(x, u, self._weights)

    # -- one filter step ----------------------------------------------------------------
    def step(self, q_meas: np.ndarray, d_meas: np.ndarray) -> np.ndarray:
        """Advance one step with the IMU measurement.

        Args:
            q_meas: ``[4]`` orientation of IMU2 relative to IMU1 (w first, unit).
            d_meas: ``[3]`` IMU2 position relative to IMU1, in IMU1 axes [m].

        Returns:
            the posterior state (``self.x``, updated in place by the next step: copy it to
            keep it).

        Raises:
            SimulationError: a non-finite input, or a singular innovation covariance.
        """
        u = np.empty(INPUT_SIZE)
        u[:4] = q_meas
        u[4:] = d_meas
        return self.step_input(u)

    def step_input(self, u: np.ndarray) -> np.ndarray:
        """:meth:`step` with the input ``u = [Q_meas, d_meas]`` (7) in one array."""
        if not math.isfinite(float(u.sum())):  # any NaN/inf makes the sum non-finite
            raise SimulationError(
                self.steps * self.settings.dt, "WKI input [Q_meas, d_meas]", f"is not finite: {u}"
            )
        self.u = u
        s = self.settings
        status = wki_ekf.ekf_step(
            self.x,
            self.P,
            u,
            s.dt,
            self._weights,
            s.input_noise,
            s.observation_input_noise,
            self.process_base,
            self.observation_base,
            self.x_prior,
            self.P_prior,
        )
        if status != wki_ekf.OK:
            raise SimulationError(
                self.steps * s.dt, "WKI innovation covariance", "is singular (the filter has diverged)"
            )
        self.steps += 1
        return self.x


# ---------------------------------------------------------------------------------------
# measurements and the controller-side map
# ---------------------------------------------------------------------------------------
def imu_measurement(
    imu1_pos: np.ndarray,
    imu1_quat: np.ndarray,
    imu2_pos: np.ndarray,
    imu2_quat: np.ndarray,
    position_noise: np.ndarray | None = None,
    angle_noise: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The EKF input from two IMU poses (docs/tawe.md T11).

    ``d_meas = R_1ᵀ (p_2 − p_1) + n_d`` and ``Q_meas = quat( YPR(conj(Q_1) ⊗ Q_2) + n_θ )``.

    Args:
        imu1_pos, imu1_quat: world pose of IMU1 (m; w-first unit quaternion).
        imu2_pos, imu2_quat: world pose of IMU2.
        position_noise: ``n_d`` [m] (3), in IMU1 axes; None = none.
        angle_noise: ``n_θ`` [rad] (3), added to the YPR triple; None = none.

    Returns:
        ``(Q_meas [4], d_meas [3])``.
    """
    u = np.empty(INPUT_SIZE)
    wki_ekf.imu_input(
        np.asarray(imu1_pos, dtype=float),
        np.asarray(imu1_quat, dtype=float),
        np.asarray(imu2_pos, dtype=float),
        np.asarray(imu2_quat, dtype=float),
        _ZERO3 if position_noise is None else np.asarray(position_noise, dtype=float),
        _ZERO3 if angle_noise is None else np.asarray(angle_noise, dtype=float),
        angle_noise is not None,
        u,
    )
    return u[:4], u[4:]


_ZERO3 = np.zeros(3)


@dataclass
class WristEstimate:
    """What the controller takes from the EKF on one tick (docs/tawe.md T10, docs/tawe.md T11).

    Applying the kinematic part to a TAWE parameter set or model is the robot's job:
    :func:`iorac_mj.robots.tawe.with_wrist_kinematics`,
    :func:`iorac_mj.robots.tawe.apply_wrist_kinematics` (this class has the fields their
    ``WristKinematics`` protocol names).

    Attributes:
        q_wrist: ``[q_RUD, q_FE, q_SP] = [κ3, κ1, κ2]`` [rad].
        qd_wrist: ``[q̇_RUD, q̇_FE, q̇_SP]`` [rad/s] from the IMU2 gyro through the z-y-x
            Euler-rate map at the estimated angles.
        l11: wrist-centre translation from IMU1, in IMU1 axes [m] (= dd0; param idx 7–9).
        l12: IMU2 translation from the wrist centre, in the rotated wrist frame [m]
            (= dd1; idx 10–12).
        wrist_base_ypr: YPR triple of quat0 [rad] (idx 27–29).
        wrist_base_quat: quat0 (w first, unit).
        c_w: coefficient for the controller's wrist constraint row (see ``cw_source``).
        c_w_estimate: the EKF's estimate x[4], whatever ``cw_source`` says.
    """

    q_wrist: np.ndarray
    qd_wrist: np.ndarray
    l11: np.ndarray
    l12: np.ndarray
    wrist_base_ypr: np.ndarray
    wrist_base_quat: np.ndarray
    c_w: float
    c_w_estimate: float
    constraint_gradient: np.ndarray = field(default_factory=lambda: np.zeros(3))


def controller_wrist_state(
    x: np.ndarray,
    gyro_imu2: np.ndarray,
    cw_source: str = "estimate",
    dt: float = 1.0 / 250.0,
) -> WristEstimate:
    """Controller state and kinematic parameters from the EKF posterior ``x``.

    Args:
        x: EKF state (17).
        gyro_imu2: IMU2 angular velocity in its own frame, ``ω_b = R_5ᵀ ω_5`` [rad/s]
            (MuJoCo's ``gyro`` sensor on the IMU2 site). The forearm is fixed, so this is
            the wrist's body rate.
        cw_source: "estimate" (default) uses the EKF's c_w; "original" uses ``dt``, as the
            original passes the EKF step size instead (docs/tawe.md T14.4).
        dt: EKF step size [s] (the value "original" uses).

    Returns:
        a :class:`WristEstimate` (with the constraint row gradient for that c_w).
    """
    if cw_source not in CW_SOURCES:
        raise ConfigError(f"WKI: cw_source must be one of {CW_SOURCES}, got {cw_source!r}")
    x = np.asarray(x, dtype=float)
    c_w = float(x[CW]) if cw_source == "estimate" else float(dt)
    out = np.empty(16)
    wki_ekf.controller_state(x, np.asarray(gyro_imu2, dtype=float), c_w, out)
    return WristEstimate(
        q_wrist=out[0:3],
        qd_wrist=out[3:6],
        l11=x[DD0].copy(),
        l12=x[DD1].copy(),
        wrist_base_ypr=out[6:9],
        wrist_base_quat=out[9:13],
        c_w=c_w,
        c_w_estimate=float(x[CW]),
        constraint_gradient=out[13:16],
    )


# ---------------------------------------------------------------------------------------
# the observer a WKI controller runs each tick
# ---------------------------------------------------------------------------------------
#: reading -> sensor name in the model (default: the reading's own name, as the TAWE
#: model assets/mjcf/tawe.xml names its IMU sensors)
IMU_SENSORS = {
    "imu1_quat": "imu1_quat",
    "imu1_pos": "imu1_pos",
    "imu2_quat": "imu2_quat",
    "imu2_pos": "imu2_pos",
    "imu2_gyro": "imu2_gyro",
}


@dataclass
class ImuReadings:
    """IMU poses [m, w-first quaternion] in the world and the IMU2 gyro [rad/s, own frame]."""

    imu1_pos: np.ndarray
    imu1_quat: np.ndarray
    imu2_pos: np.ndarray
    imu2_quat: np.ndarray
    imu2_gyro: np.ndarray


class ImuSensorLayout:
    """Where the IMU readings sit in ``MjData.sensordata`` of a model.

    Args:
        model: a model with ``framequat``/``framepos`` sensors on both IMU sites and a
            ``gyro`` on IMU2 (names in :data:`IMU_SENSORS`).
        names: other sensor names, same keys.
    """

    def __init__(self, model: mujoco.MjModel, names: dict[str, str] | None = None):
        names = dict(IMU_SENSORS if names is None else names)
        expected = {"imu1_quat": 4, "imu1_pos": 3, "imu2_quat": 4, "imu2_pos": 3, "imu2_gyro": 3}
        self._slices: dict[str, slice] = {}
        for key, dim in expected.items():
            if key not in names:
                raise ConfigError(f"IMU sensor layout: no sensor name given for {key!r}")
            try:
                sensor = model.sensor(names[key])
            except KeyError:
                raise ConfigError(
                    f"IMU sensor layout: the model has no sensor {names[key]!r} ({key})"
                ) from None
            if int(sensor.dim[0]) != dim:
                raise ConfigError(
                    f"IMU sensor layout: sensor {names[key]!r} has dimension {int(sensor.dim[0])}, expected {dim}"
                )
            adr = int(sensor.adr[0])
            self._slices[key] = slice(adr, adr + dim)

    @property
    def slices(self) -> dict[str, slice]:
        """reading -> its slice of ``sensordata``."""
        return dict(self._slices)

    def read(self, sensordata: np.ndarray) -> ImuReadings:
        """The readings from a ``sensordata`` vector (e.g. ``Measurement.sensors``)."""
        return ImuReadings(**{key: np.array(sensordata[sl]) for key, sl in self._slices.items()})


class WkiObserver:
    """EKF + IMU noise + controller-state map, stepped once per control tick.

    Args:
        model: the *plant's* model, only to locate the IMU sensors in ``sensordata``.
        noise: IMU noise (``None``: none). Evaluated at the measurement time.
        settings: EKF settings (default: the spec's).
        cw_source: see :func:`controller_wrist_state`.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        noise=None,
        settings: WkiSettings | None = None,
        cw_source: str = "estimate",
    ):
        if cw_source not in CW_SOURCES:
            raise ConfigError(f"WKI: cw_source must be one of {CW_SOURCES}, got {cw_source!r}")
        self.layout = ImuSensorLayout(model)
        slices = self.layout.slices
        names = ("imu1_pos", "imu1_quat", "imu2_pos", "imu2_quat", "imu2_gyro")
        self._sensor_adr = np.array([slices[n].start for n in names], dtype=np.int64)
        self.noise = noise
        self.ekf = WristKinematicsEKF(settings)
        s = self.ekf.settings
        self._settings = np.array([s.dt, s.input_noise, s.observation_input_noise, *s.integral_weights])
        self.cw_source = cw_source
        # the controller's wrist-model coefficient: the estimate (NaN) or the step size
        self._c_w = math.nan if cw_source == "estimate" else float(s.dt)
        self.last_input: tuple[np.ndarray, np.ndarray] | None = None

    def reset(self, snapshot: WkiSnapshot | None = None) -> None:
        """Back to the initial state, or continue from a snapshot."""
        if snapshot is None:
            self.ekf.reset()
        else:
            self.ekf.restore(snapshot)

    def update(self, t: float, sensordata: np.ndarray) -> WristEstimate:
        """One EKF step on the (noisy) IMU input at time ``t`` [s]; the controller state
        (one compiled call: :func:`iorac_mj.kernels.wki_ekf.observer_step`, the same
        operations as :func:`imu_measurement`, :meth:`WristKinematicsEKF.step` and
        :func:`controller_wrist_state`)."""
        ekf = self.ekf
        if self.noise is None:
            n_d = n_theta = _ZERO3
        else:
            n_d, n_theta = self.noise.at(t)
        u = np.empty(INPUT_SIZE)
        out = np.empty(16)
        status = wki_ekf.observer_step(
            np.ascontiguousarray(sensordata, dtype=float),
            self._sensor_adr,
            n_d,
            n_theta,
            self.noise is not None,
            ekf.x,
            ekf.P,
            u,
            self._settings,
            ekf.process_base,
            ekf.observation_base,
            ekf.x_prior,
            ekf.P_prior,
            self._c_w,
            out,
        )
        if status == wki_ekf.NON_FINITE:
            raise SimulationError(
                ekf.steps * ekf.settings.dt, "WKI input [Q_meas, d_meas]", f"is not finite: {u}"
            )
        if status != wki_ekf.OK:
            raise SimulationError(
                ekf.steps * ekf.settings.dt,
                "WKI innovation covariance",
                "is singular (the filter has diverged)",
            )
        ekf.u = u
        ekf.steps += 1
        self.last_input = (u[:4], u[4:])
        x = ekf.x
        return WristEstimate(
            q_wrist=out[0:3],
            qd_wrist=out[3:6],
            l11=x[DD0].copy(),
            l12=x[DD1].copy(),
            wrist_base_ypr=out[6:9],
            wrist_base_quat=out[9:13],
            c_w=float(x[CW]) if math.isnan(self._c_w) else self._c_w,
            c_w_estimate=float(x[CW]),
            constraint_gradient=out[13:16],
        )

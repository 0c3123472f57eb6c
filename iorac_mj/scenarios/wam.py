"""The Barrett WAM 7-DOF joint-space control scenario (the study's configuration, path and
reference, gains, controllers, plant and one case's run and metrics): decentralized PID, PD/PID + inverse-dynamics
feedforward and computed torque (with and without the joint-1 EKF), noise-free and with
the study's joint-1 measurement noise, on a perturbed ("test") model.

Pipeline: an end-effector path (a circle in a vertical plane in front of the robot, fixed
tool orientation, started and ended at rest) -> IK (Levenberg-Marquardt) at knots ->
cubic spline joint trajectory (q, qd, qdd consistent by construction) -> the runner
(iorac_mj.sim.simulate) with each controller -> JAE per joint and TAE.

Timing: plant step 0.5 ms (2 kHz); controllers tick every 5 plant steps (400 Hz); the EKF
runs on every plant step (5x the controller, as in the study).

Joint-1 EKF: measurement covariance R = noise_std^2 (``--ekf-r matched``, the default) or the
study's 5.3e-5 rad^2 (``--ekf-r study``, ten times below the study's own noise variance);
process covariance diag(0, Q22) with Q22 = 1e-4 (rad/s)^2 per step, the study's (``--ekf-q22``).
Gains: the project's pole placement (``--gains project``, the default) or libbarrett's
default WAM joint-position gains for the PID and feedforward controllers
(``--gains libbarrett``, docs/wam.md W9); computed torque keeps ``--ct-gains`` either way.

Usage: python -m experiments.wam_joint_control [--duration 10] [--controllers ...]
       [--noise-std 0.0226] [--gains project|libbarrett] [--ekf-r matched|study]
       [--ekf-q22 1e-4] [--ct-gains project|study] [--out DIR] [--no-mcap] [--video]
       [--no-progress]
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from iorac_mj import kinematics as kin_mod
from iorac_mj.control.common import PIDGains
from iorac_mj.control.computed_torque import STUDY_KD, STUDY_KP, ComputedTorque
from iorac_mj.control.feedforward import FeedforwardPID
from iorac_mj.control.pid import DecentralizedPID
from iorac_mj.control.tuning import (
    joint_linear_models,
    loop_metrics,
    pole_placement_pid,
)
from iorac_mj.errors import ConfigError
from iorac_mj.estimation.joint_ekf import STUDY_R, Joint1EKF, JointEKFController
from iorac_mj.interfaces import share_arrays
from iorac_mj.robots import wam
from iorac_mj.scenarios.core import NOT_RECORDED, CaseResult, recorded_fields
from iorac_mj.sim import ArrayRecorder, Recorder, Reference, simulate

NAME = "wam_joint_control"
#: the experiment's one-line description (``--help``)
DESCRIPTION = (
    "Barrett WAM 7-DOF joint-space control: decentralized PID, PD/PID + inverse-dynamics "
    "feedforward and computed torque (with and without the joint-1 EKF), clean and noisy."
)
CONTROLLERS = ("decentralized", "feedforward", "computed_torque", "computed_torque_no_ekf")
SETTINGS = ("clean", "noisy")
GAIN_SETS = ("project", "libbarrett")
EKF_R_CHOICES = ("matched", "study")
#: libbarrett's default joint-position PID of the 7-DOF WAM with wrist (BarrettTechnology/
#: libbarrett, config/wam7w.conf, block ``joint_position_control``; docs/wam.md W9):
#: u = kp e + ki sum(e Ts) + kd (e - e_prev) / Ts at 500 Hz, gravity compensation added apart
LIBBARRETT_KP = np.array([900.0, 2500.0, 600.0, 500.0, 50.0, 50.0, 8.0])  # [N m/rad]
LIBBARRETT_KI = np.array([2.5, 5.0, 2.0, 0.5, 0.5, 0.5, 0.1])  # [N m/(rad s)]
LIBBARRETT_KD = np.array([10.0, 20.0, 5.0, 2.0, 0.5, 0.5, 0.05])  # [N m s/rad]
#: [rad/s] the derivative filter N used with them: libbarrett's PID differences the raw error
#: (no filter); the PID here needs a finite N, and 1e5 rad/s (about 500x the fastest loop's
#: crossover; 1 / (1 + N Ts) = 0.004 at 400 Hz) makes its derivative that raw difference
LIBBARRETT_DERIVATIVE_FILTER = 1e5
#: the study's TAE [rad] (computed torque in noise was not reported: it failed); not comparable
#: with this project's numbers, see STUDY_TAE_NOTE
STUDY_TAE = {
    "decentralized/clean": 0.0853,
    "decentralized/noisy": 0.0937,
    "feedforward/clean": 0.0028,
    "feedforward/noisy": 0.0136,
    "computed_torque/clean": 0.0492,
    "computed_torque/noisy": None,
}
STUDY_TAE_NOTE = (
    "The study's TAE is not comparable with this project's: another path (the study's is not "
    "public), another model (the project's libbarrett-based nominal set and its own +-15 % test "
    "perturbation; the study's parameter sets are not public) and other gains (the project's "
    "computed-torque Kp, Kd are 120-240x and 15-33x the study's and add an integral; the PID "
    "gains are the project's own pole placement, with integral gains 60-5200x libbarrett's)."
)


@dataclass
class WamConfig:
    """Every option that changes the numbers (written into metrics.json), and which cases
    run: ``controllers`` × ``settings`` (and whether ``figures`` are drawn; these three
    change no case's numbers and are not recorded)."""

    duration: float = 10.0  # [s] one lap of the path
    timestep: float = 0.0005  # plant step [s]
    control_every: int = 5  # controller period = 5 plant steps (400 Hz); EKF every step
    # path: circle of `path_radius` in the world x-z plane whose top point is the tool pose at
    # `path_start_q` (tool pointing down, 0.6 m in front of the base along world +y)
    path_start_q: tuple[float, ...] = (0.0, 0.6, 0.0, 1.7, 0.0, 0.8, 0.0)
    path_radius: float = 0.15  # [m]
    knot_spacing: float = 0.05  # [s] between IK samples
    ik_method: str = "lm"
    # tuning (nominal model)
    tuning_samples: int = 500
    tuning_seed: int = 0
    # triple closed-loop pole per joint [rad/s]; joint 1 is slower because its encoder is the
    # noisy one (its loop bandwidth sets how much of the noise reaches the torque)
    pid_omega: tuple[float, ...] = (6.0, 25.0, 25.0, 25.0, 25.0, 25.0, 25.0)
    pid_n_ratio: float = 10.0  # N = n_ratio * omega
    ff_omega: tuple[float, ...] = (6.0, 25.0, 25.0, 25.0, 25.0, 25.0, 25.0)
    # "project": the pole placement above for PID and feedforward; "libbarrett": libbarrett's
    # default WAM joint-position gains for both (computed torque: ct_gains either way)
    gains: str = "project"
    ct_gains: str = "project"  # "project" (below) or "study" (Kp, Kd of the study)
    ct_omega: tuple[float, ...] = (20.0,) * 7  # project CT: critically damped pair + integral
    # plant / noise
    test_seed: int = wam.TEST_SEED
    test_fraction: float = wam.TEST_FRACTION
    noise_std: float = 0.0226  # [rad] joint-1 measurement noise (noisy setting)
    velocity_cutoff: float = 15.0  # [rad/s] bandwidth of the joint-1 differentiator (noisy setting)
    ekf_process_cov: tuple[float, float] = (0.0, 1e-4)  # the study's Q (per plant step)
    # [rad^2] the EKF's R, derived from ekf_r and noise_std below (recomputed by dataclasses.replace)
    ekf_measurement_var: float = field(init=False, default=float("nan"))
    # R: "matched" = noise_std^2 (the filter designed for the noise it sees, in both settings),
    # "study" = the study's 5.3e-5 rad^2
    ekf_r: str = "matched"
    seed: int = 0  # noise Generator seed
    controllers: tuple[str, ...] = field(default=CONTROLLERS, metadata=NOT_RECORDED)
    settings: tuple[str, ...] = field(default=SETTINGS, metadata=NOT_RECORDED)
    figures: bool = field(default=True, metadata=NOT_RECORDED)

    def __post_init__(self) -> None:
        self.ekf_measurement_var = ekf_measurement_variance(self.ekf_r, self.noise_std)

    def validate(self) -> None:
        if self.control_every < 1:
            raise ConfigError(f"control_every must be >= 1, got {self.control_every}")
        if not (np.isfinite(self.noise_std) and self.noise_std > 0):
            raise ConfigError(f"--noise-std must be a positive number of radians, got {self.noise_std!r}")
        if self.noise_std > 0.5:
            raise ConfigError(
                f"--noise-std = {self.noise_std:g} rad is not a plausible encoder noise (> 0.5 rad)"
            )
        if self.ct_gains not in ("project", "study"):
            raise ConfigError(f"ct_gains must be 'project' or 'study', got {self.ct_gains!r}")
        if self.gains not in GAIN_SETS:
            raise ConfigError(f"--gains must be one of {', '.join(GAIN_SETS)}, got {self.gains!r}")
        if self.ekf_r not in EKF_R_CHOICES:
            raise ConfigError(f"--ekf-r must be one of {', '.join(EKF_R_CHOICES)}, got {self.ekf_r!r}")
        q11, q22 = self.ekf_process_cov
        if not (np.isfinite(q11) and q11 >= 0):
            raise ConfigError(f"EKF process covariance Q11 must be >= 0 rad^2, got {q11!r}")
        if not (np.isfinite(q22) and 0 < q22 <= 1.0):
            raise ConfigError(f"--ekf-q22 must be a number in (0, 1] [(rad/s)^2 per plant step], got {q22!r}")
        if not (np.isfinite(self.path_radius) and self.path_radius > 0):
            raise ConfigError(f"path_radius must be > 0 m, got {self.path_radius!r}")


def ekf_measurement_variance(ekf_r: str, noise_std: float) -> float:
    """The joint-1 EKF's measurement covariance R [rad^2]: ``noise_std**2`` for ``"matched"``,
    the study's :data:`~iorac_mj.estimation.joint_ekf.STUDY_R` (5.3e-5) for ``"study"``, NaN
    for anything else (rejected by :meth:`WamConfig.validate`)."""
    if ekf_r == "matched":
        return float(noise_std) ** 2
    if ekf_r == "study":
        return STUDY_R
    return float("nan")


def libbarrett_gains() -> PIDGains:
    """libbarrett's default WAM 7-DOF joint-position gains (:data:`LIBBARRETT_KP`, ``_KI``,
    ``_KD``) with the derivative filter N = :data:`LIBBARRETT_DERIVATIVE_FILTER` [rad/s]."""
    return PIDGains(
        kp=LIBBARRETT_KP.copy(),
        ki=LIBBARRETT_KI.copy(),
        kd=LIBBARRETT_KD.copy(),
        n_filter=np.full(7, LIBBARRETT_DERIVATIVE_FILTER),
    )


# ---------------------------------------------------------------------------------------
# Path, IK and reference
# ---------------------------------------------------------------------------------------
def circle_path(
    start_pose: np.ndarray, radius: float, t_knots: np.ndarray, duration: float
) -> list[np.ndarray]:
    """Tool poses on one lap of a circle of ``radius`` [m] in the world x-z plane whose top
    point is ``start_pose`` (the lap starts and ends there, clockwise seen from world -y),
    tool orientation fixed; the phase follows the quintic time scaling
    ``10 s^3 - 15 s^4 + 6 s^5`` so the path starts and ends at rest."""
    tau = np.clip(t_knots / duration, 0.0, 1.0)
    phase = 2 * np.pi * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    poses = []
    for p in phase:
        g = start_pose.copy()
        g[:3, 3] = start_pose[:3, 3] + radius * np.array([np.sin(p), 0.0, np.cos(p) - 1.0])
        poses.append(g)
    return poses


@dataclass
class StudyReference:
    reference: Reference
    trajectory: kin_mod.JointTrajectory
    t_knots: np.ndarray
    target_poses: list
    q_knots: np.ndarray


def build_reference(cfg: WamConfig) -> StudyReference:
    """End-effector path -> IK -> spline joint reference at the plant rate, limits checked."""
    model = wam.load(wam.NOMINAL, timestep=cfg.timestep)
    kin = kin_mod.SiteKinematics(model, wam.TOOL_SITE)
    q_start = np.asarray(cfg.path_start_q, float)
    start_pose = kin.pose(q_start)
    n_knots = max(int(round(cfg.duration / cfg.knot_spacing)), 4) + 1
    t_knots = np.linspace(0.0, cfg.duration, n_knots)
    poses = circle_path(start_pose, cfg.path_radius, t_knots, cfg.duration)
    n = int(round(cfg.duration / cfg.timestep)) + 1
    t = np.arange(n) * cfg.timestep
    traj, q_knots = kin_mod.path_to_joint_trajectory(kin, t_knots, poses, q_start, t, method=cfg.ik_method)
    traj.check_limits(wam.JOINT_LOWER, wam.JOINT_UPPER, wam.JOINT_NAMES)
    return StudyReference(Reference(t, traj.q, traj.qd, traj.qdd), traj, t_knots, poses, q_knots)


# ---------------------------------------------------------------------------------------
# Controllers
# ---------------------------------------------------------------------------------------
@dataclass
class Tuning:
    pid: PIDGains
    feedforward: PIDGains
    ct_kp: np.ndarray
    ct_kd: np.ndarray
    ct_ki: np.ndarray
    m11: float
    metrics_pid: list
    metrics_ff: list


def tune(cfg: WamConfig) -> Tuning:
    """Gains from the nominal model (see iorac_mj.control.tuning for the method), or
    libbarrett's fixed ones (``gains="libbarrett"``; the loop metrics are then computed for
    them on the same linear joint models)."""
    model = wam.load(wam.NOMINAL, timestep=cfg.timestep)
    lin = joint_linear_models(model, np.random.default_rng(cfg.tuning_seed), cfg.tuning_samples)
    if cfg.gains == "libbarrett":
        pid, ff = libbarrett_gains(), libbarrett_gains()
    else:
        pid = pole_placement_pid(lin, np.asarray(cfg.pid_omega), cfg.pid_n_ratio)
        ff = pole_placement_pid(lin, np.asarray(cfg.ff_omega), cfg.pid_n_ratio)
    delay = 0.5 * cfg.control_every * cfg.timestep  # zero-order hold
    if cfg.ct_gains == "study":
        kp, kd, ki = STUDY_KP.copy(), STUDY_KD.copy(), np.zeros(7)
    else:  # (s + w)^3 on the decoupled double integrator: e''' + kd e'' + kp e' + ki e = 0
        w = np.asarray(cfg.ct_omega, float)
        kp, kd, ki = 3 * w**2, 3 * w, w**3
    return Tuning(
        pid,
        ff,
        kp,
        kd,
        ki,
        float(lin.inertia[0]),
        loop_metrics(lin, pid, wam.JOINT_NAMES, delay),
        loop_metrics(lin, ff, wam.JOINT_NAMES, delay),
    )


def make_controller(name: str, cfg: WamConfig, tuning: Tuning):
    period = cfg.timestep * cfg.control_every
    model = wam.load_controller_model(timestep=cfg.timestep)  # the controller's own model
    limits = wam.TORQUE_LIMITS
    if name == "decentralized":
        return DecentralizedPID(tuning.pid, period, limits)
    if name == "feedforward":
        return FeedforwardPID(model, tuning.feedforward, period, limits)
    ct = ComputedTorque(model, tuning.ct_kp, tuning.ct_kd, tuning.ct_ki, period=period, torque_limits=limits)
    if name == "computed_torque_no_ekf":
        return ct
    if name == "computed_torque":
        ekf = Joint1EKF(
            cfg.timestep,
            tuning.m11,
            process_cov=np.diag(cfg.ekf_process_cov),
            measurement_var=cfg.ekf_measurement_var,
        )
        return JointEKFController(ct, ekf, torque_limit=limits[0])
    raise ConfigError(f"unknown controller {name!r}; choose from {', '.join(CONTROLLERS)}")


# ---------------------------------------------------------------------------------------
# One case
# ---------------------------------------------------------------------------------------
class TrueStateRecorder:
    """Records the plant's noise-free joint state (the measurement may be noisy)."""

    def start(self, info) -> None:
        self.q = np.full((info.n_samples, info.plant.model.nq), np.nan)
        self.qd = np.full_like(self.q, np.nan)
        self.count = 0

    def record(self, sample) -> None:
        self.q[sample.index] = sample.plant.data.qpos
        self.qd[sample.index] = sample.plant.data.qvel
        self.count = sample.index + 1

    def finish(self, ok: bool, reason: str | None) -> None:
        self.q, self.qd = self.q[: self.count], self.qd[: self.count]


def joint_absolute_errors(q_ref: np.ndarray, q: np.ndarray) -> np.ndarray:
    """JAE_i = mean over samples of |q_ref_i - q_i| [rad]."""
    return np.mean(np.abs(q_ref - q), axis=0)


def run_case(
    cfg: WamConfig,
    controller_name: str,
    setting: str,
    ref: StudyReference,
    tuning: Tuning,
    *,
    recorders: Sequence[Recorder] = (),
    progress: bool = False,
) -> CaseResult:
    """Simulate one controller in one setting on the test model: case
    ``<controller>/<setting>``, metrics JAE, TAE, the torque saturation and the wall time."""
    if setting not in SETTINGS:
        raise ConfigError(f"unknown setting {setting!r}; choose clean or noisy")
    params = wam.make_test_set(cfg.test_seed, cfg.test_fraction)
    noisy = setting == "noisy"
    # one Generator per case, derived from the seed and the case, so cases are independent
    case_index = CONTROLLERS.index(controller_name) * 2 + SETTINGS.index(setting)
    rng = np.random.default_rng([cfg.seed, case_index])
    # the scene adds only static, massless, contact-free geoms (floor, pedestal) and a camera
    plant = wam.WamPlant(
        params,
        q0=ref.reference.r[0],
        noise_std=cfg.noise_std if noisy else 0.0,
        rng=rng if noisy else None,
        velocity_cutoff=cfg.velocity_cutoff,
        timestep=cfg.timestep,
        scene=True,
    )
    controller = make_controller(controller_name, cfg, tuning)
    arrays = ArrayRecorder(extras=("ekf_angle", "ekf_rate", "saturated_joints"))
    truth = TrueStateRecorder()
    observe = controller.observe if isinstance(controller, JointEKFController) else None
    t0 = time.perf_counter()
    simulate(
        plant,
        controller,
        ref.reference,
        control_every=cfg.control_every,
        recorders=share_arrays(arrays, [truth, *recorders]),
        name=f"{controller_name}/{setting}",
        observe=observe,
        progress=progress,
        options=recorded_fields(cfg),
    )
    wall = time.perf_counter() - t0
    out = arrays.result()
    out["q_measured"] = out.pop("q")
    out["qd_measured"] = out.pop("qd")
    out["q"] = truth.q
    out["qd"] = truth.qd
    jae = joint_absolute_errors(ref.reference.r, truth.q)
    inner = controller.inner if isinstance(controller, JointEKFController) else controller
    sat = inner.saturation.summary()
    metrics = {
        "JAE": jae.tolist(),
        "TAE": float(jae.sum()),
        "saturation": sat,
        "wall_time_s": wall,
        # [N m] per joint, of the applied (clamped) controller torque
        "peak_abs_torque": np.max(np.abs(out["u"]), axis=0).tolist(),
    }
    return CaseResult(f"{controller_name}/{setting}", out, metrics, wall)

"""Barrett WAM 7-DOF joint-space control study: decentralized PID, PD/PID + inverse-dynamics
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

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from iorac_mj import kinematics as kin_mod
from iorac_mj.cli import OutputDir, save_figure_atomic
from iorac_mj.control.common import PIDGains
from iorac_mj.control.computed_torque import STUDY_KD, STUDY_KP, ComputedTorque
from iorac_mj.control.feedforward import FeedforwardPID
from iorac_mj.control.pid import DecentralizedPID
from iorac_mj.control.tuning import (
    format_table,
    joint_linear_models,
    loop_metrics,
    pole_placement_pid,
    write_table_csv,
)
from iorac_mj.errors import ConfigError, UserError
from iorac_mj.estimation.joint_ekf import STUDY_R, Joint1EKF, JointEKFController
from iorac_mj.interfaces import share_arrays
from iorac_mj.robots import wam
from iorac_mj.sim import ArrayRecorder, Recorder, Reference, simulate
from iorac_mj.studies.base import (
    NOT_RECORDED,
    CaseResult,
    LogSetup,
    Study,
    Summary,
    check_run_length,
    fit_time_axis,
    legend_outside,
    recorded_fields,
    runner_bytes_per_sample,
)

NAME = "wam_joint_control"
DESCRIPTION = " ".join(__doc__.split("\n\n")[0].split())  # the first paragraph, whole sentences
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


# ---------------------------------------------------------------------------------------
# The study
# ---------------------------------------------------------------------------------------
@dataclass
class WamPrepared:
    """What every case shares: the joint reference and the gains, and when the run began."""

    reference: StudyReference
    tuning: Tuning
    started: float  # time.perf_counter() at the start [s]


def _csv_list(text: str) -> list[str]:
    return [c.strip() for c in text.split(",") if c.strip()]


class WamStudy(Study[WamConfig, WamPrepared]):
    """The WAM study (experiments/wam_joint_control.py): cases ``<controller>/<setting>``."""

    name = NAME
    description = DESCRIPTION
    default_duration = 10.0
    default_seed = 0

    def add_options(self, parser: argparse.ArgumentParser) -> None:
        p = parser
        p.add_argument(
            "--controllers",
            default=",".join(CONTROLLERS),
            help=f"comma-separated subset of {', '.join(CONTROLLERS)}",
        )
        p.add_argument(
            "--settings", default=",".join(SETTINGS), help="comma-separated subset of clean, noisy"
        )
        p.add_argument(
            "--noise-std",
            type=float,
            default=0.0226,
            help="joint-1 measurement noise std [rad] (default 0.0226)",
        )
        p.add_argument(
            "--ct-gains",
            choices=("project", "study"),
            default="project",
            help="computed-torque gains: the project's (default) or the study's Kp, Kd",
        )
        p.add_argument(
            "--gains",
            default="project",
            help="PID and feedforward gains: project (default: pole placement on the nominal "
            "model) or libbarrett (libbarrett's default WAM joint-position gains); computed "
            "torque keeps --ct-gains",
        )
        p.add_argument(
            "--ekf-r",
            default="matched",
            help="joint-1 EKF measurement covariance R: matched (default: noise-std^2) or study "
            "(the study's 5.3e-5 rad^2, 10x below its own noise variance)",
        )
        p.add_argument(
            "--ekf-q22",
            type=float,
            default=1e-4,
            help="joint-1 EKF process covariance of the rate [(rad/s)^2 per 0.5 ms step] "
            "(default 1e-4, the study's)",
        )
        p.add_argument("--no-figures", action="store_true", help="skip the figures")

    def configure(self, args: argparse.Namespace) -> WamConfig:
        if args.reference is not None:
            raise UserError(
                "--reference is not used by this experiment (the reference comes from the end-effector path)"
            )
        controllers = _csv_list(args.controllers)
        if not controllers:
            raise ConfigError(f"--controllers: give at least one of {', '.join(CONTROLLERS)}")
        if len(set(controllers)) != len(controllers):
            raise ConfigError(f"--controllers: each controller at most once, got {args.controllers!r}")
        for c in controllers:
            if c not in CONTROLLERS:
                raise ConfigError(
                    f"--controllers: unknown controller {c!r}; choose from {', '.join(CONTROLLERS)}"
                )
        settings = _csv_list(args.settings)
        if not settings:
            raise ConfigError("--settings: give at least one of clean, noisy")
        if len(set(settings)) != len(settings):
            raise ConfigError(f"--settings: each setting at most once, got {args.settings!r}")
        for s in settings:
            if s not in SETTINGS:
                raise ConfigError(f"--settings: unknown setting {s!r}; choose from clean, noisy")
        # choices checked here (not by argparse) so that a bad value is one ConfigError line
        if args.gains not in GAIN_SETS:
            raise ConfigError(f"--gains: unknown gain set {args.gains!r}; choose from {', '.join(GAIN_SETS)}")
        if args.ekf_r not in EKF_R_CHOICES:
            raise ConfigError(
                f"--ekf-r: unknown choice {args.ekf_r!r}; choose from {', '.join(EKF_R_CHOICES)}"
            )
        cfg = WamConfig(
            duration=args.duration,
            noise_std=args.noise_std,
            seed=args.seed,
            ct_gains=args.ct_gains,
            gains=args.gains,
            ekf_r=args.ekf_r,
            ekf_process_cov=(0.0, args.ekf_q22),
            controllers=tuple(controllers),
            settings=tuple(settings),
            figures=not args.no_figures,
        )
        cfg.validate()
        nq = len(wam.JOINT_NAMES)
        check_run_length(
            cfg.duration,
            timestep=cfg.timestep,
            control_period=cfg.timestep * cfg.control_every,
            # the runner's arrays, the true state, the spline reference (q, qd, qdd)
            bytes_per_sample=runner_bytes_per_sample(
                n_coordinates=nq, n_inputs=nq, n_reference=nq, n_extras=2 + nq
            )
            + 8 * 5 * nq,
            runs=len(controllers) * len(settings),
        )
        return cfg

    def prepare(self, config: WamConfig, out: OutputDir, progress: bool) -> WamPrepared:
        started = time.perf_counter()
        return WamPrepared(build_reference(config), tune(config), started)

    def cases(self, config: WamConfig) -> Sequence[str]:
        return [f"{c}/{s}" for c in config.controllers for s in config.settings]

    def log_setup(self, config: WamConfig, prepared: WamPrepared, case: str) -> LogSetup:
        from iorac_mj.foxglove import ReferencePointMarker, SiteMarkers

        return LogSetup(
            markers=[SiteMarkers([wam.TOOL_SITE]), ReferencePointMarker(wam.TOOL_SITE)],
            model_path=wam.SCENE_XML,  # the plant's model (scene=True)
            camera="study",
        )

    def run_case(
        self,
        config: WamConfig,
        prepared: WamPrepared,
        case: str,
        recorders: Sequence[Recorder],
        progress: bool,
    ) -> CaseResult:
        controller, setting = case.split("/")
        res = run_case(
            config,
            controller,
            setting,
            prepared.reference,
            prepared.tuning,
            recorders=recorders,
            progress=progress,
        )
        if "never reached" not in res.metrics["saturation"]:
            print(f"warning: {res.name}: {res.metrics['saturation']}", file=sys.stderr)
        return res

    def metrics(
        self, config: WamConfig, prepared: WamPrepared, results: Sequence[CaseResult]
    ) -> dict[str, Any]:
        by_name = {r.name: r for r in results}
        return _metrics_json(
            config, prepared.tuning, prepared.reference, by_name, time.perf_counter() - prepared.started
        )

    def figures(
        self, config: WamConfig, prepared: WamPrepared, results: Sequence[CaseResult], out: OutputDir
    ) -> None:
        """The tuning tables (CSV), then the figures unless ``--no-figures``."""
        write_table_csv(prepared.tuning.metrics_pid, out.file("pid_tuning.csv"))
        write_table_csv(prepared.tuning.metrics_ff, out.file("feedforward_tuning.csv"))
        out.add(out.file("pid_tuning.csv"), out.file("feedforward_tuning.csv"))
        if config.figures:
            by_name = {r.name: r for r in results}
            out.add(*_figures(out, config, prepared.reference, prepared.tuning, by_name))

    def summary(self, config: WamConfig, prepared: WamPrepared, results: Sequence[CaseResult]) -> Summary:
        rows = []
        for res in results:
            row: dict[str, Any] = {"case": res.name}
            row.update({f"JAE{j + 1}": float(v) for j, v in enumerate(res.metrics["JAE"])})
            row["TAE"] = res.metrics["TAE"]
            row["peak |u1| [N m]"] = res.metrics["peak_abs_torque"][0]
            rows.append(row)
        method = "libbarrett's default gains" if config.gains == "libbarrett" else "pole placement"
        return Summary(
            tables=[
                (f"PID loops (nominal model, {method}):", format_table(prepared.tuning.metrics_pid)),
                (f"{NAME}: JAE per joint and TAE [rad] on the test model", rows),
            ],
            closing=[
                f"EKF R = {config.ekf_measurement_var:.3g} rad^2 ({config.ekf_r}), "
                f"Q22 = {config.ekf_process_cov[1]:.3g}; PID/feedforward gains: {config.gains}",
                "note: " + STUDY_TAE_NOTE,
                f"run time {time.perf_counter() - prepared.started:.1f} s",
            ],
        )


def _metrics_json(
    cfg: WamConfig,
    tuning: Tuning,
    ref: StudyReference,
    results: dict[str, CaseResult],
    wall: float,
) -> dict[str, Any]:
    cases = {k: r.metrics for k, r in results.items()}
    return {
        "experiment": NAME,
        "config": recorded_fields(cfg),
        "cases": cases,
        "study_TAE": STUDY_TAE,
        "study_TAE_note": STUDY_TAE_NOTE,
        "test_parameters": wam.make_test_set(cfg.test_seed, cfg.test_fraction).as_dict(),
        "nominal_parameters": wam.NOMINAL.as_dict(),
        "gains": {
            "decentralized": tuning.pid.as_dict(),
            "feedforward": tuning.feedforward.as_dict(),
            "computed_torque": {
                "kp": tuning.ct_kp.tolist(),
                "kd": tuning.ct_kd.tolist(),
                "ki": tuning.ct_ki.tolist(),
            },
            "ekf_m11": tuning.m11,
            "source": "libbarrett config/wam7w.conf joint_position_control (docs/wam.md W9)"
            if cfg.gains == "libbarrett"
            else "pole placement on the nominal model",
        },
        "pid_loop_metrics": [m.as_dict() for m in tuning.metrics_pid],
        "feedforward_loop_metrics": [m.as_dict() for m in tuning.metrics_ff],
        "path": {
            "type": "one lap of a circle in the world x-z plane, top point = tool pose at path_start_q, "
            "fixed orientation, quintic time scaling (starts and ends at rest)",
            "radius_m": cfg.path_radius,
            "start_pose": ref.target_poses[0].tolist(),
        },
        "wall_time_s": wall,
    }


def _figures(
    out: OutputDir, cfg: WamConfig, ref: StudyReference, tuning: Tuning, results: dict[str, CaseResult]
) -> list[Path]:
    """Reference vs response per joint, end-effector path by FK, M(1,1) surface, EKF
    estimate, error table."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    t = ref.reference.t
    colors = {"clean": "tab:blue", "noisy": "tab:orange"}
    for c in CONTROLLERS:
        runs = {s: results[f"{c}/{s}"] for s in SETTINGS if f"{c}/{s}" in results}
        if not runs:
            continue
        fig, axes = plt.subplots(7, 2, figsize=(12, 13), sharex=True, constrained_layout=True)
        for j in range(7):
            axes[j, 0].plot(t, ref.reference.r[:, j], "k--", lw=1, label="reference")
            for s, r in runs.items():
                axes[j, 0].plot(r.arrays["t"], r.arrays["q"][:, j], color=colors[s], lw=0.8, label=s)
                axes[j, 1].plot(
                    r.arrays["t"],
                    ref.reference.r[:, j] - r.arrays["q"][:, j],
                    color=colors[s],
                    lw=0.6,
                    label=s,
                )
            axes[j, 0].set_ylabel(f"q{j + 1} [rad]")
            axes[j, 1].set_ylabel(f"e{j + 1} [rad]")
        legend_outside(axes[0, 1])
        axes[-1, 0].set_xlabel("t [s]")
        axes[-1, 1].set_xlabel("t [s]")
        for ax in axes.flat:
            fit_time_axis(ax, t)
        fig.suptitle(f"{c}: reference vs response (true joint angles, test model)")
        files.append(save_figure_atomic(fig, out.file(f"figures/joints_{c}.png")))

    # end-effector path reconstructed by FK
    model = wam.load(wam.NOMINAL, timestep=cfg.timestep)
    kin = kin_mod.SiteKinematics(model, wam.TOOL_SITE)
    target = np.array([g[:3, 3] for g in ref.target_poses])
    fig, axes = plt.subplots(1, 2, figsize=(13, 5), constrained_layout=True)
    for ax, setting in zip(axes, SETTINGS, strict=False):
        ax.plot(target[:, 0], target[:, 2], "k--", lw=1.5, label="target path")
        for c in CONTROLLERS:
            r = results.get(f"{c}/{setting}")
            if r is None:
                continue
            q = r.arrays["q"][::20]
            p = np.array([kin.pose(qk)[:3, 3] for qk in q])
            ax.plot(p[:, 0], p[:, 2], lw=0.8, label=c)
        ax.set_aspect("equal")
        ax.set_xlabel("world x [m]")
        ax.set_ylabel("world z [m]")
        ax.set_title(f"tool path by FK ({setting})")
    legend_outside(axes[1])
    files.append(save_figure_atomic(fig, out.file("figures/end_effector_path.png")))

    # M(1,1) over joints 1 and 2 (others at the path's start), nominal model
    import mujoco

    data = mujoco.MjData(model)
    full = np.zeros((7, 7))
    q1 = np.linspace(wam.JOINT_LOWER[0], wam.JOINT_UPPER[0], 41)
    q2 = np.linspace(wam.JOINT_LOWER[1], wam.JOINT_UPPER[1], 41)
    m11 = np.zeros((len(q2), len(q1)))
    for a, v2 in enumerate(q2):
        for b, v1 in enumerate(q1):
            data.qpos[:] = ref.reference.r[0]
            data.qpos[0], data.qpos[1] = v1, v2
            mujoco.mj_forward(model, data)
            mujoco.mj_fullM(model, data, full)
            m11[a, b] = full[0, 0]
    fig = plt.figure(figsize=(7, 5))
    ax = fig.add_subplot(projection="3d")
    Q1, Q2 = np.meshgrid(q1, q2)
    ax.plot_surface(Q1, Q2, m11, cmap="viridis")
    ax.set_xlabel("q1 [rad]")
    ax.set_ylabel("q2 [rad]")
    ax.set_zlabel("M(1,1) [kg m^2]")
    ax.set_title(f"M(1,1) (armature incl.), q3..q7 at the path start; EKF m11 = {tuning.m11:.3f}")
    files.append(save_figure_atomic(fig, out.file("figures/m11_surface.png")))

    # EKF
    r = results.get("computed_torque/noisy")
    if r is not None and "ekf_angle" in r.arrays:
        fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True, constrained_layout=True)
        tt = r.arrays["t"]
        win = tt <= min(2.0, tt[-1])
        axes[0].plot(tt[win], r.arrays["q_measured"][win, 0], ".", ms=1.5, color="0.6", label="measured")
        axes[0].plot(tt[win], r.arrays["q"][win, 0], "k", lw=1.2, label="true")
        axes[0].plot(tt[win], r.arrays["ekf_angle"][win], "tab:red", lw=1, label="EKF")
        axes[0].set_ylabel("q1 [rad]")
        legend_outside(axes[0])
        axes[1].plot(tt[win], r.arrays["qd"][win, 0], "k", lw=1.2, label="true rate")
        axes[1].plot(tt[win], r.arrays["ekf_rate"][win], "tab:red", lw=1, label="EKF rate")
        axes[1].set_ylabel("qd1 [rad/s]")
        axes[1].set_xlabel("t [s]")
        legend_outside(axes[1])
        for ax in axes:
            fit_time_axis(ax, tt[win])
        fig.suptitle("joint-1 EKF (computed torque, noisy setting), first 2 s")
        files.append(save_figure_atomic(fig, out.file("figures/ekf_joint1.png")))

    # error table
    keys = [k for k in (f"{c}/{s}" for c in CONTROLLERS for s in SETTINGS) if k in results]
    cells = [
        [f"{v:.2e}" for v in results[k].metrics["JAE"]] + [f"{results[k].metrics['TAE']:.4f}"] for k in keys
    ]
    fig, ax = plt.subplots(figsize=(13, 0.5 + 0.4 * len(keys)))
    ax.axis("off")
    tab = ax.table(
        cellText=cells,
        rowLabels=keys,
        colLabels=[f"JAE{j + 1}" for j in range(7)] + ["TAE"],
        loc="center",
    )
    tab.auto_set_font_size(False)
    tab.set_fontsize(8)
    ax.set_title(f"JAE per joint and TAE [rad], test model (PID/feedforward gains: {cfg.gains})")
    fig.tight_layout()
    files.append(save_figure_atomic(fig, out.file("figures/error_table.png")))
    return files

"""Barrett WAM 7-DOF joint-space control study (experiments/wam_joint_control.py): its
options, metrics.json, tables and figures. What a run is — configuration, path, gains,
controllers, plant, one case's run — lives in :mod:`iorac_mj.scenarios.wam`.
"""

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from iorac_mj.control.tuning import (
    format_table,
    write_table_csv,
)
from iorac_mj.errors import ConfigError, UserError
from iorac_mj.robots import wam
from iorac_mj.runtime import OutputDir
from iorac_mj.scenarios.wam import (
    CONTROLLERS,
    DESCRIPTION,
    EKF_R_CHOICES,
    GAIN_SETS,
    NAME,
    SETTINGS,
    STUDY_TAE,
    STUDY_TAE_NOTE,
    StudyReference,
    Tuning,
    WamConfig,
    build_reference,
    run_case,
    tune,
)
from iorac_mj.sim import Recorder
from iorac_mj.studies.base import (
    CaseResult,
    LogSetup,
    Study,
    Summary,
    check_run_length,
    recorded_fields,
    runner_bytes_per_sample,
)
from iorac_mj.studies.figures.wam import figures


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
        from iorac_mj.logs import ReferencePointMarker, SiteMarkers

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
            out.add(*figures(out, config, prepared.reference, prepared.tuning, by_name))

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

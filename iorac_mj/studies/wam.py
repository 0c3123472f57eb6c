"""Barrett WAM 7-DOF joint-space control study (experiments/wam_joint_control.py): its
options, metrics.json, tables and figures. What a run is — configuration, path, gains,
controllers, plant, one case's run — lives in :mod:`iorac_mj.scenarios.wam`.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iorac_mj import kinematics as kin_mod
from iorac_mj.control.tuning import (
    format_table,
    write_table_csv,
)
from iorac_mj.errors import ConfigError, UserError
from iorac_mj.robots import wam
from iorac_mj.runtime import OutputDir, save_figure_atomic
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
    fit_time_axis,
    legend_outside,
    recorded_fields,
    runner_bytes_per_sample,
)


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

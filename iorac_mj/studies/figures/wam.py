"""The WAM study's figures: tracking errors, torques, the EKF."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iorac_mj import kinematics as kin_mod
from iorac_mj import runtime
from iorac_mj.robots import wam
from iorac_mj.runtime import OutputDir
from iorac_mj.scenarios.wam import (
    CONTROLLERS,
    SETTINGS,
    StudyReference,
    Tuning,
    WamConfig,
)
from iorac_mj.studies.base import (
    CaseResult,
    fit_time_axis,
    legend_outside,
)


def figures(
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
        files.append(runtime.save_figure_atomic(fig, out.file(f"figures/joints_{c}.png")))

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
    files.append(runtime.save_figure_atomic(fig, out.file("figures/end_effector_path.png")))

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
    files.append(runtime.save_figure_atomic(fig, out.file("figures/m11_surface.png")))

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
        files.append(runtime.save_figure_atomic(fig, out.file("figures/ekf_joint1.png")))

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
    files.append(runtime.save_figure_atomic(fig, out.file("figures/error_table.png")))
    return files

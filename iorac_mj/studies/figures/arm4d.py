"""The Arm4D study's figures: the panels of the paper's Figs. 2-4, axes scaled to the run's data."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from iorac_mj import runtime
from iorac_mj.robots import arm4d as T
from iorac_mj.robots.arm4d import identifiable as arm4d_ident
from iorac_mj.robots.arm4d import params as P
from iorac_mj.scenarios.arm4d import (
    CONTROLLERS,
    FROZEN_SUFFIX,
    Arm4DConfig,
)
from iorac_mj.studies.base import (
    CaseResult,
    fit_time_axis,
    legend_outside,
)


# --------------------------------------------------------------------------- figures
def body_label(config: Arm4DConfig) -> str:
    return ", consistent uncertain bodies" if config.uncertain_body == "consistent" else ""


def _stride(n: int, target: int = 6000) -> int:
    return max(1, n // target)


def _com_history(p_hat: np.ndarray, case: str, uncertain_body: str = "study") -> dict[int, np.ndarray]:
    return T.estimated_com(p_hat, case, uncertain_body, min_mass=1e-6)


def figures(config: Arm4DConfig, results: Sequence[CaseResult], out: runtime.OutputDir) -> list[Path]:
    """The study's figures for the scenario (PNG files in ``<out>/figures``): the panels
    of the paper's Figs. 2-4, axes scaled to the run's data (a short run is not clipped to
    the paper's ranges), units on every axis, legends beside the plots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    theta_true = T.theta_star(config.case, config.uncertain_body)
    if config.scenario in ("link4", "link34"):
        a = results[0].arrays
        t, s = a["t"], _stride(len(a["t"]))
        err = a["q"] - a["ref"]
        th = a["p_hat"]
        ix = {str(n): i for i, n in enumerate(a["p_names"])}
        coms = _com_history(th, config.case, config.uncertain_body)
        if config.scenario == "link4":
            fig, axes = plt.subplots(4, 2, figsize=(12, 11), constrained_layout=True)
            w = t <= 60.0  # the paper shows the first minute of the tracking
            for j in range(4):
                ax = axes.flat[j]
                ax.plot(t[w][::s], a["ref"][w][::s, j] - P.Q_INIT[j], "k--", lw=1, label="r - q0")
                ax.plot(t[w][::s], a["q"][w][::s, j] - P.Q_INIT[j], lw=1, label="q - q0")
                ax.set_title(f"joint {j + 1}")
                ax.set_ylabel(f"q{j + 1} - q0 [rad]")
                legend_outside(ax)
            ax = axes.flat[4]
            for j in range(4):
                ax.plot(t[w][::s], err[w][::s, j], lw=1, label=f"j{j + 1}")
            ax.set_title("tracking errors q - r")
            ax.set_ylabel("q - r [rad]")
            legend_outside(ax)
            ax = axes.flat[5]
            ax.plot(t[w][::s], th[w][::s, 0] - theta_true[0], lw=1)
            ax.set_title("mass error m_hat - m (body on link 4)")
            ax.set_ylabel("m_hat - m [kg]")
            ax = axes.flat[6]
            for lab in ("Ixx", "Iyy", "Izz"):
                i = ix[f"I4{lab[1:]}"]
                ax.plot(t[::s], th[::s, i] - theta_true[i], lw=1, label=lab)
            ax.set_title("moment errors")
            ax.set_ylabel("I_hat - I [kg m^2]")
            legend_outside(ax)
            ax = axes.flat[7]
            d_err = coms[4][::s] - T.true_com_of_difference(4)
            for i, lab in enumerate("xyz"):
                ax.plot(t[::s], d_err[:, i], lw=1, label=lab)
            ax.set_title("COM error d_hat - d")
            ax.set_ylabel("d_hat - d [m]")
            legend_outside(ax)
            for k, ax in enumerate(axes.flat):
                fit_time_axis(ax, t[w] if k < 6 else t)
        else:
            fig, axes = plt.subplots(2, 2, figsize=(12, 7), constrained_layout=True)
            ax = axes[0, 0]
            for lab in ("m3", "m4"):
                ax.plot(t[::s], th[::s, ix[lab]] - theta_true[ix[lab]], label=lab)
            ax.set_title("(a) mass errors")
            ax.set_ylabel("m_hat - m [kg]")
            legend_outside(ax)
            ax = axes[0, 1]
            # the original plotted rows 1 and 5 (masses) here by mistake; these are the moments
            for lab in ("I3xx", "I4xx", "I4zz"):
                ax.plot(t[::s], th[::s, ix[lab]] - theta_true[ix[lab]], label=lab)
            ax.set_title("(b) moment errors")
            ax.set_ylabel("I_hat - I [kg m^2]")
            legend_outside(ax)
            ax = axes[1, 0]
            if config.uncertain_body == "consistent":  # regrouped parameters (A13.3)
                names, A = arm4d_ident.identifiable_matrix("link34", "consistent")
                shown = ("I3xx_R", "I3yy_R", "I3zz_R", "I4xx", "I4yy-I4zz")
                combos = [(n, (th - theta_true) @ A[list(names).index(n)]) for n in shown]
            else:
                combos = [
                    ("I4yy-I4zz", th[:, 6] - th[:, 7] - (theta_true[6] - theta_true[7])),
                    ("I3yy+I4zz", th[:, 2] + th[:, 7] - (theta_true[2] + theta_true[7])),
                    ("I3zz+I4zz", th[:, 3] + th[:, 7] - (theta_true[3] + theta_true[7])),
                ]
            for lab, v in combos:
                ax.plot(t[::s], v[::s], label=lab)
            ax.set_title("(c) identifiable combinations, errors")
            ax.set_ylabel("error [kg m^2]")
            legend_outside(ax)
            ax = axes[1, 1]
            for k in (3, 4):
                ax.plot(
                    t[::s],
                    np.linalg.norm(coms[k] - T.true_com_of_difference(k), axis=1)[::s],
                    label=f"link {k}",
                )
            ax.set_title("(d) COM errors")
            ax.set_ylabel("|d_hat - d| [m]")
            legend_outside(ax)
            for ax in axes.flat:
                fit_time_axis(ax, t)
        for ax in fig.axes:
            ax.set_xlabel("t [s]")
            ax.grid(alpha=0.3)
        fig.suptitle(
            f"Arm4D IO-RAC, unknown body on {'link 4' if config.case == 'link4' else 'links 3 and 4'} "
            f"(fidelity {config.fidelity}, plant {config.plant}{body_label(config)})"
        )
        files.append(runtime.save_figure_atomic(fig, out.file(f"figures/{config.scenario}.png")))
    else:
        fig, axes = plt.subplots(4, 2, figsize=(12, 11), constrained_layout=True)
        shown = np.zeros(0)
        for res in results:
            a = res.arrays
            t = a["t"]
            w = (t >= 120.0) & (t <= 150.0)  # the paper's window
            if not w.any():
                w = t >= 0.5 * t[-1]
            shown = t[w] if t[w].size > shown.size else shown
            err = a["q"] - a["ref"]
            style = {"ls": "--"} if res.name.endswith(FROZEN_SUFFIX) else {}
            for j in range(4):
                axes[j, 0].plot(t[w], err[w, j], lw=0.8, label=res.name.upper(), **style)
                axes[j, 1].plot(t[w], a["u_feedback"][w, j], lw=0.8, label=res.name.upper(), **style)
        for j in range(4):
            axes[j, 0].set_title(f"tracking error, joint {j + 1}")
            axes[j, 0].set_ylabel(f"q{j + 1} - r{j + 1} [rad]")
            axes[j, 1].set_title(f"feedback torque, joint {j + 1}")
            axes[j, 1].set_ylabel(f"u_fb{j + 1} [N m]")
            for ax in axes[j]:
                ax.grid(alpha=0.3)
                ax.set_xlabel("t [s]")
                fit_time_axis(ax, shown)
        legend_outside(axes[0, 1])
        fig.suptitle(f"Arm4D with disturbance: PD vs SMC vs IO-RAC feedback (fidelity {config.fidelity})")
        files.append(runtime.save_figure_atomic(fig, out.file("figures/disturbance.png")))
        if any(r.name.endswith(FROZEN_SUFFIX) for r in results):
            files.append(disturbance_rms_figure(config, results, out))
    return files


def disturbance_rms_figure(
    config: Arm4DConfig, results: Sequence[CaseResult], out: runtime.OutputDir
) -> Path:
    """``figures/disturbance_rms.png``: last-10 % tracking RMS per joint of every case,
    adaptive runs beside their frozen-θ* baselines (hatched), log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bases = list(dict.fromkeys(r.name.removesuffix(FROZEN_SUFFIX) for r in results))
    # each controller's adaptive bar, then its frozen baseline's
    results = sorted(
        results,
        key=lambda r: (bases.index(r.name.removesuffix(FROZEN_SUFFIX)), r.name.endswith(FROZEN_SUFFIX)),
    )
    fig, ax = plt.subplots(figsize=(10, 4), constrained_layout=True)
    width = 0.8 / len(results)
    for k, res in enumerate(results):
        rms = res.metrics["tracking_error"]["last_10_percent"]["rms"]
        frozen = res.name.endswith(FROZEN_SUFFIX)
        ax.bar(
            np.arange(4) + (k - (len(results) - 1) / 2) * width,
            rms,
            width,
            label=res.name.upper(),
            hatch="//" if frozen else None,
            color=f"C{CONTROLLERS.index(res.name.removesuffix(FROZEN_SUFFIX))}",
            alpha=0.5 if frozen else 1.0,
            edgecolor="k",
            lw=0.5,
        )
    ax.set_yscale("log")
    ax.set_xticks(np.arange(4), [f"joint {j + 1}" for j in range(4)])
    ax.set_ylabel("RMS of q - r, last 10 % [rad]")
    ax.set_title(
        f"Arm4D with disturbance: adaptive vs frozen at θ* (fidelity {config.fidelity}, "
        f"{config.duration:g} s)"
    )
    ax.grid(alpha=0.3, axis="y")
    legend_outside(ax)
    return runtime.save_figure_atomic(fig, out.file("figures/disturbance_rms.png"))

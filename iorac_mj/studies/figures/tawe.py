"""The TAWE (no WKI) study's figures: the top rows of the paper's Fig. 6."""

from __future__ import annotations

from pathlib import Path

from iorac_mj import runtime
from iorac_mj.studies.base import (
    CaseResult,
    fit_time_axis,
    legend_outside,
)


# --------------------------------------------------------------------------- figures
def figures(res: CaseResult, out: runtime.OutputDir) -> list[Path]:
    """Fig. 6 panels 1–3: RUD and FE against the reference and the tracking errors (axes
    scaled to the run's data, legends beside the plots)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = res.arrays
    t = a["t"]
    s = max(1, len(t) // 6000)
    err = a["q"][:, :2] - a["ref"]
    fig, axes = plt.subplots(3, 1, figsize=(10, 9), constrained_layout=True, sharex=True)
    for j, name in enumerate(("RUD", "FE")):
        ax = axes[j]
        ax.plot(t[::s], a["ref"][::s, j], "k--", lw=1, label=f"r_{name}")
        ax.plot(t[::s], a["q"][::s, j], lw=1, label=f"q_{name}")
        ax.set_ylabel(f"q_{name} [rad]")
        ax.set_title(f"{name}: wrist angle and reference")
        legend_outside(ax)
    ax = axes[2]
    ax.plot(t[::s], err[::s, 0], lw=1, label="RUD")
    ax.plot(t[::s], err[::s, 1], lw=1, label="FE")
    ax.set_title("tracking errors q_p - r")
    ax.set_ylabel("q_p - r [rad]")
    ax.set_xlabel("t [s]")
    legend_outside(ax)
    for ax in axes:
        ax.grid(alpha=0.3)
        fit_time_axis(ax, t)
    fig.suptitle("TAWE IO-RAC without wrist kinematic identification (Fig. 6, top rows)")
    return [runtime.save_figure_atomic(fig, out.file("figures/fig6_no_wki.png"))]

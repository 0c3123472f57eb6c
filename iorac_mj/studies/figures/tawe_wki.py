"""The TAWE WKI study's figures: the paper's Fig. 6 panels 4-6, the EKF estimates, the tremor spectra."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from iorac_mj import runtime
from iorac_mj.scenarios.tawe_wki import (
    CASES,
    FROZEN_CASES,
    FROZEN_SUFFIX,
    TIMESTEP,
    TREMOR_BAND_HZ,
    TRUE_CW,
    TaweWkiConfig,
)
from iorac_mj.studies.base import (
    CaseResult,
    fit_time_axis,
    legend_outside,
)


# ---------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------
def figures(
    config: TaweWkiConfig, ident: CaseResult, results: Sequence[CaseResult], out: runtime.OutputDir
) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    titles = {
        "disturbance": "(4) disturbance",
        "tremor_passive": "(5) tremor + disturbance, passive",
        "tremor_active": f"(6) tremor + disturbance, BMFLC ({config.bmflc})",
    }
    for c in CASES:
        titles[c + FROZEN_SUFFIX] = titles[c] + ", hand parameters frozen at exact values"
    for r in results:
        if "diverged_at_s" in r.metrics:
            titles[r.name] += f" (diverged at {r.metrics['diverged_at_s']:.2f} s)"
    fig, axes = plt.subplots(
        len(results), 1, figsize=(10, 2.6 * len(results)), sharex=True, squeeze=False, constrained_layout=True
    )
    longest = max((r.arrays["t"] for r in results), key=len)  # shared axis: a diverged case is shorter
    for ax, res in zip(axes[:, 0], results, strict=False):
        a = res.arrays
        err = a["q"][:, :2] - a["ref"]
        ax.plot(a["t"], err[:, 0], lw=0.6, label="RUD")
        ax.plot(a["t"], err[:, 1], lw=0.6, label="FE")
        ax.set_ylabel("q − r [rad]")
        ax.set_title(titles[res.name], fontsize=9)
        legend_outside(ax)
        fit_time_axis(ax, longest)
    axes[-1, 0].set_xlabel("t [s]")
    written.append(runtime.save_figure_atomic(fig, out.file("figures/fig6_errors.png")))

    # EKF estimates against truth: identification, then the first control case
    follow = results[0].arrays
    t_all = np.concatenate((ident.arrays["t"], ident.arrays["t"][-1] + follow["t"]))
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True, constrained_layout=True)
    for ax, key, label, scale in (
        (axes[0], "base_ypr", "wrist base YPR [deg]", 180 / math.pi),
        (axes[1], "l11", "l11 [mm]", 1e3),
        (axes[2], "l12", "l12 [mm]", 1e3),
    ):
        est = np.concatenate((ident.arrays[f"wki_{key}"], follow[f"wki_{key}"])) * scale
        true = np.concatenate((ident.arrays[f"true_{key}"], follow[f"true_{key}"])) * scale
        for i in range(3):
            (line,) = ax.plot(t_all, est[:, i], lw=0.8, label=f"est {'xyz'[i]}")
            ax.plot(t_all, true[:, i], "--", color=line.get_color(), lw=0.8, label=f"true {'xyz'[i]}")
        ax.set_ylabel(label)
        legend_outside(ax, ncol=2)
    cw = np.concatenate((ident.arrays["wki_cw"], follow["wki_cw"]))
    axes[3].plot(t_all, cw, lw=0.8, label="c_w estimate")
    axes[3].axhline(TRUE_CW, ls="--", color="k", lw=0.8, label="two-joint wrist (0.5)")
    axes[3].set_ylabel("c_w [-]")
    legend_outside(axes[3])
    for ax in axes:
        ax.axvline(ident.arrays["t"][-1], color="grey", lw=0.6)
        fit_time_axis(ax, t_all)
    axes[-1].set_xlabel(f"t [s] (identification, then run '{results[0].name}'; dashed: true)")
    written.append(runtime.save_figure_atomic(fig, out.file("figures/wki_estimates.png")))

    by_name = {r.name: r for r in results}
    if "tremor_passive" in by_name and "tremor_active" in by_name:
        from scipy.signal import welch

        fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), constrained_layout=True)
        top = np.zeros(2)
        low = np.full(2, np.inf)
        spectra = ["tremor_passive", "tremor_active"]
        spectra += [c for c in FROZEN_CASES[1:] if c in by_name and "diverged_at_s" not in by_name[c].metrics]
        for name in spectra:
            a = by_name[name].arrays
            err = a["q"][:, :2] - a["ref"]
            f, psd = welch(err, fs=1.0 / TIMESTEP, nperseg=min(4096, len(err)), axis=0)
            shown = f <= 10.0
            top = np.maximum(top, psd[shown].max(axis=0))
            for i, ax in enumerate(axes):
                positive = psd[shown, i][psd[shown, i] > 0]
                low[i] = min(low[i], positive.min()) if positive.size else low[i]
                ax.semilogy(
                    f[shown], psd[shown, i], lw=0.8, label=name, ls="--" if name in FROZEN_CASES else "-"
                )
        for i, ax in enumerate(axes):
            if top[i] > 0:  # the run's range, down to 12 decades below its peak (float noise)
                ax.set_ylim(max(low[i], top[i] * 1e-12) / 2, top[i] * 3)
            ax.axvspan(*TREMOR_BAND_HZ, color="0.9")
            ax.set_xlim(0, 10)
            ax.set_xlabel("f [Hz]")
            ax.set_ylabel("PSD of q − r [rad²/Hz]")
            ax.set_title(("RUD", "FE")[i], fontsize=9)
        legend_outside(axes[1])
        written.append(runtime.save_figure_atomic(fig, out.file("figures/tremor_spectrum.png")))
    return written

"""Stability map of IO-RAC on TAWE's compliant strap (docs/tawe.md T24.6): tawe_no_wki runs over
strap stiffness × damping ratio × random misalignment × seeds, for the study's update and
``--interaction-robust``; every run is counted (tracked, diverged with its time, or refused
by the plant's sub-step limit), none is dropped.

    python benchmarks/tawe_stability_map.py [--out DIR] [--duration S] [--seeds N]
        [--kt 300,1000,...] [--zeta 0.2,0.5,...] [--max-mm 10] [--max-deg 10]
        [--laws study,interaction_robust] [--rigid-reference] [--figure PATH]

Strap: translational stiffness KT [N/m] with KR = KT / 300 [N·m/rad] (the defaults' ratio,
docs/tawe.md T16.3); damping at ratio ζ of the defaults' critical rule, BT = 2ζ√(0.212 kg · KT),
BR = 2ζ√(2e-5 kg m² · KR). Misalignment of case (KT, ζ, seed): per axis uniform in
±max-mm [mm] and ±max-deg [deg] from ``numpy.random.default_rng([seed, i_KT, i_ζ])``; the
reference is the study's of ``seed``. RMS error: of (q_RUD, q_FE) − r over t ≥ 10 s, or over
the second half of runs of 20 s and less. ``--rigid-reference`` also runs the rigid weld with
each case's misalignment (same law), for the RMS ratio strap / weld.

Outputs in ``--out``: ``runs.json`` (every run), ``summary.md`` (per law and cell: tracked,
diverged, refused, median RMS), and the figure (default ``docs/figures/tawe_stability_map.png``).
The default grid (5 × 4 cells, 4 seeds, 2 laws, 3-s runs: 160 runs) takes about 4 min on one
core (docs/tawe.md T24.6).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from iorac_mj.errors import SimulationError, UserError
from iorac_mj.robots import tawe
from iorac_mj.scenarios import tawe as study
from iorac_mj.sim import ArrayRecorder, sample_count, simulate

LAWS = ("study", "interaction_robust")
DEFAULT_KT = (300.0, 1000.0, 3000.0, 10000.0, 30000.0)
DEFAULT_ZETA = (0.2, 0.5, 1.0, 2.0)
#: the defaults' damping rule: critical on the exoskeleton's mass and end-link inertia
EXO_MASS, END_LINK_INERTIA, KR_PER_KT = 0.212, 2e-5, 1.0 / 300.0


def strap(kt: float, zeta: float, misalignment: np.ndarray | tuple[float, ...]) -> tawe.Attachment:
    """The compliant strap of stiffness ``kt`` [N/m] and damping ratio ``zeta`` (module docstring)."""
    kr = kt * KR_PER_KT
    damping = (2 * zeta * math.sqrt(EXO_MASS * kt), 2 * zeta * math.sqrt(END_LINK_INERTIA * kr))
    return tawe.Attachment(
        strap="compliant",
        stiffness=(kt, kr),
        damping=damping,
        misalignment=tuple(float(v) for v in misalignment),
    )


def draw_misalignment(
    seed: int, i_kt: int, i_zeta: int, max_mm: float, max_deg: float, stream: int = 0
) -> np.ndarray:
    """(dx, dy, dz [m], rx, ry, rz [rad]), each uniform within the bounds (seeded Generator;
    ``stream`` > 0 draws another set for the same cells)."""
    rng = np.random.default_rng([seed, i_kt, i_zeta, stream] if stream else [seed, i_kt, i_zeta])
    return np.r_[1e-3 * rng.uniform(-max_mm, max_mm, 3), np.radians(rng.uniform(-max_deg, max_deg, 3))]


def run_case(attachment: tawe.Attachment, law: str, seed: int, duration: float) -> dict[str, Any]:
    """One tawe_no_wki run (the study's plant, reference and controller, no outputs):
    ``status`` tracked / diverged / refused, ``diverged_at_s``, ``rms`` (RUD, FE) [rad]."""
    config = study.TaweConfig(
        duration=duration, seed=seed, attachment=attachment, interaction_robust=(law == "interaction_robust")
    )
    reference = study.reference_for(config, sample_count(duration, tawe.TIMESTEP))
    start = time.perf_counter()
    try:
        plant = tawe.TawePlant(attachment=attachment)
    except UserError as exc:  # more RK4 sub-steps than the plant accepts
        return {"status": "refused", "reason": str(exc), "wall_s": 0.0}
    controller = study.build_controller(config, tawe.load())
    rec = ArrayRecorder()
    out: dict[str, Any] = {"substeps": int(plant.substeps)}
    try:
        simulate(plant, controller, reference, control_every=2, recorders=[rec], name=law, progress=False)
    except SimulationError as exc:
        out.update(status="diverged", diverged_at_s=float(exc.time), reason=str(exc))
    else:
        a = rec.result()
        t = a["t"]
        window = t >= (10.0 if t[-1] > 20.0 else 0.5 * t[-1])
        err = a["q"][window, :2] - a["ref"][window]
        out.update(status="tracked", rms=np.sqrt(np.mean(err**2, axis=0)).tolist())
    out["wall_s"] = time.perf_counter() - start
    return out


def floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not values or not all(math.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"expected positive numbers, got {text!r}")
    return values


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("runs/tawe_stability_map"))
    p.add_argument("--duration", type=float, default=3.0, help="simulated seconds per run (default 3)")
    p.add_argument("--seeds", type=int, default=4, help="seeds 0..N-1 (default 4)")
    p.add_argument("--kt", type=floats, default=DEFAULT_KT, help="strap stiffnesses KT [N/m]")
    p.add_argument("--no-strap", action="store_true", help="no strap runs (with --include-rigid)")
    p.add_argument("--stream", type=int, default=0, help="another misalignment draw per cell (default 0)")
    p.add_argument(
        "--cutoff-hz",
        type=float,
        default=None,
        help="a design study: the interaction-robust filter's cutoff [Hz] (default the option's)",
    )
    p.add_argument("--zeta", type=floats, default=DEFAULT_ZETA, help="damping ratios")
    p.add_argument("--max-mm", type=float, default=10.0, help="misalignment bound per axis [mm]")
    p.add_argument("--max-deg", type=float, default=10.0, help="misalignment bound per axis [deg]")
    p.add_argument("--laws", default=",".join(LAWS), help=f"comma-separated subset of {', '.join(LAWS)}")
    p.add_argument("--rigid-reference", action="store_true", help="also run the rigid weld per case")
    p.add_argument(
        "--include-rigid",
        action="store_true",
        help="also run the study's aligned rigid weld per seed and law",
    )
    p.add_argument("--figure", type=Path, default=Path("docs/figures/tawe_stability_map.png"))
    return p


def summary_rows(runs: list[dict[str, Any]], laws: list[str]) -> list[str]:
    lines = [
        "| law | KT [N/m] | ζ | tracked | diverged (times [s]) | refused | median RMS RUD, FE [mrad] | "
        "max RMS ratio strap / weld |",
        "|---|---|---|---|---|---|---|---|",
    ]
    cells = sorted({(r["kt"], r["zeta"]) for r in runs})
    for law in laws:
        for kt, zeta in cells:
            rs = [r for r in runs if r["law"] == law and r["kt"] == kt and r["zeta"] == zeta]
            ok = [r for r in rs if r["status"] == "tracked"]
            div = [r for r in rs if r["status"] == "diverged"]
            ref = [r for r in rs if r["status"] == "refused"]
            rms = np.median([r["rms"] for r in ok], axis=0) * 1e3 if ok else None
            ratios = [max(r["ratio"]) for r in ok if r.get("ratio") is not None]
            times = ", ".join(f"{r['diverged_at_s']:.3g}" for r in div)
            rms_text = "" if rms is None else f"{rms[0]:.2f}, {rms[1]:.2f}"
            lines.append(
                f"| {law} | {kt:g} | {zeta:g} | {len(ok)}/{len(rs)} | {len(div)}"
                + (f" ({times})" if div else "")
                + f" | {len(ref)} | {rms_text} | "
                + (f"{max(ratios):.2f}" if ratios else "")
                + " |"
            )
    return lines


def figure(runs: list[dict[str, Any]], laws: list[str], path: Path, duration: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    tracked = [r for r in runs if r["status"] == "tracked"]
    norms = [float(np.linalg.norm(r["rms"])) for r in tracked]
    norm = LogNorm(vmin=min(norms), vmax=max(norms)) if norms else None
    kts = sorted({r["kt"] for r in runs})
    zetas = sorted({r["zeta"] for r in runs})
    fig, axes = plt.subplots(
        1, len(laws), figsize=(5.6 * len(laws), 4.4), squeeze=False, constrained_layout=True
    )
    scatter = None
    for ax, law in zip(axes[0], laws, strict=True):
        for kt in kts:
            for zeta in zetas:
                rs = [r for r in runs if r["law"] == law and r["kt"] == kt and r["zeta"] == zeta]
                n = len(rs)
                for k, r in enumerate(rs):  # one marker per seed, side by side in the cell
                    x = kt * 10 ** (0.06 * (k - (n - 1) / 2))
                    if r["status"] == "tracked":
                        scatter = ax.scatter(
                            x, zeta, c=[np.linalg.norm(r["rms"])], cmap="viridis", norm=norm, s=40, marker="o"
                        )
                    elif r["status"] == "diverged":
                        ax.scatter(x, zeta, c="red", s=50, marker="x")
                    else:
                        ax.scatter(x, zeta, c="grey", s=40, marker="s")
                n_div = sum(r["status"] == "diverged" for r in rs)
                ax.annotate(
                    f"{n_div}/{n}",
                    (kt, zeta),
                    textcoords="offset points",
                    xytext=(0, 9),
                    ha="center",
                    fontsize=7,
                )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(kts, [f"{k:g}" for k in kts])
        ax.set_yticks(zetas, [f"{z:g}" for z in zetas])
        ax.minorticks_off()
        ax.set_xlim(min(kts) / 1.6, max(kts) * 1.6)
        ax.set_ylim(min(zetas) / 1.35, max(zetas) * 1.35)
        ax.set_xlabel("strap stiffness KT [N/m] (KR = KT/300)")
        ax.set_ylabel("damping ratio ζ")
        ax.set_title(f"{law}: o tracked (colour: RMS), x diverged; diverged/runs per cell", fontsize=9)
    if scatter is not None:
        fig.colorbar(scatter, ax=axes[0, -1], label="‖RMS error (RUD, FE)‖ [rad]")
    fig.suptitle(
        f"TAWE IO-RAC on the compliant strap, {duration:g}-s runs, misalignment up to "
        f"{runs[0]['max_mm']:g} mm / {runs[0]['max_deg']:g}° per axis (random)",
        fontsize=10,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    laws = [law.strip() for law in args.laws.split(",") if law.strip()]
    if not laws or any(law not in LAWS for law in laws):
        print(f"tawe_stability_map: error: --laws: choose from {', '.join(LAWS)}", file=sys.stderr)
        return 2
    if not (args.duration > 0 and args.seeds >= 1 and args.max_mm >= 0 and 0 <= args.max_deg < 90):
        print("tawe_stability_map: error: need duration > 0, seeds >= 1, 0 <= max-deg < 90", file=sys.stderr)
        return 2
    if args.cutoff_hz is not None:  # the one constant every surface reads (docs/tawe.md T24.3)
        from iorac_mj.control.adaptation import FilteredGradientConfig

        study.INTERACTION_ROBUST = FilteredGradientConfig(cutoff_hz=args.cutoff_hz)
    args.out.mkdir(parents=True, exist_ok=True)
    runs: list[dict[str, Any]] = []
    start = time.perf_counter()
    for i_kt, kt in enumerate(() if args.no_strap else args.kt):
        for i_zeta, zeta in enumerate(args.zeta):
            for seed in range(args.seeds):
                mis = draw_misalignment(seed, i_kt, i_zeta, args.max_mm, args.max_deg, args.stream)
                for law in laws:
                    r = run_case(strap(kt, zeta, mis), law, seed, args.duration)
                    if args.rigid_reference and r["status"] == "tracked":
                        weld = run_case(tawe.Attachment(misalignment=tuple(mis)), law, seed, args.duration)
                        r["rigid"] = weld
                        if weld["status"] == "tracked":
                            r["ratio"] = (np.array(r["rms"]) / np.array(weld["rms"])).tolist()
                    r.update(
                        law=law,
                        kt=kt,
                        zeta=zeta,
                        seed=seed,
                        misalignment_mm_deg=[*(1e3 * mis[:3]), *np.degrees(mis[3:])],
                        max_mm=args.max_mm,
                        max_deg=args.max_deg,
                    )
                    runs.append(r)
                    print(
                        f"{law:18s} KT {kt:7g} zeta {zeta:4g} seed {seed}: {r['status']}"
                        + (f" at {r['diverged_at_s']:.3g} s" if r["status"] == "diverged" else "")
                        + (
                            f" rms {np.round(1e3 * np.array(r['rms']), 3).tolist()} mrad"
                            if "rms" in r
                            else ""
                        )
                        + (f" ratio {np.round(r['ratio'], 2).tolist()}" if "ratio" in r else ""),
                        flush=True,
                    )
    rigid_runs = []
    if args.include_rigid:  # the study's attachment, per seed and law: the reference rows
        for seed in range(args.seeds):
            for law in laws:
                r = run_case(tawe.Attachment(), law, seed, args.duration)
                r.update(law=law, seed=seed)
                rigid_runs.append(r)
                print(f"{law:18s} rigid weld seed {seed}: {r['status']} {r.get('rms')}", flush=True)
    wall = time.perf_counter() - start
    doc = {
        "duration_s": args.duration,
        "seeds": args.seeds,
        "wall_s": wall,
        "command": sys.argv,
        "runs": runs,
        "rigid_runs": rigid_runs,
    }
    (args.out / "runs.json").write_text(json.dumps(doc, indent=1) + "\n")
    lines = summary_rows(runs, laws) if runs else []
    for law in laws if rigid_runs else ():
        ok = [r["rms"] for r in rigid_runs if r["law"] == law and r["status"] == "tracked"]
        n = sum(r["law"] == law for r in rigid_runs)
        lines.append(
            f"rigid weld, {law}: {len(ok)}/{n} tracked, RMS RUD, FE per seed [mrad]: "
            + "; ".join(f"{1e3 * a:.3f}, {1e3 * b:.3f}" for a, b in ok)
        )
    (args.out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    if runs:
        figure(runs, laws, args.figure, args.duration)
    counts = {law: sum(r["status"] == "diverged" for r in runs if r["law"] == law) for law in laws}
    print(f"diverged: {counts} of {len(runs) // len(laws)} cases per law; wall {wall:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

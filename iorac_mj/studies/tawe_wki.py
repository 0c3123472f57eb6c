"""TAWE with wrist kinematics identification and tremor suppression (docs/tawe.md T11, T12): the
experiment's options, metrics.json, summary and the figures of the paper's Fig. 6 panels 4–6. What a
run is lives in :mod:`iorac_mj.scenarios.tawe_wki`.
"""

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iorac_mj import runtime
from iorac_mj.control.adaptation import (
    ADAPTATIONS,
)
from iorac_mj.control.bmflc_robust import (
    ROBUST_FREQUENCIES_HZ,
    ROBUST_MU,
)
from iorac_mj.errors import ConfigError
from iorac_mj.estimation.imu_noise import (
    NOISE_MODELS,
)
from iorac_mj.estimation.wki import WkiSnapshot
from iorac_mj.paths import CAD_MESHES_ENV, MJCF_DIR
from iorac_mj.robots import tawe
from iorac_mj.scenarios.metrics import Undefined
from iorac_mj.scenarios.tawe import (
    add_attachment_options,
    add_interaction_robust_option,
    attachment_from_args,
    interaction_robust_record,
)
from iorac_mj.scenarios.tawe_wki import (
    BMFLC_CHOICES,
    BMFLC_UPDATES,
    CASES,
    FROZEN_CASES,
    FROZEN_SUFFIX,
    INTERACTION_ROBUST_MU,
    TIMESTEP,
    TREMOR_BAND_HZ,
    TRUE_CW,
    Signals,
    TaweWkiConfig,
    check_bmflc_frequencies,
    config_dict,
    draw_signals,
    reference_samples,
    robust_design_record,
    run_case,
    run_identification,
    tremor_for,
)
from iorac_mj.sim import (
    Recorder,
    sample_count,
)
from iorac_mj.studies.base import (
    CaseResult,
    LogSetup,
    Study,
    Summary,
    check_run_length,
    compile_checked,
    runner_bytes_per_sample,
)
from iorac_mj.studies.figures.tawe_wki import figures
from iorac_mj.studies.tawe import interaction_arrow, interaction_note
from iorac_mj.tremor import TREMOR_MODELS

PROG = "tawe_wki"
#: the configuration's defaults, the options' defaults (written once, in TaweWkiConfig)
DEFAULTS = TaweWkiConfig()
#: the experiment's one-line description (``--help``)
DESCRIPTION = "TAWE with wrist kinematics identification and tremor suppression (paper Fig. 6, panels 4–6)."


# ---------------------------------------------------------------------------------------
# the study
# ---------------------------------------------------------------------------------------
def summary_rows(results: Sequence[CaseResult]) -> list[dict[str, Any]]:
    rows = []
    for r in results:
        m = r.metrics
        rows.append(
            {
                "case": r.name,
                "rms RUD": m["rms_error"][0],
                "rms FE": m["rms_error"][1],
                "max RUD": m["max_error"][0],
                "max FE": m["max_error"][1],
                "band RUD": m["tremor_band_power"][0],
                "band FE": m["tremor_band_power"][1],
                "x real time": m["real_time_factor"],
            }
        )
    return rows


def band_power_reduction(
    results: Sequence[CaseResult], passive_case: str = "tremor_passive", active_case: str = "tremor_active"
) -> list[float] | None:
    """Tremor-band error power of ``passive_case`` over ``active_case`` (RUD, FE), or
    ``None`` when either case was not run."""
    by_name = {r.name: r for r in results}
    if passive_case not in by_name or active_case not in by_name:
        return None
    passive = np.array(by_name[passive_case].metrics["tremor_band_power"])
    active = np.array(by_name[active_case].metrics["tremor_band_power"])
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = passive / active
    # a run too short for the Welch estimate to resolve the band has no power in it
    why = Undefined(
        f"{active_case} has no error power in the tremor band (the run is too short to resolve it, "
        "or it diverged)"
    )
    return [float(r) if a > 0 else why for r, a in zip(ratio, active, strict=True)]


@dataclass
class WkiPrepared:
    """The identification phase's outcome, shared by the cases: the protocol's signals,
    the plant (the cases continue on it), the EKF state and the phase's result."""

    signals: Signals
    plant: tawe.TawePlant
    snapshot: WkiSnapshot
    identification: CaseResult
    #: the tremor torque of the tremor cases (n, 2) [N·m], None when none is run
    tremor: np.ndarray | None = None


class TaweWkiStudy(Study[TaweWkiConfig, WkiPrepared]):
    """The WKI protocol as a study (experiments/tawe_wki.py): the identification phase is
    the preparation step (``identification.npz``), its EKF state starts each case."""

    name = PROG
    description = DESCRIPTION
    default_duration = DEFAULTS.duration
    default_seed = DEFAULTS.seed

    def add_options(self, parser: argparse.ArgumentParser) -> None:
        p = parser
        p.add_argument(
            "--identification",
            type=runtime.positive_float,
            default=DEFAULTS.identification,
            help=f"duration of the identification phase [s] (default {DEFAULTS.identification:g})",
        )
        p.add_argument(
            "--noise-model",
            choices=NOISE_MODELS,
            default=DEFAULTS.noise_model,
            help="IMU noise in the control runs: advancing (default) or original (frozen, docs/tawe.md T14.2)",
        )
        p.add_argument("--no-noise", action="store_true", help="no IMU noise at all")
        p.add_argument(
            "--bmflc",
            choices=BMFLC_CHOICES,
            default=DEFAULTS.bmflc,
            help="BMFLC: study (sin/cos of ω t, default), original (time-free, docs/tawe.md T14.1) or robust "
            "(26 lines 2-7 Hz at 0.2 Hz, leakage 0.6/s, gain normalised by the estimated inertia, on the "
            "robust adaptation, docs/tawe.md T20)",
        )
        p.add_argument(
            "--adaptation",
            choices=ADAPTATIONS,
            default=None,
            help="parameter update: study (the paper's gradient law; default) or robust (filtered least "
            "squares + tracking term + projection, docs/tawe.md T19; default with --bmflc robust)",
        )
        p.add_argument(
            "--tremor-model",
            choices=TREMOR_MODELS,
            default=None,
            help="tremor of the tremor cases: tones (the study's seven tones, default), fm (frequency- and "
            "amplitude-modulated, 3-6 Hz) or narrowband (band-pass noise 3.5-5.5 Hz), docs/tawe.md T20.4",
        )
        p.add_argument(
            "--tremor",
            type=Path,
            default=None,
            metavar="CSV",
            help="tremor torque of the tremor cases from a CSV (columns t, w_1, w_2 in N m on the RUD and FE "
            "human inputs, one row per plant step of 2 ms from t = 0), replacing the generated tremor",
        )
        p.add_argument(
            "--bmflc-update",
            choices=BMFLC_UPDATES,
            default=DEFAULTS.bmflc_update,
            help="BMFLC update: phi (Φ ξ, as the original) or mapped (Φ B_hᵀ ξ)",
        )
        p.add_argument(
            "--gamma3",
            type=runtime.positive_float,
            default=DEFAULTS.gamma3,
            help=f"BMFLC adaptation gain Γ3 (default {DEFAULTS.gamma3:g})",
        )
        p.add_argument(
            "--bmflc-mu",
            type=runtime.positive_float,
            default=None,
            help=f"with --bmflc robust: the normalised bank gain mu (default {ROBUST_MU}, "
            f"{INTERACTION_ROBUST_MU} with --interaction-robust, docs/tawe.md T24.5; the "
            "simulated loop diverged above 0.11 on fm tremor, seed 0, docs/tawe.md T20.3)",
        )
        p.add_argument(
            "--bmflc-frequencies",
            type=int,
            default=None,
            help="number of BMFLC frequencies, evenly from 2 to 7 Hz (default 16, the study's; 26 with --bmflc "
            "robust or --interaction-robust)",
        )
        p.add_argument(
            "--cases",
            default=",".join(DEFAULTS.cases),
            help=f"comma-separated subset of {', '.join(CASES)} (<case>_frozen: that case with the hand "
            "and damping parameters frozen at values that make the model exact)",
        )
        p.add_argument(
            "--frozen-baseline",
            action="store_true",
            help="also run each case with the hand and damping parameters frozen (cases <case>_frozen)",
        )
        p.add_argument(
            "--no-projection",
            action="store_true",
            help="with --adaptation robust: no projection onto a realisable hand (an ablation, "
            "docs/tawe.md T19.4)",
        )
        add_interaction_robust_option(p)
        add_attachment_options(p)

    def configure(self, args: argparse.Namespace) -> TaweWkiConfig:
        cases = tuple(c.strip() for c in args.cases.split(",") if c.strip())
        robust_bank = args.bmflc == "robust"
        if args.bmflc_frequencies is None:  # the leaky banks need the 0.2-Hz grid (docs/tawe.md T20.3, T24.5)
            args.bmflc_frequencies = (
                ROBUST_FREQUENCIES_HZ.size if robust_bank or args.interaction_robust else 16
            )
        check_bmflc_frequencies(args.bmflc_frequencies)  # before the run-length check uses it
        adaptation = args.adaptation or ("robust" if robust_bank else "study")
        if args.tremor is not None and args.tremor_model is not None:
            raise ConfigError("--tremor and --tremor-model both give the tremor: choose one")
        if not cases or any(c not in CASES + FROZEN_CASES for c in cases):
            raise ConfigError(
                f"--cases: give a comma-separated subset of {', '.join(CASES)} "
                f"(or their _frozen variants), got {args.cases!r}"
            )
        if len(set(cases)) != len(cases):
            raise ConfigError(f"--cases: each case at most once, got {args.cases!r}")
        if args.frozen_baseline:
            extra = [c + FROZEN_SUFFIX for c in cases if not c.endswith(FROZEN_SUFFIX)]
            cases += tuple(c for c in extra if c not in cases)
        n_extras = 26 + 2 + 1  # WKI_EXTRAS, xi, lyapunov
        check_run_length(
            args.identification,
            timestep=TIMESTEP,
            control_period=2 * TIMESTEP,
            bytes_per_sample=runner_bytes_per_sample(
                n_coordinates=len(tawe.COORDINATE_NAMES), n_inputs=4, n_reference=2, n_extras=n_extras
            )
            // 2,  # recorded every second sample
            option="--identification",
        )
        n_bmflc = 4 * args.bmflc_frequencies if {"tremor_active", "tremor_active_frozen"} & set(cases) else 0
        check_run_length(
            args.duration,
            timestep=TIMESTEP,
            control_period=2 * TIMESTEP,
            bytes_per_sample=runner_bytes_per_sample(
                n_coordinates=len(tawe.COORDINATE_NAMES),
                n_inputs=4,
                n_reference=2,
                n_parameters=19 + n_bmflc,
                n_extras=n_extras,
            ),
            runs=len(cases),
        )
        return TaweWkiConfig(
            duration=args.duration,
            identification=args.identification,
            seed=args.seed,
            noise_model=args.noise_model,
            noise=not args.no_noise,
            bmflc=args.bmflc,
            bmflc_update=args.bmflc_update,
            gamma3=args.gamma3,
            bmflc_frequencies=args.bmflc_frequencies,
            cases=cases,
            reference_csv=None if args.reference is None else str(args.reference),
            attachment=attachment_from_args(args),
            adaptation=adaptation,
            tremor_model="csv" if args.tremor is not None else (args.tremor_model or "tones"),
            tremor_csv=None if args.tremor is None else str(args.tremor),
            projection=not args.no_projection,
            bmflc_mu=(
                args.bmflc_mu
                if args.bmflc_mu is not None
                else (INTERACTION_ROBUST_MU if args.interaction_robust else ROBUST_MU)
            ),
            interaction_robust=args.interaction_robust,
        )

    def prepare(self, config: TaweWkiConfig, out: runtime.OutputDir, progress: bool) -> WkiPrepared:
        signals = draw_signals(config.seed)
        # validate the reference (CSV length) before anything is written
        reference_samples(
            config,
            signals,
            max(sample_count(config.duration, TIMESTEP), sample_count(config.identification, TIMESTEP)),
        )
        # scene model: same dynamics, with light, backdrop and the "side" camera for videos
        att = config.attachment
        plant = compile_checked(lambda: tawe.TawePlant(scene=True, attachment=att), f"${CAD_MESHES_ENV}")
        tremor = None
        if any(
            c.removesuffix(FROZEN_SUFFIX) != "disturbance" for c in config.cases
        ):  # checked before any write
            tremor = tremor_for(
                config, signals, np.arange(sample_count(config.duration, TIMESTEP)) * TIMESTEP
            )
        snapshot, ident = run_identification(config, signals, plant, progress)
        out.add(
            runtime.write_npz_atomic(
                out.file("identification.npz"),
                coordinate_names=np.array(tawe.COORDINATE_NAMES),
                **ident.arrays,
            )
        )
        return WkiPrepared(signals, plant, snapshot, ident, tremor)

    def cases(self, config: TaweWkiConfig) -> Sequence[str]:
        return config.cases

    def log_setup(self, config: TaweWkiConfig, prepared: WkiPrepared, case: str) -> LogSetup:
        from iorac_mj.logs import SiteMarkers

        return LogSetup(
            markers=[SiteMarkers(list(tawe.TETRAHEDRON_SITES), connect=True), interaction_arrow()],
            model_path=MJCF_DIR / "tawe_scene.xml",
            camera="side",
            multisampling=0,
            reference_names=tawe.COORDINATE_NAMES[:2],  # the reference is (q_RUD, q_FE)
        )

    def run_case(
        self,
        config: TaweWkiConfig,
        prepared: WkiPrepared,
        case: str,
        recorders: Sequence[Recorder],
        progress: bool,
    ) -> CaseResult:
        res = run_case(
            config,
            prepared.signals,
            prepared.plant,
            prepared.snapshot,
            case,
            recorders,
            progress,
            prepared.tremor,
        )
        res.arrays = {"coordinate_names": np.array(tawe.COORDINATE_NAMES), **res.arrays}
        return res

    def metrics(
        self, config: TaweWkiConfig, prepared: WkiPrepared, results: Sequence[CaseResult]
    ) -> dict[str, Any]:
        ident = prepared.identification
        metrics: dict[str, Any] = {
            "experiment": PROG,
            "config": {
                **config_dict(config),
                **robust_design_record(config),
                **interaction_robust_record(config.interaction_robust, bank_mu=config.bmflc_mu),
            },
            "identification": {
                **ident.metrics,
                "wall_time_s": ident.wall_time,
                "ekf_state": ident.arrays["wki_state"].tolist(),
            },
            "runs": {r.name: r.metrics for r in results},
        }
        reduction = band_power_reduction(results)
        if reduction is not None:
            metrics["tremor_band_power_reduction"] = reduction
        frozen = band_power_reduction(results, "tremor_passive_frozen", "tremor_active_frozen")
        if frozen is not None:
            metrics["tremor_band_power_reduction_frozen"] = frozen
        return metrics

    def figures(
        self,
        config: TaweWkiConfig,
        prepared: WkiPrepared,
        results: Sequence[CaseResult],
        out: runtime.OutputDir,
    ) -> None:
        out.add(*figures(config, prepared.identification, results, out))

    def summary(self, config: TaweWkiConfig, prepared: WkiPrepared, results: Sequence[CaseResult]) -> Summary:
        ident = prepared.identification
        im = ident.metrics
        title = (
            f"{PROG}: tracking error q − r [rad], tremor-band ({TREMOR_BAND_HZ[0]:g}–{TREMOR_BAND_HZ[1]:g} Hz) "
            f"error power [rad²]; BMFLC {config.bmflc}, noise {config.noise_model if config.noise else 'off'}"
        )
        notes = [
            f"\nEKF after the {config.identification:g}-s identification: alignment error "
            f"{im['ekf_alignment_error_deg']:.3f} deg, l11 {im['ekf_l11_error_mm']:.3f} mm, "
            f"l12 {im['ekf_l12_error_mm']:.3f} mm, c_w {im['ekf_cw']:.3f} (two-joint wrist: {TRUE_CW})"
        ]
        notes += [f"{r.name}: {interaction_note(r.metrics['interaction'])}" for r in results]
        reduction = band_power_reduction(results)
        if reduction is not None:
            notes.append(
                f"active suppression (BMFLC {config.bmflc}) divides the tremor-band error power by "
                f"{reduction[0]:.2f} (RUD) and {reduction[1]:.2f} (FE) against the passive case"
            )
        frozen = band_power_reduction(results, "tremor_passive_frozen", "tremor_active_frozen")
        if frozen is not None and all(math.isfinite(v) for v in frozen):
            notes.append(f"with the hand parameters frozen: {frozen[0]:.2f} (RUD) and {frozen[1]:.2f} (FE)")
        for r in results:
            if "diverged_at_s" in r.metrics:
                notes.append(f"{r.name}: {r.metrics['diverged_reason']}")
        closing = [
            "wall time: identification "
            + f"{ident.wall_time:.1f} s, "
            + ", ".join(f"{r.name} {r.wall_time:.1f} s" for r in results)
        ]
        return Summary(tables=[(title, summary_rows(results))], notes=notes, closing=closing)

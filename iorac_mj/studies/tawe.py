"""The TAWE IO-RAC study without wrist kinematics identification (docs/tawe.md T9, T10, T12): the
experiment's options, metrics.json, summary and the top rows of the paper's Fig. 6. What a run is
lives in :mod:`iorac_mj.scenarios.tawe`.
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
from iorac_mj.paths import CAD_MESHES_ENV, MJCF_DIR
from iorac_mj.robots import tawe
from iorac_mj.scenarios.tawe import (
    DEFAULT_DURATION,
    GAMMA,
    REGRESSOR_ROTATIONS,
    THETA0_CHOICES,
    TaweConfig,
    adaptation_record,
    add_attachment_options,
    add_interaction_robust_option,
    attachment_from_args,
    interaction_robust_record,
    reference_for,
    run_one,
)
from iorac_mj.sim import (
    Recorder,
    Reference,
    sample_count,
)
from iorac_mj.studies.base import (
    CaseResult,
    LogSetup,
    Study,
    Summary,
    check_run_length,
    compile_checked,
    recorded_fields,
    runner_bytes_per_sample,
)
from iorac_mj.studies.figures.tawe import figures


def interaction_arrow():
    """The MCAP ``/interaction`` topic and its arrow on the hand (:class:`iorac_mj.logs.WrenchArrow`),
    read from the plant (:meth:`TawePlant.interaction`, cached: no second evaluation)."""
    from iorac_mj.logs import WrenchArrow

    return WrenchArrow(
        site="imu2",
        source=lambda sample: (
            sample.plant.interaction(
                np.asarray(sample.u, float) + np.asarray(sample.disturbance, float)
            ).wrench
        ),
    )


def interaction_note(m: dict[str, Any]) -> str:
    """One summary line of :func:`interaction_metrics`."""
    return (
        f"interaction ({m['strap']}): force RMS {m['force_rms']:.3g} N (peak {m['force_peak']:.3g}), "
        f"moment RMS {m['moment_rms']:.3g} N m (peak {m['moment_peak']:.3g}), power RMS {m['power_rms']:.3g} W, "
        f"displacement peak {1e3 * m['displacement_peak']:.3g} mm / {math.degrees(m['rotation_peak']):.3g} deg"
    )


def summary_rows(res: CaseResult) -> list[dict[str, Any]]:
    tr = res.metrics["tracking_error"]
    return [
        {
            "axis": axis,
            "rms_all [rad]": tr["whole_run"]["rms"][j],
            "max_all [rad]": tr["whole_run"]["max"][j],
            "rms_after_10s [rad]": tr["after_10s"]["rms"][j],
            "max_after_10s [rad]": tr["after_10s"]["max"][j],
        }
        for j, axis in enumerate(("RUD", "FE"))
    ]


# ------------------------------------------------------------------------ experiment
@dataclass
class TawePrepared:
    """What the run needs besides the config: the reference and the CAD-mesh messages."""

    reference: Reference
    mesh_log: list[str]


class TaweStudy(Study[TaweConfig, TawePrepared]):
    """The no-WKI run as a study (experiments/tawe_no_wki.py): one case, ``iorac``."""

    name = "tawe_no_wki"
    description = (
        "TAWE wrist exoskeleton: IO-RAC without wrist kinematic identification (paper Fig. 6, top rows)."
    )
    default_duration = DEFAULT_DURATION
    default_seed = 0

    def add_options(self, parser: argparse.ArgumentParser) -> None:
        p = parser
        p.add_argument("--no-adapt", action="store_true", help="freeze the parameter estimates")
        p.add_argument(
            "--theta0",
            choices=THETA0_CHOICES,
            default="zero",
            help="initial estimates: zero (the study), true (the study's reference θ*: exact weight and "
            "damping, inertia ~27 %% off) or exact (a θ with which the model equals the plant)",
        )
        p.add_argument(
            "--regressor",
            choices=tuple(REGRESSOR_ROTATIONS),
            default=None,
            help="original: uncertain inertia rotated with ArmIMU2Frame as in the authors' code "
            "(default with --adaptation study); consistent: with its own frame (default and "
            "required with --adaptation robust)",
        )
        p.add_argument(
            "--adaptation",
            choices=ADAPTATIONS,
            default="study",
            help="parameter update: study (the paper's gradient law, default) or robust (filtered "
            "least squares on the dynamics + the tracking term + projection onto a realisable "
            "hand inertia about the wrist centre, docs/tawe.md T19)",
        )
        p.add_argument(
            "--no-projection",
            action="store_true",
            help="with --adaptation robust: no projection onto a realisable hand (an ablation, "
            "docs/tawe.md T19.4)",
        )
        add_interaction_robust_option(p)
        p.add_argument(
            "--cad-meshes",
            type=Path,
            default=None,
            metavar="DIR",
            help="the authors' TAWE STL folder for the video/MCAP (default $IORAC_MJ_CAD_MESHES)",
        )
        add_attachment_options(p)

    def configure(self, args: argparse.Namespace) -> TaweConfig:
        config = TaweConfig(
            duration=args.duration,
            seed=args.seed,
            reference_csv=None if args.reference is None else str(args.reference),
            adapt=not args.no_adapt,
            regressor=args.regressor or ("consistent" if args.adaptation == "robust" else "original"),
            theta0=args.theta0,
            adaptation=args.adaptation,
            projection=not args.no_projection,
            interaction_robust=args.interaction_robust,
            # absolute: the model resolves a relative mesh path against its own mesh folder
            cad_meshes=None if args.cad_meshes is None else args.cad_meshes.expanduser().resolve(),
            attachment=attachment_from_args(args),
        )
        check_run_length(
            config.duration,
            timestep=tawe.TIMESTEP,
            control_period=2 * tawe.TIMESTEP,
            bytes_per_sample=runner_bytes_per_sample(
                n_coordinates=len(tawe.COORDINATE_NAMES),
                n_inputs=4,
                n_reference=2,
                n_parameters=len(GAMMA),
                n_extras=1,
            ),
        )
        return config

    def prepare(self, config: TaweConfig, out: runtime.OutputDir, progress: bool) -> TawePrepared:
        n = sample_count(config.duration, tawe.TIMESTEP)
        reference = reference_for(config, n)  # validates the CSV before anything is written
        mesh_log: list[str] = []
        if config.cad_meshes is not None or tawe.cad_mesh_dir() is not None:
            mesh_log = tawe.cad_mesh_log(config.cad_meshes)  # fails early on a bad folder
            # ... and on a corrupt or unreadable mesh file
            what = "--cad-meshes" if config.cad_meshes is not None else f"${CAD_MESHES_ENV}"
            compile_checked(lambda: tawe.load(scene=True, cad_meshes=config.cad_meshes), what)
        return TawePrepared(reference, mesh_log)

    def cases(self, config: TaweConfig) -> Sequence[str]:
        return ("iorac",)

    def log_setup(self, config: TaweConfig, prepared: TawePrepared, case: str) -> LogSetup:
        from iorac_mj.logs import SiteMarkers

        return LogSetup(
            markers=[SiteMarkers(list(tawe.TETRAHEDRON_SITES), connect=True), interaction_arrow()],
            model_path=MJCF_DIR / "tawe_scene.xml",
            log_lines=prepared.mesh_log,
            camera="side",
            multisampling=0,
            reference_names=tawe.COORDINATE_NAMES[:2],  # the reference is (q_RUD, q_FE)
        )

    def run_case(
        self,
        config: TaweConfig,
        prepared: TawePrepared,
        case: str,
        recorders: Sequence[Recorder],
        progress: bool,
    ) -> CaseResult:
        res = run_one(config, prepared.reference, recorders=recorders, progress=progress)
        arrays = {k: v for k, v in res.arrays.items() if k not in ("disturbance",)}
        res.arrays = {"coordinate_names": np.array(tawe.COORDINATE_NAMES), **arrays}
        return res

    def metrics(
        self, config: TaweConfig, prepared: TawePrepared, results: Sequence[CaseResult]
    ) -> dict[str, Any]:
        return {
            "experiment": self.name,
            "config": {
                **recorded_fields(config),
                **adaptation_record(config),
                **interaction_robust_record(config.interaction_robust),
            },
            "n_samples": prepared.reference.n_samples,
            "mesh_log": prepared.mesh_log,
            "run": results[0].metrics,
        }

    def figures(
        self,
        config: TaweConfig,
        prepared: TawePrepared,
        results: Sequence[CaseResult],
        out: runtime.OutputDir,
    ) -> None:
        out.add(*figures(results[0], out))

    def summary(self, config: TaweConfig, prepared: TawePrepared, results: Sequence[CaseResult]) -> Summary:
        res = results[0]
        closure = res.info["closure"]
        return Summary(
            tables=[
                (
                    f"{self.name}: tracking errors (duration {config.duration:g} s, regressor {config.regressor})",
                    summary_rows(res),
                )
            ],
            notes=[
                f"\nloop closure (max): {closure.get('position', math.nan):.2e} m, "
                f"{closure.get('rotation', math.nan):.2e} rad",
                interaction_note(res.info["interaction"]),
                *prepared.mesh_log,
            ],
            closing=[
                f"wall time: {res.wall_time:.1f} s (real-time factor {res.metrics['real_time_factor']:.2f})"
            ],
        )

"""The Arm4D IO-RAC study (docs/arm4d.md A6, A7): the experiments' options, metrics.json,
summary tables and the figures of the paper's Figs. 2–4. What a run is (configuration,
reference, controllers, metrics of a run) lives in :mod:`iorac_mj.scenarios.arm4d`.

:class:`Arm4DStudy` is a scenario as a :class:`~iorac_mj.studies.base.Study` (its cases
are the feedback variants compared), run by experiments/arm4d_<scenario>.py.
"""

import argparse
from collections.abc import Sequence
from typing import Any

from iorac_mj import runtime
from iorac_mj.control.adaptation import (
    ADAPTATIONS,
)
from iorac_mj.errors import ConfigError
from iorac_mj.paths import CAD_MESHES_ENV, cad_mesh_dir
from iorac_mj.robots import arm4d as T
from iorac_mj.robots.arm4d import params as P
from iorac_mj.scenarios.arm4d import (
    CONTROLLERS,
    DEFAULT_DURATION,
    DESCRIPTIONS,
    FROZEN_SUFFIX,
    SCENARIOS,
    Arm4DConfig,
    adaptation_record,
    config_dict,
    gains_for,
    model_file,
    reference_for,
    run_one,
)
from iorac_mj.scenarios.identifiability import ratio_rows
from iorac_mj.sim import Recorder, Reference, sample_count
from iorac_mj.studies.base import (
    CaseResult,
    LogSetup,
    Study,
    Summary,
    check_run_length,
    compile_checked,
    runner_bytes_per_sample,
)
from iorac_mj.studies.figures.arm4d import body_label, figures


def frozen_baseline_ratios(results: Sequence[CaseResult]) -> dict[str, Any]:
    """For every controller run beside its frozen-θ* baseline: the last-10 % RMS of the
    adaptive run over the frozen run's, per joint [–]."""
    by_name = {r.name: r for r in results}
    out = {}
    for name, res in by_name.items():
        frozen = by_name.get(name + FROZEN_SUFFIX)
        if frozen is None:
            continue
        a = res.metrics["tracking_error"]["last_10_percent"]["rms"]
        f = frozen.metrics["tracking_error"]["last_10_percent"]["rms"]
        out[name] = {"rms_last_10_percent_ratio": ratio_rows(a, f)}
    return out


def summary_rows(results: Sequence[CaseResult]) -> list[dict[str, Any]]:
    rows = []
    for res in results:
        tr = res.metrics["tracking_error"]
        for j in range(4):
            rows.append(
                {
                    "controller": res.name,
                    "joint": f"j{j + 1}",
                    "rms_all [rad]": tr["whole_run"]["rms"][j],
                    "max_all [rad]": tr["whole_run"]["max"][j],
                    "rms_last10% [rad]": tr["last_10_percent"]["rms"][j],
                }
            )
    return rows


def estimate_rows(res: CaseResult, config: Arm4DConfig) -> list[dict[str, Any]]:
    """Masses and COM errors of the uncertain bodies, each marked with whether the dynamics
    determine it on its own (links 3+4: the per-body COMs never are, along the shared x axis;
    with consistent bodies neither are the per-body masses, only m3 + m4: A11, A13.3)."""
    both = config.case == "link34"
    mass_alone = not (both and config.uncertain_body == "consistent")
    rows = []
    for name, v in res.metrics["parameters"].items():
        if name.startswith("m"):
            rows.append(
                {
                    "parameter": name,
                    "estimate": v["estimate"],
                    "true": v["true"],
                    "error": v["error"],
                    "identifiable alone": "yes" if mass_alone else "no",
                }
            )
    for link, v in res.metrics["unknown_body_com"].items():
        rows.append(
            {
                "parameter": f"|d_hat - d| {link} [m]",
                "estimate": v["error_norm"],
                "true": 0.0,
                "error": v["error_norm"],
                "identifiable alone": "no" if both else "yes",
            }
        )
    return rows


def identifiable_rows(res: CaseResult) -> list[dict[str, Any]]:
    """One row per identifiable quantity: estimate, truth and error at the end, and the
    error at a quarter and half of the run (docs/arm4d.md A11)."""
    ident = res.metrics["identifiable"]
    times = ident["history_times_s"]
    rows = []
    for name, v in ident["quantities"].items():
        rows.append(
            {
                "quantity": name,
                "estimate": v["estimate"],
                "true": v["true"],
                "error": v["error"],
                f"error at {times[1]:.0f} s": v["error_history"][1],
                f"error at {times[2]:.0f} s": v["error_history"][2],
            }
        )
    return rows


# ------------------------------------------------------------------------ experiment


class Arm4DStudy(Study[Arm4DConfig, Reference]):
    """One Arm4D scenario as a study (experiments/arm4d_<scenario>.py): its cases are the
    feedback variants compared (IO-RAC alone without disturbance); every case runs on the
    same reference, prepared once."""

    default_seed = 0

    def __init__(self, scenario: str):
        if scenario not in SCENARIOS:
            raise ConfigError(f"unknown scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")
        self.scenario = scenario
        self.name = f"arm4d_{scenario}"
        self.description = DESCRIPTIONS[scenario]
        self.default_duration = DEFAULT_DURATION[scenario]

    def add_options(self, parser: argparse.ArgumentParser) -> None:
        p = parser
        p.add_argument(
            "--fidelity",
            choices=T.FIDELITIES,
            default="original",
            help="original: the study's numerics (original C factorisation, forward-difference Jdot, "
            "first control at t = h); corrected: consistent factorisation, exact Jdot, control from t = 0",
        )
        p.add_argument(
            "--plant",
            choices=T.PLANTS,
            default="original",
            help="original: the study's equations (mass at the joint point, weight at the COM); "
            "rigid: the physically consistent arm",
        )
        p.add_argument(
            "--uncertain-body",
            choices=T.UNCERTAIN_BODIES,
            default="study",
            help="the controller's model of the unknown bodies: study (the paper's load "
            "tetrahedron, 7 parameters per body) or consistent (a rigid body in its 10 standard "
            "parameters, so theta* makes the model equal the plant; needs --plant rigid, "
            "docs/arm4d.md A13)",
        )
        if self.scenario == "disturbance":
            p.add_argument(
                "--controllers",
                default="smc,pd,iorac",
                help="comma-separated feedback variants to compare (from smc, pd, iorac; "
                "<name>_frozen: that controller with θ frozen at θ*)",
            )
            p.add_argument(
                "--frozen-baseline",
                action="store_true",
                help="also run each controller with θ frozen at θ* (cases <name>_frozen)",
            )
        p.add_argument("--no-adapt", action="store_true", help="freeze the parameter estimates")
        p.add_argument(
            "--c1",
            type=runtime.positive_float,
            default=None,
            help="feedback gain c1 (default: 4 without disturbance, 2 with, as in the study; "
            "K2 stays 0.25 I, computed with c1 = 2)",
        )
        p.add_argument(
            "--theta0",
            choices=("zero", "true"),
            default="zero",
            help="initial parameter estimates: zero (the study) or the true values",
        )
        p.add_argument(
            "--adaptation",
            choices=ADAPTATIONS,
            default="study",
            help="parameter update: study (the paper's gradient law, default) or robust (filtered "
            "least squares on the dynamics + the tracking term + projection onto physical "
            "parameters, docs/arm4d.md A12)",
        )
        p.add_argument(
            "--no-projection",
            action="store_true",
            help="with --adaptation robust: no projection onto physical parameters (an ablation, "
            "docs/arm4d.md A13.6)",
        )

    def configure(self, args: argparse.Namespace) -> Arm4DConfig:
        controllers: tuple[str, ...] = ("iorac",)
        if self.scenario == "disturbance":
            controllers = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
            if not controllers:
                raise ConfigError("--controllers: give at least one of smc, pd, iorac")
            if len(set(controllers)) != len(controllers):
                raise ConfigError(f"--controllers: each controller at most once, got {args.controllers!r}")
            for c in controllers:
                if c.removesuffix(FROZEN_SUFFIX) not in CONTROLLERS:
                    raise ConfigError(
                        f"--controllers: unknown controller {c!r} (choose from smc, pd, iorac, "
                        "or one of them with _frozen)"
                    )
            if args.frozen_baseline:
                extra = [c + FROZEN_SUFFIX for c in controllers if not c.endswith(FROZEN_SUFFIX)]
                controllers += tuple(c for c in extra if c not in controllers)
        config = Arm4DConfig(
            scenario=self.scenario,
            duration=args.duration,
            seed=args.seed,
            fidelity=args.fidelity,
            plant=args.plant,
            controllers=controllers,
            reference_csv=None if args.reference is None else str(args.reference),
            adapt=not args.no_adapt,
            theta0=args.theta0,
            c1=args.c1,
            adaptation=args.adaptation,
            uncertain_body=args.uncertain_body,
            projection=not args.no_projection,
        )
        for c in controllers:  # the stability conditions, checked before anything is written
            gains_for(config, c.removesuffix(FROZEN_SUFFIX))
        check_run_length(
            config.duration,
            timestep=P.TIMESTEP,
            control_period=2 * P.TIMESTEP,
            bytes_per_sample=runner_bytes_per_sample(
                n_coordinates=4,
                n_inputs=4,
                n_reference=4,
                n_parameters=len(T.theta_star(config.case, config.uncertain_body)),
                n_extras=1,
            ),
            runs=len(controllers),
        )
        return config

    def prepare(self, config: Arm4DConfig, out: runtime.OutputDir, progress: bool) -> Reference:
        # validates the CSV before anything is written
        reference = reference_for(config, sample_count(config.duration, P.TIMESTEP))
        if cad_mesh_dir() is not None:  # the plant's display meshes: a corrupt file fails here
            from iorac_mj.robots import arm4d

            compile_checked(lambda: arm4d.load(plant=config.plant, scene=True), f"${CAD_MESHES_ENV}")
        return reference

    def cases(self, config: Arm4DConfig) -> Sequence[str]:
        return config.controllers

    def log_setup(self, config: Arm4DConfig, prepared: Reference, case: str) -> LogSetup:
        from iorac_mj.logs import ReferencePointMarker, SiteMarkers

        links = (3, 4) if config.case == "link34" else (4,)
        markers: list[Any] = [SiteMarkers([f"tet{k}_{i}" for i in range(1, 5)], connect=True) for k in links]
        markers.append(ReferencePointMarker("end"))
        return LogSetup(markers=markers, model_path=model_file(config), camera="overview", multisampling=0)

    def run_case(
        self,
        config: Arm4DConfig,
        prepared: Reference,
        case: str,
        recorders: Sequence[Recorder],
        progress: bool,
    ) -> CaseResult:
        res = run_one(config, case, prepared, recorders=recorders, progress=progress)
        # the npz holds the disturbance only where there is one
        res.arrays = {k: v for k, v in res.arrays.items() if k != "disturbance" or config.disturbed}
        return res

    def metrics(
        self, config: Arm4DConfig, prepared: Reference, results: Sequence[CaseResult]
    ) -> dict[str, Any]:
        doc = {
            "experiment": self.name,
            "config": {**config_dict(config), **adaptation_record(config)},
            "n_samples": prepared.n_samples,
            "runs": {r.name: r.metrics for r in results},
        }
        ratios = frozen_baseline_ratios(results)
        if ratios:
            doc["frozen_baseline"] = ratios
        return doc

    def figures(
        self, config: Arm4DConfig, prepared: Reference, results: Sequence[CaseResult], out: runtime.OutputDir
    ) -> None:
        out.add(*figures(config, results, out))

    def summary(self, config: Arm4DConfig, prepared: Reference, results: Sequence[CaseResult]) -> Summary:
        title = (
            f"{self.name}: tracking errors (duration {config.duration:g} s, "
            f"fidelity {config.fidelity}, plant {config.plant}{body_label(config)})"
        )
        tables: list[tuple[str, Any]] = [(title, summary_rows(results))]
        notes: list[str] = []
        if self.scenario != "disturbance":
            tables.append(("parameter estimates at the end of the run", estimate_rows(results[0], config)))
            tables.append(
                (
                    "identifiable quantities at the end of the run (docs/arm4d.md "
                    + ("A13.3)" if config.uncertain_body == "consistent" else "A11)"),
                    identifiable_rows(results[0]),
                )
            )
        for name, v in frozen_baseline_ratios(results).items():
            ratio = ", ".join(f"{x:.2f}" for x in v["rms_last_10_percent_ratio"])
            notes.append(f"{name}: last-10 % RMS / frozen-θ* RMS per joint: {ratio}")
        return Summary(
            tables=tables,
            notes=notes,
            closing=["wall time: " + ", ".join(f"{r.name} {r.wall_time:.1f} s" for r in results)],
        )

"""The Arm4D IO-RAC study (docs/arm4d.md A6, A7): the experiments' options, metrics.json,
summary tables and the figures of the paper's Figs. 2–4. What a run is (configuration,
reference, controllers, metrics of a run) lives in :mod:`iorac_mj.scenarios.arm4d`.

:class:`Arm4DStudy` is a scenario as a :class:`~iorac_mj.studies.base.Study` (its cases
are the feedback variants compared), run by experiments/arm4d_<scenario>.py.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from iorac_mj import runtime
from iorac_mj.control.adaptation import (
    ADAPTATIONS,
)
from iorac_mj.errors import ConfigError
from iorac_mj.paths import CAD_MESHES_ENV, cad_mesh_dir
from iorac_mj.robots import arm4d as T
from iorac_mj.robots.arm4d import identifiable as arm4d_ident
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
    fit_time_axis,
    legend_outside,
    runner_bytes_per_sample,
)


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


# --------------------------------------------------------------------------- figures
def _body_label(config: Arm4DConfig) -> str:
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
            f"(fidelity {config.fidelity}, plant {config.plant}{_body_label(config)})"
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
            f"fidelity {config.fidelity}, plant {config.plant}{_body_label(config)})"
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

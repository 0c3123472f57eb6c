"""The Arm4D IO-RAC study (docs/arm4d.md A6, docs/arm4d.md A7): scenarios, gains, one function per run,
metrics and the figures of the paper's Figs. 2–4.

Scenarios:

* ``link4``: unknown body on link 4, no disturbance, 300 s (Fig. 2);
* ``link34``: unknown bodies on links 3 and 4, no disturbance, 600 s (Fig. 3);
* ``disturbance``: links 3 and 4 unknown, joint disturbance on, SMC vs PD vs IO-RAC
  feedback with the same model compensation and adaptation, 240 s (Fig. 4).

Random draws: one ``numpy.random.default_rng(seed)`` per experiment, drawn in the
original's order (reference rows in joint order, then the disturbance rows).

:class:`Arm4DStudy` is a scenario as a :class:`~iorac_mj.studies.base.Study` (its cases
are the feedback variants compared), run by experiments/arm4d_<scenario>.py.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from iorac_mj import cli
from iorac_mj.control.adaptation import (
    ADAPTATIONS,
    ControlTermsIdentification,
    PolyhedralProjection,
    PseudoInertiaProjection,
    RobustAdaptation,
    RobustAdaptationConfig,
    TetrahedronBody,
    tetrahedron_constraints,
)
from iorac_mj.control.iorac import IORACController, IORACGains
from iorac_mj.errors import ConfigError
from iorac_mj.interfaces import share_arrays
from iorac_mj.paths import CAD_MESHES_ENV, cad_mesh_dir
from iorac_mj.robots import arm4d as T
from iorac_mj.robots.arm4d import identifiable as arm4d_ident
from iorac_mj.robots.arm4d import params as P
from iorac_mj.sim import ArrayRecorder, Recorder, Reference, sample_count, simulate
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
from iorac_mj.studies.identifiability import arm4d_report, ratio_rows
from iorac_mj.studies.metrics import window_stats
from iorac_mj.trajectories import harmonic_reference, random_harmonic, read_reference_csv, sample_times

SCENARIOS = ("link4", "link34", "disturbance")
CONTROLLERS = ("iorac", "pd", "smc")
#: case-name suffix of a controller's frozen-θ* baseline (θ frozen at θ*: ``--no-adapt
#: --theta0 true`` for that controller), e.g. ``iorac_frozen``
FROZEN_SUFFIX = "_frozen"
DEFAULT_DURATION = {"link4": 300.0, "link34": 600.0, "disturbance": 240.0}
#: per-joint reference scale (joint 3 halved) [–]
REFERENCE_SCALE = np.array([1.0, 1.0, 0.5, 1.0])
#: disturbance input scaling diag(3, 1, 3, 1)
DISTURBANCE_SCALE = np.array([3.0, 1.0, 3.0, 1.0])
#: SMC switching gains
SMC_GAIN = np.array([1.0, 0.5, 1.0, 0.5])
#: IO-RAC disturbance Jacobian J_w = 0.4 diag(3, 1, 3, 1) in the disturbance study
DISTURBANCE_JW = 0.4 * np.diag(DISTURBANCE_SCALE)


@dataclass
class Arm4DConfig:
    """Everything that changes an Arm4D run's numbers (written into every output)."""

    scenario: str = "link34"
    duration: float | None = None
    seed: int = 0
    fidelity: str = "original"  # or "corrected"
    plant: str = "original"  # or "rigid"
    controllers: tuple[str, ...] = ("iorac",)
    reference_csv: str | None = None
    adapt: bool = True
    c1: float | None = None  # default: 4 without disturbance, 2 with
    theta0: str = "zero"  # or "true"
    adaptation: str = "study"  # or "robust" (docs/arm4d.md A12)
    uncertain_body: str = "study"  # or "consistent" (rigid plant, docs/arm4d.md A13)
    projection: bool = True  # robust update only: project onto Θ (False: the ablation)

    def __post_init__(self) -> None:
        if self.adaptation not in ADAPTATIONS:
            raise ConfigError(
                f"unknown adaptation {self.adaptation!r}; choose one of {', '.join(ADAPTATIONS)}"
            )
        if self.scenario not in SCENARIOS:
            raise ConfigError(f"unknown scenario {self.scenario!r}; choose one of {', '.join(SCENARIOS)}")
        if self.duration is None:
            self.duration = DEFAULT_DURATION[self.scenario]
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ConfigError(f"duration must be a positive number of seconds, got {self.duration}")
        if self.fidelity not in T.FIDELITIES:
            raise ConfigError(f"unknown fidelity {self.fidelity!r}; choose one of {', '.join(T.FIDELITIES)}")
        if self.plant not in T.PLANTS:
            raise ConfigError(f"unknown plant {self.plant!r}; choose one of {', '.join(T.PLANTS)}")
        for c in self.controllers:
            if c.removesuffix(FROZEN_SUFFIX) not in CONTROLLERS:
                raise ConfigError(f"unknown controller {c!r}; choose from {', '.join(CONTROLLERS)}")
        if self.theta0 not in ("zero", "true"):
            raise ConfigError(f"theta0 must be 'zero' or 'true', got {self.theta0!r}")
        T.check_uncertain_body(self.uncertain_body, self.plant)
        if not self.projection and self.adaptation != "robust":
            raise ConfigError("--no-projection applies to the robust update only (--adaptation robust)")

    @property
    def case(self) -> str:
        return "link4" if self.scenario == "link4" else "link34"

    @property
    def disturbed(self) -> bool:
        return self.scenario == "disturbance"


def reference_for(config: Arm4DConfig, n_samples: int) -> Reference:
    """The scenario's reference (and disturbance), generated or read from the CSV."""
    if config.reference_csv is not None:
        ref = read_reference_csv(
            config.reference_csv, dim=4, timestep=P.TIMESTEP, n_samples=n_samples, n_inputs=4
        )
        return ref
    rng = np.random.default_rng(config.seed)
    t = sample_times(n_samples, P.TIMESTEP)
    f_hi = 0.3 if config.disturbed else 0.4
    signal = random_harmonic(rng, 4, 0.4, np.linspace(0.2, f_hi, 10))
    disturbance = None
    if config.disturbed:
        dsig = random_harmonic(rng, 4, 1.0, np.linspace(4.0, 4.0 * math.sqrt(5.0), 20))
        disturbance = dsig.evaluate(t) * DISTURBANCE_SCALE
    return harmonic_reference(signal, t, REFERENCE_SCALE, P.Q_INIT, disturbance)


def gamma_inv(case: str, uncertain_body: str = "study") -> np.ndarray:
    """Diagonal of Γ⁻¹ (docs/arm4d.md A6; consistent bodies: 2 on the mass, 0.2 on the
    first moment and every inertia entry, docs/arm4d.md A13.5)."""
    if uncertain_body == "consistent":
        per_body = 2.0 * np.array([1.0] + [0.1] * 9)
        return np.tile(per_body, 2 if case == "link34" else 1)
    if case == "link34":
        return 2.0 * np.array([1, 0.1, 0.1, 0.1, 1, 0.1, 0.1, 0.1, 1, 1, 1, 1, 1, 1], float)
    return 2.0 * np.array([1, 0.1, 0.1, 0.1, 1, 1, 1], float)


def gains_for(config: Arm4DConfig, controller: str) -> IORACGains:
    """The study's gains: K1 = 4I, K3 = 2I, K2 from c1 = 2 (0.25 I), c1 = 4 without and
    2 with disturbance; IO-RAC's J_w = I (no disturbance) or 0.4 diag(3, 1, 3, 1)."""
    c1 = config.c1 if config.c1 is not None else (2.0 if config.disturbed else 4.0)
    kwargs: dict[str, Any] = {}
    if controller == "smc":
        kwargs["smc_gain"] = SMC_GAIN
    if controller == "iorac":
        kwargs["disturbance_jacobian"] = DISTURBANCE_JW if config.disturbed else np.eye(4)
    return IORACGains(
        K1=4.0 * np.eye(4),
        K3=2.0 * np.eye(4),
        c1=c1,
        c1_for_K2=2.0,
        gamma_inv=gamma_inv(config.case, config.uncertain_body),
        dt=2 * P.TIMESTEP,
        feedback=controller,
        adapt=config.adapt,
        **kwargs,
    )


def build_controller(config: Arm4DConfig, controller: str, kin_model) -> IORACController:
    model = T.build_controller_model(
        kin_model, config.case, config.fidelity, config.plant, uncertain_body=config.uncertain_body
    )
    theta_true = T.theta_star(config.case, config.uncertain_body)
    theta0 = theta_true if config.theta0 == "true" else None
    gains = gains_for(config, controller)
    adaptation = None
    if config.adaptation == "robust":
        adaptation = RobustAdaptation(
            gains.gamma_inv,
            gains.dt,
            ControlTermsIdentification(model),
            projection=robust_projection(config.case, config.uncertain_body) if config.projection else None,
        )
    return IORACController(model, gains, theta0=theta0, true_parameters=theta_true, adaptation=adaptation)


# ------------------------------------------------------------- robust adaptation (A12)
#: bounds of Θ for the uncertain bodies (docs/arm4d.md A12.4; θ* inside with slack)
ROBUST_BOUNDS = {"m_min": 0.0, "m_max": 20.0, "r_com": 0.5, "r_gyr": 0.6}


def robust_projection(
    case: str, uncertain_body: str = "study"
) -> PolyhedralProjection | PseudoInertiaProjection:
    """Θ of ``--adaptation robust``: for the study's θ (``link4``: 7 entries, ``link34``:
    14) :func:`~iorac_mj.control.adaptation.tetrahedron_constraints` with
    :data:`ROBUST_BOUNDS`; for consistent bodies (10 per body) the pseudo-inertia condition
    J(θ_b) ⪰ 0 with m ≤ m_max and the body inside a sphere of radius r_gyr about the
    link-frame origin (m r_gyr² ≥ ½ tr I_O = ∫|x|² dm), docs/arm4d.md A13.4."""
    if uncertain_body == "consistent":
        n_bodies = 2 if case == "link34" else 1
        n = 10 * n_bodies
        A = np.zeros((2 * n_bodies, n))
        b = np.zeros(2 * n_bodies)
        interior = np.zeros(n)
        r2 = ROBUST_BOUNDS["r_gyr"] ** 2
        for k in range(n_bodies):
            o = 10 * k
            A[2 * k, o], b[2 * k] = -1.0, -ROBUST_BOUNDS["m_max"]  # m ≤ m_max
            A[2 * k + 1, o], A[2 * k + 1, o + 4 : o + 7] = r2, -0.5  # m r² − ½ tr I_O ≥ 0
            # 1 kg, uniform ball of radius r_gyr/2 at the origin: strictly inside Θ
            interior[o] = 1.0
            interior[o + 4 : o + 7] = 0.4 * r2 / 4.0
        return PseudoInertiaProjection(
            [range(10 * k, 10 * k + 10) for k in range(n_bodies)], n, A, b, interior
        )
    if case == "link34":
        bodies = [
            TetrahedronBody((0, 1, 2, 3, 8, 9, 10), P.UNCERTAIN_LINK3.vertices, **ROBUST_BOUNDS),
            TetrahedronBody((4, 5, 6, 7, 11, 12, 13), P.UNCERTAIN_LINK4.vertices, **ROBUST_BOUNDS),
        ]
        n = 14
    else:
        bodies = [TetrahedronBody(tuple(range(7)), P.UNCERTAIN_LINK4.vertices, **ROBUST_BOUNDS)]
        n = 7
    return PolyhedralProjection(*tetrahedron_constraints(n, bodies))


def adaptation_record(config: Arm4DConfig) -> dict[str, Any]:
    """What metrics.json's config says about the update law (new keys of issue 16)."""
    out: dict[str, Any] = {"adaptation": config.adaptation}
    if config.adaptation == "robust":
        projection: dict[str, Any] = dict(ROBUST_BOUNDS)
        if config.uncertain_body == "consistent":
            projection = {
                "set": "pseudo-inertia",
                "m_max": ROBUST_BOUNDS["m_max"],
                "r_bound": ROBUST_BOUNDS["r_gyr"],
            }
        if not config.projection:
            projection = {"set": "none (--no-projection)"}
        out["robust_adaptation"] = {**RobustAdaptationConfig().as_dict(), "projection": projection}
    return out


def log_options(config: Arm4DConfig) -> dict[str, Any]:
    """The run's options as the logs carry them: :func:`config_dict`, the update law only
    when it is not the study's (so the default run's logs keep their bytes)."""
    d = config_dict(config)
    if config.adaptation == "study":
        d.pop("adaptation")
    if config.uncertain_body == "study":
        d.pop("uncertain_body")
    if config.projection:
        d.pop("projection")
    return d


def run_one(
    config: Arm4DConfig,
    controller_name: str,
    reference: Reference,
    *,
    recorders: Sequence[Recorder] = (),
    progress: bool = True,
) -> CaseResult:
    """Simulate one controller on the true-parameter plant (the runner's arrays, all of
    them, in ``arrays``). ``<controller>_frozen`` runs that controller with θ frozen at θ*
    (the frozen-θ* baseline: ``adapt=False, theta0="true"``)."""
    from iorac_mj.robots import arm4d

    feedback = controller_name.removesuffix(FROZEN_SUFFIX)
    if feedback != controller_name:
        config = replace(config, adapt=False, theta0="true")
    # the scene (floor, lights, camera) has no contacts: same dynamics, nicer videos
    plant = arm4d.Arm4DPlant(plant=config.plant, scene=True)
    controller = build_controller(config, feedback, arm4d.load(plant="original"))
    arrays = ArrayRecorder(extras=("lyapunov",))
    start = time.perf_counter()
    simulate(
        plant,
        controller,
        reference,
        control_every=2,
        first_tick=1 if config.fidelity == "original" else 0,
        recorders=share_arrays(arrays, recorders),
        name=f"arm4d {config.scenario} {controller_name}",
        true_parameters=T.theta_star(config.case, config.uncertain_body),
        options=log_options(config),
        progress=progress,
    )
    wall = time.perf_counter() - start
    res = CaseResult(controller_name, arrays.result(), wall_time=wall)
    res.metrics = run_metrics(config, res.arrays)
    res.metrics["feedback_gain_diagonal"] = np.diag(controller.feedback_gain()).tolist()
    if controller.adaptation is not None:  # how often Θ's boundary was met (robust update)
        res.metrics["robust_adaptation"] = controller.adaptation.diagnostics()
    res.metrics["wall_time_s"] = wall
    return res


def model_file(config: Arm4DConfig) -> Path:
    """The MJCF file of the plant :func:`run_one` simulates (named in MCAP logs for replay)."""
    return T.model_file(config.plant, scene=True)


def config_dict(config: Arm4DConfig) -> dict[str, Any]:
    d = asdict(config)
    d["controllers"] = list(config.controllers)
    return d


# --------------------------------------------------------------------------- metrics
def run_metrics(config: Arm4DConfig, a: dict[str, np.ndarray]) -> dict[str, Any]:
    t = a["t"]
    err = a["q"] - a["ref"]
    duration = t[-1]
    out: dict[str, Any] = {
        "tracking_error": {
            "whole_run": window_stats(err, np.ones_like(t, bool)),
            "first_10s": window_stats(err, t <= 10.0),
            "last_10_percent": window_stats(err, t >= 0.9 * duration),
        }
    }
    theta = a["p_hat"][-1]
    ub = config.uncertain_body
    theta_true = T.theta_star(config.case, ub)
    names = list(a["p_names"])
    out["parameters"] = {
        n: {"estimate": float(e), "true": float(tt), "error": float(e - tt)}
        for n, e, tt in zip(names, theta, theta_true, strict=False)
    }
    coms = T.estimated_com(theta, config.case, ub)
    out["unknown_body_com"] = {
        f"link{k}": {
            "estimate": v.tolist(),
            "true": T.true_com_of_difference(k).tolist(),
            "error_norm": float(np.linalg.norm(v - T.true_com_of_difference(k))),
        }
        for k, v in coms.items()
    }
    if config.case == "link34" and ub == "study":
        th, ts = theta, theta_true
        # identifiable combinations (paper Eq. 22): I4yy−I4zz, I3yy+I4zz, I3zz+I4zz
        combos = {
            "I4yy-I4zz": (th[6] - th[7], ts[6] - ts[7]),
            "I3yy+I4zz": (th[2] + th[7], ts[2] + ts[7]),
            "I3zz+I4zz": (th[3] + th[7], ts[3] + ts[7]),
        }
        out["identifiable_combinations"] = {
            k: {"estimate": float(e), "true": float(v), "error": float(e - v)} for k, (e, v) in combos.items()
        }
    theta0 = theta_true if config.theta0 == "true" else np.zeros_like(theta_true)
    out["identifiable"] = arm4d_report(t, a["p_hat"], config.case, theta0, gamma_inv(config.case, ub), ub)
    return out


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


def figures(config: Arm4DConfig, results: Sequence[CaseResult], out: cli.OutputDir) -> list[Path]:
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
        files.append(cli.save_figure_atomic(fig, out.file(f"figures/{config.scenario}.png")))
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
        files.append(cli.save_figure_atomic(fig, out.file("figures/disturbance.png")))
        if any(r.name.endswith(FROZEN_SUFFIX) for r in results):
            files.append(disturbance_rms_figure(config, results, out))
    return files


def disturbance_rms_figure(config: Arm4DConfig, results: Sequence[CaseResult], out: cli.OutputDir) -> Path:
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
    return cli.save_figure_atomic(fig, out.file("figures/disturbance_rms.png"))


# ------------------------------------------------------------------------ experiment
DESCRIPTIONS = {
    "link4": "Arm4D IO-RAC with an unknown body on link 4 (paper Fig. 2).",
    "link34": "Arm4D IO-RAC with unknown bodies on links 3 and 4 (paper Fig. 3).",
    "disturbance": "Arm4D with disturbance: SMC vs PD vs IO-RAC feedback (paper Fig. 4).",
}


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
            type=cli.positive_float,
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

    def prepare(self, config: Arm4DConfig, out: cli.OutputDir, progress: bool) -> Reference:
        # validates the CSV before anything is written
        reference = reference_for(config, sample_count(config.duration, P.TIMESTEP))
        if cad_mesh_dir() is not None:  # the plant's display meshes: a corrupt file fails here
            from iorac_mj.robots import arm4d

            compile_checked(lambda: arm4d.load(plant=config.plant, scene=True), f"${CAD_MESHES_ENV}")
        return reference

    def cases(self, config: Arm4DConfig) -> Sequence[str]:
        return config.controllers

    def log_setup(self, config: Arm4DConfig, prepared: Reference, case: str) -> LogSetup:
        from iorac_mj.foxglove import ReferencePointMarker, SiteMarkers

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
        self, config: Arm4DConfig, prepared: Reference, results: Sequence[CaseResult], out: cli.OutputDir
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

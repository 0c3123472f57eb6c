"""The Arm4D scenarios of the IO-RAC study (docs/arm4d.md A6, A7): what a run is — the
configuration, the reference and disturbance drawn from the seed, the study's gains and
controllers (IO-RAC with its feedback variants and update laws), the plant, the timing, θ*
and the run's metrics. The experiments (:mod:`iorac_mj.studies.arm4d`), the benchmark's
Arm4D tasks and the Arm4D environments all build their runs from here.

Scenarios:

* ``link4``: unknown body on link 4, no disturbance, 300 s (Fig. 2);
* ``link34``: unknown bodies on links 3 and 4, no disturbance, 600 s (Fig. 3);
* ``disturbance``: links 3 and 4 unknown, joint disturbance on, SMC vs PD vs IO-RAC
  feedback with the same model compensation and adaptation, 240 s (Fig. 4).

Random draws: one ``numpy.random.default_rng(seed)`` per experiment, drawn in the
original's order (reference rows in joint order, then the disturbance rows).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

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
from iorac_mj.robots import arm4d as T
from iorac_mj.robots.arm4d import params as P
from iorac_mj.scenarios.core import CaseResult, Scenario
from iorac_mj.scenarios.identifiability import arm4d_report
from iorac_mj.scenarios.metrics import window_stats
from iorac_mj.sim import Recorder, Reference, sample_count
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


#: the Arm4DConfig fields that configure the model-based controller, by the names every
#: surface uses (the experiments' --fidelity, --uncertain-body, --adaptation,
#: --no-projection, --theta0, --no-adapt; the environments' keywords)
CONTROLLER_OPTIONS = ("fidelity", "uncertain_body", "adaptation", "projection", "theta0", "adapt")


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
    """What metrics.json's config says about the update law (keys beside the study's, added with the robust update)."""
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


def make_scenario(config: Arm4DConfig, reference: Reference | None = None) -> Scenario:
    """The run of ``config``: the scene plant (floor, lights, camera; no contacts, so the
    same dynamics), the reference and disturbance of its seed (``reference``: one already
    drawn), the study's timing (a control tick every 2 plant steps, the first at t = h with
    the original fidelity, at t = 0 corrected) and θ*."""
    if reference is None:
        reference = reference_for(config, sample_count(config.duration, P.TIMESTEP))
    return Scenario(
        name=f"arm4d {config.scenario}",
        plant=T.Arm4DPlant(plant=config.plant, scene=True),
        reference=reference,
        control_every=2,
        first_tick=1 if config.fidelity == "original" else 0,
        true_parameters=T.theta_star(config.case, config.uncertain_body),
        extras=("lyapunov",),
        options=log_options(config),
        context=config,
    )


def controller_for(config: Arm4DConfig, controller_name: str) -> IORACController:
    """The controller of case ``controller_name`` (``<feedback>`` or
    ``<feedback>_frozen``: θ frozen at θ*), on the original plant's kinematic model (the
    study's controller model whatever the plant)."""
    feedback = controller_name.removesuffix(FROZEN_SUFFIX)
    if feedback != controller_name:
        config = replace(config, adapt=False, theta0="true")
    return build_controller(config, feedback, T.load(plant="original"))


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
    feedback = controller_name.removesuffix(FROZEN_SUFFIX)
    if feedback != controller_name:
        config = replace(config, adapt=False, theta0="true")
    scenario = make_scenario(config, reference)
    controller = build_controller(config, feedback, T.load(plant="original"))
    start = time.perf_counter()
    arrays = scenario.run(
        controller, recorders=recorders, progress=progress, name=f"{scenario.name} {controller_name}"
    )
    wall = time.perf_counter() - start
    res = CaseResult(controller_name, arrays, wall_time=wall)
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


DESCRIPTIONS = {
    "link4": "Arm4D IO-RAC with an unknown body on link 4 (paper Fig. 2).",
    "link34": "Arm4D IO-RAC with unknown bodies on links 3 and 4 (paper Fig. 3).",
    "disturbance": "Arm4D with disturbance: SMC vs PD vs IO-RAC feedback (paper Fig. 4).",
}

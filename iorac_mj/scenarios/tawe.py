"""The TAWE scenario without wrist kinematics identification (docs/tawe.md T9, T10, T12): what a run
is — the configuration and its validation, the reference of a seed, the study's gains and IO-RAC
on the reduced 2-DOF model (the study's update law, ``--adaptation robust``,
``--interaction-robust``), the closed-chain plant with its human–exoskeleton attachment
(``--strap``, ``--misalignment``: the options every TAWE surface shares), one run, its
interaction recorder and metrics. The experiment (:mod:`iorac_mj.studies.tawe`), the benchmark's
TAWE tasks and the TAWE environments build their runs from here.

Run 1 of docs/tawe.md T12.2: 60 s, x₀ = 0 (the closed pose at q_p = 0), estimates 0, the true plant
state fed to the controller with the no-WKI parameter set, no tremor, disturbance or noise.
Reference: one ``numpy.random.default_rng(seed)``; two channels (RUD, FE), amplitude 0.4,
``linspace(0.2, 0.4, 10)`` Hz, the RUD channel and its derivatives × 0.5.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from iorac_mj.control.adaptation import (
    ADAPTATIONS,
    ControlTermsIdentification,
    FilteredGradientAdaptation,
    FilteredGradientConfig,
    PolyhedralProjection,
    RobustAdaptation,
    RobustAdaptationConfig,
    first_moment_constraints,
    pivot_inertia_constraints,
)
from iorac_mj.control.iorac import IORACController, IORACGains
from iorac_mj.errors import ConfigError
from iorac_mj.interfaces import share_arrays
from iorac_mj.robots import tawe
from iorac_mj.scenarios.core import (
    NOT_RECORDED,
    CaseResult,
    recorded_fields,
)
from iorac_mj.scenarios.identifiability import tawe_report
from iorac_mj.scenarios.metrics import window_stats
from iorac_mj.sim import (
    ArrayRecorder,
    ControlOutput,
    Measurement,
    Recorder,
    Reference,
    ReferenceSample,
    simulate,
)
from iorac_mj.trajectories import harmonic_reference, random_harmonic, read_reference_csv, sample_times

DEFAULT_DURATION = 60.0
#: reference scale per preserved coordinate (RUD halved, docs/tawe.md T12.1)
REFERENCE_SCALE = np.array([0.5, 1.0])
#: diagonal of Γ (the study's update gains; the runner's gamma_inv): Γ1 = diag(1, 0.1×6, 1×3), Γ2 = 10 I₉
GAMMA = np.r_[1.0, [0.1] * 6, [1.0] * 3, [10.0] * 9]
REGRESSOR_ROTATIONS = {"original": "hand", "consistent": "hand_adjust"}
#: initial estimates: 0 (the study), the study's reference θ* (``true``), or a θ with which
#: the controller model equals the plant (``exact``, docs/tawe.md T17)
THETA0_CHOICES = ("zero", "true", "exact")


#: the TaweConfig fields that configure the model-based controller, by the names every
#: surface uses (the experiments' --no-adapt, --regressor, --theta0, --adaptation,
#: --no-projection, --interaction-robust; the environments' keywords)
CONTROLLER_OPTIONS = ("adapt", "regressor", "theta0", "adaptation", "projection", "interaction_robust")
#: the attachment's options by the names every surface uses (--strap, --strap-stiffness,
#: --strap-damping, --misalignment; :func:`attachment_from_options`)
ATTACHMENT_OPTIONS = ("strap", "strap_stiffness", "strap_damping", "misalignment")


def attachment_from_options(
    strap: str = "rigid",
    strap_stiffness: str | Sequence[float] | None = None,
    strap_damping: str | Sequence[float] | None = None,
    misalignment: str | Sequence[float] | None = None,
) -> tawe.Attachment:
    """The attachment of the options :data:`ATTACHMENT_OPTIONS` (the command line's forms or
    sequences: ``strap_stiffness = (KT, KR)`` [N/m, N·m/rad], ``misalignment`` [mm, deg]);
    one-line ConfigError on bad values (:meth:`~iorac_mj.robots.tawe.Attachment.from_options`)."""
    return tawe.Attachment.from_options(strap, strap_stiffness, strap_damping, misalignment)


@dataclass
class TaweConfig:
    """Everything that changes a TAWE no-WKI run's numbers (written into every output).

    ``regressor``: ``original`` rotates the uncertain inertia in Y₁ with ArmIMU2Frame as
    the authors' code does (docs/tawe.md T14.5); ``consistent`` with its own frame.
    ``cad_meshes``: the authors' STL folder for the plant's visual meshes (video and MCAP
    only; not recorded: it changes no number).
    """

    duration: float = DEFAULT_DURATION
    seed: int = 0
    reference_csv: str | None = None
    adapt: bool = True
    regressor: str = "original"
    theta0: str = "zero"  # or "true" (the study's θ*), "exact" (θ reproducing the plant)
    cad_meshes: Path | None = field(default=None, metadata=NOT_RECORDED)
    #: the plant's human–exoskeleton attachment (misalignment in m, rad)
    attachment: tawe.Attachment = field(default_factory=tawe.Attachment)
    adaptation: str = "study"  # or "robust" (docs/tawe.md T19)
    projection: bool = True  # robust update only: project onto Θ (False: the ablation)
    #: the interaction-robust update and rigid-chain compensator rates (docs/tawe.md T24)
    interaction_robust: bool = False

    def __post_init__(self) -> None:
        check_interaction_robust(self.interaction_robust, self.adaptation, self.adapt)
        if self.adaptation not in ADAPTATIONS:
            raise ConfigError(
                f"unknown adaptation {self.adaptation!r}; choose one of {', '.join(ADAPTATIONS)}"
            )
        if not self.projection and self.adaptation != "robust":
            raise ConfigError("--no-projection applies to the robust update only (--adaptation robust)")
        if self.adaptation == "robust" and self.regressor != "consistent":
            raise ConfigError(
                "--adaptation robust needs the consistent regressor (--regressor consistent): with the "
                "original rotation the compensation is not Φᵀθ plus a θ-free part (docs/tawe.md T19.1)"
            )
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ConfigError(f"duration must be a positive number of seconds, got {self.duration}")
        if self.regressor not in REGRESSOR_ROTATIONS:
            raise ConfigError(
                f"regressor must be one of {', '.join(REGRESSOR_ROTATIONS)}, got {self.regressor!r}"
            )
        if self.theta0 not in THETA0_CHOICES:
            raise ConfigError(f"theta0 must be one of {', '.join(THETA0_CHOICES)}, got {self.theta0!r}")


def reference_for(config: TaweConfig, n_samples: int) -> Reference:
    """The run's reference in (q_RUD, q_FE), generated or read from the CSV (r_1 = RUD,
    r_2 = FE; optional w_1..w_4 disturbance columns act on the plant's 4 inputs)."""
    if config.reference_csv is not None:
        return read_reference_csv(
            config.reference_csv, dim=2, timestep=tawe.TIMESTEP, n_samples=n_samples, n_inputs=4
        )
    rng = np.random.default_rng(config.seed)
    signal = random_harmonic(rng, 2, 0.4, np.linspace(0.2, 0.4, 10))
    return harmonic_reference(signal, sample_times(n_samples, tawe.TIMESTEP), REFERENCE_SCALE)


def true_parameters() -> np.ndarray:
    """The study's reference θ* (19) for the estimates (``parameters.*.true`` in
    metrics.json, ``--theta0 true``): the hand's mass, its inertia about the
    ArmIMU2AdjustFrame origin by the parallel-axis theorem, vertex masses μ1..μ3 that put
    its weight at the hand COM (μ4 = m − Σμ), and the true damping (b1 ×3, b2 ×6).

    Weights and damping are exact; the inertia is not: the model's body has its mass m at
    the frame origin (p from the wrist centre), so about the wrist centre it has
    I + m(|p|²1 − ppᵀ), which misses the hand's cross terms m(2 p·c 1 − pcᵀ − cpᵀ) (c the
    COM in the frame): the reduced inertia M̄ is ~27 % off. The model *can* represent the
    hand exactly: any θ with the hand's inertia and first moment about the wrist centre
    does (:func:`iorac_mj.robots.tawe.exact_parameters`, docs/tawe.md T17), and the run's
    report of what was identified uses those quantities (``identifiable`` in
    metrics.json)."""
    p = tawe.DEFAULT_PARAMETERS
    m, c = p.hand.mass, np.array(p.hand.com)
    inertia = p.hand.tensor() + m * (c @ c * np.eye(3) - np.outer(c, c))
    vertices = p.tetrahedron_vertices()
    mu = np.linalg.solve(np.vstack([np.ones(4), vertices.T]), np.r_[m, m * c])
    i6 = [inertia[0, 0], inertia[0, 1], inertia[0, 2], inertia[1, 1], inertia[1, 2], inertia[2, 2]]
    return np.r_[m, i6, mu[:3], [p.b_hand] * 3, [p.b_exo] * 6]


def initial_parameters(config: TaweConfig) -> np.ndarray:
    """θ₀ (19) of ``config.theta0``: zeros, the study's θ* or the exact θ."""
    if config.theta0 == "true":
        return true_parameters()
    if config.theta0 == "exact":
        return tawe.exact_parameters()
    return np.zeros(len(GAMMA))


def gains_for(config: TaweConfig) -> IORACGains:
    """docs/tawe.md T9: c1 = 2, K1 = 4 I, K3 = 2 I, K2 = 2 K4 / c1 = 0.25 I, J_w = 0.5 Bᵀ, Δt = 4 ms."""
    return IORACGains(
        K1=4.0 * np.eye(2),
        K3=2.0 * np.eye(2),
        c1=2.0,
        c1_for_K2=2.0,
        gamma_inv=GAMMA,
        dt=2 * tawe.TIMESTEP,
        feedback="iorac",
        disturbance_jacobian=lambda model: model.disturbance_jacobian(),
        adapt=config.adapt,
    )


class TaweTorqueController:
    """IO-RAC on the reduced model, returning the plant's 4 inputs (human torques 0)."""

    def __init__(self, inner: IORACController):
        self.inner = inner
        self.parameter_names = inner.parameter_names

    @property
    def parameters(self) -> np.ndarray:
        return self.inner.parameters

    def reset(self, measurement: Measurement) -> None:
        self.inner.reset(measurement)

    def compute(self, measurement: Measurement, ref: ReferenceSample) -> ControlOutput:
        out = self.inner.compute(measurement, ref)
        u = np.zeros(4)
        u_fb = np.zeros(4)
        u[2:] = out.u
        u_fb[2:] = out.u_feedback
        return ControlOutput(u=u, u_feedback=u_fb, extras=out.extras)


def build_controller(config: TaweConfig, kin_model) -> TaweTorqueController:
    model = tawe.TaweIORACModel(
        tawe.CONTROLLER_NO_WKI,
        kin_model,
        regressor_rotation=REGRESSOR_ROTATIONS[config.regressor],
        rigid_chain_rates=config.interaction_robust,
    )
    theta_true = true_parameters()
    theta0 = initial_parameters(config)
    gains = gains_for(config)
    adaptation: RobustAdaptation | FilteredGradientAdaptation | None = None
    if config.interaction_robust:
        adaptation = interaction_robust_law(gains.gamma_inv, gains.dt)
    elif config.adaptation == "robust":
        adaptation = RobustAdaptation(
            gains.gamma_inv,
            gains.dt,
            ControlTermsIdentification(model),
            projection=robust_projection() if config.projection else None,
        )
    return TaweTorqueController(
        IORACController(model, gains, theta0=theta0, true_parameters=theta_true, adaptation=adaptation)
    )


# ------------------------------------------------------------- robust adaptation (T19)
#: bounds of Θ for the hand and the damping (docs/tawe.md T19.2)
ROBUST_BOUNDS = {"m_max": 2.0, "r_gyr": 0.15, "b_max": 1.0}


def wrist_centre_offset(model: mujoco.MjModel | None = None) -> np.ndarray:
    """p: the uncertain body's frame origin (ArmIMU2AdjustFrame, body ``hand_adjust``)
    relative to the wrist centre O (origin of body ``hand``, where the four wrist hinges
    meet), in hand_adjust axes [m]. Constant: hand_adjust is fixed on the hand."""
    model = model if model is not None else tawe.load()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    adjust, hand = model.body("hand_adjust").id, model.body("hand").id
    R = data.xmat[adjust].reshape(3, 3)
    return R.T @ (data.xpos[adjust] - data.xpos[hand])


def robust_projection(n_theta: int = 19, bounds: dict[str, float] | None = None) -> PolyhedralProjection:
    """Θ of ``--adaptation robust`` on the 19 plant parameters (m, I_f (6), μ1..μ3, b (9)):
    the hand's inertia about the wrist centre realisable, 0 ≤ m ≤ 2 kg, tr I_O bounded,
    0 ≤ b ≤ 1 N·m·s/rad (:func:`~iorac_mj.control.adaptation.pivot_inertia_constraints`);
    ``bounds``: other values of :data:`ROBUST_BOUNDS`' entries."""
    return PolyhedralProjection(
        *pivot_inertia_constraints(
            n_theta, wrist_centre_offset(), damping_index=range(10, 19), **(bounds or ROBUST_BOUNDS)
        )
    )


# ------------------------------------------------ interaction-robust adaptation (T24)
#: the constants of ``--interaction-robust`` (docs/tawe.md T24.3), for every surface
INTERACTION_ROBUST = FilteredGradientConfig()
#: the plant parameters of TAWE's θ (hand 10, damping 9) that the filtered law adapts
N_PLANT_PARAMETERS = 19
#: Θ of ``--interaction-robust``: T19.2's set with the damping bounded by 0.2 N·m·s/rad
#: (a compensator above the real damping injects energy, docs/tawe.md T24.2)
INTERACTION_ROBUST_BOUNDS = {**ROBUST_BOUNDS, "b_max": 0.2}
#: with a tremor bank adapting beside the hand: its centre of mass within ±8 cm per axis of
#: the ArmIMU2AdjustFrame origin (docs/tawe.md T24.2, T24.5)
INTERACTION_ROBUST_COM_BOX = 0.08


def interaction_robust_projection(
    n_theta: int = N_PLANT_PARAMETERS, first_moment: bool = False
) -> PolyhedralProjection:
    """Θ of ``--interaction-robust`` on the 19 plant parameters: :func:`robust_projection`'s
    rows with :data:`INTERACTION_ROBUST_BOUNDS`; with ``first_moment`` also the weight's
    first moment about the frame origin within ``m ×`` :data:`INTERACTION_ROBUST_COM_BOX`
    per axis (:func:`~iorac_mj.control.adaptation.first_moment_constraints`)."""
    A, b = pivot_inertia_constraints(
        n_theta, wrist_centre_offset(), damping_index=range(10, 19), **INTERACTION_ROBUST_BOUNDS
    )
    if first_moment:
        Ah, bh = first_moment_constraints(
            n_theta, tawe.DEFAULT_PARAMETERS.tetrahedron_vertices(), INTERACTION_ROBUST_COM_BOX
        )
        A, b = np.vstack((A, Ah)), np.concatenate((b, bh))
    return PolyhedralProjection(A, b)


def check_interaction_robust(interaction_robust: bool, adaptation: str, adapt: bool = True) -> None:
    """One-line ConfigError when ``--interaction-robust`` meets an option it replaces."""
    if not interaction_robust:
        return
    if adaptation != "study":
        raise ConfigError(
            "--interaction-robust is its own parameter update: drop --adaptation robust (docs/tawe.md T24)"
        )
    if not adapt:
        raise ConfigError(
            "--interaction-robust changes the parameter update: it has no effect with --no-adapt"
        )


def interaction_robust_law(
    gamma_inv: np.ndarray,
    dt: float,
    *,
    plant_parameters: bool = True,
    rest_gain: Callable[[], np.ndarray] | None = None,
    rest_leakage: float = 0.0,
    first_moment: bool = False,
) -> FilteredGradientAdaptation:
    """The update of ``--interaction-robust`` (docs/tawe.md T24): the projected gradient on
    filtered Φ, ξ (:data:`INTERACTION_ROBUST`) on TAWE's 19 plant parameters (hand, damping:
    the first entries of θ when ``plant_parameters``, none for a frozen-hand θ), projected
    onto Θ of :func:`robust_projection` in the Γ⁻¹ metric; the other entries (the BMFLC
    amplitudes) take the unfiltered step with ``rest_gain`` and ``rest_leakage``
    (:class:`~iorac_mj.control.adaptation.FilteredGradientAdaptation`); ``first_moment``:
    Θ with the centre-of-mass rows (:func:`interaction_robust_projection`; tawe_wki's cases
    with the BMFLC). ``gamma_inv``: the
    study's Γ⁻¹ diagonal; ``dt``: the control period [s]."""
    n = N_PLANT_PARAMETERS if plant_parameters else 0
    return FilteredGradientAdaptation(
        gamma_inv,
        dt,
        INTERACTION_ROBUST,
        identified=np.arange(n),
        projection=interaction_robust_projection(n, first_moment) if n else None,
        rest_gain=rest_gain,
        rest_leakage=rest_leakage,
    )


def interaction_robust_record(interaction_robust: bool, bank_mu: float | None = None) -> dict[str, Any]:
    """metrics.json config entry ``interaction_robust_adaptation`` (only with the option);
    ``bank_mu``: tawe_wki's normalised BMFLC gain under the option (its leakage is T20's)."""
    if not interaction_robust:
        return {}
    out: dict[str, Any] = {
        "law": "projected gradient on low-pass filtered regressor and xi",
        **INTERACTION_ROBUST.as_dict(),
        "projection": dict(INTERACTION_ROBUST_BOUNDS),
        "compensator_rates": "rigid chain (J_c q̇_p)",
    }
    if bank_mu is not None:
        from iorac_mj.control.bmflc_robust import ROBUST_LEAKAGE

        out["bmflc_bank"] = {"mu": bank_mu, "leakage_per_s": ROBUST_LEAKAGE, "gain": "mu M_hat / (N dt^2)"}
        # the cases with the BMFLC add the centre-of-mass rows to Θ
        out["projection_with_bmflc"] = {**INTERACTION_ROBUST_BOUNDS, "com_box": INTERACTION_ROBUST_COM_BOX}
    return {"interaction_robust_adaptation": out}


def adaptation_record(config: TaweConfig) -> dict[str, Any]:
    """What metrics.json's config says about the update law (keys beside the study's, added with the robust update)."""
    out: dict[str, Any] = {"adaptation": config.adaptation}
    if config.adaptation == "robust":
        projection: dict[str, Any] = (
            dict(ROBUST_BOUNDS) if config.projection else {"set": "none (--no-projection)"}
        )
        out["robust_adaptation"] = {**RobustAdaptationConfig().as_dict(), "projection": projection}
    return out


def log_options(config: TaweConfig) -> dict[str, Any]:
    """The options the logs carry: the recorded config, the update law only when it is not
    the study's (so the default run's logs keep their bytes)."""
    d = recorded_fields(config)
    if config.adaptation == "study":
        d.pop("adaptation")
    if not config.interaction_robust:
        d.pop("interaction_robust")
    if config.projection:
        d.pop("projection", None)
    return d


class ClosureMonitor:
    """Recorder of the loop-closure error (largest weld and wrist-equality residuals and
    rates, :meth:`TawePlant.closure_error`) every ``every`` samples."""

    def __init__(self, every: int = 50):
        self.every = int(every)
        self.worst: dict[str, float] = {}

    def start(self, info) -> None:
        self.worst = {}

    def record(self, sample) -> None:
        if sample.index % self.every:
            return
        for key, value in sample.plant.closure_error().items():
            self.worst[key] = max(self.worst.get(key, 0.0), value)

    def finish(self, ok: bool, reason: str | None) -> None:
        pass


class InteractionRecorder:
    """Recorder of the attachment's interaction (:meth:`TawePlant.interaction` with the
    input held over the next step, ``u + disturbance``) every ``every`` samples: wrench
    (N×6, hand IMU2 frame), relative displacement (N×6), power (N)."""

    def __init__(self, every: int = 1):
        self.every = int(every)
        self.count = 0
        self.substeps = 1

    def start(self, info) -> None:
        n = (info.n_samples + self.every - 1) // self.every
        self.wrench = np.full((n, 6), np.nan)
        self.displacement = np.full((n, 6), np.nan)
        self.power = np.full(n, np.nan)
        self.count = 0
        self.substeps = int(info.plant.substeps)

    def record(self, sample) -> None:
        if sample.index % self.every:
            return
        s = sample.plant.interaction(np.asarray(sample.u, float) + np.asarray(sample.disturbance, float))
        k = self.count
        self.wrench[k] = s.wrench
        self.displacement[k] = s.displacement
        self.power[k] = s.power
        self.count = k + 1

    def finish(self, ok: bool, reason: str | None) -> None:
        self.wrench = self.wrench[: self.count]
        self.displacement = self.displacement[: self.count]
        self.power = self.power[: self.count]


#: the measured entries of :func:`interaction_metrics` (the rest describe the attachment)
INTERACTION_STATISTICS = (
    "force_rms",
    "force_peak",
    "force_axes_rms",
    "moment_rms",
    "moment_peak",
    "moment_axes_rms",
    "power_mean",
    "power_rms",
    "power_peak",
    "displacement_rms",
    "displacement_peak",
    "rotation_rms",
    "rotation_peak",
)


def interaction_metrics(rec: InteractionRecorder, attachment: tawe.Attachment) -> dict[str, Any]:
    """metrics.json ``interaction``: RMS and peak of the force and moment magnitudes
    (and per IMU2 axis), mean, RMS and peak |power|, work, RMS and peak of the relative
    translation and rotation angle of the attachment (docs/tawe.md T16.5)."""
    force = np.linalg.norm(rec.wrench[:, :3], axis=1)
    moment = np.linalg.norm(rec.wrench[:, 3:], axis=1)
    shift = np.linalg.norm(rec.displacement[:, :3], axis=1)
    angle = np.linalg.norm(rec.displacement[:, 3:], axis=1)
    power = rec.power

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(x**2))) if x.size else math.nan

    def peak(x: np.ndarray) -> float:
        return float(np.max(np.abs(x))) if x.size else math.nan

    return {
        "strap": attachment.strap,
        "stiffness": list(attachment.stiffness) if attachment.compliant else None,
        "damping": list(attachment.damping) if attachment.compliant else None,
        "misalignment_mm_deg": list(attachment.misalignment_mm_deg()),
        "substeps": rec.substeps,
        "frame": "hand IMU2 (site imu2); force on the hand, moment about the IMU2 origin",
        "force_rms": rms(force),
        "force_peak": peak(force),
        "force_axes_rms": [rms(rec.wrench[:, i]) for i in range(3)],
        "moment_rms": rms(moment),
        "moment_peak": peak(moment),
        "moment_axes_rms": [rms(rec.wrench[:, i]) for i in range(3, 6)],
        "power_mean": float(np.mean(power)) if power.size else math.nan,
        "power_rms": rms(power),
        "power_peak": peak(power),
        "displacement_rms": rms(shift),
        "displacement_peak": peak(shift),
        "rotation_rms": rms(angle),
        "rotation_peak": peak(angle),
        "units": {"force": "N", "moment": "N m", "power": "W", "displacement": "m", "rotation": "rad"},
    }


def run_one(
    config: TaweConfig,
    reference: Reference,
    *,
    recorders: Sequence[Recorder] = (),
    progress: bool = True,
) -> CaseResult:
    """Simulate IO-RAC (no WKI) on the true TAWE plant (scene model: same dynamics, with
    floor, light and camera for videos; CAD meshes from ``config.cad_meshes`` or
    $IORAC_MJ_CAD_MESHES). Case ``iorac``: the runner's arrays; ``info["closure"]``: the
    largest loop-closure errors."""
    att = config.attachment
    plant = tawe.TawePlant(scene=True, cad_meshes=config.cad_meshes, attachment=att)
    controller = build_controller(config, tawe.load())  # the rigid chain: the study's assumption
    arrays = ArrayRecorder(extras=("lyapunov",))
    closure = ClosureMonitor()
    interaction = InteractionRecorder()
    start = time.perf_counter()
    simulate(
        plant,
        controller,
        reference,
        control_every=2,
        recorders=share_arrays(arrays, [closure, interaction, *recorders]),
        name="tawe no_wki",
        true_parameters=true_parameters(),
        options=log_options(config),
        progress=progress,
    )
    wall = time.perf_counter() - start
    res = CaseResult(
        "iorac",
        {**arrays.result(), "interaction_wrench": interaction.wrench},
        wall_time=wall,
        info={"closure": dict(closure.worst), "interaction": interaction_metrics(interaction, att)},
    )
    res.metrics = run_metrics(res)
    if controller.inner.adaptation is not None:  # how often Θ's boundary was met
        key = "interaction_robust_adaptation" if config.interaction_robust else "robust_adaptation"
        res.metrics[key] = controller.inner.adaptation.diagnostics()
    a = res.arrays
    res.metrics["identifiable"] = tawe_report(
        a["t"],
        a["q"],
        a["qd"],
        a["p_hat"],
        initial_parameters(config),
        GAMMA,
        study_reference=true_parameters(),
    )
    return res


# --------------------------------------------------------------------------- metrics
def run_metrics(res: CaseResult) -> dict[str, Any]:
    a = res.arrays
    t = a["t"]
    err = a["q"][:, :2] - a["ref"]
    theta = a["p_hat"][-1]
    theta_true = true_parameters()
    return {
        "axes": ["q_RUD", "q_FE"],
        "tracking_error": {
            "whole_run": window_stats(err, np.ones_like(t, bool)),
            "after_10s": window_stats(err, t >= 10.0),
            "last_10_percent": window_stats(err, t >= 0.9 * t[-1]),
        },
        "max_abs_u_tawe": np.max(np.abs(a["u"][:, 2:]), axis=0).tolist(),
        "closure_max": res.info["closure"],
        "interaction": res.info["interaction"],
        "parameters": {
            n: {"estimate": float(e), "true": float(v)}
            for n, e, v in zip(a["p_names"], theta, theta_true, strict=False)
        },
        "wall_time_s": res.wall_time,
        "real_time_factor": float(t[-1] / res.wall_time) if res.wall_time > 0 else math.nan,
    }


# ------------------------------------------------------------------ attachment
def add_attachment_options(parser: argparse.ArgumentParser) -> None:
    """The attachment options of every TAWE experiment (docs/tawe.md T16)."""
    g = parser.add_argument_group("human–exoskeleton attachment (docs/tawe.md T16)")
    g.add_argument(
        "--strap",
        choices=tawe.STRAP_KINDS,
        default="rigid",
        help="rigid: the study's weld (default); compliant: a 6-DOF spring-damper strap",
    )
    k, b = tawe.DEFAULT_STRAP_STIFFNESS, tawe.DEFAULT_STRAP_DAMPING
    g.add_argument(
        "--strap-stiffness",
        metavar="KT,KR",
        default=None,
        help=f"compliant strap stiffness per translation [N/m] and rotation [N·m/rad] axis (default {k[0]:g},{k[1]:g})",
    )
    g.add_argument(
        "--strap-damping",
        metavar="BT,BR",
        default=None,
        help=f"compliant strap damping [N·s/m, N·m·s/rad] (default {b[0]:g},{b[1]:g})",
    )
    g.add_argument(
        "--misalignment",
        metavar="DX,DY,DZ,RX,RY,RZ",
        default=None,
        help="exoskeleton attachment frame at rest in the hand's IMU2 frame: offset [mm], rotation "
        "R_x R_y R_z [deg] (default 0; write --misalignment=-5,0,0,0,0,0 for a leading minus)",
    )


def add_interaction_robust_option(parser: argparse.ArgumentParser) -> None:
    """``--interaction-robust`` of every TAWE experiment (docs/tawe.md T24)."""
    parser.add_argument(
        "--interaction-robust",
        action="store_true",
        help="an update that stays stable on a compliant strap: the damping compensator on the rigid "
        "chain's rates, the gradient on 7-Hz low-pass filtered regressor and xi, projected onto a "
        "realisable hand and 0 <= b <= 0.2 (docs/tawe.md T24; default off: the study's law)",
    )


def attachment_from_args(args: argparse.Namespace) -> tawe.Attachment:
    """The :class:`~iorac_mj.robots.tawe.params.Attachment` of the parsed options (one-line
    ConfigError on bad values)."""
    return attachment_from_options(args.strap, args.strap_stiffness, args.strap_damping, args.misalignment)

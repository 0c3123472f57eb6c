"""The TAWE IO-RAC study without wrist kinematic identification (docs/tawe.md T9, docs/tawe.md T10, docs/tawe.md T12):
configuration, reference, gains, one run, metrics and the top rows of the paper's Fig. 6.

Run 1 of docs/tawe.md T12.2: 60 s, x₀ = 0 (the closed pose at q_p = 0), estimates 0, the true plant
state fed to the controller with the no-WKI parameter set, no tremor, disturbance or noise.
Reference: one ``numpy.random.default_rng(seed)``; two channels (RUD, FE), amplitude 0.4,
``linspace(0.2, 0.4, 10)`` Hz, the RUD channel and its derivatives × 0.5.

Attachment (docs/tawe.md T16, every TAWE experiment): ``--strap rigid|compliant``,
``--strap-stiffness KT,KR``, ``--strap-damping BT,BR``, ``--misalignment DX,DY,DZ,RX,RY,RZ``
(:func:`add_attachment_options`); the plant takes it, the controller keeps its rigid-chain
model. Every run records the interaction wrench (npz ``interaction_wrench``, N×6, hand IMU2
frame) and its summary (metrics.json ``interaction``, :func:`interaction_metrics`).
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

from iorac_mj import runtime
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
from iorac_mj.paths import CAD_MESHES_ENV, MJCF_DIR
from iorac_mj.robots import tawe
from iorac_mj.scenarios.identifiability import tawe_report
from iorac_mj.scenarios.metrics import window_stats
from iorac_mj.scenarios.tawe import (
    add_attachment_options,
    add_interaction_robust_option,
    attachment_from_args,
)
from iorac_mj.sim import (
    ArrayRecorder,
    ControlOutput,
    Measurement,
    Recorder,
    Reference,
    ReferenceSample,
    sample_count,
    simulate,
)
from iorac_mj.studies.base import (
    NOT_RECORDED,
    CaseResult,
    LogSetup,
    Study,
    Summary,
    check_run_length,
    compile_checked,
    fit_time_axis,
    legend_outside,
    recorded_fields,
    runner_bytes_per_sample,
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
    """What metrics.json's config says about the update law (new keys of issue 16)."""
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

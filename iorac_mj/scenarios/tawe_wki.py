"""The TAWE scenario with wrist kinematics identification, disturbance and tremor (docs/tawe.md T11,
T12, T14, T19, T20): the configuration (its defaults and validation, once), the signals of a
seed (reference, disturbance, tremor, IMU noise), the identification phase, the controller-side
models (:class:`WkiIORACModel` on the WKI EKF's estimates, :class:`FrozenHandModel`), the
simulated user, the BMFLC tremor models, a case's run and its metrics. The experiment
(:mod:`iorac_mj.studies.tawe_wki`) and the benchmark's tremor task build their runs from here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from iorac_mj.control.adaptation import (
    ADAPTATIONS,
    FilteredGradientAdaptation,
    RobustAdaptation,
    RobustAdaptationConfig,
)
from iorac_mj.control.bmflc import BMFLC_VARIANTS, BmflcRegressor, bmflc_control_terms
from iorac_mj.control.bmflc_robust import (
    ROBUST_LEAKAGE,
    ROBUST_MU,
    NormalisedBankGain,
)
from iorac_mj.control.iorac import IORACController, IORACGains, SeparateTerms
from iorac_mj.errors import ConfigError, SimulationError, UserError
from iorac_mj.estimation.imu_noise import (
    ORIGINAL_FROZEN_TIME,
    ORIGINAL_IDENTIFICATION_OFFSET,
    ImuNoise,
)
from iorac_mj.estimation.wki import WkiObserver, WkiSnapshot
from iorac_mj.interfaces import share_arrays
from iorac_mj.robots import tawe
from iorac_mj.scenarios.core import (
    CaseResult,
)
from iorac_mj.scenarios.metrics import Undefined
from iorac_mj.scenarios.tawe import (
    INTERACTION_STATISTICS,
    ROBUST_BOUNDS,
    InteractionRecorder,
    TaweTorqueController,
    check_interaction_robust,
    interaction_metrics,
    interaction_robust_law,
    robust_projection,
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
from iorac_mj.trajectories import HarmonicSignal, harmonic_reference, random_harmonic, read_reference_csv
from iorac_mj.tremor import TREMOR_MODELS, read_tremor_csv, tremor_torque

CASES = ("disturbance", "tremor_passive", "tremor_active")
#: case-name suffix of a case's frozen-hand baseline: the 19 hand and damping parameters
#: frozen at values with which the controller model equals the plant
#: (:func:`iorac_mj.robots.tawe.exact_parameters`), the BMFLC (if any) adapting
FROZEN_SUFFIX = "_frozen"
FROZEN_CASES = tuple(c + FROZEN_SUFFIX for c in CASES)
BMFLC_UPDATES = ("phi", "mapped")
#: ``--bmflc``: the regressor variants of control/bmflc.py and the robust bank (docs/tawe.md T20)
BMFLC_CHOICES = (*BMFLC_VARIANTS, "robust")
#: ``--tremor-model`` values, and "csv" for a ``--tremor`` file
TREMOR_SOURCES = (*TREMOR_MODELS, "csv")
#: the second seed entry of the generated tremor models' Generator ([seed, 16])
TREMOR_STREAM = 16
TIMESTEP = tawe.TIMESTEP
#: the normalised bank gain μ of the BMFLC under --interaction-robust (docs/tawe.md T24.5):
#: that law's estimated inertia runs 1.2–1.3x the true one, which scales the bank's loop
#: gain, and the strap takes margin; μ = 0.05 and 0.04 diverged on the strap, 0.03 ran
INTERACTION_ROBUST_MU = 0.03
TREMOR_BAND_HZ = (2.0, 7.0)
#: the wrist-model coefficient of the plant's two-joint wrist in the EKF's form (docs/tawe.md T2.3)
TRUE_CW = 0.5
WKI_EXTRAS = (
    "wki_q", "wki_qd", "wki_l11", "wki_l12", "wki_base_ypr", "wki_cw",
    "true_l11", "true_l12", "true_base_ypr", "true_cw",
)  # fmt: skip


# ---------------------------------------------------------------------------------------
# configuration and signals
# ---------------------------------------------------------------------------------------
#: the most BMFLC frequencies (2-7 Hz, 0.005 Hz apart): a finer bank resolves nothing a run
#: of any length can tell apart, and each frequency costs every tick
MAX_BMFLC_FREQUENCIES = 1001


def check_bmflc_frequencies(n: int) -> None:
    """The BMFLC bank's size: 2 to :data:`MAX_BMFLC_FREQUENCIES` lines (one-line ConfigError)."""
    if n < 2:
        raise ConfigError(f"--bmflc-frequencies: need at least 2, got {n}")
    if n > MAX_BMFLC_FREQUENCIES:
        raise ConfigError(
            f"--bmflc-frequencies: at most {MAX_BMFLC_FREQUENCIES} (the 2-7 Hz bank would be spaced "
            f"{5.0 / (n - 1):.2g} Hz apart, far below what a run resolves), got {n}"
        )


@dataclass(frozen=True)
class TaweWkiConfig:
    """Everything that changes the numbers (written into metrics.json)."""

    duration: float = 120.0
    identification: float = 30.0
    seed: int = 0
    noise_model: str = "advancing"
    noise: bool = True
    bmflc: str = "study"
    bmflc_update: str = "phi"
    gamma3: float = 10.0
    bmflc_frequencies: int = 16
    cases: tuple[str, ...] = CASES
    reference_csv: str | None = None
    #: the plant's human–exoskeleton attachment (misalignment in m, rad)
    attachment: tawe.Attachment = field(default_factory=tawe.Attachment)
    adaptation: str = "study"  # or "robust" (docs/tawe.md T19)
    tremor_model: str = "tones"  # fm, narrowband (docs/tawe.md T20.4), csv (tremor_csv)
    tremor_csv: str | None = None
    bmflc_mu: float = ROBUST_MU  # --bmflc robust: the normalised gain μ (docs/tawe.md T20.3)
    #: the interaction-robust update and rigid-chain compensator rates (docs/tawe.md T24)
    interaction_robust: bool = False
    #: robust update only: project the hand estimate onto a realisable hand (False: the
    #: ablation ``--no-projection``, as tawe_no_wki's, docs/tawe.md T19.4)
    projection: bool = True

    def __post_init__(self) -> None:
        check_interaction_robust(self.interaction_robust, self.adaptation)
        check_bmflc_frequencies(self.bmflc_frequencies)
        if not self.projection and self.adaptation != "robust":
            raise ConfigError("--no-projection applies to the robust update only (--adaptation robust)")
        if self.adaptation not in ADAPTATIONS:
            raise ConfigError(
                f"unknown adaptation {self.adaptation!r}; choose one of {', '.join(ADAPTATIONS)}"
            )
        if self.bmflc not in BMFLC_CHOICES:
            raise ConfigError(f"unknown BMFLC {self.bmflc!r}; choose one of {', '.join(BMFLC_CHOICES)}")
        if self.bmflc == "robust" and self.adaptation != "robust" and not self.interaction_robust:
            raise ConfigError(
                "--bmflc robust runs on the robust adaptation (its gain is normalised by the estimated "
                "inertia, which the study's law biases): drop --adaptation study (docs/tawe.md T20)"
            )
        if self.tremor_model not in TREMOR_SOURCES:
            raise ConfigError(
                f"unknown tremor model {self.tremor_model!r}; choose one of {', '.join(TREMOR_MODELS)}"
            )
        if self.bmflc_mu != ROBUST_MU and self.bmflc != "robust" and not self.interaction_robust:
            raise ConfigError(
                "--bmflc-mu sets the robust bank's gain: it needs --bmflc robust (or --interaction-robust)"
            )
        if not (math.isfinite(self.bmflc_mu) and self.bmflc_mu > 0):
            raise ConfigError(f"--bmflc-mu must be a positive number, got {self.bmflc_mu}")
        if (self.tremor_model == "csv") != (self.tremor_csv is not None):
            raise ConfigError("tremor model 'csv' goes with a tremor CSV file (--tremor) and only with one")


@dataclass
class Signals:
    """The protocol's random signals (docs/tawe.md T12.1), drawn in the original's order."""

    reference: HarmonicSignal
    tremor: HarmonicSignal
    disturbance: HarmonicSignal
    noise: ImuNoise


def draw_signals(seed: int) -> Signals:
    """Reference, tremor, disturbance, position noise, angle noise from one Generator."""
    rng = np.random.default_rng(seed)
    ref = random_harmonic(rng, 2, 0.4, np.linspace(0.2, 0.4, 10))
    tremor = random_harmonic(rng, 2, 0.2, np.linspace(3.0, 6.0, 7))
    disturbance = random_harmonic(rng, 2, 0.01, np.linspace(10.0, 10.0 * math.sqrt(5.0), 20))
    noise = ImuNoise.draw(rng)
    return Signals(ref, tremor, disturbance, noise)


def reference_samples(config: TaweWkiConfig, signals: Signals, n: int) -> Reference:
    """Reference (RUD × 0.5) for ``n`` samples, or the CSV's."""
    t = np.arange(n) * TIMESTEP
    if config.reference_csv is None:
        return harmonic_reference(signals.reference, t, scale=[0.5, 1.0])
    ref = read_reference_csv(config.reference_csv, dim=2, timestep=TIMESTEP, n_samples=n)
    if ref.disturbance is not None:
        raise UserError(
            f"{config.reference_csv}: tawe_wki generates its own tremor and disturbance; drop the w_* columns"
        )
    return ref


def run_noise(config: TaweWkiConfig, signals: Signals, phase: str) -> ImuNoise | None:
    """The IMU noise of a phase: identification at t + 120 s (the original's table offset);
    control runs advancing at t + 150 s (after the identification's samples) or frozen at
    150 s (original)."""
    if not config.noise:
        return None
    if phase == "identification":
        return signals.noise.with_model("advancing", time_offset=ORIGINAL_IDENTIFICATION_OFFSET)
    if config.noise_model == "original":
        return signals.noise.with_model("original", frozen_time=ORIGINAL_FROZEN_TIME)
    return signals.noise.with_model("advancing", time_offset=ORIGINAL_FROZEN_TIME)


# ---------------------------------------------------------------------------------------
# controllers
# ---------------------------------------------------------------------------------------
def wki_extras(observer: WkiObserver) -> dict[str, Any]:
    """EKF estimates and the true values they estimate (for arrays and MCAP)."""
    est = observer.last_estimate
    p = tawe.DEFAULT_PARAMETERS
    return {
        "wki_q": est.q_wrist,
        "wki_qd": est.qd_wrist,
        "wki_l11": est.l11,
        "wki_l12": est.l12,
        "wki_base_ypr": est.wrist_base_ypr,
        "wki_cw": est.c_w_estimate,
        "true_l11": np.array(p.l11),
        "true_l12": np.array(p.l12),
        "true_base_ypr": np.array(p.rf1_dev),
        "true_cw": TRUE_CW,
    }


class LoggingObserver(WkiObserver):
    """WkiObserver that keeps its last controller-state estimate."""

    def update(self, t, sensordata):
        self.last_estimate = super().update(t, sensordata)
        return self.last_estimate


class SimulatedUser:
    """The identification phase's user (docs/tawe.md T12.2 step 2): human torques from the true
    reduced model every plant step, TAWE torque 0; the EKF stepped on every second sample
    (the 250-Hz ticks)."""

    parameter_names: tuple[str, ...] = ()

    def __init__(self, observer: LoggingObserver):
        self.model = tawe.TaweIORACModel(tawe.DEFAULT_PARAMETERS)
        self.observer = observer
        self._k = 0
        self._extras: dict[str, Any] = {}

    @property
    def parameters(self) -> np.ndarray:
        return np.zeros(0)

    def reset(self, measurement: Measurement) -> None:
        self._k = 0

    def compute(self, measurement: Measurement, ref: ReferenceSample) -> ControlOutput:
        self.model.observe(measurement)
        terms = self.model.terms
        qp, qdp = measurement.q[:2], measurement.qd[:2]
        rhs = terms.M @ ref.rdd + terms.M @ ((ref.r - qp) + (ref.rd - qdp)) + terms.C @ qdp - terms.h
        u_h = np.linalg.solve(terms.inputs["human"], rhs)
        if self._k % 2 == 1:  # 0-based sample k odd = the spec's even 1-based index
            self.observer.update(measurement.t, measurement.sensors)
            self._extras = wki_extras(self.observer)
        self._k += 1
        u = np.array([u_h[0], u_h[1], 0.0, 0.0])
        return ControlOutput(u=u, u_feedback=np.zeros(4), extras=dict(self._extras))


class WkiIORACModel(SeparateTerms):
    """TAWE IO-RAC controller model (``tawe.TaweIORACModel``, WKI parameter set) fed by
    the WKI EKF, optionally with the BMFLC tremor model as 64 more parameters.

    ``compensation += B_h Φ(t)ᵀ p̂₃`` (docs/tawe.md T9, B_h the reduced human-input matrix);
    the BMFLC regressor rows are ``Φ(t)`` (``update="phi"``, the original) or ``Φ(t) B_hᵀ``
    (``"mapped"``)."""

    def __init__(
        self,
        observer: LoggingObserver,
        bmflc: BmflcRegressor | None,
        update: str,
        *,
        regressor_rotation: str = "hand",
        rigid_chain_rates: bool = False,
    ):
        self.base = tawe.TaweIORACModel(
            tawe.CONTROLLER_WKI, regressor_rotation=regressor_rotation, rigid_chain_rates=rigid_chain_rates
        )
        self.observer = observer
        self.bmflc = bmflc
        self.update = update
        names = tuple(self.base.parameter_names)
        if bmflc is not None:
            names += tuple(f"bmflc_{k}" for k in range(bmflc.n_parameters))
        self.parameter_names = names
        self._n_base = len(self.base.parameter_names)
        self.p3 = np.zeros(0 if bmflc is None else bmflc.n_parameters)
        self.phi = None

    def set_parameters(self, theta: np.ndarray) -> None:
        self.base.set_parameters(theta[: self._n_base])
        if self.bmflc is not None:
            self.p3 = np.asarray(theta[self._n_base :], float).copy()

    def observe(self, measurement: Measurement) -> tuple[np.ndarray, np.ndarray]:
        est = self.observer.update(measurement.t, measurement.sensors)
        tawe.apply_wrist_kinematics(self.base.model, est)
        q = np.concatenate((est.q_wrist, measurement.q[3:9]))
        qd = np.concatenate((est.qd_wrist, measurement.qd[3:9]))
        q_c, qd_c = self.base.observe(Measurement(measurement.t, q, qd, measurement.sensors))
        # damping compensator: true rates (T14.9); with rigid_chain_rates those the rigid
        # chain implies from the true wrist rates (the strap's relative motion left out)
        qd_true = np.asarray(measurement.qd, float)
        self.base.qd = self.base.Jc_study @ qd_true[:2] if self.base.rigid_chain_rates else qd_true.copy()
        if self.bmflc is not None:
            self.phi = self.bmflc(measurement.t)
        return q_c, qd_c

    def compensation(self, zeta: np.ndarray, zeta_dot: np.ndarray) -> np.ndarray:
        out = self.base.compensation(zeta, zeta_dot)
        if self.bmflc is not None:
            out = out + self.base.terms.inputs["human"] @ (self.phi.T @ self.p3)
        return out

    def regressor(self, zeta: np.ndarray, zeta_dot: np.ndarray) -> np.ndarray:
        rows = self.base.regressor(zeta, zeta_dot)
        if self.bmflc is None:
            return rows
        phi = self.phi @ self.base.terms.inputs["human"].T if self.update == "mapped" else self.phi
        return np.vstack((rows, phi))

    def control_terms(
        self, zeta: np.ndarray, zeta_dot: np.ndarray, xi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """The base model's fused terms plus the BMFLC share (same values as the separate
        methods)."""
        force, rows, xMx = self.base.control_terms(zeta, zeta_dot, xi)
        if self.bmflc is None:
            return force, rows, xMx
        Bh = self.base.human_input_matrix()
        force, rows = bmflc_control_terms(force, rows, self.phi, self.p3, Bh, self.update == "mapped")
        return force, rows, xMx

    def input_matrix(self) -> np.ndarray:
        return self.base.input_matrix()

    def mass_matrix(self) -> np.ndarray:
        return self.base.mass_matrix()

    def disturbance_jacobian(self) -> np.ndarray:
        return self.base.disturbance_jacobian()

    def identification_terms(
        self, theta: np.ndarray, qd: np.ndarray, acc: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The plant part for the robust law (:class:`~iorac_mj.control.adaptation.IdentificationModel`):
        the reduced model's force at ζ = q̇, ζ̇ = a without the BMFLC term, split into its
        θ-free part and the 19 plant rows (exact with ``regressor_rotation="hand_adjust"``)."""
        force, Y, _ = self.base.control_terms(qd, acc, qd)
        return force - Y.T @ np.asarray(theta, float)[: self._n_base], Y.copy()  # the model may reuse Y


class FrozenHandModel(WkiIORACModel):
    """:class:`WkiIORACModel` with the 19 hand and damping parameters frozen at
    ``theta_hand`` (the frozen-hand baseline): only the BMFLC amplitudes, if any, are
    adaptive parameters."""

    def __init__(
        self,
        observer: LoggingObserver,
        bmflc: BmflcRegressor | None,
        update: str,
        theta_hand: np.ndarray,
        *,
        regressor_rotation: str = "hand",
        rigid_chain_rates: bool = False,
    ):
        super().__init__(
            observer,
            bmflc,
            update,
            regressor_rotation=regressor_rotation,
            rigid_chain_rates=rigid_chain_rates,
        )
        n_hand = len(self.base.parameter_names)
        self.base.set_parameters(np.asarray(theta_hand, float))
        self.parameter_names = self.parameter_names[n_hand:]
        self._n_hand = n_hand

    def set_parameters(self, theta: np.ndarray) -> None:
        if self.bmflc is not None:
            self.p3 = np.asarray(theta, float).copy()

    def regressor(self, zeta: np.ndarray, zeta_dot: np.ndarray) -> np.ndarray:
        return super().regressor(zeta, zeta_dot)[self._n_hand :]

    def control_terms(
        self, zeta: np.ndarray, zeta_dot: np.ndarray, xi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        # the fused terms carry the 19 frozen rows too: Φ must match the BMFLC-only θ
        force, rows, xMx = super().control_terms(zeta, zeta_dot, xi)
        return force, rows[self._n_hand :], xMx


class TaweInputs(TaweTorqueController):
    """IO-RAC's two TAWE torques → the plant input ``[u_RUD, u_FE, u_w1, u_w2]`` (human 0),
    with the EKF estimates added to the extras."""

    def __init__(self, inner: IORACController, observer: LoggingObserver):
        super().__init__(inner)
        self.observer = observer

    def compute(self, measurement: Measurement, ref: ReferenceSample) -> ControlOutput:
        out = super().compute(measurement, ref)
        out.extras = {**out.extras, **wki_extras(self.observer)}
        return out


def gains(config: TaweWkiConfig, n_bmflc: int) -> IORACGains:
    """docs/tawe.md T9: c1 = 2, K1 = 4 I, K3 = 2 I, K2 = 2 K4 / c1, Γ1 = diag(1, 0.1×6, 1×3),
    Γ2 = 10 I₉, Γ3 = γ3 I₆₄; J_w = 0.5 Bᵀ; Δt = 4 ms."""
    gamma = np.concatenate(([1.0], [0.1] * 6, [1.0] * 3, [10.0] * 9, [config.gamma3] * n_bmflc))
    return IORACGains(
        K1=4.0 * np.eye(2),
        K3=2.0 * np.eye(2),
        c1=2.0,
        gamma_inv=gamma,
        dt=2 * TIMESTEP,
        disturbance_jacobian=lambda model: model.disturbance_jacobian(),
    )


# ---------------------------------------------------------------------------------------
# runs
# ---------------------------------------------------------------------------------------
def run_identification(
    config: TaweWkiConfig, signals: Signals, plant: tawe.TawePlant, progress: bool
) -> tuple[WkiSnapshot, CaseResult]:
    """Step 1 of the protocol: the simulated user tracks the reference with the EKF running;
    returns the EKF's final state (which starts every case) and the phase's arrays."""
    n = sample_count(config.identification, TIMESTEP)
    ref = reference_samples(config, signals, n)
    observer = LoggingObserver(plant.model, noise=run_noise(config, signals, "identification"))
    recorder = ArrayRecorder(every=2, extras=WKI_EXTRAS)
    interaction = InteractionRecorder(every=2)
    t0 = time.perf_counter()
    simulate(
        plant,
        SimulatedUser(observer),
        ref,
        control_every=1,
        recorders=[recorder, interaction],
        name="identification",
        options=log_options(config),
        progress=progress,
    )
    wall = time.perf_counter() - t0
    arrays = recorder.result()
    arrays["wki_state"] = observer.ekf.x.copy()
    arrays["interaction_wrench"] = interaction.wrench
    metrics = {**ekf_metrics(arrays), "interaction": interaction_metrics(interaction, config.attachment)}
    return observer.ekf.snapshot(), CaseResult("identification", arrays, metrics, wall)


def run_case(
    config: TaweWkiConfig,
    signals: Signals,
    plant: tawe.TawePlant,
    snapshot: WkiSnapshot,
    case: str,
    recorders: Sequence[Recorder],
    progress: bool,
    tremor: np.ndarray | None = None,
) -> CaseResult:
    """One 120-s case from rest, the EKF started from ``snapshot``; ``tremor`` (n, 2) [N·m]
    on the human inputs of the tremor cases (default :func:`tremor_for`). A ``<case>_frozen``
    case is ``<case>`` with the hand parameters frozen (:class:`FrozenHandModel`); when it
    diverges, its result holds the samples up to there and ``diverged_at_s``."""
    frozen = case.endswith(FROZEN_SUFFIX)
    case_kind = case.removesuffix(FROZEN_SUFFIX)
    n = sample_count(config.duration, TIMESTEP)
    base = reference_samples(config, signals, n)
    disturbance = np.zeros((n, 4))
    disturbance[:, 2:] = signals.disturbance.evaluate(base.t)
    if case_kind != "disturbance":
        disturbance[:, :2] = tremor_for(config, signals, base.t) if tremor is None else tremor
    ref = Reference(base.t, base.r, base.rd, base.rdd, disturbance)
    observer = LoggingObserver(plant.model, noise=run_noise(config, signals, "control"))
    observer.reset(snapshot)
    bmflc = None
    if case_kind == "tremor_active":
        variant = "study" if config.bmflc == "robust" else config.bmflc
        bmflc = BmflcRegressor(variant, frequencies_hz=np.linspace(2.0, 7.0, config.bmflc_frequencies))
    rotation = "hand_adjust" if config.adaptation == "robust" else "hand"
    n_bmflc = 0 if bmflc is None else bmflc.n_parameters
    rigid_rates = config.interaction_robust
    if frozen:
        model: WkiIORACModel = FrozenHandModel(
            observer,
            bmflc,
            config.bmflc_update,
            tawe.exact_parameters(),
            regressor_rotation=rotation,
            rigid_chain_rates=rigid_rates,
        )
        g = gains(config, n_bmflc)
        g = replace(g, gamma_inv=g.gamma_inv[len(model.base.parameter_names) :])
    else:
        model = WkiIORACModel(
            observer, bmflc, config.bmflc_update, regressor_rotation=rotation, rigid_chain_rates=rigid_rates
        )
        g = gains(config, n_bmflc)
    iorac = IORACController(model, g, adaptation=adaptation_law(config, model, g, frozen))
    controller = TaweInputs(iorac, observer)
    recorder = ArrayRecorder(extras=WKI_EXTRAS + ("xi", "lyapunov"))
    interaction = InteractionRecorder()
    t0 = time.perf_counter()
    diverged: SimulationError | None = None
    try:
        simulate(
            plant,
            controller,
            ref,
            recorders=share_arrays(recorder, [interaction, *recorders]),
            name=case,
            options=log_options(config),
            progress=progress,
        )
    except SimulationError as exc:
        if not frozen or recorder.count == 0:
            raise
        diverged = exc  # a baseline that diverges is a result: the row says where
    wall = time.perf_counter() - t0
    arrays = {**recorder.result(), "interaction_wrench": interaction.wrench}
    metrics = {
        **case_metrics(arrays, wall, config.duration),
        "interaction": interaction_metrics(interaction, config.attachment),
    }
    if iorac.adaptation is not None:  # how often Θ's boundary was met
        key = "interaction_robust_adaptation" if config.interaction_robust else "robust_adaptation"
        metrics[key] = iorac.adaptation.diagnostics()
    if diverged is not None:
        why = Undefined(f"the run diverged at t = {diverged.time:.3f} s")
        for key in ("rms_error", "max_error", "tremor_band_power"):
            metrics[key] = [why, why]
        # the interaction statistics of a diverged run measure the divergence, not the strap
        inter = metrics["interaction"]
        for key in INTERACTION_STATISTICS:
            inter[key] = [why] * len(inter[key]) if isinstance(inter[key], list) else why
        metrics["real_time_factor"] = diverged.time / wall if wall > 0 else why
        metrics["diverged_at_s"] = diverged.time
        metrics["diverged_reason"] = str(diverged)
    return CaseResult(case, arrays, metrics, wall)


# ---------------------------------------------------------------------------------------
# metrics
# ---------------------------------------------------------------------------------------
def tremor_band_power(err: np.ndarray, fs: float = 1.0 / TIMESTEP) -> np.ndarray:
    """Power of each column of ``err`` in the tremor band [rad²] (Welch PSD integrated)."""
    from scipy.signal import welch

    f, psd = welch(err, fs=fs, nperseg=min(4096, len(err)), axis=0)
    band = (f >= TREMOR_BAND_HZ[0]) & (f <= TREMOR_BAND_HZ[1])
    return np.trapezoid(psd[band], f[band], axis=0)


def case_metrics(a: dict[str, np.ndarray], wall: float, duration: float) -> dict[str, Any]:
    err = a["q"][:, :2] - a["ref"]
    return {
        "rms_error": np.sqrt(np.mean(err**2, axis=0)).tolist(),
        "max_error": np.max(np.abs(err), axis=0).tolist(),
        "tremor_band_power": tremor_band_power(err).tolist(),
        "wall_time_s": wall,
        "real_time_factor": duration / wall,
        **ekf_metrics(a),
    }


def ekf_metrics(a: dict[str, np.ndarray]) -> dict[str, Any]:
    """EKF errors at the end of a run: alignment angle [deg], displacements [mm], c_w."""
    from scipy.spatial.transform import Rotation

    est = Rotation.from_euler("ZYX", a["wki_base_ypr"][-1][::-1])
    true = Rotation.from_euler("ZYX", a["true_base_ypr"][-1][::-1])
    return {
        "ekf_alignment_error_deg": float(np.degrees((est.inv() * true).magnitude())),
        "ekf_l11_error_mm": float(1e3 * np.linalg.norm(a["wki_l11"][-1] - a["true_l11"][-1])),
        "ekf_l12_error_mm": float(1e3 * np.linalg.norm(a["wki_l12"][-1] - a["true_l12"][-1])),
        "ekf_cw": float(a["wki_cw"][-1]),
        "ekf_wrist_angle_rms_error": np.sqrt(np.nanmean((a["wki_q"] - a["q"][:, :3]) ** 2, axis=0)).tolist(),
    }


def config_dict(config: TaweWkiConfig) -> dict[str, Any]:
    d = asdict(config)
    d["cases"] = list(config.cases)
    return d


# ---------------------------------------------------------------------------------------
# the robust adaptation and BMFLC, the tremor models (docs/tawe.md T19, T20)
# ---------------------------------------------------------------------------------------
#: the options beyond the study's (robust designs, tremor models), with the values that leave a run as the study's
EXTENSION_DEFAULTS = {
    "adaptation": "study",
    "tremor_model": "tones",
    "tremor_csv": None,
    "bmflc_mu": ROBUST_MU,
    "projection": True,
}


def tremor_for(config: TaweWkiConfig, signals: Signals, t: np.ndarray) -> np.ndarray:
    """The tremor torque (len(t), 2) [N·m] of the tremor cases: the ``--tremor`` CSV, or the
    ``--tremor-model`` generated through ``numpy.random.default_rng([seed, 16])`` (the
    study's tones for ``tones``)."""
    if config.tremor_csv is not None:
        return read_tremor_csv(config.tremor_csv, n_samples=len(t), timestep=TIMESTEP)
    rng = np.random.default_rng([config.seed, TREMOR_STREAM])
    return tremor_torque(config.tremor_model, t, signals.tremor, rng, TIMESTEP)


def robust_law(
    config: TaweWkiConfig, model: WkiIORACModel, g: IORACGains, frozen: bool = False
) -> RobustAdaptation | None:
    """``--adaptation robust`` for a case (None for the study's law): the robust update on the
    19 plant parameters through the model's identification terms, the BMFLC rows (if any)
    with the study's gradient or, for ``--bmflc robust``, the normalised leaky bank update.
    A frozen-hand case has no plant parameters: only the bank's update is left (None when
    there is no robust bank)."""
    if config.adaptation != "robust":
        return None
    bank = model.bmflc is not None and config.bmflc == "robust"
    rest_gain = (
        NormalisedBankGain(model.mass_matrix, model.bmflc.n_freq, config.bmflc_mu, g.dt) if bank else None
    )
    if frozen:
        if not bank:
            return None
        return RobustAdaptation(
            g.gamma_inv,
            g.dt,
            model,
            RobustAdaptationConfig(kappa=0.0, alpha=0.0),
            identified=np.arange(0),
            rest_gain=rest_gain,
            rest_leakage=ROBUST_LEAKAGE,
        )
    return RobustAdaptation(
        g.gamma_inv,
        g.dt,
        model,
        identified=np.arange(len(model.base.parameter_names)),
        projection=robust_projection() if config.projection else None,
        rest_gain=rest_gain,
        rest_leakage=ROBUST_LEAKAGE if bank else 0.0,
    )


def adaptation_law(
    config: TaweWkiConfig, model: WkiIORACModel, g: IORACGains, frozen: bool = False
) -> RobustAdaptation | FilteredGradientAdaptation | None:
    """The case's parameter update (None: the study's gradient step): ``--interaction-robust``
    (:func:`~iorac_mj.scenarios.tawe.interaction_robust_law` on the 19 plant parameters, the
    BMFLC amplitudes with the study's step; a frozen-hand case has no plant parameters to
    adapt: the study's step on the BMFLC), else :func:`robust_law`."""
    if config.interaction_robust:
        rest_gain = None
        if model.bmflc is not None:
            rest_gain = NormalisedBankGain(model.mass_matrix, model.bmflc.n_freq, config.bmflc_mu, g.dt)
        return interaction_robust_law(
            g.gamma_inv,
            g.dt,
            plant_parameters=not frozen,
            rest_gain=rest_gain,
            rest_leakage=ROBUST_LEAKAGE if rest_gain is not None else 0.0,
            first_moment=model.bmflc is not None,
        )
    return robust_law(config, model, g, frozen)


def robust_design_record(config: TaweWkiConfig) -> dict[str, Any]:
    """metrics.json config entries of the robust designs (new keys)."""
    out: dict[str, Any] = {}
    if config.adaptation == "robust":
        out["robust_adaptation"] = {
            **RobustAdaptationConfig().as_dict(),
            "projection": dict(ROBUST_BOUNDS) if config.projection else {"set": "none (--no-projection)"},
            "regressor_rotation": "hand_adjust",
        }
    if config.bmflc == "robust":
        out["bmflc_robust"] = {"mu": config.bmflc_mu, "leakage_per_s": ROBUST_LEAKAGE, "band_hz": [2.0, 7.0]}
    return out


def log_options(config: TaweWkiConfig) -> dict[str, Any]:
    """The options the logs carry: :func:`config_dict` without the options beyond the study's left at
    their study values (so the default run's logs keep their bytes)."""
    d = config_dict(config)
    for key, default in EXTENSION_DEFAULTS.items():
        if d[key] == default:
            d.pop(key)
    if not config.interaction_robust:
        d.pop("interaction_robust")
    return d

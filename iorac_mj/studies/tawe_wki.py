"""TAWE with wrist kinematics identification and tremor suppression (paper Fig. 6, panels 4–6).

    python -m experiments.tawe_wki --help

Protocol (docs/tawe.md T12.2):

1. identification phase (``--identification``, 30 s): a simulated user tracks the first
   seconds of the reference with the human inputs (``u_h = B_h⁻¹ [M̄ r̈ + M̄((r − q_p) +
   (ṙ − q̇_p)) + C̄ q̇_p − h̄]``, true parameters, every plant step), TAWE torque 0, the WKI
   EKF running at 250 Hz on the noisy IMUs;
2. three control runs (``--duration``, 120 s) from rest at q = 0, each with the EKF state
   at the end of step 1 and IO-RAC estimates at 0: (a) ``disturbance`` (TAWE disturbance
   only), (b) ``tremor_passive`` (+ tremor torque on the human inputs), (c) ``tremor_active``
   (+ the BMFLC tremor model among IO-RAC's adaptive parameters);
3. optionally (``--frozen-baseline`` or ``--cases ..._frozen``) each case again with the
   19 hand and damping parameters frozen at values that make the controller model exact
   (docs/tawe.md T17), the BMFLC adapting: the baseline that separates the adaptation's
   own error from the rest. A frozen case that diverges is reported, not fatal.

The controller sees the EKF: wrist angles κ, IMU-gyro rates, the estimated l11, l12 and
wrist-base alignment written into its own MuJoCo model each tick; exo joints exact; the
damping compensator uses the true rates (docs/tawe.md T10, docs/tawe.md T14.9).

Options that change numerics: ``--noise-model`` (advancing: the noise keeps evolving;
original: frozen at its last table sample during the 120-s runs, docs/tawe.md T14.2), ``--bmflc``
(study: ``sin(ω_i t), cos(ω_i t)``; original: time-free constants, docs/tawe.md T14.1),
``--bmflc-update`` (phi: ``p̂₃ −= Δt Γ3 Φ ξ`` as the original; mapped: ``Φ B_hᵀ ξ``,
consistent with the ``B_h Φᵀ p̂₃`` term of the law), ``--gamma3``, ``--bmflc-frequencies``
(16 in the study: a 1/3-Hz grid that misses the tremor's 3.5, 4.5 and 5.5 Hz components),
``--no-noise``; the attachment options of every TAWE experiment (``--strap``,
``--strap-stiffness``, ``--strap-damping``, ``--misalignment``, docs/tawe.md T16: the plant's,
the controllers keep the rigid chain).

The wrist-model coefficient c_w of the EKF is estimated and logged; the controller's own
MuJoCo model keeps its native two-joint wrist (joint equalities), so the c_w-dependent
constraint row of the original's controller (docs/tawe.md T11, docs/tawe.md T14.4) has no counterpart here.

Outputs in ``--out``: ``identification.npz``, ``<case>.npz`` (runner arrays + EKF
estimates ``wki_*`` and true values ``true_*`` + ``interaction_wrench``), ``<case>.mcap`` (unless ``--no-mcap``;
EKF estimates and truths in /control diagnostics), ``<case>.mp4`` (``--video``),
``metrics.json``, figures ``fig6_errors.png``, ``wki_estimates.png``,
``tremor_spectrum.png``.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from iorac_mj import runtime
from iorac_mj.control.adaptation import (
    ADAPTATIONS,
    FilteredGradientAdaptation,
    RobustAdaptation,
    RobustAdaptationConfig,
)
from iorac_mj.control.bmflc import BMFLC_VARIANTS, BmflcRegressor, bmflc_control_terms
from iorac_mj.control.bmflc_robust import (
    ROBUST_FREQUENCIES_HZ,
    ROBUST_LEAKAGE,
    ROBUST_MU,
    NormalisedBankGain,
)
from iorac_mj.control.iorac import IORACController, IORACGains, SeparateTerms
from iorac_mj.errors import ConfigError, SimulationError, UserError
from iorac_mj.estimation.imu_noise import (
    NOISE_MODELS,
    ORIGINAL_FROZEN_TIME,
    ORIGINAL_IDENTIFICATION_OFFSET,
    ImuNoise,
)
from iorac_mj.estimation.wki import WkiObserver, WkiSnapshot
from iorac_mj.interfaces import share_arrays
from iorac_mj.paths import CAD_MESHES_ENV, MJCF_DIR
from iorac_mj.robots import tawe
from iorac_mj.scenarios.metrics import Undefined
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
from iorac_mj.studies.tawe import (
    INTERACTION_STATISTICS,
    ROBUST_BOUNDS,
    InteractionRecorder,
    TaweTorqueController,
    add_attachment_options,
    add_interaction_robust_option,
    attachment_from_args,
    check_interaction_robust,
    interaction_arrow,
    interaction_metrics,
    interaction_note,
    interaction_robust_law,
    interaction_robust_record,
    robust_projection,
)
from iorac_mj.trajectories import HarmonicSignal, harmonic_reference, random_harmonic, read_reference_csv
from iorac_mj.tremor import TREMOR_MODELS, read_tremor_csv, tremor_torque

PROG = "tawe_wki"
DESCRIPTION = __doc__.splitlines()[0]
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
#: the second seed entry of the generated tremor models' Generator ([seed, 16], issue 16)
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

    def __post_init__(self) -> None:
        check_interaction_robust(self.interaction_robust, self.adaptation)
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
# issue 16: robust adaptation and BMFLC, tremor models (docs/tawe.md T19, T20)
# ---------------------------------------------------------------------------------------
#: the options issue 16 added, with the values that leave a run as the study's
ISSUE16_DEFAULTS = {"adaptation": "study", "tremor_model": "tones", "tremor_csv": None, "bmflc_mu": ROBUST_MU}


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
        projection=robust_projection(),
        rest_gain=rest_gain,
        rest_leakage=ROBUST_LEAKAGE if bank else 0.0,
    )


def adaptation_law(
    config: TaweWkiConfig, model: WkiIORACModel, g: IORACGains, frozen: bool = False
) -> RobustAdaptation | FilteredGradientAdaptation | None:
    """The case's parameter update (None: the study's gradient step): ``--interaction-robust``
    (:func:`~iorac_mj.studies.tawe.interaction_robust_law` on the 19 plant parameters, the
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


def issue16_record(config: TaweWkiConfig) -> dict[str, Any]:
    """metrics.json config entries of the robust designs (new keys)."""
    out: dict[str, Any] = {}
    if config.adaptation == "robust":
        out["robust_adaptation"] = {
            **RobustAdaptationConfig().as_dict(),
            "projection": dict(ROBUST_BOUNDS),
            "regressor_rotation": "hand_adjust",
        }
    if config.bmflc == "robust":
        out["bmflc_robust"] = {"mu": config.bmflc_mu, "leakage_per_s": ROBUST_LEAKAGE, "band_hz": [2.0, 7.0]}
    return out


def log_options(config: TaweWkiConfig) -> dict[str, Any]:
    """The options the logs carry: :func:`config_dict` without the issue-16 options left at
    their study values (so the default run's logs keep their bytes)."""
    d = config_dict(config)
    for key, default in ISSUE16_DEFAULTS.items():
        if d[key] == default:
            d.pop(key)
    if not config.interaction_robust:
        d.pop("interaction_robust")
    return d


# ---------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------
def figures(
    config: TaweWkiConfig, ident: CaseResult, results: Sequence[CaseResult], out: runtime.OutputDir
) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    titles = {
        "disturbance": "(4) disturbance",
        "tremor_passive": "(5) tremor + disturbance, passive",
        "tremor_active": f"(6) tremor + disturbance, BMFLC ({config.bmflc})",
    }
    for c in CASES:
        titles[c + FROZEN_SUFFIX] = titles[c] + ", hand parameters frozen at exact values"
    for r in results:
        if "diverged_at_s" in r.metrics:
            titles[r.name] += f" (diverged at {r.metrics['diverged_at_s']:.2f} s)"
    fig, axes = plt.subplots(
        len(results), 1, figsize=(10, 2.6 * len(results)), sharex=True, squeeze=False, constrained_layout=True
    )
    longest = max((r.arrays["t"] for r in results), key=len)  # shared axis: a diverged case is shorter
    for ax, res in zip(axes[:, 0], results, strict=False):
        a = res.arrays
        err = a["q"][:, :2] - a["ref"]
        ax.plot(a["t"], err[:, 0], lw=0.6, label="RUD")
        ax.plot(a["t"], err[:, 1], lw=0.6, label="FE")
        ax.set_ylabel("q − r [rad]")
        ax.set_title(titles[res.name], fontsize=9)
        legend_outside(ax)
        fit_time_axis(ax, longest)
    axes[-1, 0].set_xlabel("t [s]")
    written.append(runtime.save_figure_atomic(fig, out.file("figures/fig6_errors.png")))

    # EKF estimates against truth: identification, then the first control case
    follow = results[0].arrays
    t_all = np.concatenate((ident.arrays["t"], ident.arrays["t"][-1] + follow["t"]))
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True, constrained_layout=True)
    for ax, key, label, scale in (
        (axes[0], "base_ypr", "wrist base YPR [deg]", 180 / math.pi),
        (axes[1], "l11", "l11 [mm]", 1e3),
        (axes[2], "l12", "l12 [mm]", 1e3),
    ):
        est = np.concatenate((ident.arrays[f"wki_{key}"], follow[f"wki_{key}"])) * scale
        true = np.concatenate((ident.arrays[f"true_{key}"], follow[f"true_{key}"])) * scale
        for i in range(3):
            (line,) = ax.plot(t_all, est[:, i], lw=0.8, label=f"est {'xyz'[i]}")
            ax.plot(t_all, true[:, i], "--", color=line.get_color(), lw=0.8, label=f"true {'xyz'[i]}")
        ax.set_ylabel(label)
        legend_outside(ax, ncol=2)
    cw = np.concatenate((ident.arrays["wki_cw"], follow["wki_cw"]))
    axes[3].plot(t_all, cw, lw=0.8, label="c_w estimate")
    axes[3].axhline(TRUE_CW, ls="--", color="k", lw=0.8, label="two-joint wrist (0.5)")
    axes[3].set_ylabel("c_w [-]")
    legend_outside(axes[3])
    for ax in axes:
        ax.axvline(ident.arrays["t"][-1], color="grey", lw=0.6)
        fit_time_axis(ax, t_all)
    axes[-1].set_xlabel(f"t [s] (identification, then run '{results[0].name}'; dashed: true)")
    written.append(runtime.save_figure_atomic(fig, out.file("figures/wki_estimates.png")))

    by_name = {r.name: r for r in results}
    if "tremor_passive" in by_name and "tremor_active" in by_name:
        from scipy.signal import welch

        fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), constrained_layout=True)
        top = np.zeros(2)
        low = np.full(2, np.inf)
        spectra = ["tremor_passive", "tremor_active"]
        spectra += [c for c in FROZEN_CASES[1:] if c in by_name and "diverged_at_s" not in by_name[c].metrics]
        for name in spectra:
            a = by_name[name].arrays
            err = a["q"][:, :2] - a["ref"]
            f, psd = welch(err, fs=1.0 / TIMESTEP, nperseg=min(4096, len(err)), axis=0)
            shown = f <= 10.0
            top = np.maximum(top, psd[shown].max(axis=0))
            for i, ax in enumerate(axes):
                positive = psd[shown, i][psd[shown, i] > 0]
                low[i] = min(low[i], positive.min()) if positive.size else low[i]
                ax.semilogy(
                    f[shown], psd[shown, i], lw=0.8, label=name, ls="--" if name in FROZEN_CASES else "-"
                )
        for i, ax in enumerate(axes):
            if top[i] > 0:  # the run's range, down to 12 decades below its peak (float noise)
                ax.set_ylim(max(low[i], top[i] * 1e-12) / 2, top[i] * 3)
            ax.axvspan(*TREMOR_BAND_HZ, color="0.9")
            ax.set_xlim(0, 10)
            ax.set_xlabel("f [Hz]")
            ax.set_ylabel("PSD of q − r [rad²/Hz]")
            ax.set_title(("RUD", "FE")[i], fontsize=9)
        legend_outside(axes[1])
        written.append(runtime.save_figure_atomic(fig, out.file("figures/tremor_spectrum.png")))
    return written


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
    default_duration = 120.0
    default_seed = 0

    def add_options(self, parser: argparse.ArgumentParser) -> None:
        p = parser
        p.add_argument(
            "--identification",
            type=runtime.positive_float,
            default=30.0,
            help="duration of the identification phase [s] (default 30)",
        )
        p.add_argument(
            "--noise-model",
            choices=NOISE_MODELS,
            default="advancing",
            help="IMU noise in the control runs: advancing (default) or original (frozen, docs/tawe.md T14.2)",
        )
        p.add_argument("--no-noise", action="store_true", help="no IMU noise at all")
        p.add_argument(
            "--bmflc",
            choices=BMFLC_CHOICES,
            default="study",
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
            default="phi",
            help="BMFLC update: phi (Φ ξ, as the original) or mapped (Φ B_hᵀ ξ)",
        )
        p.add_argument(
            "--gamma3",
            type=runtime.positive_float,
            default=10.0,
            help="BMFLC adaptation gain Γ3 (default 10)",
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
            default=",".join(CASES),
            help=f"comma-separated subset of {', '.join(CASES)} (<case>_frozen: that case with the hand "
            "and damping parameters frozen at values that make the model exact)",
        )
        p.add_argument(
            "--frozen-baseline",
            action="store_true",
            help="also run each case with the hand and damping parameters frozen (cases <case>_frozen)",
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
        if args.bmflc_frequencies < 2:
            raise ConfigError(f"--bmflc-frequencies: need at least 2, got {args.bmflc_frequencies}")
        if args.bmflc_frequencies > MAX_BMFLC_FREQUENCIES:
            raise ConfigError(
                f"--bmflc-frequencies: at most {MAX_BMFLC_FREQUENCIES} (the 2-7 Hz bank would be spaced "
                f"{5.0 / (args.bmflc_frequencies - 1):.2g} Hz apart, far below what a run resolves), "
                f"got {args.bmflc_frequencies}"
            )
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
                **issue16_record(config),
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

"""The benchmark's tasks: the scenarios as fixed problems a controller is scored on.

A task builds, for a seed, the plant, the reference and the disturbance with the scenario
layer (:mod:`iorac_mj.scenarios.arm4d`, :mod:`~iorac_mj.scenarios.tawe`,
:mod:`~iorac_mj.scenarios.tawe_wki`, :mod:`~iorac_mj.scenarios.wam`, the code the experiments
run), builds its baseline controllers with the same builders, runs any controller through the one runner
(:func:`iorac_mj.sim.simulate`) with the study's timing, and scores the run:

* every task: ``tracking_rms`` and ``tracking_rms_last10`` (RMS of q − r over the tracked
  coordinates, whole run and last 10 % of it) [rad], ``effort_rms`` (RMS of the
  controller's input over the actuated inputs, disturbance excluded) [N m];
* where the plant has torque limits (WAM): ``saturation``, the control ticks with an input
  at its limit, and the study's ``tae`` [rad];
* Arm4D: ``param_error`` of the identifiable parameters and ``com_error`` (adaptive
  controllers with the study's parameter vector);
* TAWE tremor: ``tremor_band_power`` (2–7 Hz error power) [rad²] and its reduction against
  IO-RAC without tremor model, per axis;
* where the controller estimates the state (the baselines' EKFs): ``estimator_rms`` [rad];
* TAWE: the human–exoskeleton interaction at every sample (:class:`iorac_mj.scenarios.tawe.InteractionRecorder`,
  summarised by :func:`~iorac_mj.scenarios.tawe.interaction_metrics`): ``interaction_force_rms``
  and ``_peak`` [N], ``interaction_moment_rms`` and ``_peak`` [N m] (magnitudes, on the hand,
  IMU2 frame), ``displacement_rms`` and ``_peak`` [m] of the attachment's relative
  translation (also ``rotation_rms``, ``rotation_peak`` [rad], ``interaction_power_rms`` [W]).

The TAWE tasks take an attachment (:meth:`Task.with_attachment`, the benchmark's
``--strap``, ``--strap-stiffness``, ``--strap-damping``, ``--misalignment``): the plant's,
the controllers keep the study's rigid-chain model. It is an option of the run, not a task
of the registry, so that any stiffness and misalignment can be scored on the same task
(the leaderboard records it).

:data:`TASKS` is the registry; a new task subclasses :class:`Task`. What a user's
controller factory is given is a :class:`TaskInfo`.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from iorac_mj.errors import ConfigError, UserError
from iorac_mj.interfaces import Controller, Measurement, Plant, Recorder, Reference, Sample
from iorac_mj.robots import arm4d
from iorac_mj.scenarios import arm4d as arm4d_scenario
from iorac_mj.scenarios import registry
from iorac_mj.scenarios import tawe as tawe_scenario
from iorac_mj.scenarios.core import Scenario
from iorac_mj.sim import sample_count

__all__ = [
    "METRICS",
    "TASKS",
    "BuiltController",
    "Metric",
    "TaskScenario",
    "Task",
    "TaskInfo",
    "load_factory",
    "run_job",
]


# ---------------------------------------------------------------------------------------
# What a controller is given, and what a run is scored on
# ---------------------------------------------------------------------------------------
@dataclass
class TaskInfo:
    """What a user's controller factory gets: ``FACTORY(task)``.

    Attributes:
        name: the task (``arm4d_link34``, ...).
        robot: ``arm4d``, ``tawe`` or ``wam``.
        seed: the seed of this run's reference and disturbance.
        duration: simulated time [s].
        timestep: plant step h [s].
        control_every: controller period in plant steps (``compute`` is called every
            ``control_every`` samples, the input held in between).
        model: the controller-side MuJoCo model (the studies' controllers use the same;
            a fresh copy per run, yours to change).
        n_inputs: length of the input vector ``compute`` returns (the plant's inputs).
        coordinate_names: names of ``measurement.q`` entries.
        input_names: names of the inputs.
        reference_dim: length of ``ref.r``; it tracks ``measurement.q[:reference_dim]``.
        actuated: indices of the inputs the controller drives; the others must stay 0
            (TAWE: inputs 0 and 1 are the human's wrist torques).
        torque_limits: per-input limit [N m] the plant clips to, or ``None``.
    """

    name: str
    robot: str
    seed: int
    duration: float
    timestep: float
    control_every: int
    model: mujoco.MjModel
    n_inputs: int
    coordinate_names: tuple[str, ...]
    input_names: tuple[str, ...]
    reference_dim: int
    actuated: tuple[int, ...]
    torque_limits: np.ndarray | None = None

    @property
    def control_dt(self) -> float:
        """Control period [s]."""
        return self.timestep * self.control_every


@dataclass(frozen=True)
class Metric:
    """A scored quantity: its label and unit in the tables, which way is better."""

    label: str
    unit: str
    better: str  # "lower" or "higher"
    description: str


METRICS: dict[str, Metric] = {
    "tracking_rms": Metric(
        "tracking RMS", "rad", "lower", "RMS of q − r over the run and the tracked coordinates"
    ),
    "tracking_rms_last10": Metric(
        "tracking RMS, last 10 %", "rad", "lower", "the same over the last 10 % of the run"
    ),
    "effort_rms": Metric(
        "torque RMS", "N m", "lower", "RMS of the controller's input over the run and the actuated inputs"
    ),
    "saturation": Metric("saturated ticks", "", "lower", "control ticks with an input at its torque limit"),
    "tae": Metric("TAE", "rad", "lower", "sum over the joints of the mean |r − q| (the WAM study's measure)"),
    "param_error": Metric(
        "parameter error",
        "",
        "lower",
        "‖θ̂ − θ*‖ of the identifiable parameters at the end: link 4 all seven (kg, kg m²), links 3 "
        "and 4 the three inertia combinations of the paper's Eq. 22 (kg m²)",
    ),
    "com_error": Metric(
        "COM error", "m", "lower", "largest |d̂ − d| of the unknown bodies' centres of mass at the end"
    ),
    "tremor_band_power": Metric(
        "tremor-band power", "rad²", "lower", "2–7 Hz power of q − r (Welch PSD), RUD + FE"
    ),
    "tremor_reduction_rud": Metric(
        "tremor reduction RUD",
        "×",
        "higher",
        "band power of IO-RAC without tremor model ÷ this controller's (RUD)",
    ),
    "tremor_reduction_fe": Metric("tremor reduction FE", "×", "higher", "the same for FE"),
    "estimator_rms": Metric(
        "estimator RMS",
        "rad",
        "lower",
        "RMS error of the controller's state estimate (TAWE: the WKI EKF's wrist angles; WAM: the joint-1 EKF)",
    ),
    "interaction_force_rms": Metric(
        "interaction force RMS",
        "N",
        "lower",
        "RMS of the magnitude of the force the exoskeleton applies to the hand (TAWE, every sample)",
    ),
    "interaction_force_peak": Metric("interaction force peak", "N", "lower", "its largest value"),
    "interaction_moment_rms": Metric(
        "interaction moment RMS",
        "N m",
        "lower",
        "RMS of the magnitude of the moment the exoskeleton applies to the hand, about its IMU2 origin",
    ),
    "interaction_moment_peak": Metric("interaction moment peak", "N m", "lower", "its largest value"),
    "displacement_rms": Metric(
        "attachment displacement RMS",
        "m",
        "lower",
        "RMS of the translation of the exoskeleton's attachment frame from its rest frame on the hand",
    ),
    "displacement_peak": Metric("attachment displacement peak", "m", "lower", "its largest value"),
}

#: the interaction scores of the TAWE tasks: score → key of scenarios.tawe.interaction_metrics
INTERACTION_SCORES = {
    "interaction_force_rms": "force_rms",
    "interaction_force_peak": "force_peak",
    "interaction_moment_rms": "moment_rms",
    "interaction_moment_peak": "moment_peak",
    "displacement_rms": "displacement_rms",
    "displacement_peak": "displacement_peak",
    "rotation_rms": "rotation_rms",
    "rotation_peak": "rotation_peak",
    "interaction_power_rms": "power_rms",
}
#: the interaction columns of the TAWE tasks' leaderboards
INTERACTION_METRICS = tuple(m for m in INTERACTION_SCORES if m in METRICS)


@dataclass
class TaskScenario(Scenario):
    """One seed of a task, built in the worker: the scenario's run
    (:class:`iorac_mj.scenarios.core.Scenario`: plant, reference with the disturbance,
    timing, θ*, the scenario's own objects in ``context``) and what the controller
    factory is given (``info``)."""

    info: TaskInfo | None = None

    @classmethod
    def of(cls, scenario: TaskScenario, info: TaskInfo) -> TaskScenario:
        """``scenario`` with the task's ``info``."""
        fields = {f.name: getattr(scenario, f.name) for f in dataclasses.fields(Scenario)}
        return cls(**fields, info=info)


@dataclass
class BuiltController:
    """A controller and, for estimators that filter every plant sample, the runner's
    ``observe`` callback."""

    controller: Controller
    observe: Callable[[Measurement], None] | None = None


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else math.nan


def _nan_rms(x: np.ndarray) -> float:
    """RMS of the finite entries (an estimate is NaN before the controller's first tick)."""
    x = np.asarray(x, float)
    return _rms(x[np.isfinite(x)])


def _option_value(name: str, value: Any, type_name: str) -> Any:
    """``value`` (text from the command line, or already typed) as the field's type."""
    if not isinstance(value, str):
        return value
    text = value.strip()
    if type_name.startswith("bool"):
        if text.lower() not in ("true", "false"):
            raise ConfigError(f"option {name}: true or false, got {value!r}")
        return text.lower() == "true"
    for kind in ("int", "float"):
        if type_name.startswith(kind):
            try:
                return int(text) if kind == "int" else float(text)
            except ValueError:
                raise ConfigError(f"option {name}: a number, got {value!r}") from None
    return text


class HumanInputGuard:
    """Recorder that stops a run whose controller drives inputs outside ``actuated``."""

    def __init__(self, info: TaskInfo):
        self.free = np.array([i for i in range(info.n_inputs) if i not in info.actuated], int)
        self.names = [info.input_names[i] for i in self.free]

    def start(self, info) -> None:
        pass

    def record(self, sample: Sample) -> None:
        if self.free.size and np.any(sample.u[self.free] != 0.0):
            raise ConfigError(
                f"the controller drives {', '.join(self.names)}: the task's controller must leave them 0"
            )

    def finish(self, ok: bool, reason: str | None) -> None:
        pass


# ---------------------------------------------------------------------------------------
# Tasks
# ---------------------------------------------------------------------------------------
class Task:
    """A benchmark task (subclass it to add one to :data:`TASKS`).

    Attributes:
        name, robot, description: what the tables show.
        duration, quick_duration: simulated time of a run [s], normal and ``--quick``.
        baselines: the project's controllers scored on it (names for :meth:`baseline`).
        metrics: the leaderboard's columns, in order.
        reference_controller: the baseline that ratios (reductions) refer to.
        cost: CPU seconds per simulated second, roughly (to start the long runs first).
        takes_attachment: the task's plant takes a human–exoskeleton attachment
            (:meth:`with_attachment`; TAWE).
    """

    name: str
    robot: str
    description: str
    duration: float
    quick_duration: float
    baselines: tuple[str, ...]
    metrics: tuple[str, ...] = ("tracking_rms", "tracking_rms_last10", "effort_rms")
    reference_controller: str | None = None
    cost: float = 0.1
    takes_attachment: bool = False

    def run_duration(self, quick: bool) -> float:
        return self.quick_duration if quick else self.duration

    def with_attachment(self, attachment: Any) -> Task:
        """This task with the plant's human–exoskeleton attachment ``attachment`` (a
        :class:`~iorac_mj.robots.tawe.Attachment`), a copy; tasks without one
        (``takes_attachment`` False) refuse."""
        raise ConfigError(f"{self.name}: the task has no human–exoskeleton attachment (TAWE tasks only)")

    def with_interaction_robust(self, on: bool = True) -> Task:
        """This task with its IO-RAC baselines on the ``--interaction-robust`` update
        (docs/tawe.md T24), a copy; tasks without a strap (``takes_attachment`` False) refuse."""
        raise ConfigError(f"{self.name}: --interaction-robust is an option of the TAWE tasks only")

    #: the scenario options the task takes (``bench --option NAME=VALUE``): fields of its
    #: scenario's configuration, named as the experiments name them
    option_names: tuple[str, ...] = ()
    #: the options given (:meth:`with_options`)
    options: Mapping[str, Any] = {}

    #: the scenario's configuration class (the options' types)
    config_class: Any = None

    def with_options(self, options: Mapping[str, Any], *, check: bool = True) -> Task:
        """This task with the scenario options ``options`` (a copy): text values converted to
        the configuration field's type (``true``/``false`` for a flag, numbers), and with
        ``check`` the values validated by building the scenario once (a job's options were
        checked by the command before it started); an option it does not take is one
        ConfigError."""
        unknown = sorted(set(options) - set(self.option_names))
        if unknown:
            takes = ", ".join(self.option_names) or "none"
            raise ConfigError(f"{self.name}: no option {', '.join(unknown)} (it takes: {takes})")
        types = {f.name: str(f.type) for f in dataclasses.fields(self.config_class)} if options else {}
        task = copy.copy(self)
        task.options = {k: _option_value(k, v, types[k]) for k, v in options.items()}
        if check:
            task.scenario(0, quick=True)  # the scenario's own validation, one line
        return task

    def scenario(self, seed: int, quick: bool) -> TaskScenario:
        """The plant, reference and disturbance of ``seed``."""
        raise NotImplementedError

    def baseline(self, name: str, scenario: TaskScenario) -> BuiltController:
        """The baseline controller ``name`` for ``scenario``."""
        raise NotImplementedError

    def recorders(self, scenario: TaskScenario) -> list[Recorder]:
        """Recorders besides the arrays (e.g. the plant's true state)."""
        return [HumanInputGuard(scenario.info)]

    def run(self, scenario: TaskScenario, built: BuiltController, label: str) -> dict[str, np.ndarray]:
        """Simulate ``built`` on the scenario; the runner's arrays."""
        others = self.recorders(scenario)
        arrays = scenario.run(
            built.controller, recorders=others, observe=built.observe, name=f"{self.name} {label}"
        )
        return self.arrays(arrays, others)

    def arrays(self, arrays: dict[str, np.ndarray], recorders: Sequence[Recorder]) -> dict[str, np.ndarray]:
        return arrays

    def evaluate(self, scenario: TaskScenario, arrays: Mapping[str, np.ndarray]) -> dict[str, float]:
        """The scores of one run (the common ones; tasks add theirs)."""
        info = scenario.info
        t = arrays["t"]
        err = arrays["q"][:, : info.reference_dim] - arrays["ref"]
        u = arrays["u"][:, list(info.actuated)]
        out = {
            "tracking_rms": _rms(err),
            "tracking_rms_last10": _rms(err[t >= 0.9 * t[-1]]),
            "effort_rms": _rms(u),
        }
        if info.torque_limits is not None:
            limits = np.asarray(info.torque_limits, float)[list(info.actuated)]
            ticks = scenario.ticks[scenario.ticks < len(t)]
            at_limit = np.abs(u[ticks]) >= limits * (1 - 1e-9)
            out["saturation"] = int(np.count_nonzero(at_limit.any(axis=1)))
        return out

    def derive(self, scores: dict[str, dict[int, dict[str, float]]]) -> None:
        """Scores that compare controllers (``scores[controller][seed]``), added in place."""


# --------------------------------------------------------------------------- Arm4D
#: IO-RAC adaptation laws the Arm4D baselines use: name → Arm4DConfig fields. The study's
#: law is ``study`` (rows ``<feedback>``); ``robust`` is ``--adaptation robust``
#: (docs/arm4d.md A12), scored as ``<feedback>/robust`` on every Arm4D task.
IORAC_ADAPTATIONS: dict[str, dict[str, Any]] = {"study": {}, "robust": {"adaptation": "robust"}}


def arm4d_baselines(feedbacks: Sequence[str]) -> dict[str, tuple[str, dict[str, Any]]]:
    """Baseline name → (feedback variant, config fields), per feedback and adaptation."""
    return {
        (f if law == "study" else f"{f}/{law}"): (f, fields)
        for f in feedbacks
        for law, fields in IORAC_ADAPTATIONS.items()
    }


class Arm4DTask(Task):
    """An Arm4D scenario of the IO-RAC study (unknown bodies, disturbance): the study's
    reference and disturbance for the seed, its plant (``original``) and timing; baselines
    IO-RAC with the study's feedback variants (IO-RAC, PD, SMC)."""

    robot = "arm4d"
    cost = 0.07
    option_names = (*arm4d_scenario.CONTROLLER_OPTIONS, "plant", "c1")
    config_class = arm4d_scenario.Arm4DConfig

    def __init__(self, name: str, scenario: str, description: str, duration: float, feedbacks: Sequence[str]):
        self.name = name
        self.scenario_name = scenario
        self.description = description
        self.duration = duration
        self.quick_duration = 2.0
        self.specs = arm4d_baselines(feedbacks)
        self.baselines = tuple(self.specs)
        self.metrics = ("tracking_rms", "tracking_rms_last10", "effort_rms", "param_error", "com_error")

    def scenario(self, seed: int, quick: bool) -> TaskScenario:
        config = arm4d_scenario.Arm4DConfig(
            scenario=self.scenario_name, duration=self.run_duration(quick), seed=seed, **self.options
        )
        info = TaskInfo(
            name=self.name,
            robot=self.robot,
            seed=seed,
            duration=config.duration,
            timestep=arm4d.TIMESTEP,
            control_every=2,
            model=arm4d.load(plant="original"),
            n_inputs=4,
            coordinate_names=tuple(arm4d.JOINT_NAMES),
            input_names=tuple(f"u_{n}" for n in arm4d.JOINT_NAMES),
            reference_dim=4,
            actuated=(0, 1, 2, 3),
        )
        return TaskScenario.of(arm4d_scenario.make_scenario(config), info)

    def baseline(self, name: str, scenario: TaskScenario) -> BuiltController:
        feedback, fields = self.specs[name]
        config = dataclasses.replace(scenario.context, **fields)
        return BuiltController(arm4d_scenario.build_controller(config, feedback, scenario.info.model))

    def evaluate(self, scenario: TaskScenario, arrays: Mapping[str, np.ndarray]) -> dict[str, float]:
        out = super().evaluate(scenario, arrays)
        config = scenario.context
        names = arm4d.build_controller_model(arm4d.load(plant="original"), config.case).parameter_names
        if list(arrays["p_names"]) == list(names):  # an adaptive controller with the study's θ
            doc = arm4d_scenario.run_metrics(config, dict(arrays))
            errors = doc["identifiable_combinations"] if config.case == "link34" else doc["parameters"]
            out["param_error"] = float(np.linalg.norm([v["error"] for v in errors.values()]))
            out["com_error"] = max(v["error_norm"] for v in doc["unknown_body_com"].values())
        return out


# --------------------------------------------------------------------------- TAWE
class TaweTask(Task):
    """TAWE without wrist identification (Fig. 6, top rows): the study's reference for the
    seed, the closed-chain plant, IO-RAC on the reduced model as baseline."""

    robot = "tawe"
    name = "tawe_no_wki"
    description = "TAWE wrist exoskeleton, IO-RAC on the reduced 2-DOF model, true state"
    duration = 30.0
    quick_duration = 1.0
    baselines = ("iorac",)
    cost = 0.21
    metrics = ("tracking_rms", "tracking_rms_last10", "effort_rms", *INTERACTION_METRICS)
    takes_attachment = True
    # the scenario's controller options but --interaction-robust (the benchmark's own flag)
    option_names = tuple(o for o in tawe_scenario.CONTROLLER_OPTIONS if o != "interaction_robust")
    config_class = tawe_scenario.TaweConfig
    #: the plant's attachment (None: the study's rigid weld; :meth:`with_attachment`)
    attachment: Any = None
    #: the IO-RAC baselines on the interaction-robust update (:meth:`with_interaction_robust`)
    interaction_robust: bool = False

    def with_attachment(self, attachment: Any) -> Task:
        task = copy.copy(self)
        task.attachment = attachment
        return task

    def with_interaction_robust(self, on: bool = True) -> Task:
        task = copy.copy(self)
        task.interaction_robust = bool(on)
        return task

    def plant_attachment(self) -> Any:
        """The plant's attachment (:class:`~iorac_mj.robots.tawe.Attachment`)."""
        from iorac_mj.robots import tawe

        return tawe.RIGID_ATTACHMENT if self.attachment is None else self.attachment

    def plant(self) -> Plant:
        """The scene plant with the task's attachment (as the studies' runs build it)."""
        from iorac_mj.robots import tawe

        att = self.plant_attachment()
        return tawe.TawePlant(model=tawe.load(scene=True, attachment=att), attachment=att)

    def recorders(self, scenario: TaskScenario) -> list[Recorder]:
        from iorac_mj.scenarios import tawe as study

        return [*super().recorders(scenario), study.InteractionRecorder()]

    def arrays(self, arrays: dict[str, np.ndarray], recorders: Sequence[Recorder]) -> dict[str, np.ndarray]:
        from iorac_mj.scenarios import tawe as study

        (rec,) = (r for r in recorders if isinstance(r, study.InteractionRecorder))
        arrays["interaction_wrench"] = rec.wrench
        arrays["interaction_displacement"] = rec.displacement
        arrays["interaction_power"] = rec.power
        return arrays

    def evaluate(self, scenario: TaskScenario, arrays: Mapping[str, np.ndarray]) -> dict[str, float]:
        from iorac_mj.scenarios import tawe as study

        out = super().evaluate(scenario, arrays)
        if "interaction_wrench" in arrays:
            rec = study.InteractionRecorder()
            rec.wrench = np.asarray(arrays["interaction_wrench"], float)
            rec.displacement = np.asarray(arrays["interaction_displacement"], float)
            rec.power = np.asarray(arrays["interaction_power"], float)
            summary = study.interaction_metrics(rec, self.plant_attachment())
            out.update({score: summary[key] for score, key in INTERACTION_SCORES.items()})
        return out

    def _info(self, seed: int, duration: float) -> TaskInfo:
        from iorac_mj.robots import tawe

        return TaskInfo(
            name=self.name,
            robot=self.robot,
            seed=seed,
            duration=duration,
            timestep=tawe.TIMESTEP,
            control_every=2,
            model=tawe.load(),
            n_inputs=4,
            coordinate_names=tuple(tawe.COORDINATE_NAMES),
            input_names=tuple(tawe.INPUT_NAMES),
            reference_dim=2,
            actuated=(2, 3),
        )

    def scenario(self, seed: int, quick: bool) -> TaskScenario:
        from iorac_mj.robots import tawe
        from iorac_mj.scenarios import tawe as study

        config = study.TaweConfig(
            duration=self.run_duration(quick),
            seed=seed,
            attachment=self.plant_attachment(),
            interaction_robust=self.interaction_robust,
            **self.options,
        )
        reference = study.reference_for(config, sample_count(config.duration, tawe.TIMESTEP))
        plant = self.plant()  # as study.run_one
        info = self._info(seed, config.duration)
        return TaskScenario(
            name=self.name,
            plant=plant,
            reference=reference,
            control_every=info.control_every,
            extras=("lyapunov",),
            true_parameters=study.true_parameters(),
            context=config,
            info=info,
        )

    def baseline(self, name: str, scenario: TaskScenario) -> BuiltController:
        from iorac_mj.scenarios import tawe as study

        return BuiltController(study.build_controller(scenario.context, scenario.info.model))


@dataclass
class TremorContext:
    config: Any  # TaweWkiConfig
    signals: Any  # tawe_wki.Signals


class TremorTask(TaweTask):
    """TAWE with tremor and disturbance (Fig. 6, panels 5–6): the study's identification
    phase seeds the WKI EKF the baselines see the wrist through; IO-RAC without (``iorac``)
    and with the BMFLC tremor model (``iorac_bmflc``). A user controller gets the true
    wrist angles in ``measurement.q`` (and the IMUs in ``measurement.sensors``)."""

    name = "tawe_tremor"
    option_names = ()  # its configuration is the WKI study's (tawe_wki's own options)
    description = "TAWE with tremor and disturbance, wrist seen through the WKI EKF"
    duration = 60.0
    quick_duration = 1.0
    identification = 20.0
    baselines = ("iorac", "iorac_bmflc")
    reference_controller = "iorac"
    cost = 0.35
    metrics = (
        "tracking_rms",
        "tracking_rms_last10",
        "effort_rms",
        "tremor_band_power",
        "tremor_reduction_rud",
        "tremor_reduction_fe",
        "estimator_rms",
        *INTERACTION_METRICS,
    )

    def scenario(self, seed: int, quick: bool) -> TaskScenario:
        from iorac_mj.scenarios import tawe_wki as study

        duration = self.run_duration(quick)
        config = study.TaweWkiConfig(
            duration=duration,
            identification=1.0 if quick else self.identification,
            seed=seed,
            cases=("tremor_passive", "tremor_active"),
            attachment=self.plant_attachment(),
            interaction_robust=self.interaction_robust,
            bmflc_mu=study.INTERACTION_ROBUST_MU if self.interaction_robust else study.ROBUST_MU,
            bmflc_frequencies=study.ROBUST_FREQUENCIES_HZ.size if self.interaction_robust else 16,
        )
        signals = study.draw_signals(seed)
        n = sample_count(duration, study.TIMESTEP)
        base = study.reference_samples(config, signals, n)
        # as study.run_case for the tremor cases: tremor on the human inputs, disturbance on TAWE's
        disturbance = np.zeros((n, 4))
        disturbance[:, 2:] = signals.disturbance.evaluate(base.t)
        disturbance[:, :2] = signals.tremor.evaluate(base.t)
        reference = Reference(base.t, base.r, base.rd, base.rdd, disturbance)
        info = self._info(seed, duration)
        return TaskScenario(
            name=self.name,
            plant=self.plant(),
            reference=reference,
            control_every=info.control_every,
            extras=(*study.WKI_EXTRAS, "xi", "lyapunov"),
            context=TremorContext(config, signals),
            info=info,
        )

    def baseline(self, name: str, scenario: TaskScenario) -> BuiltController:
        from iorac_mj.control.bmflc import BmflcRegressor
        from iorac_mj.control.iorac import IORACController
        from iorac_mj.scenarios import tawe_wki as study

        config, signals = scenario.context.config, scenario.context.signals
        plant = scenario.plant
        snapshot, _ = study.run_identification(config, signals, plant, False)
        # as study.run_case: the EKF from the identification's state, IO-RAC on its estimates
        observer = study.LoggingObserver(plant.model, noise=study.run_noise(config, signals, "control"))
        observer.reset(snapshot)
        bmflc = None
        if name == "iorac_bmflc":
            bmflc = BmflcRegressor(
                config.bmflc, frequencies_hz=np.linspace(2.0, 7.0, config.bmflc_frequencies)
            )
        model = study.WkiIORACModel(
            observer, bmflc, config.bmflc_update, rigid_chain_rates=config.interaction_robust
        )
        gains = study.gains(config, 0 if bmflc is None else bmflc.n_parameters)
        # the study's step, or --interaction-robust's update (studies.tawe_wki.adaptation_law)
        adaptation = study.adaptation_law(config, model, gains)
        return BuiltController(
            study.TaweInputs(IORACController(model, gains, adaptation=adaptation), observer)
        )

    def evaluate(self, scenario: TaskScenario, arrays: Mapping[str, np.ndarray]) -> dict[str, float]:
        from iorac_mj.scenarios import tawe_wki as study

        out = super().evaluate(scenario, arrays)
        power = study.tremor_band_power(arrays["q"][:, :2] - arrays["ref"])
        out["tremor_band_power"] = float(power.sum())
        out["tremor_band_power_rud"], out["tremor_band_power_fe"] = (float(p) for p in power)
        if "wki_q" in arrays:
            out["estimator_rms"] = _rms(
                np.asarray(study.ekf_metrics(dict(arrays))["ekf_wrist_angle_rms_error"])
            )
        return out

    def derive(self, scores: dict[str, dict[int, dict[str, float]]]) -> None:
        reference = scores.get(self.reference_controller or "", {})
        for per_seed in scores.values():
            for seed, s in per_seed.items():
                ref = reference.get(seed)
                if ref is None:
                    continue
                for axis in ("rud", "fe"):
                    power = s[f"tremor_band_power_{axis}"]
                    s[f"tremor_reduction_{axis}"] = (
                        ref[f"tremor_band_power_{axis}"] / power if power > 0 else math.inf
                    )


# --------------------------------------------------------------------------- WAM
@functools.lru_cache(maxsize=4)
def _wam_shared(duration: float):
    """The study's joint reference (IK of the path) and gains (nominal model) for a lap
    of ``duration``: the same for every seed, so computed once per worker."""
    from iorac_mj.scenarios import wam as study

    config = study.WamConfig(duration=duration)
    return study.build_reference(config), study.tune(config)


class WamTask(Task):
    """The WAM joint-space study in one setting: the study's path, gains and controllers;
    seed ``s`` simulates the ±15 % perturbed test model drawn with seed
    ``TEST_SEED + s`` (``s = 0`` is the study's test model) and, in the noisy setting,
    its joint-1 noise (the same for every controller)."""

    robot = "wam"
    duration = 10.0
    quick_duration = 1.0
    baselines = ("decentralized", "feedforward", "computed_torque", "computed_torque_no_ekf")
    cost = 0.1

    def __init__(self, setting: str):
        self.setting = setting
        self.name = f"wam_{setting}"
        noise = "N(0, 0.0226 rad) on the joint-1 encoder" if setting == "noisy" else "exact measurements"
        self.description = f"Barrett WAM, one lap of the study's circle, perturbed model, {noise}"
        metrics = ("tracking_rms", "tracking_rms_last10", "tae", "effort_rms", "saturation")
        self.metrics = (*metrics, "estimator_rms") if setting == "noisy" else metrics

    def scenario(self, seed: int, quick: bool) -> TaskScenario:
        from iorac_mj.robots import wam
        from iorac_mj.scenarios import wam as study

        duration = self.run_duration(quick)
        config = study.WamConfig(duration=duration, seed=seed, test_seed=wam.TEST_SEED + seed)
        reference, tuning = _wam_shared(duration)
        noisy = self.setting == "noisy"
        plant = wam.WamPlant(
            wam.make_test_set(config.test_seed, config.test_fraction),
            q0=reference.reference.r[0],
            noise_std=config.noise_std if noisy else 0.0,
            rng=np.random.default_rng([seed, 1]) if noisy else None,
            velocity_cutoff=config.velocity_cutoff,
            timestep=config.timestep,
            scene=True,
        )
        info = TaskInfo(
            name=self.name,
            robot=self.robot,
            seed=seed,
            duration=duration,
            timestep=config.timestep,
            control_every=config.control_every,
            model=wam.load_controller_model(timestep=config.timestep),
            n_inputs=wam.N_JOINTS,
            coordinate_names=tuple(wam.JOINT_NAMES),
            input_names=tuple(f"u_{n}" for n in wam.JOINT_NAMES),
            reference_dim=wam.N_JOINTS,
            actuated=tuple(range(wam.N_JOINTS)),
            torque_limits=np.array(wam.TORQUE_LIMITS, float),
        )
        return TaskScenario(
            name=self.name,
            plant=plant,
            reference=reference.reference,
            control_every=info.control_every,
            extras=("ekf_angle",),
            context=(config, tuning),
            info=info,
        )

    def baseline(self, name: str, scenario: TaskScenario) -> BuiltController:
        from iorac_mj.estimation.joint_ekf import JointEKFController
        from iorac_mj.scenarios import wam as study

        config, tuning = scenario.context
        controller = study.make_controller(name, config, tuning)
        observe = controller.observe if isinstance(controller, JointEKFController) else None
        return BuiltController(controller, observe)

    def recorders(self, scenario: TaskScenario) -> list[Recorder]:
        from iorac_mj.scenarios import wam as study

        return [study.TrueStateRecorder()]

    def arrays(self, arrays: dict[str, np.ndarray], recorders: Sequence[Recorder]) -> dict[str, np.ndarray]:
        truth = recorders[0]
        arrays["q_measured"], arrays["q"] = arrays["q"], truth.q  # scored on the true angles
        return arrays

    def evaluate(self, scenario: TaskScenario, arrays: Mapping[str, np.ndarray]) -> dict[str, float]:
        from iorac_mj.scenarios import wam as study

        out = super().evaluate(scenario, arrays)
        out["tae"] = float(study.joint_absolute_errors(arrays["ref"], arrays["q"]).sum())
        if "ekf_angle" in arrays:
            out["estimator_rms"] = _nan_rms(arrays["ekf_angle"] - arrays["q"][:, 0])
        return out


#: the tasks of each benchmark entry of the scenario registry, by task name
TASK_BUILDERS: dict[str, Callable[[], Task]] = {
    "arm4d_link4": lambda: Arm4DTask(
        "arm4d_link4", "link4", "Arm4D, unknown body on link 4 (Fig. 2)", duration=120.0, feedbacks=("iorac",)
    ),
    "arm4d_link34": lambda: Arm4DTask(
        "arm4d_link34",
        "link34",
        "Arm4D, unknown bodies on links 3 and 4 (Fig. 3)",
        duration=240.0,
        feedbacks=("iorac",),
    ),
    "arm4d_disturbance": lambda: Arm4DTask(
        "arm4d_disturbance",
        "disturbance",
        "Arm4D, links 3 and 4 unknown, 4–9 Hz joint disturbance (Fig. 4)",
        duration=120.0,
        feedbacks=("iorac", "pd", "smc"),
    ),
    "tawe_no_wki": TaweTask,
    "tawe_tremor": TremorTask,
    "wam_clean": lambda: WamTask("clean"),
    "wam_noisy": lambda: WamTask("noisy"),
}
registry.require_same("benchmark tasks", TASK_BUILDERS, registry.BENCHMARK_TASKS)
#: the registry: task name → task, in the scenario registry's order
TASKS: dict[str, Task] = {name: TASK_BUILDERS[name]() for name in registry.BENCHMARK_TASKS}


# ---------------------------------------------------------------------------------------
# One run, in a worker
# ---------------------------------------------------------------------------------------
def load_factory(spec: str) -> Callable[[TaskInfo], Controller | None]:
    """``MODULE:FACTORY`` → the factory (imported; one-line UserError when it is not)."""
    import importlib

    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise UserError(f"--controller {spec!r}: expected MODULE:FACTORY (e.g. my_controller:make)")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UserError(f"--controller {spec}: cannot import {module_name} ({exc})") from None
    except SystemExit as exc:  # sys.exit() at import: nothing to run, say so
        raise UserError(
            f"--controller {spec}: importing {module_name} called sys.exit({exc.code!r})"
        ) from None
    except Exception as exc:  # a SyntaxError, or the module raising as it loads
        text = str(exc).strip().splitlines()
        raise UserError(
            f"--controller {spec}: importing {module_name} failed: {type(exc).__name__}"
            + (f": {text[0]}" if text else "")
        ) from None
    factory = module
    for part in attr.split("."):
        if not hasattr(factory, part):
            raise UserError(f"--controller {spec}: {module_name} has no {attr}")
        factory = getattr(factory, part)
    if not callable(factory):
        raise UserError(f"--controller {spec}: {attr} is not callable")
    return factory


def run_job(job: Mapping[str, Any]) -> dict[str, Any]:
    """One (task, controller, seed) run: ``status`` (``ok`` or ``skipped``: the factory
    returned None), ``scores`` and ``wall_s``. Raises when the run fails. ``job`` may hold
    ``attachment``: the fields of a :class:`~iorac_mj.robots.tawe.Attachment` for a task
    that takes one (plain data: jobs travel to the workers), ``interaction_robust``
    (true: the TAWE baselines on that update, :meth:`Task.with_interaction_robust`) and
    ``options`` (the scenario options, :meth:`Task.with_options`)."""
    import time

    task = TASKS[job["task"]]
    if job.get("attachment") is not None:
        from iorac_mj.robots import tawe

        task = task.with_attachment(tawe.Attachment(**job["attachment"]))
    if job.get("interaction_robust"):
        task = task.with_interaction_robust(True)
    if job.get("options"):
        task = task.with_options(job["options"], check=False)  # checked before the jobs started
    scenario = task.scenario(int(job["seed"]), bool(job["quick"]))
    name = job["controller"]
    if job["baseline"]:
        built = task.baseline(name, scenario)
    else:
        controller = load_factory(name)(scenario.info)
        if controller is None:
            return {"status": "skipped"}
        if not isinstance(controller, Controller):
            raise ConfigError(
                f"{name} returned a {type(controller).__name__}, not a Controller "
                "(parameter_names, parameters, reset, compute)"
            )
        built = BuiltController(controller)
    start = time.perf_counter()
    arrays = task.run(scenario, built, name)
    wall = time.perf_counter() - start
    return {"status": "ok", "scores": task.evaluate(scenario, arrays), "wall_s": wall}


def _check_registry() -> None:
    for task in TASKS.values():
        for metric in task.metrics:
            if metric not in METRICS:
                raise AssertionError(f"{task.name}: unknown metric {metric}")


_check_registry()

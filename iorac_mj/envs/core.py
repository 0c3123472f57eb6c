"""The task logic that every environment of :mod:`iorac_mj.envs` shares, robot-agnostic:
the Gymnasium environments (:mod:`iorac_mj.envs.gym_env`) and the dm_control tasks
(:mod:`iorac_mj.envs.dm_task`) both drive a :class:`TrackingTask` through a
:class:`Simulation`, so reference, disturbance, observation, reward, divergence and
randomisation are written once.

* :class:`TrackingTask` (one subclass per robot task, in the robot modules): builds the
  plant (the robot package's plant wrapper, e.g. :class:`~iorac_mj.robots.tawe.TawePlant`),
  draws an episode from its seed, and turns the plant's measurement into observations,
  rewards and a divergence verdict.
* :class:`Simulation`: steps that plant as :func:`iorac_mj.sim.simulate` does, sample by
  sample: the motor torque held over a control step, the episode's disturbance added at
  every plant step, a measurement after every plant step (the WAM's joint-1 differentiator
  runs at the plant rate). A plant step is the plant's own :meth:`step` (TAWE: the hand's
  damping is refreshed there).
* :class:`Randomization`: the ranges of the domain randomisation (off by default).

Seeding: an episode is a function of one integer, its *episode seed*. Its reference and
disturbance come from ``numpy.random.default_rng(seed)`` (Arm4D and TAWE: drawn by the
study's own functions, so episode seed N is the study's ``--seed N`` reference), the
randomisation from ``default_rng([seed, 1])`` and the sensor noise from
``default_rng([seed, 2])``.
"""

from __future__ import annotations

import collections
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import mujoco
import numpy as np
from dm_control.utils import rewards

from iorac_mj.errors import ConfigError, SimulationError
from iorac_mj.interfaces import Controller, ControlOutput, Measurement, Plant, Reference, ReferenceSample
from iorac_mj.sim import Run

#: Generator streams of an episode seed: signals (the study's draws), randomisation, noise
SIGNAL_STREAM, RANDOMIZATION_STREAM, NOISE_STREAM = 0, 1, 2


def check_finite_action(action: np.ndarray, names: Sequence[str]) -> None:
    """Refuse a NaN or infinite action entry (ValueError naming the entries), before
    anything is applied: MuJoCo would zero a non-finite control silently (Gymnasium) or
    the step would end in a PhysicsError (dm_control); both environments raise this
    instead, and the episode goes on with the next, finite, action. A finite action out
    of its bounds is clipped (documented in each environment)."""
    a = np.asarray(action, float).ravel()
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        entries = ", ".join(f"[{i}] {names[i] if i < len(names) else '?'} = {float(a[i])}" for i in bad[:8])
        raise ValueError(f"the action must be finite; not finite: {entries}")


def episode_rng(seed: int, stream: int) -> np.random.Generator:
    """The Generator of ``stream`` for episode ``seed``: ``default_rng(seed)`` for the
    signals (the Generator the studies draw their reference from for that seed),
    ``default_rng([seed, stream])`` for the others."""
    return np.random.default_rng(seed if stream == SIGNAL_STREAM else [seed, stream])


Range = tuple[float, float]

#: the :class:`Randomization` entries that are offsets (added), not factors (multiplied)
OFFSET_ENTRIES = frozenset({"tremor_frequency", "misalignment_mm", "misalignment_deg"})


@dataclass(frozen=True)
class Randomization:
    """Ranges of the domain randomisation, each drawn uniformly and independently per
    episode (``(1, 1)`` or ``(0, 0)`` for an offset turns one off). Factors multiply the
    nominal value; an entry applies to the robots named.

    Attributes:
        link_mass: factor on each link mass (Arm4D links 1–4, TAWE exoskeleton bodies,
            WAM links 1–7).
        link_inertia: factor on each link's inertia tensor (one factor per tensor, so it
            stays physical).
        link_com: factor on each COM coordinate in the link frame.
        joint_damping: factor on the joint damping (Arm4D's one coefficient, TAWE's
            ``b_exo``, each WAM joint).
        armature: factor on each WAM joint's reflected drive inertia.
        hand_mass, hand_inertia, hand_com: factors on the human hand's mass, inertia
            tensor and each COM coordinate (TAWE).
        hand_damping: factor on the wrist damping ``b_hand`` (TAWE).
        tremor_frequency: offset [Hz] added to every tremor frequency (TAWE tremor: the
            study's 3–6 Hz grid moves within 2–7 Hz).
        tremor_amplitude: factor on the tremor torque (TAWE tremor).
        sensor_noise: factor on the sensor noise standard deviation (WAM joint-1 noise).
        disturbance_amplitude: factor on the disturbance torque (Arm4D with disturbance,
            the TAWE motors' disturbance in the tremor task).
        strap_stiffness: factor on both the stiffness (KT, KR) of TAWE's compliant strap
            (one draw; the damping (BT, BR) is scaled by its square root, so the damping
            ratio stays the nominal attachment's); off by default, not drawn for the
            rigid weld. The interface stiffnesses measured around the default 3000 N/m
            span 2.1–4.6 N/mm, i.e. ``(0.7, 1.5)`` (docs/tawe.md T16.3).
        misalignment_mm: offset [mm] added to each of the attachment's dx, dy, dz (TAWE,
            rigid or compliant; three draws); off by default. IO-RAC still tracks with
            ±5 mm per axis (README, "Compliant and misaligned attachment"), i.e.
            ``(-5, 5)``.
        misalignment_deg: angle [deg] added to each of the attachment's rx, ry, rz (TAWE;
            three draws; within ±90°); off by default; ``(-5, 5)`` as above.
    """

    link_mass: Range = (0.8, 1.2)
    link_inertia: Range = (0.8, 1.2)
    link_com: Range = (0.9, 1.1)
    joint_damping: Range = (0.7, 1.3)
    armature: Range = (0.8, 1.2)
    hand_mass: Range = (0.7, 1.3)
    hand_inertia: Range = (0.7, 1.3)
    hand_com: Range = (0.8, 1.2)
    hand_damping: Range = (0.5, 1.5)
    tremor_frequency: Range = (-1.0, 1.0)
    tremor_amplitude: Range = (0.5, 1.5)
    sensor_noise: Range = (0.5, 1.5)
    disturbance_amplitude: Range = (0.5, 1.5)
    strap_stiffness: Range = (1.0, 1.0)
    misalignment_mm: Range = (0.0, 0.0)
    misalignment_deg: Range = (0.0, 0.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            try:
                low, high = (float(v) for v in value)
            except (TypeError, ValueError):
                raise ConfigError(f"randomize.{f.name}: expected a (low, high) pair, got {value!r}") from None
            if not (np.isfinite(low) and np.isfinite(high) and low <= high):
                raise ConfigError(f"randomize.{f.name}: expected finite low <= high, got {value!r}")
            if f.name not in OFFSET_ENTRIES and low <= 0:
                raise ConfigError(f"randomize.{f.name}: a factor range must be positive, got {value!r}")
            if f.name == "misalignment_deg" and max(abs(low), abs(high)) >= 90.0:
                raise ConfigError(f"randomize.{f.name}: angles must be within ±90 degrees, got {value!r}")
            object.__setattr__(self, f.name, (low, high))

    def is_off(self, name: str) -> bool:
        """Entry ``name`` changes nothing: ``(1, 1)`` for a factor, ``(0, 0)`` for an offset."""
        neutral = 0.0 if name in OFFSET_ENTRIES else 1.0
        return getattr(self, name) == (neutral, neutral)

    def draw(self, rng: np.random.Generator, name: str, size: int | tuple[int, ...] | None = None) -> Any:
        """One draw (``size=None``: a float) of entry ``name`` from ``rng``."""
        low, high = getattr(self, name)
        value = rng.uniform(low, high, size)
        return float(value) if size is None else value


def as_randomization(value: bool | Randomization | Mapping[str, Range] | None) -> Randomization | None:
    """``randomize=`` of the environments: ``False``/``None`` (off), ``True`` (the
    default ranges), a :class:`Randomization`, or a mapping of some of its fields (the
    others keep their defaults)."""
    if value is None or value is False:
        return None
    if value is True:
        return Randomization()
    if isinstance(value, Randomization):
        return value
    if isinstance(value, Mapping):
        known = {f.name for f in fields(Randomization)}
        unknown = sorted(set(value) - known)
        if unknown:
            raise ConfigError(f"randomize: unknown entries {unknown}; known: {', '.join(sorted(known))}")
        return Randomization(**dict(value))
    raise ConfigError(f"randomize: expected a bool, a Randomization or a mapping, got {type(value).__name__}")


def merge_options(
    names: Sequence[str], mapping: Mapping[str, Any] | None, keywords: Mapping[str, Any]
) -> dict[str, Any]:
    """A scenario's options given as a mapping (e.g. ``iorac_options``) and as keywords,
    merged: each name among ``names`` (the scenario's options, spelled as the
    experiments' options are), a name given both ways with one value.

    Raises:
        ConfigError: an unknown name (the message lists the valid ones) or two values.
    """
    merged = dict(mapping or {})
    for key, value in keywords.items():
        if key in merged and merged[key] != value:
            raise ConfigError(
                f"option {key!r} given twice with different values ({merged[key]!r}, {value!r})"
            )
        merged[key] = value
    unknown = sorted(set(merged) - set(names))
    if unknown:
        raise ConfigError(f"unknown option(s) {', '.join(unknown)}; this task takes {', '.join(names)}")
    return merged


@dataclass
class Episode:
    """One episode, everything drawn from its seed.

    Attributes:
        seed: the episode seed.
        reference: the reference (r, ṙ, r̈ of the tracked coordinates [rad, rad/s,
            rad/s²]) at every plant step, and the disturbance [N m] added to the plant's
            inputs at every plant step (``None``: none).
        plant: the plant of this episode (the nominal one unless randomised).
        randomization: the values drawn by the randomisation (empty when off).
        noise_rng: the Generator of the sensor noise.
    """

    seed: int
    reference: Reference
    plant: Plant
    randomization: dict[str, Any] = field(default_factory=dict)
    noise_rng: np.random.Generator | None = None


class TrackingTask:
    """The logic of one robot task (subclassed per robot task).

    A subclass sets the class attributes and implements the hooks marked below. The
    action of an environment is the torque [N m] on the plant inputs ``action_index``
    (the robot's motors), bounded by ``torque_limit``; the other plant inputs (TAWE's
    human torques) receive only the episode's disturbance.

    Args:
        time_limit: episode length [s].
        randomize: see :func:`as_randomization`.
    """

    #: domain (robot) and task names (``envs.load(robot, task)``)
    domain: str = ""
    name: str = ""
    #: the scene camera the environments render from
    camera: str = ""
    #: plant steps per control step (the study's controller period)
    control_every: int = 1
    #: names of the actions (the motors)
    action_names: tuple[str, ...] = ()
    #: names of the measured coordinates (``Measurement.q``)
    coordinate_names: tuple[str, ...] = ()
    #: reward: tracking error [rad] (Euclidean norm) below which the reward is 1, and the
    #: margin beyond it at which it has fallen to 0.1 (dm_control ``tolerance``, gaussian)
    bound: float = 0.01
    margin: float = 0.2
    #: divergence: a joint rate above this [rad/s] ends the episode
    max_speed: float = 100.0
    #: default episode length [s]
    default_time_limit: float = 10.0

    def __init__(self, *, time_limit: float | None = None, randomize: Any = False):
        time_limit = self.default_time_limit if time_limit is None else float(time_limit)
        if not (np.isfinite(time_limit) and time_limit > 0):
            raise ConfigError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
        self.randomization = as_randomization(randomize)
        self._nominal_plant: Plant | None = None
        plant = self.nominal_plant()
        self.timestep = float(plant.model.opt.timestep)
        self.control_timestep = self.control_every * self.timestep
        self.time_limit = time_limit
        #: control steps of an episode (the Gymnasium environments truncate there)
        self.n_steps = max(1, int(round(time_limit / self.control_timestep)))
        # samples of the episode's reference: one control step more than the episode
        # (dm_control counts its step limit in floating point)
        self.n_samples = (self.n_steps + 1) * self.control_every + 1
        self.torque_limit = np.asarray(self.torque_limit_of(plant), float)
        self.action_index = np.asarray(self.action_index_of(plant), int)
        if self.torque_limit.shape != (len(self.action_names),) or np.any(self.torque_limit <= 0):
            raise ConfigError(f"{self.domain} {self.name}: torque limits must be positive, one per action")
        self.tracked = np.asarray(self.tracked_index(), int)
        self.angle_low, self.angle_high = (np.asarray(b, float) for b in self.angle_bounds(plant))
        self.episode: Episode | None = None

    # ----------------------------------------------------------------- robot hooks
    def nominal_parameters(self) -> Any:
        """The plant's nominal parameter set."""
        raise NotImplementedError

    def build_plant(self, params: Any) -> Plant:
        """A plant simulating ``params`` (with the scene: the camera)."""
        raise NotImplementedError

    def randomize_parameters(
        self, params: Any, rng: np.random.Generator, ranges: Randomization
    ) -> tuple[Any, dict[str, Any]]:
        """A randomised copy of ``params`` and the values drawn."""
        raise NotImplementedError

    def draw_signals(
        self, seed: int, ranges: Randomization | None, rng: np.random.Generator
    ) -> tuple[Reference, dict[str, Any]]:
        """The episode's reference and disturbance over :attr:`n_samples` plant steps,
        from the signal Generator of ``seed`` (the study's draws), scaled when
        randomising (``ranges``, drawn from ``rng``, the randomisation Generator); and the
        values drawn."""
        raise NotImplementedError

    def torque_limit_of(self, plant: Plant) -> np.ndarray:
        """Torque bound [N m] of each action."""
        raise NotImplementedError

    def action_index_of(self, plant: Plant) -> np.ndarray:
        """The plant inputs the actions drive."""
        return np.arange(plant.n_inputs)

    def tracked_index(self) -> np.ndarray:
        """The measured coordinates the reference prescribes."""
        return np.arange(len(self.coordinate_names))

    def angle_bounds(self, plant: Plant) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of each measured coordinate [rad]: leaving them ends the episode."""
        raise NotImplementedError

    def make_controller(self) -> Controller:
        """The project's model-based controller for this task (residual environments)."""
        raise NotImplementedError

    def start_episode(self, episode: Episode) -> None:
        """Per-episode set-up of the plant (e.g. its noise Generator)."""

    def true_state(self, plant: Plant, measurement: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """The noise-free (q, q̇) of the measured coordinates (the measurement itself
        where the plant adds no noise)."""
        return measurement.q, measurement.qd

    def extra_observations(self, simulation: Simulation) -> dict[str, np.ndarray]:
        """Task-specific observations after the common ones."""
        return {}

    def extra_observation_bounds(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {}

    def after_control_step(self, simulation: Simulation) -> None:
        """Called once per control step, after the plant steps (task state, filters)."""

    def extra_reward(self, simulation: Simulation, tracking: float) -> float:
        """The reward from the tracking term ``tracking`` (default: that term)."""
        return tracking

    def extra_info(self, simulation: Simulation) -> dict[str, Any]:
        return {}

    # ---------------------------------------------------------------- shared logic
    def nominal_plant(self) -> Plant:
        """The plant of the nominal parameters (built once)."""
        if self._nominal_plant is None:
            self._nominal_plant = self.build_plant(self.nominal_parameters())
        return self._nominal_plant

    def new_episode(self, seed: int) -> Episode:
        """Draw the episode of ``seed``: signals (the study's order), then the
        randomisation of the plant's parameters, then the sensor noise's Generator."""
        seed = int(seed)
        rand_rng = episode_rng(seed, RANDOMIZATION_STREAM)
        reference, drawn = self.draw_signals(seed, self.randomization, rand_rng)
        if reference.n_samples < self.n_samples:
            raise ConfigError(f"{self.domain} {self.name}: the reference is shorter than the episode")
        drawn = dict(drawn)
        if self.randomization is None:
            plant = self.nominal_plant()
        else:
            params, values = self.randomize_parameters(
                self.nominal_parameters(), rand_rng, self.randomization
            )
            drawn.update(values)
            plant = self.build_plant(params)
        self.episode = Episode(seed, reference, plant, drawn, episode_rng(seed, NOISE_STREAM))
        self.start_episode(self.episode)
        return self.episode

    def reference_sample(self, k: int) -> ReferenceSample:
        """The reference at plant sample ``k`` (t = k h)."""
        ref = self.episode.reference
        return ReferenceSample(k * self.timestep, ref.r[k], ref.rd[k], ref.rdd[k])

    def tracking_error(self, q: np.ndarray, k: int) -> np.ndarray:
        """q − r of the tracked coordinates at sample ``k`` [rad]."""
        return q[self.tracked] - self.episode.reference.r[k]

    def observation(self, simulation: Simulation) -> collections.OrderedDict[str, np.ndarray]:
        """The observation (float64 copies): ``joint_angles`` = the measured coordinates
        q [rad], ``joint_velocities`` = q̇ [rad/s], ``reference_angles`` r [rad] and
        ``reference_velocities`` ṙ [rad/s] of the tracked coordinates at the current
        time, then the task's extras."""
        m, k = simulation.measurement, simulation.k
        ref = self.episode.reference
        obs = collections.OrderedDict()
        obs["joint_angles"] = np.array(m.q, float)
        obs["joint_velocities"] = np.array(m.qd, float)
        obs["reference_angles"] = ref.r[k].copy()
        obs["reference_velocities"] = ref.rd[k].copy()
        obs.update(self.extra_observations(simulation))
        return obs

    def observation_bounds(self) -> collections.OrderedDict[str, tuple[np.ndarray, np.ndarray]]:
        """(low, high) of each observation: the divergence bounds (angles, ±max_speed)."""
        n = len(self.coordinate_names)
        speed = np.full(n, self.max_speed)
        out = collections.OrderedDict()
        out["joint_angles"] = (self.angle_low, self.angle_high)
        out["joint_velocities"] = (-speed, speed)
        out["reference_angles"] = (self.angle_low[self.tracked], self.angle_high[self.tracked])
        out["reference_velocities"] = (-speed[self.tracked], speed[self.tracked])
        out.update(self.extra_observation_bounds())
        return out

    def observation_names(self) -> tuple[str, ...]:
        """``"<observation>/<coordinate>"`` for every entry of the flat observation."""
        names = []
        for key, (low, _) in self.observation_bounds().items():
            if key in ("joint_angles", "joint_velocities"):
                coords = self.coordinate_names
            elif key.startswith("reference_") or len(low) == len(self.tracked):
                # references and per-tracked-coordinate extras (e.g. a band-passed error)
                coords = tuple(self.coordinate_names[i] for i in self.tracked)
            else:
                coords = tuple(str(i) for i in range(len(low)))
            names += [f"{key}/{c}" for c in coords]
        return tuple(names)

    def reward(self, simulation: Simulation) -> float:
        """dm_control ``tolerance`` of the true tracking error's norm (1 within
        :attr:`bound`, 0.1 at ``bound + margin``), then the task's shaping."""
        q, _ = simulation.true_state()
        error = float(np.linalg.norm(self.tracking_error(q, simulation.k)))
        if not np.isfinite(error):
            return 0.0
        tracking = float(rewards.tolerance(error, (0.0, self.bound), margin=self.margin, sigmoid="gaussian"))
        return self.extra_reward(simulation, tracking)

    def diverged(self, simulation: Simulation) -> bool:
        """The runner stopped the episode (:attr:`Simulation.failure`), the true state
        is not finite, a rate exceeds :attr:`max_speed`, a coordinate left its bounds, or
        MuJoCo reset an unstable state."""
        if simulation.failure is not None:  # the runner stopped the episode
            return True
        q, qd = simulation.true_state()
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return True
        if np.any(np.abs(qd) > self.max_speed) or np.any(q < self.angle_low) or np.any(q > self.angle_high):
            return True
        return simulation.plant.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0

    def info(self, simulation: Simulation) -> dict[str, Any]:
        """``time`` [s], ``tracking_error`` (true q − r of the tracked coordinates
        [rad]) and its norm, the applied motor ``torque`` [N m], ``divergence`` (the
        runner's reason, only when it stopped the episode), then the task's extras."""
        q, _ = simulation.true_state()
        error = self.tracking_error(q, simulation.k)
        out = {
            "time": simulation.t,
            "tracking_error": error,
            "tracking_error_norm": float(np.linalg.norm(error)),
            "torque": simulation.torque.copy(),
        }
        if simulation.failure is not None:  # why the runner stopped the episode
            out["divergence"] = simulation.failure
        out.update(self.extra_info(simulation))
        return out


class HeldInput:
    """The environments' controller in the runner: on each control tick, the input the
    last action holds (the torque on the motors, zero on the other plant inputs)."""

    parameter_names: tuple[str, ...] = ()
    parameters = np.zeros(0)  # no estimates (read by the runner on every tick)

    def __init__(self, n_inputs: int):
        self._zero = np.zeros(n_inputs)
        self.output = ControlOutput(self._zero.copy(), self._zero)

    def hold(self, u: np.ndarray) -> None:
        self.output = ControlOutput(u, self._zero)

    def reset(self, measurement: Measurement) -> None:
        self.output = ControlOutput(self._zero.copy(), self._zero)

    def compute(self, measurement: Measurement, ref: ReferenceSample) -> ControlOutput:
        return self.output


class Simulation:
    """Steps a :class:`TrackingTask`'s plant through the runner
    (:class:`iorac_mj.sim.Run`, the loop :func:`iorac_mj.sim.simulate` runs): at plant
    sample k (t = k h) the plant receives the held input plus the episode's disturbance
    ``w[k]``, steps once, and is measured at sample k + 1 (MuJoCo's warnings and the
    state checked as in every run).

    A step the runner stops (a divergence it detects: MuJoCo reset a bad state, a
    non-finite or runaway state) ends the episode: :attr:`failure` holds the runner's
    reason and :meth:`TrackingTask.diverged` is true.
    """

    def __init__(self, task: TrackingTask):
        self.task = task
        self.torque = np.zeros(len(task.action_names))
        self._held = HeldInput(task.nominal_plant().n_inputs)
        self._run: Run | None = None
        self._measurement: Measurement | None = None
        self._observer: Callable[[Measurement], None] | None = None
        #: the runner's reason when it stopped the episode (a divergence), else None
        self.failure: str | None = None

    @property
    def episode(self) -> Episode | None:
        return self.task.episode

    @property
    def plant(self) -> Plant:
        """The current episode's plant (the nominal one before the first episode)."""
        episode = self.task.episode
        return self.task.nominal_plant() if episode is None else episode.plant

    @property
    def k(self) -> int:
        """The current plant sample."""
        return 0 if self._run is None else self._run.k

    @property
    def t(self) -> float:
        """Time of the current sample [s]."""
        return self.k * self.task.timestep

    @property
    def measurement(self) -> Measurement | None:
        """The current sample's measurement (``None`` before the first episode)."""
        return self._measurement if self._run is None else self._run.measurement

    @measurement.setter
    def measurement(self, value: Measurement) -> None:  # the state was set from outside
        if self._run is None:
            self._measurement = value
        else:
            self._run.measurement = value

    @property
    def observer(self) -> Callable[[Measurement], None] | None:
        """Called with every measurement after a plant step (a controller's per-sample
        estimator, as ``simulate(..., observe=...)``)."""
        return self._observer

    @observer.setter
    def observer(self, value: Callable[[Measurement], None] | None) -> None:
        self._observer = value
        if self._run is not None:
            self._run.observe = value

    def reset(self, seed: int) -> Episode:
        """Start the episode of ``seed`` at sample 0 (the plant's reset: its ``home``
        keyframe or initial pose at rest, zero input) and measure."""
        episode = self.task.new_episode(seed)
        if self._run is not None:
            self._run.close()
        self._run = None
        self.failure = None
        self.torque = np.zeros(len(self.task.action_names))
        self._held = HeldInput(episode.plant.n_inputs)
        # a control tick at the start of every control step reads the held input (both
        # APIs hold an action, then step one control period); no recorder: the environment
        # reads the state itself
        self._run = Run(
            episode.plant,
            self._held,
            episode.reference,
            control_every=self.task.control_every,
            first_tick=0,
            name=f"{self.task.domain} {self.task.name}",
            progress=False,
            observe=self._observer,
            measure_first_again=False,
        )
        return episode

    def true_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.task.true_state(self.plant, self.measurement)

    def hold(self, torque: np.ndarray) -> np.ndarray:
        """Hold ``torque`` [N m] on the motors from the next control tick (the start of
        the next control step, every ``control_every`` plant steps), clipped to the torque
        limits; returns the torque held."""
        torque = np.asarray(torque, float)
        if torque.shape != self.torque.shape:
            raise ValueError(
                f"expected {self.torque.size} torques {self.task.action_names}, got shape {torque.shape}"
            )
        limit = self.task.torque_limit
        self.torque = np.clip(torque, -limit, limit)
        u = np.zeros(self.plant.n_inputs)
        u[self.task.action_index] = self.torque
        self._held.hold(u)
        return self.torque

    def advance(self, n: int) -> None:
        """``n`` plant steps with the held input (+ the disturbance of each sample); a
        step the runner stops ends the episode (:attr:`failure`)."""
        run = self._run
        if run is None or self.task.episode is None:
            raise RuntimeError("no episode: reset first")
        if run.k + n >= self.task.episode.reference.n_samples:
            raise RuntimeError("the episode is over: reset first")
        if self.failure is not None:
            return  # the runner stopped the episode: its state stays as it was
        try:
            run.advance(n)
        except SimulationError as exc:
            self.failure = str(exc)

"""TAWE environments: the wrist exoskeleton on the human hand, a closed kinematic chain
(:class:`~iorac_mj.robots.tawe.TawePlant`, RK4 at 2 ms, scene camera ``side``), controlled
every 4 ms (250 Hz, the study's controller period). Every plant step is the plant's own
``step``: the hand's damping on the Euler-angle rates is refreshed there (the rate
tendons' coefficients set at the step's predicted midpoint pose), in the Gymnasium
environments and in the dm_control domain alike.

Tasks:

* ``track``: follow the study's random reference in (q_RUD, q_FE) (docs/tawe.md T12.1,
  :func:`iorac_mj.scenarios.tawe.reference_for` of the episode seed: A = 0.4, 0.2–0.4 Hz,
  RUD × 0.5), from the closed pose at q_p = 0 at rest.
* ``tremor``: the same with the study's tremor protocol (docs/tawe.md T12.1,
  :func:`iorac_mj.scenarios.tawe_wki.draw_signals` of the episode seed): a tremor torque
  (A = 0.2, 3–6 Hz) on the human inputs (u_RUD, u_FE) and a small disturbance
  (A = 0.01, 10–22 Hz) on the motors, both added at every plant step. The tracking
  error's tremor band (the study's 2–7 Hz, ``tawe_wki.TREMOR_BAND_HZ``; a causal Butterworth
  band-pass at the control rate) is an
  observation, half of the reward and in ``info``.

Actions: the two TAWE motor torques (u_w1, u_w2) [N m], bounded by :data:`TORQUE_LIMIT`
(the model's motors are unbounded; the bound is 2.5 times the largest torque IO-RAC asks
for in the study's runs with tremor: 0.97, 2.09 N m); the human's torques are the
task's disturbance only. Observations: ``joint_angles`` = the study's nine coordinates
q = (q_RUD, q_FE, q_SP [the wrist's z-y-x Euler angles], q_w1..q_w6 [the exoskeleton
joints]) [rad], ``joint_velocities`` q̇ (9) [rad/s], ``reference_angles`` and
``reference_velocities`` of (q_RUD, q_FE) (2 each) [rad, rad/s]; ``tremor``: also
``tremor_band_error`` (2) [rad]. Divergence: a wrist angle beyond ±π/2 (the hand folded
at a right angle, the Euler angles' singularity for q_SP), an exoskeleton joint beyond ±2π,
a rate above 50 rad/s. Residual controller: the study's IO-RAC without wrist
identification (19 parameters, :func:`iorac_mj.scenarios.tawe.build_controller`, fed the
true state), ticking at t = 0, 4 ms, …

The plant is built by ``TawePlant(params, model=tawe.load(params, scene=True,
attachment=attachment, **model_kwargs), attachment=attachment, **plant_kwargs)``: options
of the plant and the model reach the environment through ``plant_kwargs`` and
``model_kwargs``.

Attachment (docs/tawe.md T16): ``attachment=`` a :class:`~iorac_mj.robots.tawe.Attachment`
or a dict of its fields (``strap``, ``stiffness`` (KT, KR), ``damping`` (BT, BR),
``misalignment`` (dx, dy, dz [m], rx, ry, rz [rad])); default the study's rigid weld. The
residual controller keeps the study's rigid-chain model. Every ``info`` carries the
attachment's interaction at the current state (:meth:`TawePlant.interaction
<iorac_mj.robots.tawe.TawePlant.interaction>`, with the input that acted over the last
plant step): ``interaction_wrench`` (6,) = force [N] and moment about the IMU2 origin
[N·m] that the exoskeleton applies to the hand, in the hand's IMU2 frame;
``interaction_displacement`` (6,) = translation [m] and rotation vector [rad] of the
exoskeleton's attachment frame from its rest frame on the hand; ``interaction_power`` [W]
(exoskeleton → hand). The dm_control physics reads the same with ``physics.interaction()``.
The residual controller's update: ``iorac_options`` = fields of
:class:`~iorac_mj.scenarios.tawe.TaweConfig` among :data:`IORAC_OPTIONS`, e.g.
``{"interaction_robust": True}`` (the update that stays stable on a compliant strap,
docs/tawe.md T24); default the study's.
The randomisation may draw the strap's stiffness and the misalignment
(:class:`~iorac_mj.envs.core.Randomization` ``strap_stiffness``, ``misalignment_mm``,
``misalignment_deg``; off by default, :data:`STRAP_RANDOMIZATION` the documented ranges).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from dm_control.rl import control
from dm_control.utils import containers, rewards

from iorac_mj.envs.core import Episode, Randomization, Simulation, TrackingTask, merge_options
from iorac_mj.envs.dm_task import environment
from iorac_mj.envs.gym_env import TrackingEnv
from iorac_mj.envs.physics import RobotPhysics
from iorac_mj.errors import ConfigError
from iorac_mj.interfaces import Controller, Plant, Reference
from iorac_mj.robots import tawe as robot
from iorac_mj.robots.inertial import LinkInertial
from iorac_mj.scenarios import tawe as scenario
from iorac_mj.trajectories import HarmonicSignal

SUITE = containers.TaggedTasks()
#: torque bound of the two TAWE motors (u_w1, u_w2) [N m]
TORQUE_LIMIT = np.array([2.5, 5.0])
#: bound of the wrist angles (q_RUD, q_FE, q_SP) [rad] and of the exoskeleton joints [rad]
WRIST_RANGE = np.pi / 2
EXO_RANGE = 2 * np.pi
#: reward of the tremor band: its error norm [rad] below which the term is 1, and the
#: margin at which it falls to 0.1 (the study's passive IO-RAC leaves ~0.004 rad rms)
TREMOR_BOUND, TREMOR_MARGIN = 0.001, 0.01
#: time constant [s] of the running tremor-band power in ``info``
TREMOR_POWER_TIME = 1.0
#: the documented randomisation ranges of the attachment (``randomize=`` entries,
#: :class:`~iorac_mj.envs.core.Randomization`): the strap stiffness over the measured
#: interface stiffnesses (docs/tawe.md T16.3), misalignment within what IO-RAC still tracks
STRAP_RANDOMIZATION: dict[str, tuple[float, float]] = {
    "strap_stiffness": (0.7, 1.5),
    "misalignment_mm": (-5.0, 5.0),
    "misalignment_deg": (-5.0, 5.0),
}


#: the TaweConfig fields an environment's IO-RAC controller may take (keywords or
#: ``iorac_options``): the scenario's controller options
IORAC_OPTIONS = scenario.CONTROLLER_OPTIONS


def as_attachment(value: robot.Attachment | Mapping[str, Any] | None) -> robot.Attachment:
    """``attachment=`` of the TAWE environments: ``None`` (the study's rigid weld), an
    :class:`~iorac_mj.robots.tawe.Attachment`, or a mapping of its fields (SI units:
    misalignment in m and rad).

    Raises:
        ConfigError: unknown fields, bad values (one line).
    """
    if value is None:
        return robot.RIGID_ATTACHMENT
    if isinstance(value, robot.Attachment):
        return value
    if isinstance(value, Mapping):
        known = {f.name for f in fields(robot.Attachment)}
        unknown = sorted(set(value) - known)
        if unknown:
            raise ConfigError(f"attachment: unknown fields {unknown}; known: {', '.join(sorted(known))}")
        return robot.Attachment(**dict(value))
    raise ConfigError(
        f"attachment: expected a tawe.Attachment or a dict of its fields, got {type(value).__name__}"
    )


@dataclass(frozen=True)
class TaweSetup:
    """What a TAWE episode's plant is built from (the tasks' parameter object): the
    parameter set and the attachment."""

    params: robot.TaweParameters
    attachment: robot.Attachment


def _scaled_link(link: LinkInertial, mass: float, inertia: float, com: np.ndarray) -> LinkInertial:
    return LinkInertial(
        float(link.mass * mass),
        tuple(float(c) for c in np.asarray(link.com) * com),
        tuple(float(v) for v in np.asarray(link.inertia) * inertia),
    )


class Physics(RobotPhysics):
    """TAWE physics with named accessors: the exoskeleton joints w1..w6 (``joint_angles``)
    and the study's coordinates (``coordinates``, the plant's measurement)."""

    JOINT_NAMES = robot.EXO_JOINTS

    def wrist_angles(self) -> np.ndarray:
        """(q_RUD, q_FE, q_SP) [rad]: the wrist's z-y-x Euler angles."""
        return self.coordinates()[0][:3]

    def hand_position(self) -> np.ndarray:
        """World position of the hand IMU (site ``imu2``) [m]."""
        return self.site_position("imu2")

    def interaction(self) -> robot.InteractionSample:
        """The attachment's interaction at the current state (module docstring: wrench on
        the hand in the IMU2 frame [N, N·m], relative displacement [m, rad], power [W])."""
        return self.simulation.plant.interaction()


class TaweTask(TrackingTask):
    """The TAWE tasks' common part.

    Args:
        time_limit: episode length [s].
        randomize: see :class:`~iorac_mj.envs.core.Randomization` (the hand's mass,
            inertia, COM and damping b_hand; the exoskeleton bodies' masses, inertias,
            COMs and damping b_exo; tremor frequencies and amplitude, disturbance).
        plant_kwargs: keyword arguments of :class:`~iorac_mj.robots.tawe.TawePlant`
            (e.g. ``initial``).
        model_kwargs: keyword arguments of :func:`iorac_mj.robots.tawe.load` (``scene``
            is always True).
        attachment: the human–exoskeleton attachment (:func:`as_attachment`; default the
            study's rigid weld).
        iorac_options: fields of :class:`~iorac_mj.scenarios.tawe.TaweConfig` for the
            residual IO-RAC controller, among :data:`IORAC_OPTIONS` (e.g.
            ``{"interaction_robust": True}``, docs/tawe.md T24); default the study's.
        **options: the scenario's options as keywords, named as the experiments name them:
            the attachment's (``strap="compliant"``, ``strap_stiffness=(KT, KR)``,
            ``strap_damping=(BT, BR)``, ``misalignment=(DX, DY, DZ, RX, RY, RZ)`` in mm and
            degrees; instead of ``attachment=``) and the controller's (:data:`IORAC_OPTIONS`,
            e.g. ``interaction_robust=True``; the same as ``iorac_options``).
    """

    domain = "tawe"
    camera = "side"
    control_every = 2
    action_names = ("w1_motor", "w2_motor")
    coordinate_names = robot.COORDINATE_NAMES
    max_speed = 50.0

    def __init__(
        self,
        *,
        time_limit: float | None = None,
        randomize: Any = False,
        plant_kwargs: dict[str, Any] | None = None,
        model_kwargs: dict[str, Any] | None = None,
        attachment: robot.Attachment | Mapping[str, Any] | None = None,
        iorac_options: Mapping[str, Any] | None = None,
        **options: Any,
    ):
        strap = {k: options.pop(k) for k in scenario.ATTACHMENT_OPTIONS if k in options}
        try:
            self.iorac_options = merge_options(IORAC_OPTIONS, iorac_options, options)
        except ConfigError as exc:  # the message names the attachment options too
            raise ConfigError(f"{exc}; attachment: {', '.join(scenario.ATTACHMENT_OPTIONS)}") from None
        self.study_config()  # invalid values fail here, with the study's message
        self.plant_kwargs = dict(plant_kwargs or {})
        self.model_kwargs = dict(model_kwargs or {})
        if "model" in self.plant_kwargs or "scene" in self.model_kwargs:
            raise ConfigError(
                "plant_kwargs may not hold 'model', model_kwargs not 'scene' (the env sets them)"
            )
        if "attachment" in self.plant_kwargs or "attachment" in self.model_kwargs:
            raise ConfigError("give the attachment as attachment=, not in plant_kwargs or model_kwargs")
        if strap and attachment is not None:
            raise ConfigError(f"give the attachment either as attachment= or as {', '.join(strap)}, not both")
        self.attachment = scenario.attachment_from_options(**strap) if strap else as_attachment(attachment)
        super().__init__(time_limit=time_limit, randomize=randomize)

    def nominal_parameters(self) -> TaweSetup:
        return TaweSetup(robot.DEFAULT_PARAMETERS, self.attachment)

    def build_plant(self, params: TaweSetup) -> Plant:
        att = params.attachment
        model = robot.load(params.params, scene=True, attachment=att, **self.model_kwargs)
        return robot.TawePlant(params.params, model=model, attachment=att, **self.plant_kwargs)

    def torque_limit_of(self, plant: Plant) -> np.ndarray:
        return TORQUE_LIMIT

    def action_index_of(self, plant: Plant) -> np.ndarray:
        return np.array([plant.input_names.index(name) for name in ("u_w1", "u_w2")])

    def tracked_index(self) -> np.ndarray:
        return np.array([0, 1])  # (q_RUD, q_FE), the preserved coordinates

    def angle_bounds(self, plant: Plant) -> tuple[np.ndarray, np.ndarray]:
        high = np.r_[np.full(3, WRIST_RANGE), np.full(len(robot.EXO_JOINTS), EXO_RANGE)]
        return -high, high

    def randomize_parameters(
        self, setup: TaweSetup, rng: np.random.Generator, ranges: Randomization
    ) -> tuple[TaweSetup, dict[str, Any]]:
        params = setup.params
        n = len(params.exo)
        drawn = {
            "hand_mass": ranges.draw(rng, "hand_mass"),
            "hand_inertia": ranges.draw(rng, "hand_inertia"),
            "hand_com": ranges.draw(rng, "hand_com", 3),
            "hand_damping": ranges.draw(rng, "hand_damping"),
            "link_mass": ranges.draw(rng, "link_mass", n),
            "link_inertia": ranges.draw(rng, "link_inertia", n),
            "link_com": ranges.draw(rng, "link_com", (n, 3)),
            "joint_damping": ranges.draw(rng, "joint_damping"),
        }
        hand = _scaled_link(params.hand, drawn["hand_mass"], drawn["hand_inertia"], drawn["hand_com"])
        exo = tuple(
            _scaled_link(link, drawn["link_mass"][i], drawn["link_inertia"][i], drawn["link_com"][i])
            for i, link in enumerate(params.exo)
        )
        out = replace(
            params,
            name="randomized",
            hand=hand,
            exo=exo,
            b_hand=params.b_hand * drawn["hand_damping"],
            b_exo=params.b_exo * drawn["joint_damping"],
        )
        # the attachment's draws after the others (their values stay those of earlier
        # versions); an entry that is off draws nothing
        att = setup.attachment
        if att.compliant and not ranges.is_off("strap_stiffness"):
            f = drawn["strap_stiffness"] = ranges.draw(rng, "strap_stiffness")
            att = replace(
                att,
                stiffness=tuple(k * f for k in att.stiffness),
                damping=tuple(b * math.sqrt(f) for b in att.damping),  # the damping ratio kept
            )
        offset = np.zeros(6)
        if not ranges.is_off("misalignment_mm"):
            drawn["misalignment_mm"] = ranges.draw(rng, "misalignment_mm", 3)
            offset[:3] = 1e-3 * drawn["misalignment_mm"]
        if not ranges.is_off("misalignment_deg"):
            drawn["misalignment_deg"] = ranges.draw(rng, "misalignment_deg", 3)
            offset[3:] = np.radians(drawn["misalignment_deg"])
        if np.any(offset != 0.0):
            att = replace(att, misalignment=tuple(float(v) for v in np.asarray(att.misalignment) + offset))
        return TaweSetup(out, att), drawn

    def extra_info(self, simulation: Simulation) -> dict[str, Any]:
        """``interaction_wrench`` (6,) [N, N·m], ``interaction_displacement`` (6,) [m,
        rad], ``interaction_power`` [W] at the current state (module docstring)."""
        s = simulation.plant.interaction()
        return {
            "interaction_wrench": s.wrench.copy(),
            "interaction_displacement": s.displacement.copy(),
            "interaction_power": float(s.power),
        }

    def study_config(self):
        """The study's configuration of the residual controller (with ``iorac_options``)."""
        from iorac_mj.scenarios import tawe as study

        return study.TaweConfig(**self.iorac_options)

    def make_controller(self) -> Controller:
        from iorac_mj.scenarios import tawe as study

        return study.build_controller(self.study_config(), robot.load())


class TaweTrack(TaweTask):
    """Track the study's reference of the episode seed (no disturbance)."""

    name = "track"
    default_time_limit = 10.0

    def draw_signals(
        self, seed: int, ranges: Randomization | None, rng: np.random.Generator
    ) -> tuple[Reference, dict[str, Any]]:
        from iorac_mj.scenarios import tawe as study

        config = study.TaweConfig(seed=seed, duration=self.n_samples * self.timestep)
        return study.reference_for(config, self.n_samples), {}


class TaweTremor(TaweTask):
    """Track the reference against the study's tremor and motor disturbance."""

    name = "tremor"
    default_time_limit = 10.0

    def __init__(self, **kwargs: Any):
        super().__init__(**kwargs)
        from scipy.signal import butter, sosfilt

        from iorac_mj.scenarios.tawe_wki import TREMOR_BAND_HZ

        self._sosfilt = sosfilt
        fs = 1.0 / self.control_timestep
        # 2nd-order band-pass (4 poles) in the study's tremor band, at the control rate
        self._sos = butter(2, TREMOR_BAND_HZ, btype="bandpass", fs=fs, output="sos")
        self._alpha = self.control_timestep / TREMOR_POWER_TIME
        self.band_error = np.zeros(2)
        self.band_power = np.zeros(2)
        self._zi = np.zeros((self._sos.shape[0], 2, 2))

    def draw_signals(
        self, seed: int, ranges: Randomization | None, rng: np.random.Generator
    ) -> tuple[Reference, dict[str, Any]]:
        from iorac_mj.scenarios import tawe_wki as study

        signals = study.draw_signals(seed)
        base = study.reference_samples(study.TaweWkiConfig(), signals, self.n_samples)
        tremor, motor = signals.tremor, signals.disturbance
        drawn: dict[str, Any] = {}
        if ranges is not None:
            drawn = {
                "tremor_frequency": ranges.draw(rng, "tremor_frequency"),
                "tremor_amplitude": ranges.draw(rng, "tremor_amplitude"),
                "disturbance_amplitude": ranges.draw(rng, "disturbance_amplitude"),
            }
            a, d = drawn["tremor_amplitude"], drawn["disturbance_amplitude"]
            tremor = HarmonicSignal(
                tremor.frequencies + drawn["tremor_frequency"],
                a * tremor.sin_amplitudes,
                a * tremor.cos_amplitudes,
            )
            motor = HarmonicSignal(motor.frequencies, d * motor.sin_amplitudes, d * motor.cos_amplitudes)
        disturbance = np.zeros((self.n_samples, 4))
        disturbance[:, :2] = tremor.evaluate(base.t)  # the human inputs (u_RUD, u_FE)
        disturbance[:, 2:] = motor.evaluate(base.t)  # the TAWE motors
        return Reference(base.t, base.r, base.rd, base.rdd, disturbance), drawn

    def start_episode(self, episode: Episode) -> None:
        self.band_error = np.zeros(2)
        self.band_power = np.zeros(2)
        self._zi = np.zeros_like(self._zi)

    def after_control_step(self, simulation: Simulation) -> None:
        q, _ = simulation.true_state()
        error = self.tracking_error(q, simulation.k)
        if not np.all(np.isfinite(error)):
            return
        band, self._zi = self._sosfilt(self._sos, error[None, :], axis=0, zi=self._zi)
        self.band_error = band[0]
        self.band_power = self.band_power + self._alpha * (self.band_error**2 - self.band_power)

    def extra_observations(self, simulation: Simulation) -> dict[str, np.ndarray]:
        return {"tremor_band_error": self.band_error.copy()}

    def extra_observation_bounds(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        high = np.full(2, WRIST_RANGE)
        return {"tremor_band_error": (-high, high)}

    def extra_reward(self, simulation: Simulation, tracking: float) -> float:
        band = float(np.linalg.norm(self.band_error))
        tremor = float(rewards.tolerance(band, (0.0, TREMOR_BOUND), margin=TREMOR_MARGIN, sigmoid="gaussian"))
        return 0.5 * tracking + 0.5 * tremor

    def extra_info(self, simulation: Simulation) -> dict[str, Any]:
        """``tremor_band_error`` (2–7 Hz part of the RUD, FE tracking error) [rad],
        ``tremor_band_power`` (its running mean square, 1 s time constant) [rad²],
        ``tremor_torque`` (the tremor on u_RUD, u_FE now) [N m], then the interaction
        (:meth:`TaweTask.extra_info`)."""
        return {
            **super().extra_info(simulation),
            "tremor_band_error": self.band_error.copy(),
            "tremor_band_power": self.band_power.copy(),
            "tremor_torque": self.episode.reference.disturbance[simulation.k, :2].copy(),
        }


class TaweEnv(TrackingEnv):
    """Gymnasium TAWE environment (``iorac_mj/TaweTrack-v0``, ``iorac_mj/TaweTremor-v0``).

    Args:
        task: ``"track"`` or ``"tremor"``.
        time_limit, randomize, plant_kwargs, model_kwargs, attachment, iorac_options: see
            :class:`TaweTask`.
        residual, residual_scale, render_mode, width, height: see
            :class:`~iorac_mj.envs.gym_env.TrackingEnv`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 250}

    def __init__(
        self,
        task: str = "track",
        *,
        time_limit: float | None = None,
        randomize: Any = False,
        plant_kwargs: dict[str, Any] | None = None,
        model_kwargs: dict[str, Any] | None = None,
        attachment: robot.Attachment | Mapping[str, Any] | None = None,
        iorac_options: Mapping[str, Any] | None = None,
        residual: bool = False,
        residual_scale: float = 0.1,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        **options: Any,
    ):
        tasks = {"track": TaweTrack, "tremor": TaweTremor}
        if task not in tasks:
            raise ConfigError(f"unknown TAWE task {task!r}; choose from {', '.join(tasks)}")
        logic = tasks[task](
            time_limit=time_limit,
            randomize=randomize,
            plant_kwargs=plant_kwargs,
            model_kwargs=model_kwargs,
            attachment=attachment,
            iorac_options=iorac_options,
            **options,
        )
        super().__init__(
            logic,
            render_mode=render_mode,
            width=width,
            height=height,
            residual=residual,
            residual_scale=residual_scale,
        )


@SUITE.add("benchmarking")
def track(
    time_limit: float = TaweTrack.default_time_limit,
    random: Any = None,
    plant_kwargs: dict[str, Any] | None = None,
    model_kwargs: dict[str, Any] | None = None,
    environment_kwargs: dict[str, Any] | None = None,
    attachment: robot.Attachment | Mapping[str, Any] | None = None,
    iorac_options: Mapping[str, Any] | None = None,
    **options: Any,
) -> control.Environment:
    """Track the study's random wrist reference (q_RUD, q_FE) from the closed pose at q_p = 0
    (``attachment``: see :class:`TaweTask`; ``physics.interaction()`` reads its wrench)."""
    logic = TaweTrack(
        time_limit=time_limit,
        plant_kwargs=plant_kwargs,
        model_kwargs=model_kwargs,
        attachment=attachment,
        iorac_options=iorac_options,
        **options,
    )
    return environment(logic, Physics, random, environment_kwargs)


@SUITE.add()
def tremor(
    time_limit: float = TaweTremor.default_time_limit,
    random: Any = None,
    plant_kwargs: dict[str, Any] | None = None,
    model_kwargs: dict[str, Any] | None = None,
    environment_kwargs: dict[str, Any] | None = None,
    attachment: robot.Attachment | Mapping[str, Any] | None = None,
    iorac_options: Mapping[str, Any] | None = None,
    **options: Any,
) -> control.Environment:
    """Track the wrist reference against the study's tremor torque (reward: tracking and
    tremor-band error; ``attachment``: see :class:`TaweTask`)."""
    logic = TaweTremor(
        time_limit=time_limit,
        plant_kwargs=plant_kwargs,
        model_kwargs=model_kwargs,
        attachment=attachment,
        iorac_options=iorac_options,
        **options,
    )
    return environment(logic, Physics, random, environment_kwargs)

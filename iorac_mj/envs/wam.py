"""WAM environments: the Barrett WAM 7-DOF (:class:`~iorac_mj.robots.wam.WamPlant`,
``implicitfast`` at 0.5 ms, the study's perturbed ``test`` parameter set by default, scene
camera ``study``), controlled every 2.5 ms (400 Hz, the study's controllers).

Task ``track``: follow small random smooth excursions about the study's path start
(keyframe ``path_start``, tool pointing down in front of the robot),
``r_j(t) = q0_j + A_j (1 − cos 2π f_j t)`` with A_j ~ U(−0.2, 0.2) rad and
f_j ~ U(0.1, 0.4) Hz drawn from the episode seed (the reference starts at rest at q0).
``noisy=True``: the study's joint-1 measurement chain (angle noise N(0, σ²), σ = 0.0226
rad, the rate from a 15 rad/s filtered difference of the noisy angle, both at the plant
rate), drawn from the episode's noise Generator.

Actions: the seven joint torques [N m], bounded by the motors' ``ctrlrange``
(:data:`iorac_mj.robots.wam.TORQUE_LIMITS`, the spec's continuous limits). Observations
(28): ``joint_angles`` q (7) [rad] and ``joint_velocities`` q̇ (7) [rad/s] as measured
(noisy on joint 1 with ``noisy``), ``reference_angles`` r (7) [rad],
``reference_velocities`` ṙ (7) [rad/s]; the reward and ``info["tracking_error"]`` use the
true state. Divergence: a joint 0.2 rad beyond its range or a rate above 100 rad/s.
Residual controller: the study's computed torque with the joint-1 EKF (controller
``computed_torque`` of :func:`iorac_mj.scenarios.wam.make_controller`: the nominal model, the
project's gains, the torque limits; the EKF filters joint 1 at every plant sample),
ticking at t = 0, 2.5 ms, …
"""

from __future__ import annotations

import functools
from typing import Any

import mujoco
import numpy as np
from dm_control.rl import control
from dm_control.utils import containers

from iorac_mj.envs.core import SIGNAL_STREAM, Episode, Randomization, TrackingTask, episode_rng
from iorac_mj.envs.dm_task import environment
from iorac_mj.envs.gym_env import TrackingEnv
from iorac_mj.envs.physics import RobotPhysics
from iorac_mj.errors import ConfigError
from iorac_mj.interfaces import Controller, Measurement, Plant, Reference
from iorac_mj.robots import wam as robot
from iorac_mj.robots.inertial import LinkInertial

SUITE = containers.TaggedTasks()
#: the keyframe episodes start in: the start of the study's path (tool pointing down in
#: front of the robot)
START_KEY = "path_start"
#: the study's joint-1 noise [rad] and rate-differentiator bandwidth [rad/s] (noisy setting)
NOISE_STD = 0.0226
VELOCITY_CUTOFF = 15.0
#: reference: largest excursion amplitude [rad] and frequency range [Hz]
REFERENCE_AMPLITUDE = 0.2
REFERENCE_FREQUENCIES = (0.1, 0.4)
#: how far beyond its range a joint may go before the episode ends [rad]
RANGE_MARGIN = 0.2


class Physics(RobotPhysics):
    """WAM physics with named accessors (joints j1..j7)."""

    JOINT_NAMES = robot.JOINT_NAMES

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position [m] and rotation matrix of the tool site."""
        return self.site_pose(robot.TOOL_SITE)


class WamTrack(TrackingTask):
    """Track random excursions about the path start.

    Args:
        time_limit: episode length [s].
        randomize: see :class:`~iorac_mj.envs.core.Randomization` (link masses,
            inertias, COMs, armatures, damping; the joint-1 noise level).
        parameters: the plant's parameter set, ``"test"`` (the study's) or ``"nominal"``.
        noisy: the study's joint-1 measurement noise.
        noise_std: its standard deviation [rad].
        velocity_cutoff: the joint-1 rate differentiator's bandwidth [rad/s].
    """

    domain = "wam"
    name = "track"
    camera = "study"
    control_every = 5
    action_names = robot.ACTUATOR_NAMES
    coordinate_names = robot.JOINT_NAMES
    default_time_limit = 10.0

    def __init__(
        self,
        *,
        time_limit: float | None = None,
        randomize: Any = False,
        parameters: str = "test",
        noisy: bool = False,
        noise_std: float = NOISE_STD,
        velocity_cutoff: float = VELOCITY_CUTOFF,
    ):
        self.parameters = robot.parameter_set(parameters)
        self.noise_std = float(noise_std) if noisy else 0.0
        if noisy and not (np.isfinite(self.noise_std) and self.noise_std > 0):
            raise ConfigError(f"noise_std must be a positive number of radians, got {noise_std!r}")
        self.velocity_cutoff = float(velocity_cutoff)
        super().__init__(time_limit=time_limit, randomize=randomize)

    def nominal_parameters(self) -> robot.WamParameters:
        return self.parameters

    def build_plant(self, params: robot.WamParameters) -> Plant:
        model = robot.load(params, scene=True)
        q0 = model.key_qpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, START_KEY)].copy()
        # the episode's noise Generator replaces this placeholder (start_episode)
        rng = np.random.default_rng(0) if self.noise_std > 0 else None
        return robot.WamPlant(
            model=model, q0=q0, noise_std=self.noise_std, rng=rng, velocity_cutoff=self.velocity_cutoff
        )

    def torque_limit_of(self, plant: Plant) -> np.ndarray:
        return plant.u_high

    def angle_bounds(self, plant: Plant) -> tuple[np.ndarray, np.ndarray]:
        return robot.JOINT_LOWER - RANGE_MARGIN, robot.JOINT_UPPER + RANGE_MARGIN

    def randomize_parameters(
        self, params: robot.WamParameters, rng: np.random.Generator, ranges: Randomization
    ) -> tuple[robot.WamParameters, dict[str, Any]]:
        n = len(params.links)
        drawn = {
            "link_mass": ranges.draw(rng, "link_mass", n),
            "link_inertia": ranges.draw(rng, "link_inertia", n),
            "link_com": ranges.draw(rng, "link_com", (n, 3)),
            "armature": ranges.draw(rng, "armature", n),
            "joint_damping": ranges.draw(rng, "joint_damping", n),
            "sensor_noise": ranges.draw(rng, "sensor_noise"),
        }
        links = tuple(
            LinkInertial(
                float(link.mass * drawn["link_mass"][i]),
                tuple(float(c) for c in np.asarray(link.com) * drawn["link_com"][i]),
                tuple(float(v) for v in np.asarray(link.inertia) * drawn["link_inertia"][i]),
            )
            for i, link in enumerate(params.links)
        )
        out = robot.WamParameters(
            name="randomized",
            links=links,
            armature=tuple(float(v) for v in np.asarray(params.armature) * drawn["armature"]),
            damping=tuple(float(v) for v in np.asarray(params.damping) * drawn["joint_damping"]),
            frictionloss=params.frictionloss,
            description=f"'{params.name}' randomised by iorac_mj.envs",
        )
        out.validate()
        return out, drawn

    def draw_signals(
        self, seed: int, ranges: Randomization | None, rng: np.random.Generator
    ) -> tuple[Reference, dict[str, Any]]:
        signal_rng = episode_rng(seed, SIGNAL_STREAM)
        n_joints = len(self.coordinate_names)
        amplitude = signal_rng.uniform(-REFERENCE_AMPLITUDE, REFERENCE_AMPLITUDE, n_joints)
        w = 2 * np.pi * signal_rng.uniform(*REFERENCE_FREQUENCIES, n_joints)
        q0 = self.nominal_plant().q0
        t = np.arange(self.n_samples) * self.timestep
        phase = np.outer(t, w)
        r = q0 + amplitude * (1.0 - np.cos(phase))
        rd = amplitude * w * np.sin(phase)
        rdd = amplitude * w**2 * np.cos(phase)
        return Reference(t, r, rd, rdd), {}

    def start_episode(self, episode: Episode) -> None:
        plant = episode.plant
        if self.noise_std > 0:
            plant.rng = episode.noise_rng
            plant.noise_std = self.noise_std * episode.randomization.get("sensor_noise", 1.0)

    def true_state(self, plant: Plant, measurement: Measurement) -> tuple[np.ndarray, np.ndarray]:
        return plant.true_state()

    def make_controller(self) -> Controller:
        from iorac_mj.scenarios import wam as study

        config, tuning = _study_tuning(self.timestep, self.control_every)
        return study.make_controller("computed_torque", config, tuning)


@functools.cache
def _study_tuning(timestep: float, control_every: int):
    """The WAM study's configuration and gains for this plant step and controller period
    (tuned once per process: the study's ``tune`` linearises the nominal model)."""
    from iorac_mj.scenarios import wam as study

    config = study.WamConfig(timestep=timestep, control_every=control_every)
    return config, study.tune(config)


class WamEnv(TrackingEnv):
    """Gymnasium WAM environment (``iorac_mj/WamTrack-v0``, ``iorac_mj/WamTrackNoisy-v0``).

    Args:
        task: ``"track"``.
        time_limit, randomize, parameters, noisy, noise_std, velocity_cutoff: see
            :class:`WamTrack`.
        residual, residual_scale, render_mode, width, height: see
            :class:`~iorac_mj.envs.gym_env.TrackingEnv`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 400}

    def __init__(
        self,
        task: str = "track",
        *,
        time_limit: float | None = None,
        randomize: Any = False,
        parameters: str = "test",
        noisy: bool = False,
        noise_std: float = NOISE_STD,
        velocity_cutoff: float = VELOCITY_CUTOFF,
        residual: bool = False,
        residual_scale: float = 0.1,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
    ):
        if task != "track":
            raise ConfigError(f"unknown WAM task {task!r}; choose track")
        logic = WamTrack(
            time_limit=time_limit,
            randomize=randomize,
            parameters=parameters,
            noisy=noisy,
            noise_std=noise_std,
            velocity_cutoff=velocity_cutoff,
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
    time_limit: float = WamTrack.default_time_limit,
    random: Any = None,
    parameters: str = "test",
    environment_kwargs: dict[str, Any] | None = None,
) -> control.Environment:
    """Track small random excursions about the study's path start (keyframe
    ``path_start``; reward: tracking error)."""
    return environment(
        WamTrack(time_limit=time_limit, parameters=parameters), Physics, random, environment_kwargs
    )


@SUITE.add()
def track_noisy(
    time_limit: float = WamTrack.default_time_limit,
    random: Any = None,
    parameters: str = "test",
    noise_std: float = NOISE_STD,
    environment_kwargs: dict[str, Any] | None = None,
) -> control.Environment:
    """``track`` with the study's joint-1 measurement noise (observations as measured)."""
    logic = WamTrack(time_limit=time_limit, parameters=parameters, noisy=True, noise_std=noise_std)
    return environment(logic, Physics, random, environment_kwargs)

"""Arm4D environments: the 4-DOF upper-limb exoskeleton, the study's plant
(:class:`~iorac_mj.robots.arm4d.Arm4DPlant`, RK4 at 2 ms, with the scene's ``overview``
camera), controlled every 4 ms (250 Hz, the study's controller period).

Tasks:

* ``track``: follow the study's random harmonic joint reference (docs/arm4d.md A7,
  :func:`iorac_mj.scenarios.arm4d.reference_for` of the episode seed: A = 0.4,
  0.2–0.4 Hz, joint 3 × 0.5, about q0 = the ``home`` keyframe); ``disturbance=True``:
  the study's disturbance scenario (reference band 0.2–0.3 Hz, the joint disturbance
  0.2–0.4·√5 Hz × diag(3, 1, 3, 1) added to the torques at every plant step).
* ``hold``: hold a random pose q0 + U(−0.3, 0.3) rad per joint against gravity.

Actions: the four joint torques [N m], bounded by :data:`TORQUE_LIMIT` (the model's
motors are unbounded; the bound is about twice the largest torque IO-RAC asks for in the
study's runs: 122, 48, 13, 37 N m). Observations (16): ``joint_angles`` q (4) [rad],
``joint_velocities`` q̇ (4) [rad/s], ``reference_angles`` r (4) [rad],
``reference_velocities`` ṙ (4) [rad/s]. Divergence: a joint more than π from q0 or a rate
above 100 rad/s. Residual controller: the study's IO-RAC (14 parameters, links 3 and 4
unknown, :func:`iorac_mj.scenarios.arm4d.build_controller`), ticking at t = 0, 4 ms, …
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from dm_control.rl import control
from dm_control.utils import containers

from iorac_mj.envs.core import SIGNAL_STREAM, Randomization, TrackingTask, episode_rng, merge_options
from iorac_mj.envs.dm_task import environment
from iorac_mj.envs.gym_env import TrackingEnv
from iorac_mj.envs.physics import RobotPhysics
from iorac_mj.errors import ConfigError
from iorac_mj.interfaces import Controller, Plant, Reference
from iorac_mj.robots import arm4d as robot
from iorac_mj.robots.inertial import LinkInertial
from iorac_mj.scenarios import arm4d as arm4d_scenario

SUITE = containers.TaggedTasks()
#: torque bound of each motor [N m] (j1..j4)
TORQUE_LIMIT = np.array([250.0, 100.0, 30.0, 80.0])
#: a joint farther than this from its ``home`` angle ends the episode [rad]
ANGLE_RANGE = np.pi
#: hold task: the target's largest offset from q0 [rad]
HOLD_RANGE = 0.3


class Physics(RobotPhysics):
    """Arm4D physics with named accessors (joints j1..j4)."""

    JOINT_NAMES = robot.JOINT_NAMES

    def end_position(self) -> np.ndarray:
        """World position of the end point (site ``end``) [m]."""
        return self.site_position("end")


#: the Arm4DConfig fields an environment's IO-RAC controller may take (keywords, or
#: ``iorac_options``): the scenario's controller options
IORAC_OPTIONS = arm4d_scenario.CONTROLLER_OPTIONS


class Arm4DTask(TrackingTask):
    """The Arm4D tasks' common part.

    Args:
        time_limit: episode length [s].
        randomize: see :class:`~iorac_mj.envs.core.Randomization` (link masses,
            inertias, COMs, the joint damping; the disturbance amplitude).
        plant: ``"original"`` (the study's plant) or ``"rigid"``.
        disturbance: the study's joint disturbance (``track`` only).
        iorac_options: fields of :class:`~iorac_mj.scenarios.arm4d.Arm4DConfig` for the
            model-based IO-RAC controller (``residual=True``), among :data:`IORAC_OPTIONS`,
            e.g. ``{"uncertain_body": "consistent", "adaptation": "robust"}`` with the rigid
            plant (docs/arm4d.md A12, A13); default the study's.
        **options: the same fields as keywords (``adaptation="robust"``), the names the
            experiments' options have; an option given both ways must agree.
    """

    domain = "arm4d"
    camera = "overview"
    control_every = 2
    action_names = robot.ACTUATOR_NAMES
    coordinate_names = robot.JOINT_NAMES

    def __init__(
        self,
        *,
        time_limit: float | None = None,
        randomize: Any = False,
        plant: str = "original",
        disturbance: bool = False,
        iorac_options: Mapping[str, Any] | None = None,
        **options: Any,
    ):
        if plant not in robot.PLANTS:
            raise ConfigError(f"plant must be one of {', '.join(robot.PLANTS)}, got {plant!r}")
        self.plant_kind = plant
        self.disturbance = bool(disturbance)
        self.iorac_options = merge_options(IORAC_OPTIONS, iorac_options, options)
        self.study_config()  # invalid values fail here, with the study's message
        super().__init__(time_limit=time_limit, randomize=randomize)

    def study_config(self, seed: int = 0):
        """The study's configuration of this task (reference recipe, controller gains)."""
        name = "disturbance" if self.disturbance else "link34"
        return arm4d_scenario.Arm4DConfig(
            scenario=name, seed=seed, plant=self.plant_kind, **self.iorac_options
        )

    def nominal_parameters(self) -> robot.Arm4DParameters:
        return robot.DEFAULT_PARAMETERS

    def build_plant(self, params: robot.Arm4DParameters) -> Plant:
        return robot.Arm4DPlant(params, plant=self.plant_kind, scene=True)

    def torque_limit_of(self, plant: Plant) -> np.ndarray:
        return TORQUE_LIMIT

    def angle_bounds(self, plant: Plant) -> tuple[np.ndarray, np.ndarray]:
        return plant.q_init - ANGLE_RANGE, plant.q_init + ANGLE_RANGE

    def randomize_parameters(
        self, params: robot.Arm4DParameters, rng: np.random.Generator, ranges: Randomization
    ) -> tuple[robot.Arm4DParameters, dict[str, Any]]:
        n = len(params.links)
        drawn = {
            "link_mass": ranges.draw(rng, "link_mass", n),
            "link_inertia": ranges.draw(rng, "link_inertia", n),
            "link_com": ranges.draw(rng, "link_com", (n, 3)),
            "joint_damping": ranges.draw(rng, "joint_damping"),
        }
        links = tuple(
            LinkInertial(
                float(link.mass * drawn["link_mass"][i]),
                tuple(float(c) for c in np.asarray(link.com) * drawn["link_com"][i]),
                tuple(float(v) for v in np.asarray(link.inertia) * drawn["link_inertia"][i]),
            )
            for i, link in enumerate(params.links)
        )
        return replace(
            params, links=links, damping=params.damping * drawn["joint_damping"], name="randomized"
        ), drawn

    def make_controller(self) -> Controller:
        # as the study's run_one: the controller's kinematic model is the original plant's
        return arm4d_scenario.build_controller(self.study_config(), "iorac", robot.load(plant="original"))


class Arm4DTrack(Arm4DTask):
    """Track the study's reference (and disturbance) of the episode seed."""

    name = "track"
    default_time_limit = 20.0

    def draw_signals(
        self, seed: int, ranges: Randomization | None, rng: np.random.Generator
    ) -> tuple[Reference, dict[str, Any]]:
        ref = arm4d_scenario.reference_for(self.study_config(seed), self.n_samples)
        drawn: dict[str, Any] = {}
        if ref.disturbance is not None and ranges is not None:
            drawn["disturbance_amplitude"] = ranges.draw(rng, "disturbance_amplitude")
            ref = Reference(ref.t, ref.r, ref.rd, ref.rdd, ref.disturbance * drawn["disturbance_amplitude"])
        return ref, drawn


class Arm4DHold(Arm4DTask):
    """Hold a random pose near q0 (a constant reference)."""

    name = "hold"
    default_time_limit = 5.0

    def __init__(self, **kwargs: Any):
        if kwargs.get("disturbance"):
            raise ConfigError("the hold task has no disturbance")
        super().__init__(**kwargs)

    def draw_signals(
        self, seed: int, ranges: Randomization | None, rng: np.random.Generator
    ) -> tuple[Reference, dict[str, Any]]:
        q0 = self.nominal_plant().q_init
        target = q0 + episode_rng(seed, SIGNAL_STREAM).uniform(-HOLD_RANGE, HOLD_RANGE, q0.size)
        n = self.n_samples
        zeros = np.zeros((n, q0.size))
        return Reference(np.arange(n) * self.timestep, np.tile(target, (n, 1)), zeros, zeros.copy()), {}


class Arm4DEnv(TrackingEnv):
    """Gymnasium Arm4D environment (``iorac_mj/Arm4DTrack-v0``, ``iorac_mj/Arm4DHold-v0``).

    Args:
        task: ``"track"`` or ``"hold"``.
        time_limit, randomize, plant, disturbance, iorac_options, options: see :class:`Arm4DTask`.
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
        plant: str = "original",
        disturbance: bool = False,
        iorac_options: Mapping[str, Any] | None = None,
        residual: bool = False,
        residual_scale: float = 0.1,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        **options: Any,
    ):
        tasks = {"track": Arm4DTrack, "hold": Arm4DHold}
        if task not in tasks:
            raise ConfigError(f"unknown Arm4D task {task!r}; choose from {', '.join(tasks)}")
        logic = tasks[task](
            time_limit=time_limit,
            randomize=randomize,
            plant=plant,
            disturbance=disturbance,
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
    time_limit: float = Arm4DTrack.default_time_limit,
    random: Any = None,
    plant: str = "original",
    disturbance: bool = False,
    environment_kwargs: dict[str, Any] | None = None,
    iorac_options: Mapping[str, Any] | None = None,
    **options: Any,
) -> control.Environment:
    """Track the study's random harmonic joint reference from q0 (reward: tracking error;
    ``iorac_options``/``options``: the task's model-based controller, see :class:`Arm4DTask`)."""
    logic = Arm4DTrack(
        time_limit=time_limit, plant=plant, disturbance=disturbance, iorac_options=iorac_options, **options
    )
    return environment(logic, Physics, random, environment_kwargs)


@SUITE.add()
def hold(
    time_limit: float = Arm4DHold.default_time_limit,
    random: Any = None,
    plant: str = "original",
    environment_kwargs: dict[str, Any] | None = None,
    iorac_options: Mapping[str, Any] | None = None,
    **options: Any,
) -> control.Environment:
    """Hold a random pose near q0 (the ``home`` keyframe) against gravity (constant reference;
    ``iorac_options``/``options``: the task's model-based controller, see :class:`Arm4DTask`)."""
    logic = Arm4DHold(time_limit=time_limit, plant=plant, iorac_options=iorac_options, **options)
    return environment(logic, Physics, random, environment_kwargs)

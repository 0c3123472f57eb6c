"""The dm_control side of a :class:`~iorac_mj.envs.core.TrackingTask`: one ``Task`` class
for every domain (the logic is the tracking task's), and the ``Environment`` builder the
domains' suite functions call."""

from __future__ import annotations

import collections
from typing import Any

import numpy as np
from dm_control.rl import control
from dm_env import specs

from iorac_mj.envs.core import Simulation, TrackingTask, check_finite_action
from iorac_mj.envs.physics import RobotPhysics
from iorac_mj.errors import ConfigError


class TrackReference(control.Task):
    """A :class:`TrackingTask` as a dm_control task.

    Every episode draws its episode seed from the task's ``numpy.random.RandomState``
    (dm_control's seeded source of randomness) and starts the simulation there: the
    plant's initial pose at rest, t = 0. Actions are the motor torques [N m] (bounded by
    the task's torque limits, clipped; a NaN or infinite entry raises ``ValueError``
    naming it before the step, as in the Gymnasium envs); observations are the tracking task's (see
    :meth:`TrackingTask.observation`); the reward is its tracking reward; an episode ends
    with discount 0 when the state diverged (:meth:`TrackingTask.diverged`).

    Args:
        logic: the tracking task.
        random: seed or ``RandomState`` (dm_control convention).
    """

    def __init__(self, logic: TrackingTask, random: Any = None):
        if logic.randomization is not None:
            raise ConfigError(
                "the dm_control domains keep one model per environment: randomise with the Gymnasium environments"
            )
        self.logic = logic
        if not isinstance(random, np.random.RandomState):
            random = np.random.RandomState(random)
        self._random = random

    @property
    def random(self) -> np.random.RandomState:
        return self._random

    def initialize_episode(self, physics: RobotPhysics) -> None:
        seed = int(self._random.randint(0, 2**31 - 1))
        physics.simulation.reset(seed)

    def before_step(self, action: np.ndarray, physics: RobotPhysics) -> None:
        check_finite_action(action, self.logic.action_names)  # as the Gymnasium envs: ValueError
        physics.simulation.hold(np.asarray(action, float))

    def after_step(self, physics: RobotPhysics) -> None:
        self.logic.after_control_step(physics.simulation)

    def action_spec(self, physics: RobotPhysics) -> specs.BoundedArray:
        limit = self.logic.torque_limit
        return specs.BoundedArray(
            (limit.size,), float, -limit, limit, name="\t".join(self.logic.action_names)
        )

    def observation_spec(self, physics: RobotPhysics) -> collections.OrderedDict:
        return collections.OrderedDict(
            (name, specs.Array(low.shape, float, name=name))
            for name, (low, _) in self.logic.observation_bounds().items()
        )

    def get_observation(self, physics: RobotPhysics) -> collections.OrderedDict:
        return self.logic.observation(physics.simulation)

    def get_reward(self, physics: RobotPhysics) -> float:
        return self.logic.reward(physics.simulation)

    def get_termination(self, physics: RobotPhysics) -> float | None:
        return 0.0 if self.logic.diverged(physics.simulation) else None


def environment(
    logic: TrackingTask,
    physics_class: type[RobotPhysics],
    random: Any = None,
    environment_kwargs: dict[str, Any] | None = None,
) -> control.Environment:
    """The dm_control ``Environment`` of ``logic``: a ``physics_class`` view of its
    simulation, the task's control step and episode length."""
    simulation = Simulation(logic)
    physics = physics_class.from_simulation(simulation)
    kwargs = {"time_limit": logic.time_limit, "control_timestep": logic.control_timestep}
    kwargs.update(environment_kwargs or {})
    return control.Environment(physics, TrackReference(logic, random=random), **kwargs)

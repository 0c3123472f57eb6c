"""Environments on the project's robots (the same plants the studies step), for
Gymnasium and for dm_control.

Gymnasium: importing this package registers the IDs of :data:`ENV_IDS` under the
namespace ``iorac_mj`` (``gymnasium.register_envs(iorac_mj.envs)`` names the import for
linters)::

    >>> import gymnasium
    >>> import iorac_mj.envs
    >>> env = gymnasium.make("iorac_mj/Arm4DTrack-v0")
    >>> obs, info = env.reset(seed=0)

dm_control, suite style (one module per domain with a ``Physics`` subclass of the shared
:class:`~iorac_mj.envs.physics.RobotPhysics`, task functions in ``SUITE``)::

    >>> from iorac_mj import envs
    >>> env = envs.load("arm4d", "track", task_kwargs={"random": 0})
    >>> time_step = env.reset()

Both sides run the same :class:`~iorac_mj.envs.core.TrackingTask` logic (reference,
disturbance, observation, reward, divergence). Domains and tasks: :data:`ALL_TASKS`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

# the GL backend (EGL when headless, unless MUJOCO_GL is set) before dm_control picks one
import iorac_mj.render  # noqa: F401  isort: skip
import gymnasium
from dm_control.rl import control

from iorac_mj.envs import arm4d, tawe, wam
from iorac_mj.envs.core import Randomization
from iorac_mj.scenarios import registry

_DOMAINS = {"arm4d": arm4d, "tawe": tawe, "wam": wam}

#: (domain, task) pairs that :func:`load` accepts
ALL_TASKS: tuple[tuple[str, str], ...] = tuple(
    (name, task) for name, module in _DOMAINS.items() for task in module.SUITE
)

#: Gymnasium ID -> (entry point, keyword arguments): the scenario registry's
ENV_IDS: dict[str, tuple[str, dict[str, Any]]] = registry.GYM_IDS
registry.require_same("dm_control suite", ALL_TASKS, registry.DM_CONTROL_TASKS)


def _register() -> None:
    for env_id, (entry_point, kwargs) in ENV_IDS.items():
        if env_id not in gymnasium.registry:  # importing twice (e.g. a reload) registers once
            gymnasium.register(id=env_id, entry_point=entry_point, kwargs=dict(kwargs))


_register()


def load(
    domain_name: str,
    task_name: str,
    task_kwargs: dict[str, Any] | None = None,
    environment_kwargs: dict[str, Any] | None = None,
) -> control.Environment:
    """A dm_control ``Environment`` for ``domain_name`` / ``task_name``.

    Raises:
        ValueError: unknown domain or task (the message lists the valid ones).
    """
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; choose from {', '.join(_DOMAINS)}")
    suite: dict[str, Callable[..., control.Environment]] = _DOMAINS[domain_name].SUITE
    if task_name not in suite:
        raise ValueError(
            f"unknown task {task_name!r} for domain {domain_name!r}; choose from {', '.join(suite)}"
        )
    return suite[task_name](**(task_kwargs or {}), environment_kwargs=environment_kwargs)


__all__ = ["ALL_TASKS", "ENV_IDS", "Randomization", "load"]

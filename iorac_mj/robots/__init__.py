"""Robot models: parameter sets, MjSpec loading and plant wrappers.

Load any robot's compiled MuJoCo model by name::

    from iorac_mj import robots
    model = robots.load("arm4d", plant="rigid")   # keyword arguments go to that robot's loader
"""

from __future__ import annotations

import importlib
from typing import Any

import mujoco

#: robot name -> (module, name of its loader function)
ROBOTS: dict[str, tuple[str, str]] = {
    "arm4d": ("iorac_mj.robots.arm4d", "load"),
    "tawe": ("iorac_mj.robots.tawe", "load"),
    "wam": ("iorac_mj.robots.wam", "load_model"),
}


def load(name: str, **kwargs: Any) -> mujoco.MjModel:
    """The compiled model of robot ``name`` (see :data:`ROBOTS`).

    Raises:
        ValueError: unknown robot name (the message lists the known ones).
    """
    if name not in ROBOTS:
        raise ValueError(f"unknown robot {name!r}; choose from {', '.join(ROBOTS)}")
    module, function = ROBOTS[name]
    return getattr(importlib.import_module(module), function)(**kwargs)

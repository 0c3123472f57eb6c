"""The one list of scenarios, and which surface offers each.

Every surface derives its own registry from :data:`SCENARIOS`: the experiments
(experiments/<name>.py and the sweep's :data:`iorac_mj.bench.sweep.EXPERIMENTS`), the
benchmark's tasks (:data:`iorac_mj.bench.tasks.TASKS`), the Gymnasium IDs
(:data:`iorac_mj.envs.ENV_IDS`) and the dm_control suite (:data:`iorac_mj.envs.ALL_TASKS`).
A scenario added here and not to a surface's builders fails at that surface's import.

Entries name their builders by import path (``"module:attribute"``) so that this module
imports none of the layers above it.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from iorac_mj.errors import UserError


@dataclass(frozen=True)
class GymEntry:
    """A Gymnasium ID of a scenario: the entry point and its fixed keyword arguments."""

    env_id: str
    entry_point: str
    kwargs: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ScenarioEntry:
    """One scenario and the surfaces that offer it.

    Attributes:
        name: the scenario's name (also its experiment's, where it has one).
        robot: ``arm4d``, ``tawe`` or ``wam``.
        description: one line.
        study: the experiment's study, ``"module:Class"`` with its positional arguments
            (``None``: no experiment runs this scenario).
        benchmark: the benchmark tasks built on it.
        gymnasium: its Gymnasium IDs.
        dm_control: its dm_control ``(domain, task)`` pairs.
    """

    name: str
    robot: str
    description: str
    study: tuple[str, tuple[Any, ...]] | None = None
    benchmark: tuple[str, ...] = ()
    gymnasium: tuple[GymEntry, ...] = ()
    dm_control: tuple[tuple[str, str], ...] = ()


SCENARIOS: dict[str, ScenarioEntry] = {
    e.name: e
    for e in (
        ScenarioEntry(
            "arm4d_link4",
            "arm4d",
            "Arm4D IO-RAC, unknown body on link 4 (paper Fig. 2)",
            study=("iorac_mj.studies.arm4d:Arm4DStudy", ("link4",)),
            benchmark=("arm4d_link4",),
        ),
        ScenarioEntry(
            "arm4d_link34",
            "arm4d",
            "Arm4D IO-RAC, unknown bodies on links 3 and 4 (paper Fig. 3)",
            study=("iorac_mj.studies.arm4d:Arm4DStudy", ("link34",)),
            benchmark=("arm4d_link34",),
            gymnasium=(
                GymEntry("iorac_mj/Arm4DTrack-v0", "iorac_mj.envs.arm4d:Arm4DEnv", {"task": "track"}),
            ),
            dm_control=(("arm4d", "track"),),
        ),
        ScenarioEntry(
            "arm4d_disturbance",
            "arm4d",
            "Arm4D with joint disturbance: SMC vs PD vs IO-RAC feedback (paper Fig. 4)",
            study=("iorac_mj.studies.arm4d:Arm4DStudy", ("disturbance",)),
            benchmark=("arm4d_disturbance",),
        ),
        ScenarioEntry(
            "arm4d_hold",
            "arm4d",
            "Arm4D, hold a random pose near the home keyframe against gravity",
            gymnasium=(GymEntry("iorac_mj/Arm4DHold-v0", "iorac_mj.envs.arm4d:Arm4DEnv", {"task": "hold"}),),
            dm_control=(("arm4d", "hold"),),
        ),
        ScenarioEntry(
            "tawe_no_wki",
            "tawe",
            "TAWE wrist exoskeleton, IO-RAC on the reduced 2-DOF model, true state (paper Fig. 6)",
            study=("iorac_mj.studies.tawe:TaweStudy", ()),
            benchmark=("tawe_no_wki",),
            gymnasium=(GymEntry("iorac_mj/TaweTrack-v0", "iorac_mj.envs.tawe:TaweEnv", {"task": "track"}),),
            dm_control=(("tawe", "track"),),
        ),
        ScenarioEntry(
            "tawe_wki",
            "tawe",
            "TAWE with wrist kinematics identification (EKF), disturbance and tremor (paper Fig. 6)",
            study=("iorac_mj.studies.tawe_wki:TaweWkiStudy", ()),
            benchmark=("tawe_tremor",),
            gymnasium=(GymEntry("iorac_mj/TaweTremor-v0", "iorac_mj.envs.tawe:TaweEnv", {"task": "tremor"}),),
            dm_control=(("tawe", "tremor"),),
        ),
        ScenarioEntry(
            "wam_joint_control",
            "wam",
            "Barrett WAM joint-space control: PID, feedforward, computed torque, joint-1 EKF",
            study=("iorac_mj.studies.wam:WamStudy", ()),
            benchmark=("wam_clean", "wam_noisy"),
            gymnasium=(
                GymEntry("iorac_mj/WamTrack-v0", "iorac_mj.envs.wam:WamEnv", {"task": "track"}),
                GymEntry(
                    "iorac_mj/WamTrackNoisy-v0", "iorac_mj.envs.wam:WamEnv", {"task": "track", "noisy": True}
                ),
            ),
            dm_control=(("wam", "track"), ("wam", "track_noisy")),
        ),
    )
}

#: the scenarios an experiment runs (experiments/<name>.py), in the registry's order
EXPERIMENTS: tuple[str, ...] = tuple(name for name, e in SCENARIOS.items() if e.study is not None)
#: benchmark task names, in the registry's order
BENCHMARK_TASKS: tuple[str, ...] = tuple(t for e in SCENARIOS.values() for t in e.benchmark)
#: Gymnasium ID → (entry point, keyword arguments)
GYM_IDS: dict[str, tuple[str, dict[str, Any]]] = {
    g.env_id: (g.entry_point, dict(g.kwargs)) for e in SCENARIOS.values() for g in e.gymnasium
}
#: dm_control (domain, task) pairs
DM_CONTROL_TASKS: tuple[tuple[str, str], ...] = tuple(p for e in SCENARIOS.values() for p in e.dm_control)


def require_same(surface: str, offered: Iterable[Any], listed: Iterable[Any]) -> None:
    """A surface's import-time check: it offers exactly what the registry lists for it.

    Raises:
        ImportError: naming what the surface offers and the registry lists.
    """
    offered, listed = sorted(set(offered)), sorted(set(listed))
    if offered != listed:
        raise ImportError(f"{surface} {offered} differs from the scenario registry's {listed}")


def resolve(path: str) -> Any:
    """The object named ``"module:attribute"``."""
    module, _, attribute = path.partition(":")
    return getattr(importlib.import_module(module), attribute)


def study_for(experiment: str) -> Any:
    """A fresh study (:class:`iorac_mj.studies.base.Study`) of ``experiment``, the one
    experiments/<experiment>.py runs.

    Raises:
        UserError: ``experiment`` runs no study (the message lists those that do).
    """
    entry = SCENARIOS.get(experiment)
    if entry is None or entry.study is None:
        raise UserError(f"unknown experiment {experiment!r}; choose one of {', '.join(EXPERIMENTS)}")
    path, args = entry.study
    return resolve(path)(*args)

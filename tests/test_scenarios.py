"""The scenario registry is the one list every surface derives from: the experiments and
the sweep, the benchmark's tasks, the Gymnasium IDs and the dm_control suite each offer
exactly the scenarios (and names) the registry lists for them."""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path

import gymnasium
import pytest

from iorac_mj import envs
from iorac_mj.bench import sweep, tasks
from iorac_mj.errors import UserError
from iorac_mj.scenarios import registry

ROOT = Path(__file__).resolve().parents[1]


def test_experiments_are_the_registry_studies():
    modules = sorted(p.stem for p in (ROOT / "experiments").glob("*.py") if not p.stem.startswith("_"))
    assert modules == sorted(registry.EXPERIMENTS)
    assert sweep.EXPERIMENTS == registry.EXPERIMENTS
    for name in registry.EXPERIMENTS:
        study = importlib.import_module(f"experiments.{name}").main  # the thin script's entry point
        assert callable(study)
        assert registry.study_for(name).name == name  # the study the script runs is the scenario's


def test_benchmark_tasks_are_the_registry_tasks():
    assert list(tasks.TASKS) == list(registry.BENCHMARK_TASKS)
    for entry in registry.SCENARIOS.values():
        for name in entry.benchmark:
            assert tasks.TASKS[name].robot == entry.robot, name


def test_gymnasium_ids_are_the_registry_ids():
    assert envs.ENV_IDS == registry.GYM_IDS
    ours = {env_id for env_id in gymnasium.registry if env_id.startswith("iorac_mj/")}
    assert ours == set(registry.GYM_IDS)
    for env_id, (entry_point, kwargs) in registry.GYM_IDS.items():
        spec = gymnasium.spec(env_id)
        assert spec.entry_point == entry_point and spec.kwargs == kwargs


def test_dm_control_suite_is_the_registry_suite():
    assert sorted(envs.ALL_TASKS) == sorted(registry.DM_CONTROL_TASKS)
    for entry in registry.SCENARIOS.values():
        for domain, _ in entry.dm_control:
            assert domain == entry.robot


def test_every_scenario_is_offered_somewhere_and_names_are_unique():
    for entry in registry.SCENARIOS.values():
        assert entry.study or entry.benchmark or entry.gymnasium or entry.dm_control, entry.name
    for names in (registry.BENCHMARK_TASKS, list(registry.GYM_IDS), registry.DM_CONTROL_TASKS):
        assert len(set(names)) == len(names)


def test_unknown_experiment_is_one_clear_error():
    with pytest.raises(UserError, match="choose one of arm4d_link4, arm4d_link34"):
        registry.study_for("arm4d_hold")  # a scenario without an experiment
    with pytest.raises(UserError, match="unknown experiment 'nope'"):
        sweep.study_for("nope")


def test_a_surface_that_differs_from_the_registry_fails():
    """The surfaces' import-time check: offering one task more or less than the registry
    lists is an ImportError naming both lists."""
    registry.require_same("benchmark tasks", tasks.TASK_BUILDERS, registry.BENCHMARK_TASKS)
    with pytest.raises(ImportError, match="benchmark tasks .* differs from the scenario registry's"):
        registry.require_same("benchmark tasks", [*tasks.TASK_BUILDERS, "extra"], registry.BENCHMARK_TASKS)
    with pytest.raises(ImportError, match="dm_control suite"):
        registry.require_same("dm_control suite", envs.ALL_TASKS[1:], registry.DM_CONTROL_TASKS)


def test_registry_entries_are_frozen():
    entry = next(iter(registry.SCENARIOS.values()))
    with pytest.raises(dataclasses.FrozenInstanceError):
        entry.name = "x"  # type: ignore[misc]

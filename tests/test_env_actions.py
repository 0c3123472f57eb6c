"""A non-finite action, in both APIs (docs/safety.md#environments-non-finite-actions): ``ValueError`` naming the
entries, raised before anything is applied (the episode goes on with the next finite
action); a finite action out of its bounds is clipped. Gymnasium's checker still passes,
and an async vector env raises the same error."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from iorac_mj import envs
from iorac_mj.envs import ENV_IDS

BAD = [np.nan, np.inf, -np.inf]


@pytest.mark.parametrize("env_id", tuple(ENV_IDS))
def test_gymnasium_refuses_a_non_finite_action_and_clips_an_out_of_bounds_one(env_id):
    env = gymnasium.make(env_id, time_limit=0.1).unwrapped
    fresh = gymnasium.make(env_id, time_limit=0.1).unwrapped
    n = env.action_space.shape[0]
    names = env.unwrapped.task.action_names
    obs0, _ = env.reset(seed=3)
    fresh.reset(seed=3)
    for bad in BAD:
        action = np.zeros(n, np.float32)
        action[-1] = bad
        with pytest.raises(ValueError, match=rf"not finite: \[{n - 1}\] {names[-1]} = {bad}"):
            env.step(action)
    np.testing.assert_array_equal(env._observation(), obs0)  # nothing was applied
    # the episode goes on; beyond the bounds is the bound
    big = np.full(n, 5.0, np.float32)
    obs, *_ = env.step(big)
    expected, *_ = fresh.step(np.ones(n, np.float32))
    np.testing.assert_array_equal(obs, expected)


def test_the_checker_passes_and_an_async_vector_env_raises_the_same_error():
    env_id = next(iter(ENV_IDS))
    check_env(gymnasium.make(env_id, time_limit=0.1).unwrapped)
    vec = gymnasium.make_vec(env_id, num_envs=2, vectorization_mode="async", time_limit=0.1)
    try:
        vec.reset(seed=0)
        action = np.zeros(vec.action_space.shape, np.float32)
        action[1, 0] = np.nan
        with pytest.raises(ValueError, match="the action must be finite"):
            vec.step(action)
    finally:
        vec.close(terminate=True)


@pytest.mark.parametrize("domain, task", envs.ALL_TASKS)
def test_dm_control_refuses_a_non_finite_action_the_same_way(domain, task):
    env = envs.load(domain, task, task_kwargs={"random": 0, "time_limit": 0.1})
    env.reset()
    spec = env.action_spec()
    names = spec.name.split("\t")
    for bad in BAD:
        action = np.zeros(spec.shape)
        action[0] = bad
        with pytest.raises(ValueError, match=rf"not finite: \[0\] {names[0]} = {bad}"):
            env.step(action)
    step = env.step(spec.maximum * 3.0)  # clipped to the torque limits
    assert np.all(np.isfinite(np.concatenate([np.ravel(v) for v in step.observation.values()])))

"""Speed of the Gymnasium environments against their floor, the bare MuJoCo steps an
environment step takes (``control_every`` ``mj_step`` calls of the same plant), in one process.

    python -m benchmarks.env_speed [--steps 3000] [--repeats 3]

Prints, per environment: env steps per second (zero action; best of the repeats, CPU time),
the floor's steps per second and their ratio, and the CPU time of a reset (a new episode:
its reference drawn, the runner started).
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import mujoco
import numpy as np

import iorac_mj.envs  # noqa: F401  (registers the IDs)
from iorac_mj.scenarios import registry


def env_rate(env_id: str, steps: int, repeats: int) -> tuple[float, float, float]:
    """(env steps/s, floor steps/s, reset ms), CPU time, best of ``repeats``."""
    env = gymnasium.make(env_id)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, np.float32)
    best_env = 0.0
    for rep in range(repeats):
        env.reset(seed=rep)
        t0 = time.process_time()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset(seed=rep)
        best_env = max(best_env, steps / (time.process_time() - t0))
    task = env.unwrapped.task
    plant = task.nominal_plant()
    model, data = plant.model, mujoco.MjData(plant.model)
    best_floor = 0.0
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(steps):
            for _ in range(task.control_every):
                mujoco.mj_step(model, data)
        best_floor = max(best_floor, steps / (time.process_time() - t0))
    t0 = time.process_time()
    for seed in range(10):
        env.reset(seed=seed)
    reset_ms = 1e3 * (time.process_time() - t0) / 10
    env.close()
    return best_env, best_floor, reset_ms


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    print(
        f"{'environment':28s} {'env steps/s':>12s} {'floor steps/s':>14s} {'env/floor':>10s} {'reset [ms]':>11s}"
    )
    for env_id in registry.GYM_IDS:
        rate, floor, reset_ms = env_rate(env_id, args.steps, args.repeats)
        print(f"{env_id:28s} {rate:12.0f} {floor:14.0f} {rate / floor:10.2f} {reset_ms:11.2f}")


if __name__ == "__main__":
    main()

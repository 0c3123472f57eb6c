"""Speed of the TAWE no-WKI closed loop (IO-RAC at 250 Hz on the 500-Hz constrained plant,
recording on) against the bare constrained plant loop, in one process.

Loops (all for the same number of plant steps, on the run's scene model):

* ``mj_step only``: ``mujoco.mj_step`` on the plant's model and data;
* ``bare constrained loop`` (the baseline of the ratios): :class:`~iorac_mj.robots.tawe.TawePlant`
  stepped with a constant input (``apply`` once, then ``step``: the per-step Euler-rate
  damping refresh included);
* ``closed loop``: :func:`iorac_mj.studies.tawe.run_one`, the experiment's loop (IO-RAC,
  ArrayRecorder and closure monitor on; no MCAP, no video, no figures).

The loops run ``--repeat`` times, interleaved (bare, closed, bare, closed, ...), so that a
change of the machine's load hits both; each ratio is closed ÷ bare of the same repeat,
reported as the best and the median over the repeats, of wall time and of this process's
CPU time (less sensitive to other processes on a shared machine), with the load average.
Then the controller tick is split into its parts on a state of the run (best of several
passes).

Issue targets: closed loop ≤ 3× the bare constrained loop and ≥ 30× real time.

Run: python -m benchmarks.tawe_loop [--duration 20] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import mujoco
import numpy as np

from iorac_mj.interfaces import ReferenceSample
from iorac_mj.robots import tawe
from iorac_mj.scenarios import tawe as study
from iorac_mj.sim import sample_count


def bare_loop(plant: tawe.TawePlant, steps: int, *, raw: bool) -> tuple[float, float]:
    """(wall, CPU) time [s] of ``steps`` plant steps with a constant small TAWE torque."""
    plant.reset()
    plant.apply(np.array([0.0, 0.0, 0.01, -0.01]))
    m, d = plant.model, plant.data
    start, cpu = time.perf_counter(), time.process_time()
    if raw:
        for _ in range(steps):
            mujoco.mj_step(m, d)
    else:
        for _ in range(steps):
            plant.step()
    return time.perf_counter() - start, time.process_time() - cpu


def closed_loop(config: study.TaweConfig, reference) -> tuple[float, float]:
    """(wall, CPU) time [s] of the experiment's loop (wall as ``run_one`` measures it)."""
    cpu = time.process_time()
    wall = study.run_one(config, reference, progress=False).wall_time
    return wall, time.process_time() - cpu


def best_us(func, n: int = 400, passes: int = 5) -> float:
    """Fastest of ``passes`` timings of ``n`` calls, per call [µs]."""
    best = np.inf
    for _ in range(passes):
        start = time.perf_counter()
        for _ in range(n):
            func()
        best = min(best, time.perf_counter() - start)
    return best / n * 1e6


def tick_parts(config: study.TaweConfig) -> dict[str, float]:
    """Per-call cost [µs] of the controller tick's parts at a closed state of the plant."""
    plant = tawe.TawePlant(initial=(0.1, -0.2))
    plant.set_state(0.1, -0.2, 0.5, -0.3)
    meas = plant.measure(0.0)
    controller = study.build_controller(config, tawe.load())
    iorac = controller.inner
    model = iorac.model
    theta = study.true_parameters()
    model.set_parameters(theta)
    model.observe(meas)
    reduced = model.reduced
    zeta, zeta_dot, xi = np.array([0.1, 0.2]), np.array([0.3, -0.1]), np.array([0.01, 0.02])
    Jc, _ = reduced.rate
    lifted = np.array([Jc @ zeta, Jc @ zeta_dot, Jc @ xi])
    ref = ReferenceSample(0.0, np.array([0.1, -0.2]), np.zeros(2), np.zeros(2))
    parts = {
        "measure (plant)": best_us(lambda: plant.measure(0.0)),
        "IO-RAC tick (observe + terms + law + update)": best_us(lambda: iorac.compute(meas, ref)),
        "  model.observe": best_us(lambda: model.observe(meas)),
        "    wrist split (compiled)": best_us(lambda: model.state_from_measurement(meas.q, meas.qd)),
        "    full model update (AdaptiveChainModel)": best_us(
            lambda: reduced.full.update(model.qpos, model.qvel)
        ),
        "    rate map J_c, J̇_c (4 MuJoCo calls + compiled)": best_us(
            lambda: reduced.chain.rate_map_into(reduced.data, *reduced.rate)
        ),
        "  model.control_terms": best_us(lambda: model.control_terms(zeta, zeta_dot, xi)),
        "    full model control_terms (AdaptiveChainModel)": best_us(
            lambda: reduced.full.control_terms(lifted[0], lifted[1], lifted[2])
        ),
        "  model.set_parameters": best_us(lambda: model.set_parameters(theta)),
    }
    return parts


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds per loop (default 20)")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved repeats (default 3)")
    args = ap.parse_args(argv)
    n = sample_count(args.duration, tawe.TIMESTEP)
    steps = n - 1
    plant = tawe.TawePlant(model=tawe.load(scene=True))
    config = study.TaweConfig(duration=args.duration)
    reference = study.reference_for(config, n)
    study.run_one(config, study.reference_for(config, 50), progress=False)  # compile / load the kernels
    raw, bare, loop = [], [], []
    for _ in range(args.repeat):
        raw.append(bare_loop(plant, steps, raw=True))
        bare.append(bare_loop(plant, steps, raw=False))
        loop.append(closed_loop(config, reference))
    load = os.getloadavg()
    print(
        f"TAWE no-WKI: {args.duration:g} simulated s = {steps} RK4 steps of {tawe.TIMESTEP * 1e3:g} ms, "
        f"controller at 250 Hz; {args.repeat} interleaved repeats; load average "
        f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs"
    )
    print(f"{'loop':24s} {'best wall [s]':>13s} {'real-time x':>12s} {'us/step':>8s} {'best CPU [s]':>13s}")
    for label, runs in (("mj_step only", raw), ("bare constrained loop", bare), ("closed loop", loop)):
        wall, cpu = min(r[0] for r in runs), min(r[1] for r in runs)
        print(f"{label:24s} {wall:13.3f} {args.duration / wall:12.1f} {1e6 * wall / steps:8.1f} {cpu:13.3f}")
    for k, what in ((0, "wall"), (1, "CPU")):
        ratios = [c[k] / b[k] for c, b in zip(loop, bare, strict=True)]
        ratios_raw = [c[k] / b[k] for c, b in zip(loop, raw, strict=True)]
        print(
            f"closed loop / bare constrained loop ({what}): best {min(ratios):.2f}x, median "
            f"{statistics.median(ratios):.2f}x (target <= 3x); / mj_step only: best {min(ratios_raw):.2f}x"
        )
    best = min(r[0] for r in loop)
    print(f"closed loop real time: best {args.duration / best:.1f}x (target >= 30x)")
    print("\nper call at one state (best of 5 passes), µs:")
    for label, us in tick_parts(config).items():
        print(f"  {label:58s} {us:7.1f}")


if __name__ == "__main__":
    main()

"""Cost of each recorder relative to the bare run, measured in one process.

    python benchmarks/recorders.py [--duration 10] [--repeats 2]

The plant is the Barrett WAM (``iorac_mj.robots.wam.WamPlant``, its scene with the floor)
under computed-torque control (``iorac_mj.control.computed_torque``) along a 0.3 Hz sine on
every joint, 500 Hz plant and 250 Hz control. Each configuration runs ``--repeats`` times
and the fastest wall time and this thread's CPU time (less sensitive to other processes on
a shared machine) are kept. Outputs go to a temporary folder that is deleted.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from iorac_mj import render  # noqa: E402  (headless GL backend before mujoco loads it)
from iorac_mj.control.computed_torque import ComputedTorque  # noqa: E402
from iorac_mj.logs import McapRecorder  # noqa: E402
from iorac_mj.robots.wam import WamPlant  # noqa: E402
from iorac_mj.sim import ArrayRecorder, Reference, sample_count, simulate  # noqa: E402


def sine_reference(duration: float, h: float, n: int) -> Reference:
    t = np.arange(sample_count(duration, h)) * h
    w = 2 * np.pi * 0.3
    amp = np.full(n, 0.3)
    r = amp * np.sin(w * t)[:, None]
    rd = amp * w * np.cos(w * t)[:, None]
    rdd = -amp * w**2 * np.sin(w * t)[:, None]
    return Reference(t, r, rd, rdd)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    parser.add_argument("--repeats", type=int, default=2, help="runs per configuration (fastest kept)")
    args = parser.parse_args(argv)

    plant = WamPlant(scene=True)
    h = float(plant.model.opt.timestep)
    ref = sine_reference(args.duration, h, plant.n_inputs)
    backend = render.ensure_gl_backend()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        configs = {
            "bare run": lambda: [],
            "ArrayRecorder": lambda: [ArrayRecorder()],
            "McapRecorder (defaults)": lambda: [McapRecorder(folder / "run.mcap")],
            "VideoRecorder 320x240 @30": lambda: [
                render.VideoRecorder(folder / "a.mp4", width=320, height=240)
            ],
            "VideoRecorder 640x480 @30": lambda: [render.VideoRecorder(folder / "b.mp4")],
            "VideoRecorder 640x480 @30 multisampling=0": lambda: [
                render.VideoRecorder(folder / "d.mp4", multisampling=0)
            ],
            "VideoRecorder 640x480 @30 shadows+reflections": lambda: [
                render.VideoRecorder(folder / "c.mp4", shadows=True, reflections=True)
            ],
        }
        times: dict[str, float] = {}
        cpu: dict[str, float] = {}
        for name, make in configs.items():
            best, best_cpu = np.inf, np.inf
            for _ in range(args.repeats):
                controller = ComputedTorque(plant.model, period=2 * h)
                recorders = make()
                t0, c0 = time.perf_counter(), time.thread_time()
                simulate(plant, controller, ref, recorders=recorders, progress=False)
                best = min(best, time.perf_counter() - t0)
                best_cpu = min(best_cpu, time.thread_time() - c0)
            times[name], cpu[name] = best, best_cpu
        mcap_size = (folder / "run.mcap").stat().st_size
    bare, bare_cpu = times["bare run"], cpu["bare run"]
    print(
        f"WAM, {args.duration:g} s simulated ({ref.n_samples} samples), GL backend {backend}, "
        f"best of {args.repeats}; load average {os.getloadavg()[0]:.1f} (1 min, {os.cpu_count()} cores)"
    )
    print(
        f"{'configuration':48s} {'wall [s]':>9s} {'x bare':>7s} {'added [us/sample]':>18s}"
        f" {'cpu [s]':>8s} {'x bare':>7s} {'added [us/sample]':>18s}"
    )
    for name, t in times.items():
        added = (t - bare) / ref.n_samples * 1e6
        c = cpu[name]  # this thread's CPU time (a video's encoder threads not included)
        added_cpu = (c - bare_cpu) / ref.n_samples * 1e6
        print(
            f"{name:48s} {t:9.3f} {t / bare:7.2f} {added:18.1f} {c:8.3f} {c / bare_cpu:7.2f} {added_cpu:18.1f}"
        )
    print(f"MCAP size: {mcap_size / 1e6:.2f} MB for {args.duration:g} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

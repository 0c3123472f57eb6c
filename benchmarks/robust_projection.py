"""The robust update with consistent bodies (``--plant rigid --uncertain-body consistent
--adaptation robust``) against the study update on the same body, and its projection,
compiled (the default) and through the SciPy path (``compiled=False``).

    python benchmarks/robust_projection.py [--duration 600] [--record 20] [--scipy-loop]

Three parts, all in this process unless said:

* the projection per call on the (x, P) inputs recorded from a ``--record`` s closed loop:
  median µs of the compiled kernel and of the SciPy path on feasible and on active ticks,
  and their agreement (decisions, largest difference of the answers);
* the closed loop of ``--duration`` s (``run_one``, no files written): the bare ``mj_step``
  loop of the rigid plant, the study update, the robust update (and, with
  ``--scipy-loop``, the robust update with the SciPy projection), wall and thread CPU time
  and their ratios to the bare loop and to the study update;
* the whole experiment, ``python -m experiments.arm4d_link34 ... --no-mcap`` in a
  subprocess (kernels from numba's cache), study and robust update: wall and CPU time.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks.arm4d_experiment import run as run_arm4d_experiment  # noqa: E402
from iorac_mj.control.adaptation import PseudoInertiaProjection  # noqa: E402
from iorac_mj.robots import arm4d  # noqa: E402
from iorac_mj.robots.arm4d import params as P  # noqa: E402
from iorac_mj.scenarios import arm4d as S  # noqa: E402
from iorac_mj.sim import sample_count  # noqa: E402

BODY = ["--plant", "rigid", "--uncertain-body", "consistent"]


def config_for(adaptation: str, duration: float) -> S.Arm4DConfig:
    return S.Arm4DConfig(
        scenario="link34",
        plant="rigid",
        uncertain_body="consistent",
        adaptation=adaptation,
        duration=duration,
    )


def run_loop(config: S.Arm4DConfig) -> tuple[float, float, dict]:
    """(wall, thread CPU) seconds of one closed loop, and its robust-update counts."""
    reference = S.reference_for(config, sample_count(config.duration, arm4d.TIMESTEP))
    w0, c0 = time.perf_counter(), time.thread_time()
    res = S.run_one(config, "iorac", reference, progress=False)
    return time.perf_counter() - w0, time.thread_time() - c0, res.metrics.get("robust_adaptation", {})


def record_inputs(duration: float) -> list[tuple[np.ndarray, np.ndarray, bool]]:
    """(x, P, moved) of every projection call of a robust closed loop of ``duration`` s."""
    calls: list[tuple[np.ndarray, np.ndarray, bool]] = []
    project = PseudoInertiaProjection.__call__

    def recording(self, x, metric_inv):
        before = self.active_calls
        out = project(self, x, metric_inv)
        calls.append((np.array(x, float), np.array(metric_inv, float), self.active_calls > before))
        return out

    PseudoInertiaProjection.__call__ = recording
    try:
        run_loop(config_for("robust", duration))
    finally:
        PseudoInertiaProjection.__call__ = project
    return calls


def per_call(calls: list[tuple[np.ndarray, np.ndarray, bool]]) -> None:
    compiled = S.robust_projection("link34", "consistent")
    scipy_path = S.robust_projection("link34", "consistent")
    scipy_path.compiled = False
    compiled(calls[0][0], calls[0][1])  # the kernel loaded from numba's cache
    compiled.active_calls = 0
    times: dict[tuple[str, bool], list[float]] = {}
    worst = {False: 0.0, True: 0.0}
    for x, Pm, moved in calls:
        t0 = time.perf_counter()
        a = compiled(x, Pm)
        t1 = time.perf_counter()
        b = scipy_path(x, Pm)
        t2 = time.perf_counter()
        times.setdefault(("compiled", moved), []).append(t1 - t0)
        times.setdefault(("scipy", moved), []).append(t2 - t1)
        worst[moved] = max(worst[moved], float(np.abs(a - b).max()))
    n_active = sum(m for _, _, m in calls)
    print(f"projection per call, {len(calls)} calls of the recorded loop ({n_active} active)")
    for moved, label in ((False, "feasible"), (True, "active")):
        c = statistics.median(times.get(("compiled", moved), [np.nan])) * 1e6
        s = statistics.median(times.get(("scipy", moved), [np.nan])) * 1e6
        print(f"  {label:8s} ticks: compiled {c:8.1f} µs   scipy {s:8.1f} µs   ({s / c:5.1f}x)")
    print(
        f"  decisions: compiled {compiled.active_calls} active, scipy {scipy_path.active_calls}; "
        f"largest |difference| feasible {worst[False]:.1e}, active {worst[True]:.1e}"
    )


def breakdown(duration: float) -> None:
    """Where a robust tick's time goes: the update law's calls, its identification terms
    (the model's control terms, twice a tick) and the projection, timed by wrappers."""
    from iorac_mj.control import adaptation as A

    spent = {"update": 0.0, "identification": 0.0, "projection": 0.0}
    wrapped = {
        "update": (A.RobustAdaptation, "update"),
        "identification": (A.ControlTermsIdentification, "identification_terms"),
        "projection": (A.PseudoInertiaProjection, "__call__"),
    }
    originals = {key: getattr(cls, name) for key, (cls, name) in wrapped.items()}

    def timed(key):
        fn = originals[key]

        def call(*a, **k):
            t0 = time.perf_counter()
            out = fn(*a, **k)
            spent[key] += time.perf_counter() - t0
            return out

        return call

    for key, (cls, name) in wrapped.items():
        setattr(cls, name, timed(key))
    try:
        wall, _, counts = run_loop(config_for("robust", duration))
        study_wall, _, _ = run_loop(config_for("study", duration))
    finally:
        for key, (cls, name) in wrapped.items():
            setattr(cls, name, originals[key])
    ticks = counts["updates"]
    rest = spent["update"] - spent["identification"] - spent["projection"]
    print(f"\nrobust tick, {duration:g} s loop ({ticks} ticks), µs per tick (wall, with the wrappers' cost):")
    print(
        f"  update law {1e6 * spent['update'] / ticks:6.1f} = identification terms "
        f"{1e6 * spent['identification'] / ticks:5.1f} + projection {1e6 * spent['projection'] / ticks:5.1f} "
        f"+ filters, least squares and copies {1e6 * rest / ticks:5.1f}; "
        f"the loop's excess over the study update {1e6 * (wall - study_wall) / ticks:6.1f}"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0, help="simulated seconds of the loops [s]")
    ap.add_argument(
        "--record", type=float, default=20.0, help="simulated seconds recorded for per-call timing [s]"
    )
    ap.add_argument("--scipy-loop", action="store_true", help="also the loop with the SciPy projection")
    ap.add_argument("--no-experiment", action="store_true", help="skip the subprocess experiments")
    args = ap.parse_args(argv)
    load_before = os.getloadavg()
    per_call(record_inputs(args.record))
    breakdown(args.record)

    n = sample_count(args.duration, P.TIMESTEP)
    plant = arm4d.Arm4DPlant(plant="rigid", scene=True)
    w0, c0 = time.perf_counter(), time.thread_time()
    for _ in range(n - 1):
        mujoco.mj_step(plant.model, plant.data)
    loops = {"bare mj_step loop": (time.perf_counter() - w0, time.thread_time() - c0, {})}
    loops["study update"] = run_loop(config_for("study", args.duration))
    loops["robust update"] = run_loop(config_for("robust", args.duration))
    if args.scipy_loop:
        scipy_projection = S.robust_projection

        def scipy_path(*a, **k):
            proj = scipy_projection(*a, **k)
            proj.compiled = False
            return proj

        S.robust_projection = scipy_path
        try:
            loops["robust update, scipy"] = run_loop(config_for("robust", args.duration))
        finally:
            S.robust_projection = scipy_projection
    print(f"\nclosed loop link34, rigid plant, consistent bodies, {args.duration:g} s ({n - 1} RK4 steps)")
    print(
        f"{'':24s} {'wall s':>7s} {'x bare':>7s} {'x study':>8s}   {'cpu s':>6s} {'x bare':>7s} {'x study':>8s}"
    )
    bare, study = loops["bare mj_step loop"], loops["study update"]
    for name, (wall, cpu, counts) in loops.items():
        extra = f"   {counts}" if counts else ""
        print(
            f"{name:24s} {wall:7.2f} {wall / bare[0]:7.2f} {wall / study[0]:8.2f}   "
            f"{cpu:6.2f} {cpu / bare[1]:7.2f} {cpu / study[1]:8.2f}{extra}"
        )
    if not args.no_experiment:
        run_arm4d_experiment([*BODY, "--duration", "0.1", "--no-mcap"])  # the kernels in numba's cache
        rows = {}
        for adaptation in ("study", "robust"):
            rows[adaptation] = run_arm4d_experiment(
                [*BODY, "--adaptation", adaptation, "--duration", f"{args.duration:g}", "--no-mcap"]
            )
        print(f"\nwhole experiment (subprocess, --no-mcap), {args.duration:g} s")
        for adaptation, (wall, cpu) in rows.items():
            print(
                f"  --adaptation {adaptation:6s} wall {wall:7.2f} s ({wall / rows['study'][0]:4.2f}x study)   "
                f"cpu {cpu:7.2f} s ({cpu / rows['study'][1]:4.2f}x study)"
            )
    print(
        f"\nload average before {load_before[0]:.1f}, after {os.getloadavg()[0]:.1f} "
        f"(1 min; {os.cpu_count()} cores)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

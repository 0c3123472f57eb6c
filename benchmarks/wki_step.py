"""Speed of the WKI loop (wrist EKF + IO-RAC + BMFLC, case ``tremor_active``) against the bare
constrained plant loop, and the cost of the pieces a WKI control tick adds, in one process.

    python -m benchmarks.wki_step [--loop-duration 10] [--repeat 3] [--calls 2000]

* whole loop: :func:`iorac_mj.studies.tawe_wki.run_case` (``tremor_active``: TawePlant at
  500 Hz, the EKF on the noisy IMUs, IO-RAC with the 64 BMFLC parameters at 250 Hz,
  ArrayRecorder; after a 0.2 s identification phase that seeds the EKF) against
  :class:`~iorac_mj.robots.tawe.TawePlant` stepped with a constant input for the same
  number of steps (the bare constrained loop). Loops interleaved ``--repeat`` times; the
  ratio is closed ÷ bare of the same repeat, best and median, of wall time and of this
  process's CPU time (less sensitive to other processes on a shared machine), with the
  load average. Issue target: ≤ 4.5×.
* per call (best of 5 passes of ``--calls`` calls, µs, and in units of one ``mj_step`` of
  the plant measured here): one EKF step (model, Jacobians, filter algebra, compiled), the
  IMU input, the IMU noise, the controller-side state, the whole observer update, the
  BMFLC regressor and its control terms; the WKI controller model's observe and terms.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from iorac_mj.control.bmflc import BmflcRegressor, bmflc_control_terms  # noqa: E402
from iorac_mj.estimation.wki import WristKinematicsEKF, controller_wrist_state, imu_measurement  # noqa: E402
from iorac_mj.robots import tawe  # noqa: E402
from iorac_mj.scenarios import tawe_wki as W  # noqa: E402
from iorac_mj.sim import Measurement, sample_count  # noqa: E402


def best_us(func, n: int, passes: int = 5) -> float:
    """Fastest of ``passes`` timings of ``n`` calls, per call [µs]."""
    best = np.inf
    for _ in range(passes):
        start = time.perf_counter()
        for _ in range(n):
            func()
        best = min(best, time.perf_counter() - start)
    return best / n * 1e6


def bare_loop(plant: tawe.TawePlant, steps: int) -> tuple[float, float]:
    """(wall, CPU) time [s] of ``steps`` plant steps with a constant small TAWE torque."""
    plant.reset()
    plant.apply(np.array([0.0, 0.0, 0.01, -0.01]))
    start, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        plant.step()
    return time.perf_counter() - start, time.process_time() - cpu


def wki_loop(config, signals, plant, snapshot) -> tuple[float, float]:
    """(wall, CPU) time [s] of the ``tremor_active`` case (wall as ``run_case`` measures it)."""
    cpu = time.process_time()
    wall = W.run_case(config, signals, plant, snapshot, "tremor_active", [], False).wall_time
    return wall, time.process_time() - cpu


def parts(calls: int) -> dict[str, float]:
    """Per-call cost [µs] of the WKI tick's pieces at a state of a running loop."""
    config = W.TaweWkiConfig(duration=0.2, identification=0.2, cases=("tremor_active",))
    signals = W.draw_signals(0)
    plant = tawe.TawePlant()
    snapshot, _ = W.run_identification(config, signals, plant, False)
    plant.set_state(0.1, -0.2, 0.5, -0.3)
    meas = plant.measure(0.0)
    observer = W.LoggingObserver(plant.model, noise=W.run_noise(config, signals, "control"))
    observer.reset(snapshot)
    ekf = WristKinematicsEKF()
    ekf.restore(snapshot)
    layout = observer.layout.slices
    s = meas.sensors
    imu = (s[layout["imu1_pos"]], s[layout["imu1_quat"]], s[layout["imu2_pos"]], s[layout["imu2_quat"]])
    n_d, n_theta = observer.noise.at(0.0)
    q_meas, d_meas = imu_measurement(*imu, n_d, n_theta)
    gyro = s[layout["imu2_gyro"]]
    bmflc = BmflcRegressor()
    model = W.WkiIORACModel(observer, bmflc, "phi")
    model.set_parameters(np.zeros(len(model.parameter_names)))
    model.observe(Measurement(meas.t, meas.q, meas.qd, meas.sensors))
    zeta, zeta_dot, xi = np.array([0.1, 0.2]), np.array([0.3, -0.1]), np.array([0.01, 0.02])
    phi = bmflc(0.5)
    p3 = np.full(64, 0.01)
    force, rows = np.zeros(2), np.zeros((19, 2))

    def ekf_step():
        ekf.restore(snapshot)
        ekf.step(q_meas, d_meas)

    m, d = plant.model, plant.data
    return {
        "one mj_step of the plant": best_us(lambda: mujoco.mj_step(m, d), calls),
        "EKF step (compiled; with a snapshot restore)": best_us(ekf_step, calls),
        "IMU input (two poses + noise -> Q_meas, d_meas)": best_us(
            lambda: imu_measurement(*imu, n_d, n_theta), calls
        ),
        "IMU noise at t": best_us(lambda: observer.noise.at(1.0), calls),
        "EKF state -> controller state": best_us(lambda: controller_wrist_state(ekf.x, gyro), calls),
        "observer update (all of the above)": best_us(lambda: observer.update(0.004, s), calls),
        "BMFLC regressor Φ(t)": best_us(lambda: bmflc(0.5), calls),
        "BMFLC control terms": best_us(lambda: bmflc_control_terms(force, rows, phi, p3, np.eye(2)), calls),
        "WKI controller model observe (EKF, model update, J_c)": best_us(
            lambda: model.observe(Measurement(meas.t, meas.q, meas.qd, meas.sensors)), calls // 4
        ),
        "WKI controller model control_terms (83 parameters)": best_us(
            lambda: model.control_terms(zeta, zeta_dot, xi), calls // 4
        ),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loop-duration", type=float, default=10.0, help="simulated seconds of the loop")
    parser.add_argument("--repeat", type=int, default=3, help="interleaved repeats of the loops")
    parser.add_argument("--calls", type=int, default=2000, help="calls per pass of the per-call timings")
    args = parser.parse_args(argv)
    if args.loop_duration <= 0 or args.repeat < 1 or args.calls < 10:
        print("error: --loop-duration > 0, --repeat >= 1 and --calls >= 10", file=sys.stderr)
        return 2
    config = W.TaweWkiConfig(duration=args.loop_duration, identification=0.2, cases=("tremor_active",))
    signals = W.draw_signals(0)
    plant = tawe.TawePlant()
    snapshot, _ = W.run_identification(config, signals, plant, False)  # also compiles the kernels
    steps = sample_count(args.loop_duration, tawe.TIMESTEP) - 1
    bare, loop = [], []
    for _ in range(args.repeat):
        bare.append(bare_loop(plant, steps))
        loop.append(wki_loop(config, signals, plant, snapshot))
    load = os.getloadavg()
    print(
        f"WKI loop (tremor_active), {args.loop_duration:g} simulated s = {steps} plant steps, "
        f"{args.repeat} interleaved repeats; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
        f"on {os.cpu_count()} CPUs"
    )
    for label, runs in (("bare constrained loop", bare), ("WKI loop", loop)):
        wall, cpu = min(r[0] for r in runs), min(r[1] for r in runs)
        print(
            f"  {label:22s} best wall {wall:.3f} s ({args.loop_duration / wall:.1f}x real time), CPU {cpu:.3f} s"
        )
    for k, what in ((0, "wall"), (1, "CPU")):
        ratios = [c[k] / b[k] for c, b in zip(loop, bare, strict=True)]
        print(
            f"  WKI loop / bare constrained loop ({what}): best {min(ratios):.2f}x, median "
            f"{statistics.median(ratios):.2f}x (target <= 4.5x)"
        )
    times = parts(args.calls)
    unit = times["one mj_step of the plant"]
    print(f"\nper call, best of 5 passes of {args.calls} calls:")
    print(f"  {'item':58s} {'µs':>8s} {'x mj_step':>10s}")
    for name, us in times.items():
        print(f"  {name:58s} {us:8.1f} {us / unit:10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

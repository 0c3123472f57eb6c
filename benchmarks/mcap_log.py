"""Cost of the MCAP log: an experiment's run with its log against the same run without,
measured in one process.

    python benchmarks/mcap_log.py [--experiment arm4d_link34] [--duration 60] [--repeats 2]

The runs go through the study pipeline's own pieces (``iorac_mj.studies.base``): the
study's config from its command-line options, its prepared inputs, the case's recorders as
``run_study`` makes them (``case_recorders``: the log with the study's markers, reading the
study's array recorder) and ``Study.run_case``. Each configuration runs ``--repeats`` times,
alternating, and the fastest wall and CPU time (all threads: the log compresses its
chunks in a background thread) of each are kept. Printed: both times, the log's cost as a
fraction of the run without it (the target is at most 25 %; on a busy machine the CPU
times are the steadier figure), the CPU time of the log's chunk thread, the messages and
the file size. Outputs go to a temporary folder that is deleted.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from iorac_mj import runtime  # noqa: E402
from iorac_mj.studies.base import case_recorders, study_parser  # noqa: E402


def _study(name: str):
    """The study object of an experiment and the options it is benchmarked with."""
    if name.startswith("arm4d_"):
        from iorac_mj.studies.arm4d import Arm4DStudy

        return Arm4DStudy(name.removeprefix("arm4d_")), []
    if name == "tawe_no_wki":
        from iorac_mj.studies.tawe import TaweStudy

        return TaweStudy(), []
    from iorac_mj.studies.wam import WamStudy

    return WamStudy(), ["--controllers", "computed_torque", "--settings", "clean"]


EXPERIMENTS = ("arm4d_link34", "arm4d_link4", "tawe_no_wki", "wam_joint_control")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", choices=EXPERIMENTS, default="arm4d_link34")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds of the run")
    parser.add_argument("--repeats", type=int, default=2, help="runs per configuration (fastest kept)")
    args = parser.parse_args(argv)

    study, extra = _study(args.experiment)
    with tempfile.TemporaryDirectory() as tmp:
        out = runtime.OutputDir(Path(tmp) / "out")
        options = study_parser(study).parse_args(
            [*extra, "--duration", str(args.duration), "--out", str(out.root), "--no-progress"]
        )
        config = study.configure(options)
        prepared = study.prepare(config, out, False)
        case = list(study.cases(config))[0]
        best = {"without the log": float("inf"), "with the log": float("inf")}
        cpu = dict(best)
        chunks = float("inf")
        log = None
        for _ in range(args.repeats):
            for name in best:
                recorders = case_recorders(
                    study, config, prepared, case, out, mcap=name == "with the log", video=False
                )
                t0, c0 = time.perf_counter(), time.process_time()
                study.run_case(config, prepared, case, recorders, False)
                best[name] = min(best[name], time.perf_counter() - t0)
                cpu[name] = min(cpu[name], time.process_time() - c0)
                if recorders:
                    log = recorders[0]
                    chunks = min(chunks, log.chunk_cpu_seconds)
                    size = log.path.stat().st_size
    print(f"{args.experiment}, case {case}, {args.duration:g} s simulated, fastest of {args.repeats}")
    for what, times in (("wall", best), ("CPU (all threads)", cpu)):
        bare, logged = times["without the log"], times["with the log"]
        print(
            f"  {what:18s} without the log {bare:8.3f} s, with it {logged:8.3f} s: the log costs "
            f"{logged - bare:6.3f} s = {100 * (logged - bare) / bare:5.1f} % of the run (target <= 25 %)"
        )
    if log is not None:
        print(
            f"  of which {chunks:.3f} s CPU compressing and writing chunks in the log's own thread; "
            f"{sum(log.message_counts.values())} messages, {size / 1e6:.1f} MB ({log.path.name})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Sweeps: one experiment over seeds and a grid of its options, on Ray.

    python -m iorac_mj.sweep EXPERIMENT --seeds A-B [--grid OPTION=V1,V2 ...] [--workers N]
        [--address ADDR] [--run-timeout S] [--resume] [--no-progress] --out DIR
        [-- EXPERIMENT_OPTIONS ...]

Every combination of a seed and the grid values is one run of the experiment through
its command-line pipeline (:func:`iorac_mj.studies.base.study_main` with the run's
arguments ``EXPERIMENT_OPTIONS --OPTION VALUE ... --seed S --out RUN_DIR --no-progress``),
so a run's files are those of ``python -m experiments.EXPERIMENT`` with the same
arguments, byte for byte (metrics.json differs only by its wall times).

Layout of ``DIR`` (claimed like a run's folder: locked while the sweep runs, its
``.iorac-manifest.json`` saying it is a sweep of EXPERIMENT, docs/safety.md):

* ``runs/[OPTION=VALUE,...]/seed_S/``: each run's outputs;
* ``status/…/seed_S.json`` and ``.log``: each finished run's status and printed output;
* ``sweep.json``: what the sweep is (``--resume`` checks that it is the same sweep);
* ``summary.csv``: one row per finished run: ``run_dir`` (relative to DIR), ``seed``,
  ``status`` (``ok``/``failed``), ``error``, one column per grid option and the run's
  numbers flattened from metrics.json (``runs.iorac.tracking_error.whole_run.rms[0]``;
  its ``config`` left out);
* ``summary.md`` and ``summary.json``: per grid point, the mean and the 95 % confidence
  interval of the mean (Student t, n − 1 degrees of freedom) of every metric that varies
  over the sweep;
* ``figures/``: the distribution over seeds of the main metrics, one box per grid point.

A run that fails (bad input found only at run time, a divergence, a run past
``--run-timeout``) is recorded with its one-line error and the others go on; the exit code
is then 1. ``--resume`` skips the
runs that completed. Ctrl-C or SIGTERM stops the sweep: running runs are cancelled and
their folders removed, the summary covers what finished (exit code 130 or 143). Bad
sweep input (unknown experiment or option, a value the experiment rejects, an empty
seed range, a seed above 2**63 - 1, more than 100000 runs, an unreachable ``--address``, a
folder that is not a sweep of the same experiment) is reported before anything starts: one
line on stderr, exit code 2.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import itertools
import json
import math
import re
import sys
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from iorac_mj import runtime
from iorac_mj.bench import pool
from iorac_mj.bench.stats import flatten_metrics, format_estimate, json_safe, markdown_table, mean_ci
from iorac_mj.errors import UserError
from iorac_mj.scenarios import registry
from iorac_mj.scenarios.registry import study_for

PROG = "sweep"
#: the experiments a sweep can run (the modules experiments/<name>.py): the scenario
#: registry's
EXPERIMENTS = registry.EXPERIMENTS
#: options the sweep sets itself
RESERVED = ("seed", "out", "no-progress", "help")
#: top-level metrics.json keys that are not results
NOT_METRICS = ("experiment", "config")
#: at most this many panels in figures/distributions.png: RMS-like metrics first, then errors
MAX_FIGURES = 12
MAIN = re.compile(r"rms|TAE|JAE|reduction", re.IGNORECASE)
PRIORITY = re.compile(r"power|error", re.IGNORECASE)
TRUE_WORDS, FALSE_WORDS = ("true", "yes", "on", "1"), ("false", "no", "off", "0")
#: default ``--run-timeout`` [s]: far above the longest default run (a full TAWE-WKI run
#: takes minutes), so that only a run that hangs reaches it
DEFAULT_RUN_TIMEOUT_S = 4 * 3600.0


# ---------------------------------------------------------------------------------------
# The runs
# ---------------------------------------------------------------------------------------
@dataclass
class GridOption:
    """One ``--grid`` entry: the option's name (its long form without ``--``), whether it
    is a flag (``store_true``: values true/false) and the values, in the given order."""

    name: str
    flag: bool
    values: tuple[str, ...]

    def arguments(self, value: str) -> list[str]:
        if self.flag:
            return [f"--{self.name}"] if value.lower() in TRUE_WORDS else []
        return [f"--{self.name}", value]


@dataclass
class Run:
    """One run: a seed and one value per grid option."""

    seed: int
    point: tuple[tuple[str, str], ...]  # (option, value) per grid option
    rel: str  # path under runs/ and status/ (``c1=2,fidelity=corrected/seed_3``)
    argv: list[str]

    @property
    def run_dir(self) -> str:
        return f"runs/{self.rel}"

    @property
    def point_name(self) -> str:
        return point_name(self.point)


def point_name(point: Sequence[tuple[str, str]]) -> str:
    return ",".join(f"{k}={v}" for k, v in point) or "(all runs)"


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._+-]", "_", text) or "_"


def parse_seeds(text: str) -> range:
    """``A-B`` (inclusive) or ``A``: the seeds, ``A ≤ B``, non-negative."""
    m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", text)
    if not m:
        raise UserError(f"--seeds: expected A-B (e.g. 0-7) or a single seed, got {text!r}")
    a = int(m.group(1))
    b = int(m.group(2)) if m.group(2) is not None else a
    if b < a:
        raise UserError(f"--seeds {text}: empty seed range ({b} < {a})")
    if b > runtime.MAX_SEED:
        raise UserError(
            f"--seeds {text}: a seed is at most 2**63 - 1 = {runtime.MAX_SEED} (seeds are stored as int64), got {b}"
        )
    if b - a + 1 > runtime.MAX_RUNS:
        raise UserError(
            f"--seeds {text}: {b - a + 1} seeds; a sweep has at most {runtime.MAX_RUNS} runs (each keeps a status "
            "record, a summary row and a folder); split the range"
        )
    return range(a, b + 1)


def check_run_count(seeds: range, grid: Sequence[GridOption]) -> int:
    """The number of runs (seeds × grid points), refused (UserError) above
    :data:`iorac_mj.runtime.MAX_RUNS`."""
    n = len(seeds) * math.prod(len(g.values) for g in grid)
    if n > runtime.MAX_RUNS:
        raise UserError(
            f"{n} runs ({len(seeds)} seeds x {n // len(seeds)} grid points); a sweep has at most "
            f"{runtime.MAX_RUNS} runs (each keeps a status record, a summary row and a folder); split the sweep"
        )
    return n


def parse_grid(entries: Sequence[str], parser: runtime.OneLineParser, experiment: str) -> list[GridOption]:
    """The ``--grid OPTION=V1,V2`` entries (``OPTION=V1;V2`` when the values hold commas,
    ``OPTION=V1;`` for one such value), each option checked against the experiment's
    (every long option of its parser, those of argument groups included)."""
    actions = parser.long_options
    grid: list[GridOption] = []
    for entry in entries:
        name, sep, values_text = entry.partition("=")
        name = name.strip().lstrip("-")
        if not sep or not name:
            raise UserError(f"--grid {entry!r}: expected OPTION=V1,V2,...")
        if name in RESERVED:
            hint = "--seeds" if name == "seed" else "the sweep's own option"
            raise UserError(f"--grid {name}: set by the sweep itself (use {hint})")
        action = actions.get(name)
        if action is None:
            raise UserError(f"--grid {name}: {experiment} has no option --{name} (see its --help)")
        if any(g.name == name for g in grid):
            raise UserError(f"--grid {name}: given twice")
        if ";" in values_text:  # values that hold commas themselves (--misalignment DX,DY,...)
            values = tuple(v.strip() for v in values_text.removesuffix(";").split(";"))
        else:
            values = tuple(v.strip() for v in values_text.split(","))
        if not values or any(not v for v in values):
            raise UserError(f"--grid {entry!r}: empty value in the list")
        if len(set(values)) != len(values):
            raise UserError(f"--grid {entry!r}: a value is repeated")
        flag = action.nargs == 0
        if flag:
            for v in values:
                if v.lower() not in TRUE_WORDS + FALSE_WORDS:
                    raise UserError(f"--grid {name}: --{name} is a flag; give true/false values, got {v!r}")
        if len({_safe(v) for v in values}) != len(values):
            raise UserError(f"--grid {entry!r}: two values give the same folder name")
        grid.append(GridOption(name, flag, values))
    return grid


def plan_runs(seeds: range, grid: Sequence[GridOption], options: Sequence[str]) -> list[Run]:
    """Every (grid point, seed), grid points in the order of the ``--grid`` entries."""
    runs = []
    for combo in itertools.product(*(g.values for g in grid)):
        point = tuple((g.name, v) for g, v in zip(grid, combo, strict=True))
        args = [a for g, v in zip(grid, combo, strict=True) for a in g.arguments(v)]
        folder = ",".join(f"{k}={_safe(v)}" for k, v in point)
        for seed in seeds:
            rel = f"{folder}/seed_{seed}" if folder else f"seed_{seed}"
            runs.append(Run(seed, point, rel, [*options, *args, "--seed", str(seed)]))
    return runs


def _check_options(options: Sequence[str], grid: Sequence[GridOption]) -> None:
    for arg in options:
        name = arg.split("=", 1)[0]
        if name in ("--seed", "--out"):
            hint = "--seeds" if name == "--seed" else "the sweep's --out"
            raise UserError(f"{name} after '--': the sweep sets it for each run (use {hint})")
        for g in grid:
            if name == f"--{g.name}":
                raise UserError(f"--{g.name} is both in --grid and after '--'")


def validate(experiment: str, runs: Sequence[Run]) -> None:
    """Parse and configure every run's arguments as the experiment would (its parser and
    :meth:`Study.configure`, which write nothing); the first rejection is a UserError."""
    from iorac_mj.studies.base import study_parser

    study = study_for(experiment)
    checked: set[tuple[tuple[str, str], ...]] = set()
    for run in runs:
        # a grid point's runs differ only by --seed, every one of them in 0 … MAX_SEED
        # (parse_seeds checks the whole range): the rest is checked once per grid point
        if run.point in checked:
            continue
        checked.add(run.point)
        argv = [*run.argv, "--out", "unused"]
        parser = study_parser(study)
        where = f"{experiment} {' '.join(run.argv)}"
        stderr = io.StringIO()
        try:
            with contextlib.redirect_stderr(stderr):
                args = parser.parse_args(argv)
        except SystemExit as exc:
            if exc.code == 0:  # --help among the options: it was printed
                raise
            message = stderr.getvalue().strip().splitlines()
            text = message[-1] if message else "rejected"
            raise UserError(f"{where}: {text.split(': error: ', 1)[-1]}") from None
        try:
            study.configure(args)
        except (UserError, ValueError) as exc:
            raise UserError(f"{where}: {exc}") from None


# ---------------------------------------------------------------------------------------
# One run, in a worker
# ---------------------------------------------------------------------------------------
class _Tee(io.TextIOBase):
    def __init__(self, *streams):
        self.streams = streams

    def write(self, text: str) -> int:
        for s in self.streams:
            s.write(text)
        return len(text)

    def flush(self) -> None:
        for s in self.streams:
            s.flush()


def run_experiment(job: dict[str, Any]) -> dict[str, Any]:
    """Run one experiment in this process: ``study_main(study)(argv)``, what it prints
    written to ``job["log"]``. Returns ``status`` (``ok``, ``failed``, ``interrupted``),
    ``error`` (the experiment's one-line message), ``rc`` and ``wall_s``."""
    from iorac_mj.studies.base import study_main

    log = Path(job["log"])
    log.parent.mkdir(parents=True, exist_ok=True)
    errors = io.StringIO()
    error = None
    start = time.perf_counter()
    with log.open("w") as fh, contextlib.redirect_stdout(fh), contextlib.redirect_stderr(_Tee(fh, errors)):
        try:
            rc = study_main(study_for(job["experiment"]))(job["argv"])
        except Exception as exc:  # a bug, not bad input: the traceback goes to the log
            traceback.print_exc()
            rc, error = 1, pool.one_line(exc)
    wall = time.perf_counter() - start
    if error is None and rc != 0:
        lines = [line for line in errors.getvalue().splitlines() if line.strip()]
        error = lines[-1].split(": error: ", 1)[-1] if lines else f"exit code {rc}"
    status = "ok" if rc == 0 else "interrupted" if rc > 128 else "failed"  # 128 + signal: stopped
    return {"status": status, "error": error, "rc": rc, "wall_s": wall}


# ---------------------------------------------------------------------------------------
# Summary
# ---------------------------------------------------------------------------------------
def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def collect(out: Path, runs: Sequence[Run]) -> list[dict[str, Any]]:
    """The finished runs (a status record), in plan order, with their flattened metrics."""
    rows = []
    for run in runs:
        record = _read_json(out / "status" / f"{run.rel}.json")
        if record is None or record.get("status") not in ("ok", "failed"):
            continue
        metrics: dict[str, float] = {}
        if record["status"] == "ok":
            doc = _read_json(out / run.run_dir / "metrics.json")
            if doc is None:
                continue  # not complete after all
            metrics = flatten_metrics(doc, skip=NOT_METRICS)
        rows.append(
            {"run": run, "status": record["status"], "error": record.get("error"), "metrics": metrics}
        )
    return rows


def _varying(rows: Sequence[dict[str, Any]], names: Sequence[str]) -> tuple[list[str], dict[str, float]]:
    varying, constant = [], {}
    for name in names:
        values = {r["metrics"].get(name) for r in rows if r["status"] == "ok"}
        values = {v if v is None or math.isfinite(v) else repr(v) for v in values}
        if len(values) > 1:
            varying.append(name)
        else:
            constant[name] = next(iter(values))
    return varying, constant


def write_summary(
    out: Path,
    experiment: str,
    seeds: range,
    grid: Sequence[GridOption],
    options: Sequence[str],
    runs: Sequence[Run],
) -> dict[str, Any]:
    """summary.csv, summary.md, summary.json and figures/ of the finished runs."""
    rows = collect(out, runs)
    names: list[str] = []
    seen: set[str] = set()
    for r in rows:
        for name in r["metrics"]:
            if name not in seen:
                seen.add(name)
                names.append(name)
    grid_names = [g.name for g in grid]

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["run_dir", "seed", "status", "error", *grid_names, *names])
    for r in rows:
        run: Run = r["run"]
        values = dict(run.point)
        metrics = r["metrics"]
        writer.writerow(
            [run.run_dir, run.seed, r["status"], r["error"] or "", *(values[g] for g in grid_names)]
            + [repr(metrics[n]) if n in metrics else "" for n in names]
        )
    _write_text(out / "summary.csv", buf.getvalue())

    varying, constant = _varying(rows, names)
    points: list[dict[str, Any]] = []
    for point_runs in _by_point(runs):
        point = point_runs[0].point
        finished = [r for r in rows if r["run"].point == point]
        ok = [r for r in finished if r["status"] == "ok"]
        points.append(
            {
                "name": point_name(point),
                "values": dict(point),
                "n_runs": len(point_runs),
                "n_ok": len(ok),
                "n_failed": len(finished) - len(ok),
                "metrics": {n: mean_ci([r["metrics"].get(n, math.nan) for r in ok]) for n in varying},
            }
        )
    failed = [
        {"run_dir": r["run"].run_dir, "seed": r["run"].seed, "error": r["error"]}
        for r in rows
        if r["status"] == "failed"
    ]
    doc = {
        "experiment": experiment,
        "seeds": [seeds.start, seeds.stop - 1],
        "grid": {g.name: list(g.values) for g in grid},
        "options": list(options),
        "n_runs": len(runs),
        "n_ok": sum(r["status"] == "ok" for r in rows),
        "n_failed": len(failed),
        "n_not_finished": len(runs) - len(rows),
        "confidence": 0.95,
        "interval": "mean ± t(0.975, n-1) s / sqrt(n), s the sample standard deviation",
        "points": points,
        "constant": constant,
        "failed": failed,
    }
    doc["figures"] = _figures(out, rows, varying, [p["values"] for p in points])
    _write_text(out / "summary.json", json.dumps(json_safe(doc), indent=2, allow_nan=False) + "\n")
    _write_text(out / "summary.md", _markdown(doc, varying))
    return doc


def _by_point(runs: Sequence[Run]) -> list[list[Run]]:
    groups: dict[tuple, list[Run]] = {}
    for run in runs:
        groups.setdefault(run.point, []).append(run)
    return list(groups.values())


def _markdown(doc: dict[str, Any], varying: Sequence[str]) -> str:
    seeds = f"{doc['seeds'][0]}–{doc['seeds'][1]}"
    lines = [
        f"# Sweep of {doc['experiment']}, seeds {seeds}",
        "",
        f"{doc['n_runs']} runs: {doc['n_ok']} ok, {doc['n_failed']} failed, {doc['n_not_finished']} not finished.",
    ]
    if doc["options"]:
        lines.append(f"Options of every run: `{' '.join(doc['options'])}`.")
    lines += [
        "Each cell: mean ± half-width of the 95 % confidence interval of the mean (Student t, "
        "n − 1 degrees of freedom) over the runs that finished ok.",
        "",
    ]
    points = doc["points"]
    header = ["metric", *(f"{p['name']} (n = {p['n_ok']})" for p in points)]
    body = [[f"`{m}`", *(format_estimate(p["metrics"].get(m), 4) for p in points)] for m in varying]
    lines.append(markdown_table(header, body) if body else "(no metric varies over the runs that finished)")
    if doc["constant"]:
        lines += ["", f"{len(doc['constant'])} metrics are the same in every run (listed in summary.json)."]
    if doc["failed"]:
        lines += ["", "## Failed runs", ""]
        lines.append(
            markdown_table(["run", "error"], [[f["run_dir"], f["error"] or ""] for f in doc["failed"]])
        )
    return "\n".join(lines) + "\n"


def _figures(out: Path, rows, varying: Sequence[str], points: Sequence[dict[str, str]]) -> list[str]:
    """figures/distributions.png: a panel per main metric (at most MAX_FIGURES), in it a box
    per grid point with the runs as dots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = out / "figures"
    (folder / "distributions.png").unlink(missing_ok=True)  # of an earlier summary; nothing else

    def rank(metric: str) -> tuple[int, int]:
        tier = 0 if MAIN.search(metric) else 1 if PRIORITY.search(metric) else 2
        return tier, varying.index(metric)

    chosen = sorted(varying, key=rank)[:MAX_FIGURES]
    if not chosen:
        return []
    folder.mkdir(parents=True, exist_ok=True)
    labels = [",".join(f"{k}={v}" for k, v in p.items()) or "all runs" for p in points]
    ncol = min(3, len(chosen))
    nrow = math.ceil(len(chosen) / ncol)
    width = max(4.0, 0.9 * len(points) + 2.5)
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(width * ncol, 3.0 * nrow), squeeze=False, constrained_layout=True
    )
    positions = list(range(1, len(points) + 1))
    for ax, metric in zip(axes.flat, chosen, strict=False):
        data = [
            [
                r["metrics"][metric]
                for r in rows
                if r["status"] == "ok" and dict(r["run"].point) == p and metric in r["metrics"]
            ]
            for p in points
        ]
        ax.boxplot([d if d else [math.nan] for d in data], positions=positions, widths=0.5)
        for x, d in zip(positions, data, strict=True):
            ax.plot([x] * len(d), d, "o", ms=3, alpha=0.6, color="tab:blue")
        ax.set_xticks(positions, labels, rotation=20 if len(points) > 3 else 0, fontsize=7)
        ax.set_title(metric, fontsize=8)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(chosen) :]:
        ax.axis("off")
    fig.suptitle("distribution over the seeds, per grid point", fontsize=10)
    path = folder / "distributions.png"
    runtime.save_figure_atomic(fig, path)
    return [str(path.relative_to(out))]


def _write_text(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    runtime.write_text_atomic(path, text)


# ---------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------
def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def parser() -> runtime.OneLineParser:
    p = runtime.OneLineParser(
        prog=PROG,
        description="Run one experiment over seeds and a grid of its options on Ray; "
        "summarise mean and 95 % confidence interval per grid point.",  # a description is not %-formatted
        epilog="Options after '--' go to every run. Experiments: " + ", ".join(EXPERIMENTS),
    )
    p.add_argument("experiment", metavar="EXPERIMENT", help="an experiment's short name, e.g. arm4d_link4")
    p.add_argument("--seeds", required=True, metavar="A-B", help="seed range, inclusive (e.g. 0-7)")
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="OPTION=V1,V2",
        help="an experiment option and its values (repeat for a product grid; flags take true,false; "
        "values holding commas are separated by ';': misalignment='5,0,0,0,0,0;0,0,0,0,0,0', and one such "
        "value ends with ';')",
    )
    add_cluster_options(p)
    p.add_argument("--resume", action="store_true", help="continue the sweep in DIR, skipping complete runs")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    return p


def add_cluster_options(p: argparse.ArgumentParser) -> None:
    """``--workers`` and ``--address`` (shared with the benchmark)."""
    p.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        metavar="N",
        help="runs at once (default: every core of the local cluster, or of the joined one)",
    )
    p.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="join the Ray cluster at ADDR (HOST:PORT of `ray start --head`; DIR must be on a "
        "filesystem every node sees) instead of starting a local one",
    )
    p.add_argument(
        "--run-timeout",
        type=runtime.positive_float,
        default=DEFAULT_RUN_TIMEOUT_S,
        metavar="S",
        help="wall-clock limit of one run [s]: a run still going then is stopped and recorded as failed "
        f"(timed out), the others go on (default {DEFAULT_RUN_TIMEOUT_S:g})",
    )


def split_options(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """The sweep's own arguments and those after ``--``."""
    argv = list(argv)
    if "--" in argv:
        i = argv.index("--")
        return argv[:i], argv[i + 1 :]
    return argv, []


def interrupted_exit(signum: int | None) -> int:
    """Exit code after a signal: 128 + its number (130 for Ctrl-C, 143 for SIGTERM)."""
    return 128 + int(signum) if signum is not None else 0


def _sweep(argv: Sequence[str] | None) -> int:
    own, options = split_options(sys.argv[1:] if argv is None else argv)
    args = parser().parse_args(own)
    if args.experiment not in EXPERIMENTS:
        raise UserError(f"unknown experiment {args.experiment!r}; choose one of {', '.join(EXPERIMENTS)}")
    seeds = parse_seeds(args.seeds)
    from iorac_mj.studies.base import study_parser

    grid = parse_grid(args.grid, study_parser(study_for(args.experiment)), args.experiment)
    _check_options(options, grid)
    check_run_count(seeds, grid)
    runs = plan_runs(seeds, grid, options)
    validate(args.experiment, runs)

    out: Path = args.out
    spec = {
        "experiment": args.experiment,
        "seeds": [seeds.start, seeds.stop - 1],
        "grid": [[g.name, list(g.values)] for g in grid],
        "options": list(options),
    }
    if args.address is not None:
        pool.check_address(args.address)
    folder = runtime.OutputDir(
        out,
        kind="sweep",
        program=args.experiment,
        resume=args.resume,
        refusal_hint="continue the sweep there with --resume, or give another --out",
    )
    with folder:
        return _run_sweep(args, folder, spec, seeds, grid, options, runs)


def _run_sweep(
    args: argparse.Namespace,
    folder: runtime.OutputDir,
    spec: dict[str, Any],
    seeds: range,
    grid: Sequence[GridOption],
    options: Sequence[str],
    runs: Sequence[Run],
) -> int:
    """The sweep in its claimed folder."""
    out = folder.root
    _prepare_out(folder, spec, args.resume)
    todo = [r for r in runs if not (args.resume and _complete(out, r))]
    skipped = len(runs) - len(todo)
    by_rel = {r.rel: r for r in runs}

    def on_submit(rel: str) -> None:
        run = by_rel[rel]
        runtime.remove_recorded_outputs(out / run.run_dir)  # an incomplete earlier attempt
        status = out / "status" / f"{rel}.json"
        if status.is_file():
            status.unlink()
        folder.file(f"status/{rel}.log")  # the worker writes it

    def on_outcome(outcome: pool.JobOutcome) -> None:
        run = by_rel[outcome.key]
        result = outcome.value or {}
        status = result.get("status", outcome.status) if outcome.status == "ok" else outcome.status
        error = result.get("error") if outcome.status == "ok" else outcome.error
        if status == "interrupted":  # its worker got the Ctrl-C: a partial run
            runtime.remove_recorded_outputs(out / run.run_dir)
            (out / "status" / f"{run.rel}.log").unlink(missing_ok=True)
            return
        if outcome.timed_out:  # its worker was killed: what it wrote is incomplete
            runtime.remove_recorded_outputs(out / run.run_dir)
        record = {
            "run_dir": run.run_dir,
            "seed": run.seed,
            "grid": dict(run.point),
            "argv": run.argv,
            "status": status,
            "error": error,
            "wall_s": result.get("wall_s"),
        }
        _write_text(folder.file(f"status/{run.rel}.json"), json.dumps(record, indent=2) + "\n")

    jobs = [
        (
            r.rel,
            {
                "experiment": args.experiment,
                "argv": [*r.argv, "--out", str((out / r.run_dir).resolve()), "--no-progress"],
                "log": str((out / "status" / f"{r.rel}.log").resolve()),
            },
        )
        for r in todo
    ]
    report = pool.RunReport()
    if jobs:
        progress = not args.no_progress and sys.stderr.isatty()
        entered = False
        try:
            with pool.cluster(args.workers, args.address) as capacity:
                entered = True
                report = pool.run_jobs(
                    run_experiment,
                    jobs,
                    capacity=capacity,
                    on_outcome=on_outcome,
                    on_submit=on_submit,
                    progress=progress,
                    desc=args.experiment,
                    timeout_s=args.run_timeout,
                )
        except BaseException:
            if not entered and not args.resume:  # nothing ran: the new sweep's folder goes
                (out / "sweep.json").unlink(missing_ok=True)
            raise
    for rel in report.not_finished:  # cancelled: their partial outputs go
        runtime.remove_recorded_outputs(out / by_rel[rel].run_dir)
        (out / "status" / f"{rel}.log").unlink(missing_ok=True)
    for name in ("summary.csv", "summary.json", "summary.md", "figures/distributions.png"):
        folder.file(name)
    doc = write_summary(out, args.experiment, seeds, grid, options, runs)
    print(
        f"{PROG}: {args.experiment}, {len(runs)} runs: {doc['n_ok']} ok, {doc['n_failed']} failed"
        + (f", {skipped} already complete (skipped)" if skipped else "")
        + (f", {doc['n_not_finished']} not finished" if doc["n_not_finished"] else "")
    )
    for f in doc["failed"]:
        print(f"  failed: {f['run_dir']}: {f['error']}")
    print(f"summary: {(out / 'summary.md').resolve()}")
    if report.signal is not None:
        print(f"{PROG}: interrupted; rerun with --resume to finish", file=sys.stderr)
        return interrupted_exit(report.signal)
    return 1 if doc["n_failed"] else 0


def _complete(out: Path, run: Run) -> bool:
    record = _read_json(out / "status" / f"{run.rel}.json")
    return bool(record and record.get("status") == "ok" and (out / run.run_dir / "metrics.json").is_file())


def _prepare_out(folder: runtime.OutputDir, spec: dict[str, Any], resume: bool) -> None:
    """Check that the claimed folder holds this sweep (``--resume``: the same
    ``sweep.json``); write sweep.json."""
    spec_file = folder.root / "sweep.json"
    if resume:
        existing = _read_json(spec_file)
        if existing is not None and existing != spec:
            raise UserError(
                f"{folder.root} holds a different sweep ({spec_file}); resume with the same arguments"
            )
    _write_text(folder.file("sweep.json"), json.dumps(spec, indent=2) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m iorac_mj.sweep``: bad input → one line on stderr, exit code 2."""
    return runtime.run_main(_sweep, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())

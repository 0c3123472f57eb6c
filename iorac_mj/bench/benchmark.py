"""The benchmark: every task × controller × seed on Ray, and a leaderboard.

    python -m iorac_mj.bench [--tasks T1,T2 ...] [--controller MODULE:FACTORY ...]
        [--seeds N] [--quick] [--strap rigid|compliant] [--strap-stiffness KT,KR]
        [--strap-damping BT,BR] [--misalignment DX,DY,DZ,RX,RY,RZ]
        [--workers N] [--address ADDR] [--run-timeout S] [--no-progress] --out DIR

Tasks are :data:`iorac_mj.bench.tasks.TASKS` (default: all); each is scored with its
baselines (the studies' controllers) and with every ``--controller``: ``FACTORY(task)``
(``task`` a :class:`~iorac_mj.bench.tasks.TaskInfo`) returns an object following
:class:`iorac_mj.interfaces.Controller`, or ``None`` for a task it does not handle.
Seeds ``0 … N−1`` (default 8); ``--quick`` shortens every run (CI). The attachment
options (those of the TAWE experiments, docs/tawe.md T16) set the human–exoskeleton
attachment of the TAWE tasks' plant (default: the study's rigid weld); they are an option of
the run rather than task variants so that any stiffness and misalignment can be scored, and
the leaderboard records them (``leaderboard.json`` ``attachment``, the rerun command). Every
TAWE task scores the interaction (force and moment RMS and peak, the attachment's relative
displacement RMS and peak).

Outputs in ``DIR``: ``results.csv`` (one row per run: task, controller, seed, status,
error, wall time, scores), ``leaderboard.json`` (``{"rows": [...]}``, one row per task ×
controller: ``task``, ``controller``, ``baseline``, ``n_seeds``, ``n_failed`` and
``metrics``, each ``{"mean", "ci95", "n"}``, ci95 the half-width of the 95 % confidence
interval of the mean, Student t), ``leaderboard.md`` (a table per task, the best mean of
each metric in bold) and ``figures/<task>.png``.

A run that fails (e.g. a controller that diverges, or one still running after
``--run-timeout`` seconds) is listed with its error and the others go on (exit code 1).
Ctrl-C/SIGTERM stop cleanly with the leaderboard of what finished. Bad input (unknown
task, a controller module that fails to import in any way, more than 100000 runs, an
unreachable ``--address``, an ``--out`` that is not new or empty) is reported before
anything starts: one line, exit code 2. ``DIR`` is claimed like a run's folder (locked,
a manifest saying it is a benchmark; docs/safety.md).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from iorac_mj import runtime
from iorac_mj.bench import pool
from iorac_mj.bench.stats import (
    failure_rate,
    format_estimate,
    format_value,
    json_safe,
    markdown_table,
    mean_ci,
    median_iqr,
    paired_difference,
)
from iorac_mj.bench.sweep import add_cluster_options, interrupted_exit
from iorac_mj.bench.tasks import METRICS, TASKS, load_factory, run_job
from iorac_mj.errors import UserError
from iorac_mj.scenarios.tawe import (
    add_attachment_options,
    add_interaction_robust_option,
    attachment_from_args,
)

PROG = "bench"
DEFAULT_SEEDS = 8


def parser() -> runtime.OneLineParser:
    p = runtime.OneLineParser(
        prog=PROG,
        description="Score controllers on the benchmark's tasks over seeds (on Ray) and write a leaderboard.",
        epilog="Tasks: " + ", ".join(TASKS),
    )
    p.add_argument(
        "--tasks",
        action="append",
        default=[],
        metavar="T1,T2",
        help="comma-separated tasks (repeatable; default: all)",
    )
    p.add_argument(
        "--controller",
        action="append",
        default=[],
        metavar="MODULE:FACTORY",
        help="a controller to score besides the baselines: FACTORY(task) returns a Controller (repeatable)",
    )
    p.add_argument(
        "--seeds",
        type=_count,
        default=DEFAULT_SEEDS,
        metavar="N",
        help=f"seeds 0..N-1 (default {DEFAULT_SEEDS})",
    )
    p.add_argument("--quick", action="store_true", help="short runs (CI)")
    add_attachment_options(p)  # the TAWE tasks' plant
    add_interaction_robust_option(p)  # the TAWE tasks' IO-RAC baselines
    p.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a scenario option of the tasks that take it (repeatable), named as the experiments "
        "name it: e.g. adaptation=robust, fidelity=corrected, plant=rigid, theta0=true (Arm4D, "
        "tawe_no_wki; true/false for flags); recorded in leaderboard.json",
    )
    add_cluster_options(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder (new or empty)")
    return p


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"need at least 1 seed, got {value}")
    if value > runtime.MAX_RUNS:
        raise argparse.ArgumentTypeError(
            f"at most {runtime.MAX_RUNS} seeds (a benchmark has at most {runtime.MAX_RUNS} runs: each keeps a "
            f"result row in memory and on disk), got {value}"
        )
    return value


def parse_tasks(entries: Sequence[str]) -> list[str]:
    names = [n.strip() for entry in entries for n in entry.split(",") if n.strip()]
    if entries and not names:
        raise UserError("--tasks: give at least one task")
    for n in names:
        if n not in TASKS:
            raise UserError(f"--tasks: unknown task {n!r}; choose from {', '.join(TASKS)}")
    return list(dict.fromkeys(names)) or list(TASKS)


def _key(task: str, controller: str, seed: int) -> str:
    return f"{task}\t{controller}\t{seed}"


# ---------------------------------------------------------------------------------------
# Leaderboard
# ---------------------------------------------------------------------------------------
def leaderboard(
    tasks: Sequence[str], controllers: Sequence[str], seeds: int, results: Mapping[str, dict[str, Any]]
) -> list[dict[str, Any]]:
    """One row per task × controller that ran: the mean and 95 % CI, median and IQR of
    every score over the seeds that completed (``n`` of them); the runs that failed, counted
    with their rate's Wilson interval (``failure_rate``), so a mean never hides a failure;
    and for every controller but the task's reference (its ``reference_controller``, else
    its first baseline) the paired differences against it over the seeds both completed
    (``paired``: the runs share each seed's reference, disturbance and plant)."""
    rows = []
    for task_name in tasks:
        task = TASKS[task_name]
        names = [*task.baselines, *controllers]
        reference = task.reference_controller or task.baselines[0]
        scores: dict[str, dict[int, dict[str, float]]] = {}
        for name in names:
            for seed in range(seeds):
                r = results.get(_key(task_name, name, seed))
                if r is not None and r["status"] == "ok":
                    scores.setdefault(name, {})[seed] = dict(r["scores"])
        task.derive(scores)
        for name in names:
            runs = [results.get(_key(task_name, name, s)) for s in range(seeds)]
            if all(r is None or r["status"] == "skipped" for r in runs):
                continue
            per_seed = scores.get(name, {})
            metrics = {}
            paired: dict[str, Any] = {}
            for metric in task.metrics:
                by_seed = {s: v[metric] for s, v in per_seed.items() if v.get(metric) is not None}
                if by_seed:
                    est = mean_ci(list(by_seed.values()))
                    spread = median_iqr(list(by_seed.values()))
                    metrics[metric] = {"mean": est["mean"], "ci95": est["ci95"], "n": est["n"], **spread}
                ref_by_seed = {
                    s: v[metric] for s, v in scores.get(reference, {}).items() if v.get(metric) is not None
                }
                if name != reference and by_seed and ref_by_seed:
                    paired[metric] = paired_difference(by_seed, ref_by_seed)
            n_failed = sum(r is not None and r["status"] == "failed" for r in runs)
            n_runs = sum(r is not None and r["status"] in ("ok", "failed") for r in runs)
            row = {
                "task": task_name,
                "controller": name,
                "baseline": name in task.baselines,
                "n_seeds": len(per_seed),
                "n_failed": n_failed,
                "failure_rate": failure_rate(n_failed, n_runs),
                "metrics": metrics,
                "scores": {str(s): v for s, v in sorted(per_seed.items())},
            }
            if paired:
                row["paired"] = {"reference": reference, "metrics": paired}
            rows.append(row)
    return rows


def _best(rows: Sequence[dict[str, Any]], metric: str) -> float | None:
    means = [r["metrics"][metric]["mean"] for r in rows if metric in r["metrics"]]
    means = [m for m in means if m is not None and math.isfinite(m)]
    if len(means) < 2:
        return None
    return max(means) if METRICS[metric].better == "higher" else min(means)


def attachment_doc(attachment: Any) -> dict[str, Any] | None:
    """``leaderboard.json`` ``attachment``: the TAWE tasks' attachment in the options'
    units (None: the study's rigid weld)."""
    if attachment is None or attachment.is_rigid_aligned:
        return None
    return {
        "strap": attachment.strap,
        "stiffness": list(attachment.stiffness) if attachment.compliant else None,
        "damping": list(attachment.damping) if attachment.compliant else None,
        "misalignment_mm_deg": list(attachment.misalignment_mm_deg()),
    }


def attachment_options(attachment: Any) -> list[str]:
    """The command-line options of ``attachment`` (none for the study's rigid weld)."""
    doc = attachment_doc(attachment)
    if doc is None:
        return []
    parts = [f"--strap {doc['strap']}"]
    if attachment.compliant:
        parts.append("--strap-stiffness " + ",".join(f"{v:g}" for v in doc["stiffness"]))
        parts.append("--strap-damping " + ",".join(f"{v:g}" for v in doc["damping"]))
    if attachment.misaligned:
        parts.append("--misalignment=" + ",".join(f"{v:.12g}" for v in doc["misalignment_mm_deg"]))
    return parts


def markdown(
    rows: Sequence[dict[str, Any]],
    tasks: Sequence[str],
    seeds: int,
    quick: bool,
    command: str,
    attachment: Any = None,
) -> str:
    lines = [
        "# Benchmark leaderboard",
        "",
        f"Seeds 0–{seeds - 1} per task and controller{' (quick durations)' if quick else ''}. "
        "Each cell: mean ± half-width of the 95 % confidence interval of the mean (Student t, n − 1 "
        "degrees of freedom) over the seeds that completed (n; a failed run is counted, with the "
        "95 % Wilson interval of the failure rate, never averaged in); **bold**: the best mean of the "
        "column (↓ lower is better, ↑ higher). leaderboard.json also holds each score's median and "
        "interquartile range.",
        "",
        f"Rerun: `{command}`",
    ]
    if any(TASKS[t].takes_attachment for t in tasks):
        options = attachment_options(attachment)
        lines += [
            "",
            "TAWE tasks' attachment: "
            + (f"`{' '.join(options)}`" if options else "the study's rigid weld")
            + " (the controllers keep the rigid-chain model).",
        ]
    for task_name in tasks:
        task = TASKS[task_name]
        task_rows = [r for r in rows if r["task"] == task_name]
        if not task_rows:
            continue
        lines += ["", f"## {task_name}: {task.description} ({task.run_duration(quick):g} s)", ""]
        columns = [m for m in task.metrics if any(m in r["metrics"] for r in task_rows)]
        header = ["controller", "n"]
        for m in columns:
            meta = METRICS[m]
            unit = f" [{meta.unit}]" if meta.unit else ""
            header.append(f"{meta.label}{unit} {'↑' if meta.better == 'higher' else '↓'}")
        best = {m: _best(task_rows, m) for m in columns}
        body = []
        for r in task_rows:
            cells = [r["controller"] + ("" if r["baseline"] else " (user)"), str(r["n_seeds"])]
            if r["n_failed"]:
                rate = r["failure_rate"]
                cells[1] += (
                    f" ({r['n_failed']} of {rate['n_runs']} failed, "
                    f"{100 * rate['low']:.0f}–{100 * rate['high']:.0f} %)"
                )
            for m in columns:
                est = r["metrics"].get(m)
                text = format_estimate(est)
                if est is not None and best[m] is not None and est["mean"] == best[m]:
                    text = f"**{text}**"
                cells.append(text)
            body.append(cells)
        lines.append(markdown_table(header, body))
        paired_rows = [r for r in task_rows if "paired" in r]
        if paired_rows:
            reference = paired_rows[0]["paired"]["reference"]
            lines += [
                "",
                f"Paired differences against `{reference}` over the seeds both completed (mean ± "
                "95 % t interval, two-sided paired t test p; n pairs):",
                "",
            ]
            body = []
            for r in paired_rows:
                cells = [r["controller"] + ("" if r["baseline"] else " (user)")]
                for m in columns:
                    d = r["paired"]["metrics"].get(m)
                    if d is None:
                        cells.append("–")
                        continue
                    p = f", p = {format_value(d['p'], 2)}" if math.isfinite(d["p"]) else ""
                    cells.append(f"{format_estimate(d)}{p} (n {d['n']})")
                body.append(cells)
            lines.append(markdown_table(["controller", *header[2:]], body))
    lines += ["", "Metrics:", ""]
    used = [m for m in METRICS if any(m in r["metrics"] for r in rows)]
    lines += [f"* `{m}` ({METRICS[m].label}): {METRICS[m].description}." for m in used]
    return "\n".join(lines) + "\n"


def figures(out: Path, rows: Sequence[dict[str, Any]], tasks: Sequence[str]) -> list[Path]:
    """Per task: one panel per metric, a bar (mean, 95 % CI) and the seeds per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for task_name in tasks:
        task = TASKS[task_name]
        task_rows = [r for r in rows if r["task"] == task_name]
        columns = [m for m in task.metrics if any(m in r["metrics"] for r in task_rows)]
        if not task_rows or not columns:
            continue
        ncol = min(3, len(columns))
        nrow = math.ceil(len(columns) / ncol)
        fig, axes = plt.subplots(
            nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False, constrained_layout=True
        )
        names = [r["controller"] for r in task_rows]
        for ax, metric in zip(axes.flat, columns, strict=False):
            for i, r in enumerate(task_rows):
                est = r["metrics"].get(metric)
                if est is None:
                    continue
                ci = est["ci95"] if est["ci95"] is not None and math.isfinite(est["ci95"]) else 0.0
                ax.bar(
                    i, est["mean"], yerr=ci, color="tab:blue" if r["baseline"] else "tab:orange", alpha=0.7
                )
                values = [s[metric] for s in r["scores"].values() if s.get(metric) is not None]
                ax.plot([i] * len(values), values, "k.", ms=3)
            meta = METRICS[metric]
            ax.set_title(f"{meta.label}" + (f" [{meta.unit}]" if meta.unit else ""), fontsize=9)
            ax.set_xticks(range(len(names)), names, rotation=30, ha="right", fontsize=7)
            ax.grid(alpha=0.3, axis="y")
        for ax in list(axes.flat)[len(columns) :]:
            ax.axis("off")
        fig.suptitle(f"{task_name}: mean ± 95 % CI over seeds (dots: seeds)", fontsize=10)
        written.append(runtime.save_figure_atomic(fig, out / "figures" / f"{task_name}.png"))
    return written


def write_outputs(
    out: Path,
    tasks: Sequence[str],
    controllers: Sequence[str],
    seeds: int,
    quick: bool,
    results: Mapping[str, dict[str, Any]],
    command: str,
    attachment: Any = None,
    *,
    interaction_robust: bool = False,
    options: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """results.csv, leaderboard.json (with the run's options: the TAWE tasks' attachment,
    ``interaction_robust`` and the scenario ``options`` of ``--option``), leaderboard.md and
    the figures; the leaderboard's rows."""
    rows = leaderboard(tasks, controllers, seeds, results)
    score_names: list[str] = []
    for r in results.values():
        for name in r.get("scores", {}):
            if name not in score_names:
                score_names.append(name)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["task", "controller", "seed", "status", "error", "wall_s", *score_names])
    for key in sorted(results, key=lambda k: _order(k, tasks, controllers)):
        task_name, name, seed = key.split("\t")
        r = results[key]
        scores = r.get("scores", {})
        writer.writerow(
            [task_name, name, seed, r["status"], r.get("error") or "", _num(r.get("wall_s"))]
            + [_num(scores.get(n)) for n in score_names]
        )
    (out / "figures").mkdir(parents=True, exist_ok=True)
    _write(out / "results.csv", buf.getvalue())
    doc = {
        "seeds": seeds,
        "quick": quick,
        "confidence": 0.95,
        "command": command,
        "attachment": attachment_doc(attachment),
        "interaction_robust": bool(interaction_robust),
        "options": dict(options or {}),
        "metrics": {m: vars(METRICS[m]) for m in METRICS},
        "rows": rows,
    }
    _write(out / "leaderboard.json", json.dumps(json_safe(doc), indent=2, allow_nan=False) + "\n")
    _write(out / "leaderboard.md", markdown(rows, tasks, seeds, quick, command, attachment))
    figures(out, rows, tasks)
    return rows


def _order(key: str, tasks: Sequence[str], controllers: Sequence[str]) -> tuple[int, int, int]:
    task_name, name, seed = key.split("\t")
    names = [*TASKS[task_name].baselines, *controllers]
    return tasks.index(task_name), names.index(name), int(seed)


def _num(value: Any) -> str:
    return "" if value is None else repr(value)


def _write(path: Path, text: str) -> None:
    runtime.write_text_atomic(path, text)


# ---------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------
def parse_options(entries: Sequence[str]) -> dict[str, str]:
    """``--option NAME=VALUE`` entries as a mapping of text values (each task converts them
    to its scenario configuration's field types, :meth:`~iorac_mj.bench.tasks.Task.with_options`)."""
    out: dict[str, str] = {}
    for entry in entries:
        name, sep, text = entry.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not name:
            raise UserError(f"--option {entry!r}: expected NAME=VALUE (e.g. adaptation=robust)")
        if name in out:
            raise UserError(f"--option {name}: given twice")
        out[name] = text.strip()
    return out


def _bench(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser().parse_args(argv)
    tasks = parse_tasks(args.tasks)
    attachment = attachment_from_args(args)
    if not attachment.is_rigid_aligned and not any(TASKS[t].takes_attachment for t in tasks):
        takers = ", ".join(n for n, t in TASKS.items() if t.takes_attachment)
        raise UserError(f"--strap/--misalignment set the TAWE tasks' attachment ({takers}): none selected")
    if args.interaction_robust and not any(TASKS[t].takes_attachment for t in tasks):
        takers = ", ".join(n for n, t in TASKS.items() if t.takes_attachment)
        raise UserError(f"--interaction-robust sets the TAWE tasks' baselines ({takers}): none selected")
    options = args.scenario_options = parse_options(args.option)  # parsed once, for every job
    if options:
        takers = [t for t in tasks if set(options) <= set(TASKS[t].option_names)]
        if not takers:
            raise UserError(
                f"--option {', '.join(options)}: no selected task takes it ("
                + "; ".join(f"{t}: {', '.join(TASKS[t].option_names) or 'none'}" for t in tasks)
                + ")"
            )
        for t in takers:
            TASKS[t].with_options(options)  # the scenario's own validation, before anything runs
    controllers = list(dict.fromkeys(args.controller))
    for spec in controllers:
        load_factory(spec)  # importable, callable: checked before anything starts
        if any(spec in TASKS[t].baselines for t in tasks):
            raise UserError(f"--controller {spec}: the name of a baseline")
    n_runs = sum(len([*TASKS[t].baselines, *controllers]) for t in tasks) * args.seeds
    if n_runs > runtime.MAX_RUNS:
        raise UserError(
            f"{n_runs} runs (tasks x controllers x {args.seeds} seeds); a benchmark has at most {runtime.MAX_RUNS} "
            "runs (each keeps a result row in memory and on disk); fewer --seeds or --tasks"
        )
    if args.address is not None:
        pool.check_address(args.address)
    folder = runtime.OutputDir(
        args.out, kind="bench", program=PROG, refusal_hint="give a new or empty output folder"
    )
    with folder:
        return _run_bench(args, folder, tasks, controllers, attachment)


def _run_bench(
    args: argparse.Namespace,
    folder: runtime.OutputDir,
    tasks: Sequence[str],
    controllers: Sequence[str],
    attachment: Any,
) -> int:
    """The benchmark in its claimed folder."""
    out = folder.root
    jobs = []
    for task_name in tasks:
        task = TASKS[task_name]
        for name in [*task.baselines, *controllers]:
            for seed in range(args.seeds):
                payload = {
                    "task": task_name,
                    "controller": name,
                    "baseline": name in task.baselines,
                    "seed": seed,
                    "quick": args.quick,
                }
                if task.takes_attachment and not attachment.is_rigid_aligned:
                    payload["attachment"] = dataclasses.asdict(attachment)
                if task.takes_attachment and args.interaction_robust:
                    payload["interaction_robust"] = True
                options = args.scenario_options
                if options and set(options) <= set(task.option_names):
                    payload["options"] = options
                jobs.append((_key(task_name, name, seed), payload))
    # the long runs first: the last ones to finish are then short
    jobs.sort(key=lambda j: -TASKS[j[1]["task"]].cost * TASKS[j[1]["task"]].run_duration(args.quick))
    results: dict[str, dict[str, Any]] = {}

    def on_outcome(outcome: pool.JobOutcome) -> None:
        if outcome.status == "ok":
            results[outcome.key] = dict(outcome.value)
        else:
            results[outcome.key] = {"status": "failed", "error": outcome.error}

    progress = not args.no_progress and sys.stderr.isatty()
    with pool.cluster(args.workers, args.address) as capacity:
        report = pool.run_jobs(
            run_job,
            jobs,
            capacity=capacity,
            on_outcome=on_outcome,
            progress=progress,
            desc=PROG,
            timeout_s=args.run_timeout,
        )
    command = rerun_command(args, tasks, controllers)
    for name in ("results.csv", "leaderboard.json", "leaderboard.md", *(f"figures/{t}.png" for t in tasks)):
        folder.file(name)
    rows = write_outputs(
        out,
        tasks,
        controllers,
        args.seeds,
        args.quick,
        results,
        command,
        attachment,
        interaction_robust=args.interaction_robust,
        options=args.scenario_options,
    )
    failed = {k: r for k, r in results.items() if r["status"] == "failed"}
    print((out / "leaderboard.md").read_text())
    print(
        f"{PROG}: {len(jobs)} runs: {sum(r['status'] == 'ok' for r in results.values())} ok, {len(failed)} failed"
    )
    for key, r in failed.items():
        print(f"  failed: {key.replace(chr(9), ' ')}: {r['error']}")
    print(f"leaderboard: {(out / 'leaderboard.md').resolve()} ({len(rows)} rows)")
    if report.signal is not None:
        print(f"{PROG}: interrupted: {len(report.not_finished)} runs did not finish", file=sys.stderr)
        return interrupted_exit(report.signal)
    return 1 if failed else 0


def rerun_command(args: argparse.Namespace, tasks: Sequence[str], controllers: Sequence[str]) -> str:
    """The command that reproduces the leaderboard (where and how fast aside)."""
    parts = ["python -m iorac_mj.bench"]
    if list(tasks) != list(TASKS):
        parts.append(f"--tasks {','.join(tasks)}")
    parts += [f"--controller {c}" for c in controllers]
    parts.append(f"--seeds {args.seeds}")
    if args.quick:
        parts.append("--quick")
    parts += attachment_options(attachment_from_args(args))
    if args.interaction_robust:
        parts.append("--interaction-robust")
    parts += [f"--option {o}" for o in args.option]
    parts.append("--out DIR")
    return " ".join(parts)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m iorac_mj.bench``: bad input → one line on stderr, exit code 2."""
    return runtime.run_main(_bench, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())

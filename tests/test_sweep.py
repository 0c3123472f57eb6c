"""Sweeps on a local Ray cluster of 2 workers (started once for the module): a sweep run
is the single command-line run byte for byte, a failing grid point does not stop the
others, --resume reruns only what is incomplete, SIGTERM keeps what finished, the
summary's statistics match a direct computation, bad input is one line with exit code 2.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from iorac_mj import runtime
from iorac_mj.bench import pool, sweep
from iorac_mj.bench.stats import flatten_metrics, mean_ci
from iorac_mj.robots import arm4d
from iorac_mj.scenarios.arm4d import Arm4DConfig, reference_for
from iorac_mj.sim import Reference, sample_count
from iorac_mj.trajectories import write_reference_csv

REPO = Path(__file__).resolve().parents[1]
DURATION = "0.4"  # [s] 201 samples per run
SEEDS = "0-2"


def exit_code(argv) -> int:
    """sweep.main's exit code (argparse exits with SystemExit on malformed options)."""
    try:
        return sweep.main(argv)
    except SystemExit as exc:
        return int(exc.code)


def strip_wall_times(doc):
    if isinstance(doc, dict):
        return {
            k: strip_wall_times(v) for k, v in doc.items() if k not in ("wall_time_s", "real_time_factor")
        }
    if isinstance(doc, list):
        return [strip_wall_times(v) for v in doc]
    return doc


def files_of(folder: Path) -> dict[str, Path]:
    return {str(p.relative_to(folder)): p for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def grid_sweep(ray_cluster, tmp_path_factory):
    """arm4d_link4 over seeds 0-2 and c1 in {2, 4}: 6 runs with MCAP logs."""
    out = tmp_path_factory.mktemp("grid") / "sweep"
    rc = sweep.main(
        ["arm4d_link4", "--seeds", SEEDS, "--grid", "c1=2,4", "--out", str(out), "--", "--duration", DURATION]
    )
    assert rc == 0
    return out


def test_registry_is_the_experiments_folder():
    modules = sorted(p.stem for p in (REPO / "experiments").glob("*.py") if p.stem != "__init__")
    assert sorted(sweep.EXPERIMENTS) == modules
    for name in sweep.EXPERIMENTS:
        assert sweep.study_for(name).name == name


def test_a_sweep_run_is_the_single_run_byte_for_byte(grid_sweep, tmp_path, capsys):
    from experiments.arm4d_link4 import main as experiment_main

    single = tmp_path / "single"
    argv = ["--duration", DURATION, "--c1", "4", "--seed", "2", "--out", str(single), "--no-progress"]
    assert experiment_main(argv) == 0
    swept = grid_sweep / "runs" / "c1=4" / "seed_2"
    a, b = files_of(single), files_of(swept)
    assert set(a) == set(b) and {"iorac.npz", "iorac.mcap", "metrics.json"} <= set(a)
    for name in a:
        if name == "metrics.json":
            assert strip_wall_times(json.loads(a[name].read_text())) == strip_wall_times(
                json.loads(b[name].read_text())
            )
        elif (
            name == runtime.MANIFEST_NAME
        ):  # the same files (metrics.json's digest differs by its wall times)
            assert sorted(runtime.read_manifest(single)["files"]) == sorted(
                runtime.read_manifest(swept)["files"]
            )
        else:
            assert a[name].read_bytes() == b[name].read_bytes(), name
    # and the grid value reached the run: c1 = 2 differs
    other = grid_sweep / "runs" / "c1=2" / "seed_2" / "iorac.npz"
    assert other.read_bytes() != a["iorac.npz"].read_bytes()


def test_summary_statistics_match_a_direct_computation(grid_sweep):
    doc = json.loads((grid_sweep / "summary.json").read_text())
    assert (doc["n_runs"], doc["n_ok"], doc["n_failed"]) == (6, 6, 0)
    rows = list(csv.DictReader((grid_sweep / "summary.csv").open()))
    assert [r["run_dir"] for r in rows] == [f"runs/c1={c}/seed_{s}" for c in (2, 4) for s in range(3)]
    metric = "runs.iorac.tracking_error.whole_run.rms[3]"
    for point in doc["points"]:
        c1 = point["values"]["c1"]
        values = []
        for seed in range(3):
            m = json.loads((grid_sweep / f"runs/c1={c1}/seed_{seed}/metrics.json").read_text())
            values.append(m["runs"]["iorac"]["tracking_error"]["whole_run"]["rms"][3])
        # the CSV holds the same numbers
        assert [float(r[metric]) for r in rows if r["c1"] == c1] == values
        lo, hi = stats.t.interval(0.95, len(values) - 1, loc=np.mean(values), scale=stats.sem(values))
        est = point["metrics"][metric]
        assert est["n"] == 3
        assert est["mean"] == pytest.approx(np.mean(values), rel=1e-14)
        assert est["ci95"] == pytest.approx((hi - lo) / 2, rel=1e-12)
        assert est["mean"] - est["ci95"] == pytest.approx(lo, rel=1e-12)
    # what every run shares is not a varying metric
    assert doc["constant"]["n_samples"] == sample_count(float(DURATION), arm4d.TIMESTEP)
    assert metric in (grid_sweep / "summary.md").read_text()
    assert doc["figures"] == ["figures/distributions.png"] and (grid_sweep / doc["figures"][0]).is_file()


def test_grid_of_a_flag_and_a_value_plans_every_combination():
    from iorac_mj.studies.base import study_parser

    grid = sweep.parse_grid(
        ["no-adapt=true,false", "--c1=2"], study_parser(sweep.study_for("arm4d_link4")), "x"
    )
    runs = sweep.plan_runs(range(3, 5), grid, ["--duration", "1"])
    assert [r.rel for r in runs] == [
        "no-adapt=true,c1=2/seed_3",
        "no-adapt=true,c1=2/seed_4",
        "no-adapt=false,c1=2/seed_3",
        "no-adapt=false,c1=2/seed_4",
    ]
    assert runs[0].argv == ["--duration", "1", "--no-adapt", "--c1", "2", "--seed", "3"]
    assert runs[3].argv == ["--duration", "1", "--c1", "2", "--seed", "4"]


def test_mean_ci_edge_cases():
    assert mean_ci([1.0])["n"] == 1 and math.isnan(mean_ci([1.0])["ci95"])
    est = mean_ci([1.0, 2.0, math.nan, 4.0])  # NaN left out
    lo, hi = stats.t.interval(0.95, 2, loc=7 / 3, scale=stats.sem([1.0, 2.0, 4.0]))
    assert est["n"] == 3 and est["ci95"] == pytest.approx((hi - lo) / 2)
    assert flatten_metrics({"config": {"a": 1}, "b": {"c": [1, 2.5, "x"], "d": True}}, skip=["config"]) == {
        "b.c[0]": 1,
        "b.c[1]": 2.5,
    }


def test_resume_reruns_only_incomplete_runs(grid_sweep, capsys):
    victim = grid_sweep / "runs" / "c1=2" / "seed_1"
    before = (victim / "iorac.npz").read_bytes()
    (victim / "metrics.json").unlink()  # an incomplete run
    untouched = grid_sweep / "runs" / "c1=4" / "seed_0" / "iorac.npz"
    stamp = untouched.stat().st_mtime_ns
    capsys.readouterr()
    args = ["arm4d_link4", "--seeds", SEEDS, "--grid", "c1=2,4", "--out", str(grid_sweep)]
    rc = sweep.main([*args, "--resume", "--", "--duration", DURATION])
    assert rc == 0
    assert "5 already complete (skipped)" in capsys.readouterr().out
    assert (victim / "metrics.json").is_file() and (victim / "iorac.npz").read_bytes() == before
    assert untouched.stat().st_mtime_ns == stamp
    # a different sweep in the same folder, or the same one without --resume: refused
    assert exit_code([*args, "--", "--duration", "0.2"]) == 2
    assert exit_code([*args, "--resume", "--", "--duration", "0.2"]) == 2


def diverging_reference(path: Path) -> Path:
    """A valid reference CSV whose accelerations make the arm diverge within 0.4 s."""
    n = sample_count(float(DURATION), arm4d.TIMESTEP)
    ref = reference_for(Arm4DConfig(scenario="link4", duration=float(DURATION)), n)
    write_reference_csv(path, Reference(ref.t, ref.r, ref.rd, ref.rdd + 9e4))  # within the CSV check's bound
    return path


def test_a_failing_grid_point_is_recorded_and_the_others_go_on(ray_cluster, tmp_path, capsys):
    n = sample_count(float(DURATION), arm4d.TIMESTEP)
    good = tmp_path / "good.csv"
    write_reference_csv(good, reference_for(Arm4DConfig(scenario="link4", duration=float(DURATION)), n))
    bad = diverging_reference(tmp_path / "bad.csv")
    out = tmp_path / "sweep"
    argv = ["arm4d_link4", "--seeds", "0-1", "--grid", f"reference={good},{bad}", "--out", str(out)]
    rc = sweep.main([*argv, "--", "--duration", DURATION, "--no-mcap"])
    assert rc == 1
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "ok", "failed", "failed"]
    for r in rows[2:]:
        assert "simulation stopped at t = " in r["error"] and "\n" not in r["error"]
        assert r["reference"] == str(bad)
    assert rows[0]["runs.iorac.tracking_error.whole_run.rms[0]"] != ""
    doc = json.loads((out / "summary.json").read_text())
    assert (doc["n_ok"], doc["n_failed"]) == (2, 2)
    assert [p["n_ok"] for p in doc["points"]] == [2, 0]
    assert "## Failed runs" in (out / "summary.md").read_text()
    printed = capsys.readouterr().out
    assert printed.count("failed: runs/reference=") == 2


def test_sigterm_keeps_what_finished(ray_cluster, tmp_path):
    """A sweep joining the module's cluster, stopped by SIGTERM after its first run."""
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "iorac_mj.sweep", "arm4d_link4", "--seeds", "0-5", "--address", ray_cluster]
    cmd += ["--workers", "1", "--out", str(out), "--", "--duration", "6", "--no-mcap"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not list((out / "status").rglob("*.json")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, stderr
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert 1 <= len(rows) < 6 and all(r["status"] == "ok" for r in rows)
    # only finished runs have a folder: the cancelled one was removed
    assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(Path(r["run_dir"]).name for r in rows)
    assert "interrupted" in stderr and "--resume" in stderr


@pytest.mark.parametrize(
    "argv, message",
    [
        (["nope", "--seeds", "0-1"], "unknown experiment 'nope'"),
        (["arm4d_link4", "--seeds", "3-1"], "empty seed range"),
        (["arm4d_link4", "--seeds", "0-1", "--grid", "gain=1,2"], "has no option --gain"),
        (["arm4d_link4", "--seeds", "0-1", "--grid", "c1=2,-1"], "must be a positive number, got -1"),
        (["arm4d_link4", "--seeds", "0-1", "--grid", "fidelity=original,best"], "invalid choice: 'best'"),
        (["arm4d_link4", "--seeds", "0-1", "--grid", "seed=1,2"], "use --seeds"),
        (["arm4d_link4", "--seeds", "0-1", "--grid", "no-adapt=maybe"], "give true/false values"),
        (["arm4d_link4", "--seeds", "0-1", "--", "--seed", "3"], "the sweep sets it"),
        (["arm4d_disturbance", "--seeds", "0", "--grid", "controllers=pd,lqr"], "unknown controller 'lqr'"),
        (["wam_joint_control", "--seeds", "0", "--", "--noise-std", "2"], "not a plausible encoder noise"),
    ],
)
def test_bad_input_is_one_line_exit_2_before_anything_starts(argv, message, tmp_path, capsys):
    out = tmp_path / "sweep"
    assert exit_code([*argv[:1], "--out", str(out), *argv[1:]]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("sweep: error: ") and message in err, err
    assert not out.exists()


def test_a_run_past_the_time_limit_is_recorded_as_timed_out_and_the_others_go_on(ray_cluster):
    outcomes = {}
    start = time.monotonic()
    report = pool.run_jobs(
        time.sleep,  # the job: sleep(payload) seconds
        [("hangs", 600.0), ("quick", 0.0), ("after", 0.0)],
        capacity=2,
        on_outcome=lambda o: outcomes.setdefault(o.key, o),
        timeout_s=15.0,  # from submission: a fresh worker on a loaded 2-core machine takes seconds
    )
    assert time.monotonic() - start < 60 and report.signal is None and report.not_finished == []
    assert (outcomes["quick"].status, outcomes["after"].status) == ("ok", "ok")
    hung = outcomes["hangs"]
    assert (
        hung.status == "failed" and hung.timed_out and hung.error.startswith("timed out: stopped after 15 s")
    )

"""The benchmark's and the sweeps' statistics (iorac_mj.bench.stats) against values
worked out by hand from their formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm, t

from iorac_mj.bench.stats import failure_rate, mean_ci, median_iqr, paired_difference


def wilson(k: int, n: int) -> tuple[float, float]:
    """The Wilson score interval written out (z of the two-sided 95 % level)."""
    z = norm.ppf(0.975)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


@pytest.mark.parametrize("k, n", [(0, 8), (1, 8), (3, 8), (8, 8), (1, 4), (5, 40)])
def test_failure_rate_is_the_wilson_interval(k, n):
    out = failure_rate(k, n)
    low, high = wilson(k, n)
    assert out["rate"] == k / n and out["n_failed"] == k and out["n_runs"] == n
    assert out["low"] == pytest.approx(max(low, 0.0), abs=1e-12)
    assert out["high"] == pytest.approx(min(high, 1.0), abs=1e-12)
    assert 0.0 <= out["low"] <= out["rate"] <= out["high"] <= 1.0
    if k == 0:
        assert out["low"] == 0.0 and out["high"] > 0.25  # no failures in 8 runs is no proof of 0 %


def test_failure_rate_of_no_runs_and_bad_counts():
    assert math.isnan(failure_rate(0, 0)["rate"])
    with pytest.raises(ValueError):
        failure_rate(3, 2)


def test_paired_difference_uses_only_shared_finite_seeds():
    a = {0: 1.0, 1: 2.0, 2: 4.0, 3: 7.0, 4: math.nan}
    ref = {0: 0.5, 1: 1.0, 2: 3.5, 3: 5.0, 5: 1.0}
    out = paired_difference(a, ref)
    d = np.array([0.5, 1.0, 0.5, 2.0])  # seeds 0-3 (4 is NaN, 5 has no pair)
    assert out["n"] == 4 and out["mean"] == pytest.approx(d.mean())
    assert out["ci95"] == pytest.approx(t.ppf(0.975, 3) * d.std(ddof=1) / 2.0)
    tstat = d.mean() / (d.std(ddof=1) / 2.0)
    assert out["p"] == pytest.approx(2 * t.sf(abs(tstat), 3))


def test_pairing_removes_the_shared_seed_effect():
    """Two controllers whose scores move together with the seed: the unpaired intervals
    overlap, the paired difference is clearly away from zero (the reason to pair)."""
    rng = np.random.default_rng(0)
    seed_effect = rng.normal(0, 1.0, 8)
    a = {s: 1.0 + v + rng.normal(0, 0.05) for s, v in enumerate(seed_effect)}
    b = {s: 1.3 + v + rng.normal(0, 0.05) for s, v in enumerate(seed_effect)}
    ma, mb = mean_ci(list(a.values())), mean_ci(list(b.values()))
    assert abs(ma["mean"] - mb["mean"]) < ma["ci95"] + mb["ci95"]
    diff = paired_difference(b, a)
    assert diff["mean"] - diff["ci95"] > 0.2 and diff["p"] < 1e-4


def test_median_iqr():
    out = median_iqr([5.0, 1.0, math.inf, 3.0, 2.0, 4.0, 100.0])
    assert out == {"median": 3.5, "q1": 2.25, "q3": 4.75}
    assert math.isnan(median_iqr([math.nan])["median"])


def test_leaderboard_counts_failures_and_pairs_by_seed():
    """The leaderboard on made-up results (no simulation): a failed run is counted with its
    Wilson interval and left out of the means (n says how many seeds a mean has), the
    median and IQR sit beside the mean, and every controller but the reference gets the
    paired differences over the seeds both completed."""
    from iorac_mj.bench.benchmark import leaderboard, markdown

    task = "arm4d_disturbance"
    rms = {"iorac": [1.0, 2.0, 3.0, 4.0], "pd": [1.5, 2.4, None, 4.9]}  # pd failed on seed 2
    results = {}
    for name, values in rms.items():
        for seed, value in enumerate(values):
            key = f"{task}\t{name}\t{seed}"
            if value is None:
                results[key] = {"status": "failed", "error": "diverged"}
            else:
                results[key] = {"status": "ok", "scores": {"tracking_rms": value}}
    rows = {r["controller"]: r for r in leaderboard([task], [], 4, results)}
    assert set(rows) == {"iorac", "pd"}  # the baselines that never ran are not rows
    pd_row, ref_row = rows["pd"], rows["iorac"]
    assert (pd_row["n_seeds"], pd_row["n_failed"]) == (3, 1)
    assert pd_row["failure_rate"] == failure_rate(1, 4)
    tr = pd_row["metrics"]["tracking_rms"]
    assert tr["n"] == 3 and tr["mean"] == pytest.approx((1.5 + 2.4 + 4.9) / 3) and tr["median"] == 2.4
    assert "paired" not in ref_row and pd_row["paired"]["reference"] == "iorac"
    diff = pd_row["paired"]["metrics"]["tracking_rms"]
    assert diff["n"] == 3 and diff["mean"] == pytest.approx((0.5 + 0.4 + 0.9) / 3)
    text = markdown(rows.values(), [task], 4, True, "python -m iorac_mj.bench")
    assert "3 (1 of 4 failed, " in text and "Paired differences against `iorac`" in text


def test_leaderboard_json_records_the_update_law(tmp_path):
    """leaderboard.json says which update the TAWE tasks' IO-RAC baselines ran
    (``bench --interaction-robust``), beside the attachment."""
    import json

    from iorac_mj.bench.benchmark import write_outputs

    for flag in (False, True):
        out = tmp_path / str(flag)
        out.mkdir()
        write_outputs(out, ["tawe_no_wki"], [], 1, True, {}, "cmd", None, interaction_robust=flag)
        doc = json.loads((out / "leaderboard.json").read_text())
        assert doc["interaction_robust"] is flag and doc["attachment"] is None


def test_benchmark_scenario_options_reach_the_tasks_and_are_checked(capsys, tmp_path):
    """``bench --option NAME=VALUE``: parsed (flags, numbers, text), handed to the tasks whose
    scenario takes it (their configuration builds with it), refused in one line otherwise."""
    from iorac_mj.bench import benchmark
    from iorac_mj.bench.tasks import TASKS, run_job
    from iorac_mj.errors import ConfigError

    options = benchmark.parse_options(["adaptation=robust", "projection=false", "c1=3", "theta0=true"])
    assert options == {"adaptation": "robust", "projection": "false", "c1": "3", "theta0": "true"}
    config = TASKS["arm4d_link4"].with_options(options).scenario(0, quick=True).context
    # typed as the configuration's fields (theta0 is a word, projection a flag, c1 a number)
    assert (config.adaptation, config.projection, config.c1, config.theta0) == ("robust", False, 3.0, "true")
    scenario = TASKS["arm4d_link4"].with_options({"fidelity": "corrected"}).scenario(0, quick=True)
    assert scenario.context.fidelity == "corrected" and scenario.first_tick == 0  # control from t = 0
    with pytest.raises(ConfigError, match="option adapt: true or false"):
        TASKS["arm4d_link4"].with_options({"adapt": "maybe"})
    assert TASKS["arm4d_link4"].options == {}  # a copy
    with pytest.raises(ConfigError, match="it takes: fidelity"):
        TASKS["arm4d_link4"].with_options({"gains": "x"})
    with pytest.raises(ConfigError, match="fidelity"):
        TASKS["arm4d_link4"].with_options({"fidelity": "best"})  # the scenario's own check
    with pytest.raises(ConfigError, match="no option adaptation .it takes: none"):
        TASKS["tawe_tremor"].with_options({"adaptation": "robust"})
    job = {"task": "arm4d_link4", "controller": "iorac", "baseline": True, "seed": 0, "quick": True}
    plain, robust = run_job(job), run_job({**job, "options": {"adaptation": "robust"}})
    assert plain["status"] == robust["status"] == "ok" and plain["scores"] != robust["scores"]
    out = tmp_path / "b"
    argv = ["--tasks", "wam_clean", "--option", "adaptation=robust", "--out", str(out), "--no-progress"]
    assert benchmark.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no selected task takes it" in err and not out.exists()

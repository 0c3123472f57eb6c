"""The benchmark on a local Ray cluster of 2 workers (started once for the module), quick
durations: the README's controller example plugged in and scored as a direct simulation
scores it, the baselines scored as the experiments and studies compute the same runs, a
diverging controller recorded without stopping the rest, bad input one line, exit 2.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from iorac_mj import bench
from iorac_mj.bench.tasks import INTERACTION_METRICS, INTERACTION_SCORES, TASKS, run_job
from iorac_mj.errors import ConfigError
from iorac_mj.robots import arm4d
from iorac_mj.scenarios import wam as wam_study
from iorac_mj.scenarios.arm4d import Arm4DConfig, reference_for
from iorac_mj.sim import ArrayRecorder, sample_count, simulate

README = Path(__file__).resolve().parents[1] / "README.md"
SEEDS = 2


def readme_controller() -> str:
    """The README's benchmark controller example, verbatim."""
    blocks = re.findall(r"```python\n(# my_controller\.py\n.*?)```", README.read_text(), re.S)
    assert len(blocks) == 1
    return blocks[0]


@pytest.fixture(scope="module")
def cluster(ray_cluster):
    """The session's local Ray cluster (tests/conftest.py) for the module's benchmark runs."""
    return ray_cluster


@pytest.fixture(scope="module")
def leaderboard(tmp_path_factory, cluster):
    """One benchmark run: Arm4D link 4, TAWE and WAM clean, the README's controller and a
    diverging one, 2 seeds, quick durations."""
    folder = tmp_path_factory.mktemp("plugin")
    (folder / "readme_controller.py").write_text(readme_controller())
    out = folder / "bench"
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(folder))
        argv = [
            "--tasks",
            "arm4d_link4,tawe_no_wki",
            "--tasks",
            "wam_clean",
            "--seeds",
            str(SEEDS),
            "--quick",
        ]
        argv += ["--controller", "readme_controller:make", "--controller", "_bench_plugins:diverging"]
        rc = bench.main([*argv, "--out", str(out), "--no-progress"])
    doc = json.loads((out / "leaderboard.json").read_text())
    return rc, out, {(r["task"], r["controller"]): r for r in doc["rows"]}


def direct_rms(seed: int, duration: float) -> float:
    """The README controller on Arm4D link 4, simulated here (plant without the scene)."""
    import readme_controller  # the test module's fixture put its folder first on sys.path

    class Task:  # what the factory reads
        robot, model = "arm4d", arm4d.load(plant="original")

    ref = reference_for(
        Arm4DConfig(scenario="link4", duration=duration, seed=seed), sample_count(duration, 0.002)
    )
    rec = ArrayRecorder()
    simulate(arm4d.Arm4DPlant(), readme_controller.make(Task()), ref, recorders=[rec], progress=False)
    return float(np.sqrt(np.mean((rec.result()["q"] - ref.r) ** 2)))


def test_the_readme_controller_is_scored_like_a_direct_simulation(leaderboard, monkeypatch):
    rc, out, rows = leaderboard
    duration = TASKS["arm4d_link4"].quick_duration
    row = rows[("arm4d_link4", "readme_controller:make")]
    assert row["n_seeds"] == SEEDS and not row["baseline"]
    monkeypatch.syspath_prepend(str(out.parent))
    values = [direct_rms(seed, duration) for seed in range(SEEDS)]
    for seed, v in enumerate(values):
        assert row["scores"][str(seed)]["tracking_rms"] == pytest.approx(v, rel=1e-12)
    lo, hi = stats.t.interval(0.95, SEEDS - 1, loc=np.mean(values), scale=stats.sem(values))
    est = row["metrics"]["tracking_rms"]
    assert est["mean"] == pytest.approx(np.mean(values), rel=1e-12)
    assert est["ci95"] == pytest.approx((hi - lo) / 2, rel=1e-9)
    # it adapts nothing: no parameter scores; it returned None for TAWE: no row there
    assert "param_error" not in row["metrics"]
    assert ("tawe_no_wki", "readme_controller:make") not in rows
    assert ("wam_clean", "readme_controller:make") in rows
    md = (out / "leaderboard.md").read_text()
    assert "readme_controller:make (user)" in md and "## wam_clean" in md
    assert (out / "figures" / "arm4d_link4.png").is_file()


def test_the_baselines_score_what_the_studies_compute(leaderboard, tmp_path):
    _, _, rows = leaderboard
    from experiments.arm4d_link4 import main as experiment_main

    duration = TASKS["arm4d_link4"].quick_duration
    for seed in range(SEEDS):
        out = tmp_path / f"seed{seed}"
        argv = [
            "--duration",
            str(duration),
            "--seed",
            str(seed),
            "--no-mcap",
            "--no-progress",
            "--out",
            str(out),
        ]
        assert experiment_main(argv) == 0
        run = json.loads((out / "metrics.json").read_text())["runs"]["iorac"]
        scores = rows[("arm4d_link4", "iorac")]["scores"][str(seed)]
        # equal samples per joint: the RMS over all joints is the RMS of the joints' RMS
        for window, key in (("whole_run", "tracking_rms"), ("last_10_percent", "tracking_rms_last10")):
            per_joint = np.array(run["tracking_error"][window]["rms"])
            assert scores[key] == pytest.approx(np.sqrt(np.mean(per_joint**2)), rel=1e-12)
        errors = [p["error"] for p in run["parameters"].values()]
        assert scores["param_error"] == pytest.approx(np.linalg.norm(errors), rel=1e-12)
        assert scores["com_error"] == pytest.approx(run["unknown_body_com"]["link4"]["error_norm"], rel=1e-12)
    # the robust update's row is the experiment's --adaptation robust (seed 0)
    out = tmp_path / "robust"
    argv = ["--duration", str(duration), "--adaptation", "robust", "--no-mcap", "--no-progress"]
    assert experiment_main([*argv, "--out", str(out)]) == 0
    run = json.loads((out / "metrics.json").read_text())["runs"]["iorac"]
    scores = rows[("arm4d_link4", "iorac/robust")]["scores"]["0"]
    per_joint = np.array(run["tracking_error"]["whole_run"]["rms"])
    assert scores["tracking_rms"] == pytest.approx(np.sqrt(np.mean(per_joint**2)), rel=1e-12)
    errors = [p["error"] for p in run["parameters"].values()]
    assert scores["param_error"] == pytest.approx(np.linalg.norm(errors), rel=1e-12)
    # WAM: seed 0 is the study's test model; TAE as the study's own case function gives it
    cfg = wam_study.WamConfig(duration=TASKS["wam_clean"].quick_duration)
    ref, tuning = wam_study.build_reference(cfg), wam_study.tune(cfg)
    for name in TASKS["wam_clean"].baselines:
        case = wam_study.run_case(cfg, name, "clean", ref, tuning)
        assert rows[("wam_clean", name)]["scores"]["0"]["tae"] == pytest.approx(
            case.metrics["TAE"], rel=1e-12
        )
    assert rows[("tawe_no_wki", "iorac")]["n_seeds"] == SEEDS


def test_a_diverging_controller_is_recorded_and_the_rest_goes_on(leaderboard):
    rc, out, rows = leaderboard
    assert rc == 1
    row = rows[("arm4d_link4", "_bench_plugins:diverging")]
    assert (row["n_seeds"], row["n_failed"]) == (0, SEEDS) and row["metrics"] == {}
    lines = [line.split(",") for line in (out / "results.csv").read_text().splitlines()]
    failed = [line for line in lines if line[3] == "failed"]
    assert len(failed) == SEEDS and all("SimulationError: simulation stopped at t = " in f[4] for f in failed)
    # the first term: arm4d_link4 scores two baselines, iorac and iorac/robust
    assert sum(line[3] == "ok" for line in lines) == SEEDS * (2 + 1 + 1 + 4 + 1)
    assert sum(line[3] == "skipped" for line in lines) == SEEDS * (2 + 1)
    doc = json.loads((out / "leaderboard.json").read_text())
    assert doc["seeds"] == SEEDS and doc["quick"] is True


def exit_code(argv) -> int:
    try:
        return bench.main(argv)
    except SystemExit as exc:
        return int(exc.code)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--tasks", "arm4d_link5"], "unknown task 'arm4d_link5'"),
        (["--controller", "no_such_module:make"], "cannot import no_such_module"),
        (["--controller", "_bench_plugins:missing"], "_bench_plugins has no missing"),
        (["--controller", "_bench_plugins"], "expected MODULE:FACTORY"),
        (["--seeds", "0"], "need at least 1 seed"),
    ],
)
def test_bad_input_is_one_line_exit_2(argv, message, tmp_path, capsys):
    out = tmp_path / "bench"
    assert exit_code([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("bench: error: ") and message in err, err
    assert not out.exists()


def test_the_tawe_tasks_run_the_studies_runs():
    """In this process: a TAWE baseline through the benchmark's runner gives the arrays of
    the study's own run functions (same reference, tremor, EKF start, controller)."""
    from iorac_mj.robots import tawe
    from iorac_mj.scenarios import tawe as no_wki
    from iorac_mj.scenarios import tawe_wki

    task = TASKS["tawe_no_wki"]
    scenario = task.scenario(1, quick=True)
    ours = task.run(scenario, task.baseline("iorac", scenario), "iorac")
    theirs = no_wki.run_one(
        scenario.context, no_wki.reference_for(scenario.context, len(ours["t"])), progress=False
    )
    for key in ("q", "u", "ref", "p_hat"):
        np.testing.assert_array_equal(ours[key], theirs.arrays[key], err_msg=key)
    # the interaction: the study's recording, scored as its metrics.json summarises it
    np.testing.assert_array_equal(ours["interaction_wrench"], theirs.arrays["interaction_wrench"])
    scores = task.evaluate(scenario, ours)
    for score, key in INTERACTION_SCORES.items():
        assert scores[score] == theirs.info["interaction"][key], score

    task = TASKS["tawe_tremor"]
    scenario = task.scenario(1, quick=True)
    config = scenario.context.config
    ours = task.run(scenario, task.baseline("iorac_bmflc", scenario), "iorac_bmflc")
    signals = tawe_wki.draw_signals(1)
    plant = tawe.TawePlant(model=tawe.load(scene=True))
    snapshot, _ = tawe_wki.run_identification(config, signals, plant, False)
    theirs = tawe_wki.run_case(config, signals, plant, snapshot, "tremor_active", [], False)
    for key in ("q", "u", "disturbance", "wki_q", "p_hat"):
        np.testing.assert_array_equal(ours[key], theirs.arrays[key], err_msg=key)
    scores = task.evaluate(scenario, ours)
    assert scores["tremor_band_power"] == pytest.approx(sum(theirs.metrics["tremor_band_power"]), rel=1e-12)
    np.testing.assert_array_equal(ours["interaction_wrench"], theirs.arrays["interaction_wrench"])
    for score, key in INTERACTION_SCORES.items():
        assert scores[score] == theirs.metrics["interaction"][key], score


def test_a_factory_must_return_a_controller():
    job = {"task": "wam_clean", "controller": "_bench_plugins:not_a_controller", "baseline": False}
    with pytest.raises(ConfigError, match="returned a object, not a Controller"):
        run_job({**job, "seed": 0, "quick": True})
    skipped = run_job({**job, "controller": "_bench_plugins:diverging", "seed": 0, "quick": True})
    assert skipped == {"status": "skipped"}  # None: not an Arm4D task


# ------------------------------------------------------------- TAWE attachment
STRAP_ARGS = ["--strap", "compliant", "--strap-stiffness", "10000,33", "--misalignment=1,0,0,0,0,2"]


def strap_attachment():
    from iorac_mj.robots import tawe

    return tawe.Attachment.from_options("compliant", "10000,33", None, "1,0,0,0,0,2")


def test_a_tawe_task_with_a_strap_runs_the_studys_strap_run():
    """tawe_no_wki with a compliant, misaligned strap (Task.with_attachment, and the same
    through a job's plain-data ``attachment``) is the study's run with that attachment
    (run_one): the same trajectory and interaction, scored as metrics.json summarises it;
    the registry's task keeps the rigid weld."""
    import dataclasses

    from iorac_mj.scenarios import tawe as no_wki

    att = strap_attachment()
    task = TASKS["tawe_no_wki"].with_attachment(att)
    assert TASKS["tawe_no_wki"].attachment is None and task.plant_attachment() == att
    scenario = task.scenario(0, quick=True)
    assert scenario.plant.attachment == att and scenario.context.attachment == att
    ours = task.run(scenario, task.baseline("iorac", scenario), "iorac")
    theirs = no_wki.run_one(
        scenario.context, no_wki.reference_for(scenario.context, len(ours["t"])), progress=False
    )
    for key in ("q", "u", "interaction_wrench"):
        np.testing.assert_array_equal(ours[key], theirs.arrays[key], err_msg=key)
    scores = task.evaluate(scenario, ours)
    for score, key in INTERACTION_SCORES.items():
        assert scores[score] == theirs.info["interaction"][key], score
    assert scores["displacement_peak"] > 1e-5  # the strap stretches (rigid: ~1e-9 m)
    job = {"task": "tawe_no_wki", "controller": "iorac", "baseline": True, "seed": 0, "quick": True}
    result = run_job({**job, "attachment": dataclasses.asdict(att)})
    assert {k: result["scores"][k] for k in scores} == scores
    with pytest.raises(ConfigError, match="TAWE tasks only"):
        TASKS["wam_clean"].with_attachment(att)


def test_the_strap_options_reach_the_tawe_leaderboard(leaderboard, cluster, tmp_path):
    """--strap/--misalignment: the TAWE rows score the strap's interaction (columns in
    leaderboard.md), leaderboard.json and the rerun command record the attachment; the
    rigid default scores the weld's (force, displacement within the closure tolerance)."""
    _, _, rows = leaderboard
    rigid = rows[("tawe_no_wki", "iorac")]["metrics"]
    assert set(INTERACTION_METRICS) <= set(rigid) and set(INTERACTION_METRICS) <= set(
        TASKS["tawe_tremor"].metrics
    )
    assert rigid["interaction_force_rms"]["mean"] > 1.0 and rigid["displacement_peak"]["mean"] < 1e-6
    out = tmp_path / "bench"
    argv = [
        "--tasks",
        "tawe_no_wki",
        "--seeds",
        "1",
        "--quick",
        *STRAP_ARGS,
        "--no-progress",
        "--out",
        str(out),
    ]
    assert bench.main(argv) == 0
    doc = json.loads((out / "leaderboard.json").read_text())
    assert doc["interaction_robust"] is False  # the run's update law is recorded beside the strap
    att = strap_attachment()
    assert doc["attachment"] == {
        "strap": "compliant",
        "stiffness": [10000.0, 33.0],
        "damping": list(att.damping),
        "misalignment_mm_deg": list(att.misalignment_mm_deg()),
    }
    (row,) = doc["rows"]
    assert row["metrics"]["displacement_peak"]["mean"] > 1e-5
    text = (out / "leaderboard.md").read_text()
    assert "interaction force RMS [N]" in text and "attachment displacement peak [m]" in text
    command = doc["command"]
    assert "--strap compliant --strap-stiffness 10000,33 --strap-damping 50,0.03" in command
    assert "--misalignment=1,0,0,0,0,2" in command and f"`{command}`" in text
    # rerunning the recorded command's options gives the same attachment
    args = bench.parser().parse_args([*command.split()[3:-2], "--out", "x"])
    from iorac_mj.scenarios.tawe import attachment_from_args

    assert attachment_from_args(args) == att


def test_strap_options_without_a_tawe_task_are_one_line_errors(tmp_path, capsys):
    out = tmp_path / "bench"
    assert exit_code(["--tasks", "wam_clean", "--strap", "compliant", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "none selected" in err and not out.exists()
    assert (
        exit_code(
            ["--tasks", "tawe_no_wki", "--strap-stiffness=-1,2", "--strap", "compliant", "--out", str(out)]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "must be > 0" in err

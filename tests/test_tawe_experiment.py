"""TAWE no-WKI experiment: the controller's true parameter vector reproduces the true
reduced model, and a shortened run writes complete outputs (CI-sized: 1.5 s)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from iorac_mj.robots import tawe
from iorac_mj.scenarios import tawe as tawe_scenario
from iorac_mj.sim import Measurement
from iorac_mj.studies import tawe as study
from iorac_mj.studies.base import run_study

ROOT = Path(__file__).resolve().parents[1]


def test_true_parameters_reproduce_the_true_weights_and_damping():
    """With θ* the controller model (hand mass 0, g_hand 0, damping 0, plus the uncertain
    body's tetrahedron loads and the damping compensator) has exactly the plant's
    gravity and damping: compensation(0, 0) = −h̄_true. (Its inertia is not exact: θ* misses
    the hand's cross terms about the wrist centre; tawe.exact_parameters() is exact,
    tests/test_identifiability.py.)"""
    model = tawe.load()
    data = mujoco.MjData(model)
    tawe.set_wrist_state(model, data, 0.2, -0.3, 0.8, -1.1)
    q, qd = tawe.study_state(model, data)
    ctrl = tawe.TaweIORACModel(model=model)
    ctrl.set_parameters(tawe_scenario.true_parameters())
    ctrl.observe(Measurement(0.0, q, qd))
    truth = tawe.reduced_model(model=model).update(data.qpos.copy(), data.qvel.copy())
    np.testing.assert_allclose(ctrl.compensation(np.zeros(2), np.zeros(2)), -truth.h, rtol=1e-12, atol=1e-15)
    # the uncertain body's mass and moments about the frame origin are the hand's
    theta = tawe_scenario.true_parameters()
    assert theta[0] == pytest.approx(0.656)
    assert np.all(
        np.linalg.eigvalsh(
            np.array(
                [
                    [theta[1], theta[2], theta[3]],
                    [theta[2], theta[4], theta[5]],
                    [theta[3], theta[5], theta[6]],
                ]
            )
        )
        > 0
    )


def test_short_run_writes_complete_outputs(tmp_path):
    out = tmp_path / "run"
    code = run_study(
        study.TaweStudy(), ["--duration", "1.5", "--out", str(out), "--no-progress", "--no-mcap"]
    )
    assert code == 0
    data = np.load(out / "iorac.npz")
    n = 751
    assert data["q"].shape == (n, 9) and data["qd"].shape == (n, 9) and data["u"].shape == (n, 4)
    assert data["ref"].shape == (n, 2) and data["p_hat"].shape == (n, 19)
    for key in ("t", "ref_d", "ref_dd", "p_names"):
        assert key in data
    np.testing.assert_array_equal(data["u"][:, :2], 0.0)  # no human torques in this run
    metrics = json.loads((out / "metrics.json").read_text())
    run = metrics["run"]
    assert run["closure_max"]["position"] < 1e-6 and run["closure_max"]["rotation"] < 1e-6
    assert max(run["tracking_error"]["whole_run"]["max"]) < 0.3
    assert (out / "figures" / "fig6_no_wki.png").stat().st_size > 0
    # the RUD channel of the generated reference is halved
    assert np.abs(data["ref"][:, 0]).max() < 0.6 * max(np.abs(data["ref"][:, 1]).max(), 1e-9) + 0.2


def test_bad_reference_csv_is_one_line_error(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,r_1\n0,0\n")
    out = tmp_path / "never"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "experiments.tawe_no_wki",
            "--duration",
            "1",
            "--reference",
            str(bad),
            "--out",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "missing column" in proc.stderr
    assert not out.exists()

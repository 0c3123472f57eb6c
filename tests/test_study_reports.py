"""The studies' new reports on shortened runs: the frozen-θ* baseline cases (Arm4D
disturbance, TAWE WKI), the ``identifiable`` metrics, determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest

from iorac_mj.robots import tawe
from iorac_mj.studies import arm4d as arm4d_study
from iorac_mj.studies import tawe as tawe_study
from iorac_mj.studies import tawe_wki
from iorac_mj.studies.base import run_study

QUIET = ["--no-progress", "--no-mcap"]


def _arrays(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def disturbance_runs(tmp_path_factory):
    """(frozen-baseline run, the same run again, `--no-adapt --theta0 true` iorac run)."""
    outs = []
    for name, extra in (
        ("a", ["--controllers", "pd,iorac", "--frozen-baseline"]),
        ("b", ["--controllers", "pd,iorac", "--frozen-baseline"]),
        ("c", ["--controllers", "iorac", "--no-adapt", "--theta0", "true"]),
    ):
        out = tmp_path_factory.mktemp(name) / "run"
        argv = ["--duration", "1", "--out", str(out), *QUIET, *extra]
        assert run_study(arm4d_study.Arm4DStudy("disturbance"), argv) == 0
        outs.append(out)
    return outs


def test_frozen_case_is_the_no_adapt_true_theta_run(disturbance_runs):
    """iorac_frozen equals `--controllers iorac --no-adapt --theta0 true` sample for sample,
    and its estimates never leave θ*."""
    frozen, plain = (
        _arrays(disturbance_runs[0] / "iorac_frozen.npz"),
        _arrays(disturbance_runs[2] / "iorac.npz"),
    )
    for key in ("q", "qd", "u", "u_feedback", "p_hat"):
        np.testing.assert_array_equal(frozen[key], plain[key], err_msg=key)
    np.testing.assert_array_equal(
        frozen["p_hat"], np.tile(arm4d_study.T.theta_star("link34"), (len(frozen["t"]), 1))
    )


def test_frozen_baseline_outputs_and_metrics(disturbance_runs):
    out = disturbance_runs[0]
    for name in ("pd.npz", "iorac.npz", "pd_frozen.npz", "iorac_frozen.npz", "figures/disturbance_rms.png"):
        assert (out / name).is_file(), name
    m = json.loads((out / "metrics.json").read_text())
    assert list(m["runs"]) == ["pd", "iorac", "pd_frozen", "iorac_frozen"]
    assert m["config"]["controllers"] == ["pd", "iorac", "pd_frozen", "iorac_frozen"]
    for name in ("pd", "iorac"):
        ratio = m["frozen_baseline"][name]["rms_last_10_percent_ratio"]
        a = m["runs"][name]["tracking_error"]["last_10_percent"]["rms"]
        f = m["runs"][name + "_frozen"]["tracking_error"]["last_10_percent"]["rms"]
        np.testing.assert_allclose(ratio, np.array(a) / np.array(f), rtol=1e-15)
    # the feedback gains c1 (J_wᵀJ_w + K2) and 4 c1 K2 (docs/arm4d.md A6): 3.38/0.82 and 2
    np.testing.assert_allclose(
        m["runs"]["iorac"]["feedback_gain_diagonal"], [3.38, 0.82, 3.38, 0.82], rtol=1e-12
    )
    np.testing.assert_allclose(m["runs"]["pd"]["feedback_gain_diagonal"], [2.0] * 4, rtol=1e-12)
    ident = m["runs"]["iorac_frozen"]["identifiable"]
    assert len(ident["quantities"]) == 12
    assert all(abs(v["error"]) < 1e-12 for v in ident["quantities"].values())
    assert set(ident["null_directions"]) == {"inertia_split", "first_moment_x_split"}
    # frozen at θ*: the predicted offsets are 0
    assert all(abs(v["predicted_offset"]) < 1e-15 for v in ident["null_directions"].values())


def test_frozen_baseline_is_deterministic(disturbance_runs):
    a, b = disturbance_runs[:2]
    for name in ("iorac.npz", "iorac_frozen.npz", "pd_frozen.npz"):
        xa, xb = _arrays(a / name), _arrays(b / name)
        for key in xa:
            np.testing.assert_array_equal(xa[key], xb[key], err_msg=f"{name}:{key}")
    ma = json.loads((a / "metrics.json").read_text())
    mb = json.loads((b / "metrics.json").read_text())
    for r in ma["runs"]:
        ma["runs"][r].pop("wall_time_s"), mb["runs"][r].pop("wall_time_s")
    assert ma["runs"] == mb["runs"] and ma["frozen_baseline"] == mb["frozen_baseline"]


def test_unknown_frozen_name_is_rejected():
    from iorac_mj.errors import ConfigError

    with pytest.raises(ConfigError, match="lqr_frozen"):
        arm4d_study.Arm4DConfig(scenario="disturbance", controllers=("lqr_frozen",))


def test_link_runs_report_identifiable_quantities(tmp_path):
    out = tmp_path / "run"
    assert run_study(arm4d_study.Arm4DStudy("link4"), ["--duration", "1", "--out", str(out), *QUIET]) == 0
    m = json.loads((out / "metrics.json").read_text())["runs"]["iorac"]
    q = m["identifiable"]["quantities"]
    assert list(q) == ["m4", "I4xx", "I4yy", "I4zz", "h4_x", "h4_y", "h4_z"]
    assert m["identifiable"]["null_directions"] == {}
    # the mass entry is the parameter itself
    assert q["m4"]["estimate"] == m["parameters"]["m4"]["estimate"]


def test_tawe_no_wki_reports_identifiable_quantities(tmp_path):
    """`--no-adapt --theta0 exact`: the reported I_O, h_O and M̄ errors are 0, and the
    study's reference would have had a ~27 % M̄ error."""
    out = tmp_path / "run"
    argv = ["--duration", "0.5", "--no-adapt", "--theta0", "exact", "--out", str(out), *QUIET]
    assert run_study(tawe_study.TaweStudy(), argv) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["config"]["theta0"] == "exact"
    hand = m["run"]["identifiable"]["hand"]
    assert hand["inertia_about_wrist_centre"]["relative_error_max"] < 1e-12
    assert hand["first_moment_about_wrist_centre"]["relative_error"] < 1e-12
    assert hand["reduced_inertia_error"] < 1e-12
    assert 0.2 < hand["study_reference_reduced_inertia_error"] < 0.35
    damping = m["run"]["identifiable"]["damping"]
    assert len(damping["gram_eigenvalues"]) == 9 and damping["gram_eigenvalues_relative"][0] == 1.0
    np.testing.assert_allclose(damping["estimate_along"], damping["true_along"], atol=1e-14)
    p_hat = np.load(out / "iorac.npz")["p_hat"]
    np.testing.assert_array_equal(p_hat[-1], tawe.exact_parameters())


@pytest.fixture(scope="module")
def wki_frozen_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("wki") / "run"
    argv = ["--duration", "0.5", "--identification", "0.3", "--out", str(out), *QUIET]
    argv += ["--cases", "tremor_passive,tremor_active", "--frozen-baseline"]
    assert run_study(tawe_wki.TaweWkiStudy(), argv) == 0
    return out


def test_wki_frozen_cases(wki_frozen_run):
    """The frozen cases adapt nothing but the BMFLC; with the study's Γ3 = 10 and the exact
    hand parameters the active case diverges within 0.5 s (the default is stable only with
    the adaptive estimates), which the metrics report instead of failing the experiment."""
    out = wki_frozen_run
    m = json.loads((out / "metrics.json").read_text())
    assert list(m["runs"]) == [
        "tremor_passive",
        "tremor_active",
        "tremor_passive_frozen",
        "tremor_active_frozen",
    ]
    passive = _arrays(out / "tremor_passive_frozen.npz")
    active = _arrays(out / "tremor_active_frozen.npz")
    assert passive["p_hat"].shape[1] == 0 and active["p_hat"].shape[1] == 64
    assert all(str(n).startswith("bmflc_") for n in active["p_names"])
    assert np.all(np.isfinite(m["runs"]["tremor_passive_frozen"]["rms_error"]))
    bad = m["runs"]["tremor_active_frozen"]
    assert 0.1 < bad["diverged_at_s"] < 0.5 and bad["rms_error"] == [None, None]
    # its interaction statistics measure the blow-up: null, the strap's description kept
    assert bad["interaction"]["force_rms"] is None and bad["interaction"]["moment_axes_rms"] == [None] * 3
    assert bad["interaction"]["strap"] == "rigid"
    good = m["runs"]["tremor_active"]["interaction"]
    assert np.isfinite(good["force_rms"])
    # every measured entry (a number or a list of numbers in the stable case) is nulled
    measured = [
        k for k, v in good.items() if isinstance(v, float) or (isinstance(v, list) and k.endswith("_rms"))
    ]
    assert len(measured) >= 13 and all(
        bad["interaction"][k] is None or bad["interaction"][k] == [None] * len(good[k]) for k in measured
    )
    assert "runs.tremor_active_frozen.rms_error[0]" in m["undefined"]
    assert m["tremor_band_power_reduction_frozen"] == [None, None]
    assert len(m["tremor_band_power_reduction"]) == 2 and all(v > 0 for v in m["tremor_band_power_reduction"])


def test_wki_frozen_active_with_a_smaller_gain_is_stable(tmp_path):
    out = tmp_path / "run"
    argv = ["--duration", "0.5", "--identification", "0.3", "--out", str(out), *QUIET]
    argv += ["--cases", "tremor_active_frozen", "--gamma3", "2"]
    assert run_study(tawe_wki.TaweWkiStudy(), argv) == 0
    m = json.loads((out / "metrics.json").read_text())["runs"]["tremor_active_frozen"]
    assert "diverged_at_s" not in m and np.all(np.isfinite(m["rms_error"]))

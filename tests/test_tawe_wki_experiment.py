"""experiments/tawe_wki on shortened runs: outputs, determinism, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from iorac_mj.studies import tawe_wki
from iorac_mj.studies.base import run_study, study_main

SHORT = ["--duration", "0.3", "--identification", "0.3", "--no-progress", "--no-mcap"]


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    outs = []
    for name in ("a", "b"):
        out = tmp_path_factory.mktemp(name) / "run"
        argv = SHORT + ["--cases", "tremor_passive,tremor_active", "--out", str(out)]
        assert run_study(tawe_wki.TaweWkiStudy(), argv) == 0
        outs.append(out)
    return outs


def test_outputs_and_metrics(two_runs):
    out = two_runs[0]
    for name in (
        "identification.npz",
        "tremor_passive.npz",
        "tremor_active.npz",
        "metrics.json",
        "figures/fig6_errors.png",
        "figures/wki_estimates.png",
        "figures/tremor_spectrum.png",
    ):
        assert (out / name).is_file(), name
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["config"]["bmflc"] == "study" and metrics["config"]["noise_model"] == "advancing"
    for case in ("tremor_passive", "tremor_active"):
        m = metrics["runs"][case]
        assert len(m["rms_error"]) == 2 and len(m["tremor_band_power"]) == 2
        assert all(np.isfinite(m["rms_error"]))
    assert len(metrics["tremor_band_power_reduction"]) == 2
    active = np.load(out / "tremor_active.npz")
    passive = np.load(out / "tremor_passive.npz")
    assert active["p_hat"].shape[1] == 19 + 64 and passive["p_hat"].shape[1] == 19
    for key in ("wki_q", "wki_l11", "wki_base_ypr", "true_l11", "true_base_ypr", "q", "ref", "disturbance"):
        assert key in active.files, key
    # tremor on the human inputs, TAWE disturbance on the motors; the controller drives only the motors
    assert np.abs(active["disturbance"][:, :2]).max() > 0.05
    assert np.abs(active["u"][:, :2]).max() == 0.0
    np.testing.assert_allclose(active["true_l11"][-1], [-0.00628, 0.070, -0.041])


def test_runs_are_deterministic(two_runs):
    a, b = two_runs
    for name in ("identification.npz", "tremor_active.npz"):
        xa, xb = np.load(a / name), np.load(b / name)
        assert xa.files == xb.files
        for key in xa.files:
            np.testing.assert_array_equal(xa[key], xb[key], err_msg=f"{name}:{key}")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--cases", "tremor"], "--cases"),
        (["--gamma3", "-1"], "--gamma3"),
        (["--bmflc", "timeless"], "--bmflc"),
        (["--bmflc-frequencies", "1"], "--bmflc-frequencies"),
        (["--bmflc-frequencies", "10000000"], "--bmflc-frequencies: at most 1001"),
        (["--reference", "does_not_exist.csv"], "reference CSV not found"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "never"
    try:
        code = study_main(tawe_wki.TaweWkiStudy())(SHORT + args + ["--out", str(out)])
    except SystemExit as exc:  # argparse errors exit from the parser
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_no_projection_reaches_the_robust_update_and_only_it():
    """``--no-projection`` (the robust update's ablation, as tawe_no_wki has it): the robust
    law of every case is built without a projection, the record says so, the default run's
    config keeps the projection; with the study's law it is one clear error."""
    from iorac_mj.errors import ConfigError
    from iorac_mj.scenarios import tawe_wki as scenario
    from iorac_mj.studies.base import study_parser

    study = tawe_wki.TaweWkiStudy()
    parse = study_parser(study).parse_args
    config = study.configure(parse(["--adaptation", "robust", "--no-projection", "--cases", "disturbance"]))
    assert config.projection is False
    assert scenario.robust_design_record(config)["robust_adaptation"]["projection"] == {
        "set": "none (--no-projection)"
    }
    projected = study.configure(parse(["--adaptation", "robust", "--cases", "disturbance"]))
    assert (
        projected.projection is True
        and "set" not in scenario.robust_design_record(projected)["robust_adaptation"]["projection"]
    )
    assert "projection" not in scenario.log_options(projected)  # default: the logs' bytes unchanged
    with pytest.raises(ConfigError, match="robust update only"):
        study.configure(parse(["--no-projection"]))

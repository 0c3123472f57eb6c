"""Short runs of each study's first case through the pipeline's own pieces (the case's
recorders as ``run_study`` makes them, ``Study.run_case``; no figures), for the tests of
the logs, their layouts and replay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from iorac_mj import runtime
from iorac_mj.studies.base import case_recorders, study_parser

#: name -> (study factory, options, case)
RUNS = {
    "arm4d_link34": ("arm4d", ["--duration", "0.6"], "iorac"),
    "tawe_no_wki": ("tawe", ["--duration", "0.3"], "iorac"),
    "tawe_wki": (
        "tawe_wki",
        ["--duration", "0.3", "--identification", "0.3", "--cases", "tremor_active"],
        None,
    ),
    "wam": ("wam", ["--duration", "1", "--controllers", "computed_torque", "--settings", "noisy"], None),
}


def _study(kind: str):
    if kind == "arm4d":
        from iorac_mj.studies.arm4d import Arm4DStudy

        return Arm4DStudy("link34")
    if kind == "tawe":
        from iorac_mj.studies.tawe import TaweStudy

        return TaweStudy()
    if kind == "tawe_wki":
        from iorac_mj.studies.tawe_wki import TaweWkiStudy

        return TaweWkiStudy()
    from iorac_mj.studies.wam import WamStudy

    return WamStudy()


def run_logged_case(
    kind: str, options: list[str], case: str | None, folder: Path, *, tf_rate: float | None = None
) -> tuple[Path, object, object]:
    """Run one case of study ``kind`` (its first when ``case`` is None) with ``options``
    through the pipeline's own pieces; ``tf_rate`` [Hz] replaces the log's ``/tf`` rate.
    Returns the log, the case's result and its MCAP recorder."""
    study = _study(kind)
    out = runtime.OutputDir(folder)
    config = study.configure(
        study_parser(study).parse_args([*options, "--out", str(folder), "--no-progress"])
    )
    prepared = study.prepare(config, out, False)
    case = case or list(study.cases(config))[0]
    recorders = case_recorders(study, config, prepared, case, out, mcap=True, video=False)
    if tf_rate is not None:
        recorders[0].tf_rate = tf_rate
    result = study.run_case(config, prepared, case, recorders, False)
    return recorders[0].path, result, recorders[0]


def run_case_log(name: str, folder: Path) -> tuple[Path, dict[str, np.ndarray], object]:
    """Run one case of :data:`RUNS`; returns its log, its arrays and its MCAP recorder."""
    path, result, recorder = run_logged_case(*RUNS[name], folder)
    return path, result.arrays, recorder


@pytest.fixture(scope="session")
def study_logs(tmp_path_factory) -> dict[str, tuple[Path, dict[str, np.ndarray], object]]:
    return {name: run_case_log(name, tmp_path_factory.mktemp(name)) for name in RUNS}

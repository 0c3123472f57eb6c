"""The study pipeline (iorac_mj.studies.base.run_study) on a toy study: a two-link arm
with two PD cases, a preparation step writing a file, MCAP logs, a summary.

Expected files, names and printed lines are written down here from the pipeline's
contract (module docstring of iorac_mj.studies.base), the arrays compared with what the
toy's cases returned and with a run of the runner made here.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import signal
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _twolink import AdaptivePD, TwoLinkPlant, sine_reference, write_model
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from iorac_mj import runtime
from iorac_mj.errors import ConfigError, SimulationError
from iorac_mj.logs import ReferencePointMarker, SiteMarkers
from iorac_mj.sim import ArrayRecorder, Recorder, Reference, simulate
from iorac_mj.studies.base import (
    NOT_RECORDED,
    CaseResult,
    LogSetup,
    Study,
    Summary,
    recorded_fields,
    run_study,
    study_main,
)

GAINS = {"pd/soft": (30.0, 15.0), "pd/stiff": (60.0, 30.0)}


class SelfTerminating(AdaptivePD):
    """AdaptivePD that sends SIGTERM to its own process once, at ``at`` [s] (what
    ``timeout`` or ``docker stop`` would do)."""

    def __init__(self, at: float, **kwargs):
        super().__init__(**kwargs)
        self.at, self.sent = at, False

    def compute(self, m, ref):
        if m.t >= self.at and not self.sent:
            self.sent = True
            os.kill(os.getpid(), signal.SIGTERM)
        return super().compute(m, ref)


@dataclass
class ToyConfig:
    duration: float
    scale: float
    blow_up: bool = field(default=False, metadata=NOT_RECORDED)
    terminate_at: float | None = field(default=None, metadata=NOT_RECORDED)


class ToyStudy(Study[ToyConfig, Reference]):
    name = "toy"
    description = "A toy study of the pipeline."
    default_duration = 0.2
    default_seed = 0

    def __init__(self, model_path: Path):
        self.model_path = model_path
        self.returned: dict[str, CaseResult] = {}
        self.metrics_doc: dict[str, Any] = {}

    def add_options(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--scale", type=float, default=1.0, help="gain scale")
        parser.add_argument("--blow-up", action="store_true", help="make the first case diverge")
        parser.add_argument(
            "--terminate-at", type=float, default=None, help="send SIGTERM to itself at t [s]"
        )

    def configure(self, args: argparse.Namespace) -> ToyConfig:
        if not args.scale > 0:
            raise ConfigError(f"--scale must be positive, got {args.scale:g}")
        return ToyConfig(args.duration, args.scale, args.blow_up, args.terminate_at)

    def prepare(self, config: ToyConfig, out: runtime.OutputDir, progress: bool) -> Reference:
        ref = sine_reference(config.duration)
        path = out.file("prepared.txt")
        path.write_text(f"{ref.n_samples}\n")
        out.add(path)
        return ref

    def cases(self, config: ToyConfig) -> Sequence[str]:
        return list(GAINS)

    def log_setup(self, config: ToyConfig, prepared: Reference, case: str) -> LogSetup:
        return LogSetup(
            markers=[SiteMarkers(["v1", "v2", "v3"], connect=True), ReferencePointMarker("end")],
            model_path=self.model_path,
            log_lines=[f"toy case {case}"],
            camera="side",
        )

    def run_case(
        self, config: ToyConfig, prepared: Reference, case: str, recorders: Sequence[Recorder], progress: bool
    ) -> CaseResult:
        kp = np.array(GAINS[case]) * config.scale
        ctrl = AdaptivePD(kp=kp, blow_up_at=0.05 if config.blow_up else None)
        if config.terminate_at is not None:
            ctrl = SelfTerminating(config.terminate_at, kp=kp)
        rec = ArrayRecorder(extras=("lyapunov",))
        simulate(
            TwoLinkPlant(self.model_path),
            ctrl,
            prepared,
            recorders=[rec, *recorders],
            name=case,
            options=recorded_fields(config),
            progress=progress,
        )
        arrays = rec.result()
        err = arrays["q"] - arrays["ref"]
        res = CaseResult(
            case, {"t": arrays["t"], "q": arrays["q"], "err": err}, {"rms": np.sqrt(np.mean(err**2))}
        )
        self.returned[case] = res
        return res

    def metrics(
        self, config: ToyConfig, prepared: Reference, results: Sequence[CaseResult]
    ) -> dict[str, Any]:
        self.metrics_doc = {
            "experiment": self.name,
            "config": recorded_fields(config),
            "runs": {r.name: r.metrics for r in results},
        }
        return self.metrics_doc

    def figures(
        self, config: ToyConfig, prepared: Reference, results: Sequence[CaseResult], out: runtime.OutputDir
    ) -> None:
        path = out.file("figures/toy.txt")
        path.write_text("a figure\n")
        out.add(path)

    def summary(self, config: ToyConfig, prepared: Reference, results: Sequence[CaseResult]) -> Summary:
        rows = [{"case": r.name, "rms": r.metrics["rms"]} for r in results]
        return Summary(tables=[("toy: tracking", rows)], notes=["a note"], closing=["the end"])


@pytest.fixture()
def model_path(tmp_path) -> Path:
    return write_model(tmp_path)


def test_recorded_fields_leave_out_the_marked_ones():
    assert recorded_fields(ToyConfig(1.0, 2.0, True)) == {"duration": 1.0, "scale": 2.0}
    assert dataclasses.asdict(ToyConfig(1.0, 2.0, True))["blow_up"] is True


def test_a_study_run_writes_every_file_and_lists_it(tmp_path, model_path, capsys):
    study = ToyStudy(model_path)
    out = tmp_path / "out"
    assert run_study(study, ["--duration", "0.2", "--scale", "2", "--out", str(out), "--no-progress"]) == 0
    expected = [
        "prepared.txt",
        "pd_soft.npz",
        "pd_soft.mcap",
        "pd_soft.layout.json",
        "pd_stiff.npz",
        "pd_stiff.mcap",
        "pd_stiff.layout.json",
        "metrics.json",
        "figures/toy.txt",
    ]
    found = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert found == sorted([*expected, runtime.MANIFEST_NAME])
    # the manifest lists exactly the files written, each with its size and SHA-256
    manifest = runtime.read_manifest(out)
    assert manifest["kind"] == "run" and manifest["program"] == "toy" and manifest["complete"] is True
    assert sorted(manifest["files"]) == sorted(expected)
    for name, record in manifest["files"].items():
        data = (out / name).read_bytes()
        assert record == {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    # each npz: the case's arrays, same keys in the same order, same values
    ref = sine_reference(0.2)
    for case, stem in (("pd/soft", "pd_soft"), ("pd/stiff", "pd_stiff")):
        data = np.load(out / f"{stem}.npz")
        returned = study.returned[case].arrays
        assert data.files == list(returned)
        for key in returned:
            np.testing.assert_array_equal(data[key], returned[key])
        # and what the runner gives for that case, run here
        rec = ArrayRecorder()
        simulate(
            TwoLinkPlant(model_path),
            AdaptivePD(kp=2 * np.array(GAINS[case])),
            ref,
            recorders=[rec],
            progress=False,
        )
        np.testing.assert_array_equal(data["q"], rec.result()["q"])
        np.testing.assert_array_equal(data["err"], rec.result()["q"] - ref.r)
    assert json.loads((out / "metrics.json").read_text()) == json.loads(json.dumps(study.metrics_doc))
    assert json.loads((out / "metrics.json").read_text())["config"] == {"duration": 0.2, "scale": 2.0}
    # MCAP: the model file named for replay, the study's log line, the run's name
    with open(out / "pd_stiff.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert Path(meta["iorac_mj.run"]["model_path"]) == model_path.resolve()
    assert meta["iorac_mj.run"]["run_name"] == "pd/stiff"
    with open(out / "pd_stiff.mcap", "rb") as f:
        logs = [
            msg.message
            for _, c, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
            if c.topic == "/log"
        ]
    assert "toy case pd/stiff" in logs
    # printed: the table after a blank line, the notes, the listing in writing order, the closing line
    lines = capsys.readouterr().out.splitlines()
    i = lines.index("toy: tracking")
    assert lines[i - 1] == "" and lines[i + 1].split() == ["case", "rms"]
    rows = {ln.split()[0]: float(ln.split()[1]) for ln in lines[i + 3 : i + 5]}
    assert rows == pytest.approx({c: study.returned[c].metrics["rms"] for c in GAINS}, rel=1e-3)
    assert lines[i + 5] == "a note"
    assert lines[i + 6] == "" and lines[i + 7] == f"outputs in {out.resolve()}"
    assert [ln.strip() for ln in lines[i + 8 : i + 8 + len(expected)]] == expected
    assert lines[i + 8 + len(expected) :] == ["the end"]


def test_no_mcap_writes_no_log(tmp_path, model_path, capsys):
    out = tmp_path / "out"
    assert run_study(ToyStudy(model_path), ["--out", str(out), "--no-progress", "--no-mcap"]) == 0
    assert not list(out.glob("*.mcap")) and (out / "pd_soft.npz").is_file()


def test_bad_option_is_one_line_exit_2_and_writes_nothing(tmp_path, model_path, capsys):
    out = tmp_path / "never"
    main = study_main(ToyStudy(model_path))
    assert main(["--scale", "-1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == "toy: error: --scale must be positive, got -1\n"
    assert not out.exists()
    with pytest.raises(SystemExit) as info:  # malformed options: argparse, one line too
        main(["--duration", "-1", "--out", str(out)])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--duration" in err and "must be a positive number" in err
    assert not out.exists()


def test_a_failing_case_leaves_only_complete_files(tmp_path, model_path, capsys):
    out = tmp_path / "out"
    with pytest.raises(SimulationError):
        run_study(ToyStudy(model_path), ["--blow-up", "--out", str(out), "--no-progress"])
    # the preparation's file and the failed case's log (complete, saying why) with its
    # layout; no npz, no temporary files, nothing of the second case
    assert sorted(p.name for p in out.rglob("*")) == [
        runtime.MANIFEST_NAME,
        "pd_soft.layout.json",
        "pd_soft.mcap",
        "prepared.txt",
    ]
    with open(out / "pd_soft.mcap", "rb") as f:
        logs = [
            msg.message
            for _, c, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
            if c.topic == "/log"
        ]
    assert logs[-1].startswith("run failed: simulation stopped at t = ")
    # a diverged run: exit code 3 (not 2, bad input's)
    assert study_main(ToyStudy(model_path))(["--blow-up", "--out", str(tmp_path / "b"), "--no-progress"]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("toy: error: simulation stopped at t = ")


def test_sigterm_finishes_the_log_and_releases_the_folder(tmp_path, model_path, capsys):
    out = tmp_path / "out"
    before = signal.getsignal(signal.SIGTERM)
    code = study_main(ToyStudy(model_path))(["--terminate-at", "0.05", "--out", str(out), "--no-progress"])
    assert code == 128 + signal.SIGTERM
    assert capsys.readouterr().err == "toy: stopped by SIGTERM\n"
    # the preparation's file and the stopped case's complete log with its layout; no lock,
    # no temporary file
    assert sorted(p.name for p in out.rglob("*")) == [
        runtime.MANIFEST_NAME,
        "pd_soft.layout.json",
        "pd_soft.mcap",
        "prepared.txt",
    ]
    with open(out / "pd_soft.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None
        logs = [m.message for _, c, _, m in reader.iter_decoded_messages() if c.topic == "/log"]
    assert logs[-1].startswith("run failed: stopped by SIGTERM at t = 0.05")
    assert signal.getsignal(signal.SIGTERM) == before  # the handler is gone again


def test_metrics_json_is_strict_and_the_folder_holds_no_lock(tmp_path, model_path):
    out = tmp_path / "out"
    assert run_study(ToyStudy(model_path), ["--out", str(out), "--no-progress", "--no-mcap"]) == 0
    assert not (out / runtime.LOCK_NAME).exists()

    def refuse(constant):
        raise ValueError(constant)

    doc = json.loads((out / "metrics.json").read_text(), parse_constant=refuse)
    assert "undefined" not in doc and set(doc["runs"]) == set(GAINS)

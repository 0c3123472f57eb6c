"""The command line under hostile input and interruptions: every bad input is one
line on stderr with exit code 2 and leaves nothing in ``--out``; SIGTERM and SIGHUP stop a
run like Ctrl-C (a valid MCAP log ending with an error record, exit 128 + signal); a folder
in use or holding another run's outputs is refused (``--overwrite`` replaces them);
metrics.json is strict JSON; MuJoCo's log lands in the run's folder; progress bars only
on a terminal.

The subprocess cases run concurrently (a few at a time) in module fixtures; each test then
checks one outcome, so a failure names its case.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import mujoco
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from iorac_mj import runtime
from iorac_mj.errors import Interrupted, UserError
from iorac_mj.paths import STL_DIR
from iorac_mj.robots.tawe.model import CAD_MESHES
from iorac_mj.scenarios import metrics as M
from iorac_mj.studies.arm4d import Arm4DStudy
from iorac_mj.studies.base import CaseResult, Study, Summary, check_run_length, run_study, study_main
from iorac_mj.trajectories import (
    harmonic_reference,
    random_harmonic,
    read_reference_csv,
    sample_times,
    write_reference_csv,
)

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = (
    "arm4d_link4",
    "arm4d_link34",
    "arm4d_disturbance",
    "tawe_no_wki",
    "tawe_wki",
    "wam_joint_control",
)
H = 0.002  # Arm4D and TAWE plant step [s]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("MUJOCO_GL", "egl")
    env.pop("IORAC_MJ_CAD_MESHES", None)
    return env


def _default_signals() -> None:
    # the child starts with default dispositions even when this test runs under nohup or as
    # a background job (where SIGINT/SIGHUP are inherited as ignored)
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


def _popen(experiment: str, args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", f"experiments.{experiment}", *args],
        cwd=cwd,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_signals,
    )


def _run(experiment: str, args: list[str], cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    proc = _popen(experiment, args, cwd)
    out, err = proc.communicate(timeout=timeout)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _log_messages(path: Path) -> list[tuple[int, str]]:
    """(level, text) of every /log message, read with mcap's seeking reader (needs the
    summary and the footer)."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None, f"{path}: no summary"
        return [(m.level, m.message) for _, _, _, m in reader.iter_decoded_messages(topics=["/log"])]


# ---------------------------------------------------------------------------------------
# Bad input: one line, exit 2, nothing left
# ---------------------------------------------------------------------------------------
def _write_csvs(folder: Path) -> dict[str, Path]:
    n = sample_count_for(0.2) + 5
    ref4 = harmonic_reference(
        random_harmonic(np.random.default_rng(1), 4, 0.4, [0.2, 0.3]), sample_times(n, H)
    )
    files = {"ref4": write_reference_csv(folder / "ref4.csv", ref4)}
    lines = files["ref4"].read_text().splitlines()

    def variant(name: str, row: int, col: int, value: str, header: str | None = None) -> None:
        edited = list(lines)
        cells = edited[row].split(",")
        cells[col] = value
        edited[row] = ",".join(cells)
        if header is not None:
            edited[0] = header
        path = folder / f"{name}.csv"
        path.write_text("\n".join(edited) + "\n")
        files[name] = path

    variant("huge_value", 5, 2, "1e300")
    variant("long_field", 5, 2, "1" * (200 * 1024))
    variant("nul", 5, 2, "0\0")
    variant("duplicate_column", 1, 1, lines[1].split(",")[1], header=lines[0].replace("rd_1", "r_1"))
    variant("unknown_column", 1, 1, lines[1].split(",")[1], header=lines[0] + ",speed")
    return files


def sample_count_for(duration: float) -> int:
    return int(round(duration / H)) + 1


def _corrupt_cad(folder: Path) -> Path:
    """The authors' TAWE CAD folder layout, generated meshes under the CAD names, one file
    corrupt."""
    folder.mkdir()
    for mesh, (cad_file, _) in CAD_MESHES.items():
        if cad_file is not None:
            shutil.copy(STL_DIR / f"{mesh}.stl", folder / cad_file)
    (folder / "taweExoPan.STL").write_bytes(b"not an STL file at all" * 4)
    return folder


BAD_INPUT = {
    # name: (experiment, args, fragment of the message); {ref4} etc. name fixture files
    **{f"seed_negative_{e}": (e, ["--seed", "-1"], "--seed") for e in EXPERIMENTS},
    "seed_not_a_number": ("arm4d_link34", ["--seed", "1.5"], "--seed"),
    "duration_1e8_arm4d": ("arm4d_link34", ["--duration", "1e8"], "of memory"),
    "duration_1e8_tawe": ("tawe_no_wki", ["--duration", "1e8"], "of memory"),
    "duration_1e8_tawe_wki": ("tawe_wki", ["--duration", "1e8"], "of memory"),
    "identification_1e8": ("tawe_wki", ["--identification", "1e8"], "of memory"),
    "duration_1e8_wam": ("wam_joint_control", ["--duration", "1e8"], "of memory"),
    "duration_1e308": ("arm4d_link34", ["--duration", "1e308"], "far too long"),
    "bmflc_frequencies_1e8": (
        "tawe_wki",
        ["--bmflc-frequencies", "100000000"],
        "--bmflc-frequencies: at most 1001",
    ),
    "arm4d_controller_twice": ("arm4d_disturbance", ["--controllers", "pd,pd"], "at most once"),
    "csv_not_a_regular_file": ("arm4d_link34", ["--reference", "/dev/null"], "not a regular file"),
    "csv_header_only": ("arm4d_link34", ["--reference", "{header_only}"], "has 0 data rows"),
    "cad_empty_stl_relative_folder": ("tawe_no_wki", ["--cad-meshes", "{cad_empty_rel}"], "is empty"),
    "out_name_too_long": ("arm4d_link34", ["--out", "{long_name}"], "File name too long"),
    "duration_below_control_period_arm4d": ("arm4d_link34", ["--duration", "0.003"], "control period"),
    "duration_below_control_period_tawe": ("tawe_no_wki", ["--duration", "0.001"], "control period"),
    "duration_below_control_period_wam": ("wam_joint_control", ["--duration", "0.002"], "control period"),
    "identification_below_control_period": ("tawe_wki", ["--identification", "0.001"], "control period"),
    "csv_field_over_128k": ("arm4d_link34", ["--reference", "{long_field}"], "128 KiB"),
    "csv_nul_byte": ("arm4d_link34", ["--reference", "{nul}"], "column 'r_2': not a number ('0\\x00')"),
    "csv_value_1e300": ("arm4d_link34", ["--reference", "{huge_value}"], "not a physical value"),
    "csv_duplicate_column": ("arm4d_link34", ["--reference", "{duplicate_column}"], "appears twice"),
    "csv_unknown_column": ("arm4d_link34", ["--reference", "{unknown_column}"], "unknown column 'speed'"),
    "csv_is_a_folder": ("arm4d_link34", ["--reference", "{folder}"], "is a folder"),
    "csv_4_joints_to_tawe": ("tawe_no_wki", ["--reference", "{ref4}"], "column 'r_3'"),
    "cad_corrupt_stl": ("tawe_no_wki", ["--cad-meshes", "{cad}"], "taweExoPan.STL"),
    "wam_no_controllers": ("wam_joint_control", ["--controllers", ""], "--controllers"),
    "wam_no_settings": ("wam_joint_control", ["--settings", " , "], "--settings"),
    "wam_controller_twice": (
        "wam_joint_control",
        ["--controllers", "feedforward,feedforward"],
        "at most once",
    ),
    "tawe_wki_case_twice": ("tawe_wki", ["--cases", "disturbance,disturbance"], "at most once"),
    "out_empty": ("arm4d_link34", ["--out", ""], "--out"),
    "out_under_a_file": ("arm4d_link34", ["--out", "{file}/sub"], "not a folder"),
}


@pytest.fixture(scope="module")
def input_files(tmp_path_factory) -> dict[str, Path]:
    """The files BAD_INPUT's arguments name ({ref4}, {cad}, ...)."""
    shared = tmp_path_factory.mktemp("inputs")
    names = {**_write_csvs(shared), "cad": _corrupt_cad(shared / "cad"), "folder": shared}
    (shared / "a_file").write_text("x")
    names["file"] = shared / "a_file"
    names["header_only"] = shared / "header_only.csv"
    names["header_only"].write_text(names["ref4"].read_text().splitlines()[0] + "\n")
    empty = shared / "cad_empty"
    shutil.copytree(names["cad"], empty)
    (empty / "taweExoPan.STL").write_bytes(b"")
    names["cad_empty"] = empty
    names["long_name"] = shared / ("x" * 300)
    return names


def _bad_argv(name: str, files: dict[str, Path], out: Path) -> list[str]:
    cwd = out.parent.parent
    # a folder named relative to the working folder (the model must not resolve it elsewhere)
    files = {**files, "cad_empty_rel": Path(os.path.relpath(files["cad_empty"], cwd))}
    argv = [a.format(**files) for a in BAD_INPUT[name][1]]
    if "--out" not in argv:
        argv += ["--out", str(out)]
    return ["--duration", "0.2", *argv]


def _check_bad_input(name: str, code: int, stderr: str, cwd: Path, out: Path) -> None:
    experiment, _, fragment = BAD_INPUT[name]
    assert code == 2, (code, stderr[-2000:])
    assert "Traceback" not in stderr
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr[-2000:]
    assert lines[0].startswith(f"{experiment}: error: ") and fragment in lines[0], lines[0]
    # nothing left: neither --out nor the folder above it, nor anything in the working folder
    assert not out.exists() and not out.parent.exists()
    assert sorted(p.name for p in cwd.iterdir()) == []


@pytest.mark.parametrize("name", list(BAD_INPUT))
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(input_files, tmp_path, monkeypatch, capsys, name):
    """In-process, through the experiment's own ``main`` (what ``python -m`` runs)."""
    main = importlib.import_module(f"experiments.{BAD_INPUT[name][0]}").main
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    out = cwd / "new" / "out"
    try:
        code = main(_bad_argv(name, input_files, out))
    except SystemExit as exc:  # argparse
        code = exc.code
    _check_bad_input(name, code, capsys.readouterr().err, cwd, out)


END_TO_END = ("seed_negative_tawe_wki", "duration_1e8_wam", "csv_field_over_128k", "cad_corrupt_stl")


def test_bad_input_end_to_end(input_files, tmp_path):
    """A few of the cases as processes (concurrently): the process's exit code and stderr."""

    def one(name: str):
        cwd = tmp_path / name
        cwd.mkdir()
        out = cwd / "new" / "out"
        return name, _run(BAD_INPUT[name][0], _bad_argv(name, input_files, out), cwd), cwd, out

    with ThreadPoolExecutor(max_workers=len(END_TO_END)) as pool:
        for name, res, cwd, out in pool.map(one, END_TO_END):
            _check_bad_input(name, res.returncode, res.stderr, cwd, out)


def test_bad_input_into_an_existing_empty_folder_leaves_it_empty(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    res = _run(
        "arm4d_link34", ["--duration", "0.2", "--reference", "missing.csv", "--out", str(out)], tmp_path
    )
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "reference CSV not found" in res.stderr
    assert out.is_dir() and list(out.iterdir()) == []


def test_a_leading_byte_order_mark_is_no_header_text(input_files, tmp_path):
    plain = input_files["ref4"]
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    a, b = (read_reference_csv(p, dim=4, timestep=H, n_samples=50) for p in (plain, bom))
    for key in ("t", "r", "rd", "rdd"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))


def test_run_length_check_says_how_much_memory():
    with pytest.raises(UserError, match=r"about 8 GB of memory \(1e\+09 samples x 8 B\), more than the 1 GB"):
        check_run_length(2e6, timestep=0.002, control_period=0.004, bytes_per_sample=8, memory=10**9)
    # below 80 % of the memory: the sample count
    assert (
        check_run_length(1.0, timestep=0.002, control_period=0.004, bytes_per_sample=8, memory=10**9) == 501
    )
    with pytest.raises(UserError, match="shorter than one control period"):
        check_run_length(0.003, timestep=0.002, control_period=0.004, bytes_per_sample=8, memory=10**9)


# ---------------------------------------------------------------------------------------
# Signals
# ---------------------------------------------------------------------------------------
STOPS = {
    signal.SIGTERM: "stopped by SIGTERM",
    signal.SIGHUP: "stopped by SIGHUP",
    signal.SIGINT: "interrupted by the user",
}


@pytest.fixture(scope="module")
def stopped_runs(tmp_path_factory) -> dict[int, tuple[subprocess.CompletedProcess, Path]]:
    """A 60-s Arm4D run per signal (concurrently), sent the signal once its MCAP log is
    being written: signal -> (result, --out)."""
    procs = {}
    for sig in STOPS:
        cwd = tmp_path_factory.mktemp(signal.Signals(sig).name)
        out = cwd / "out"
        procs[sig] = (_popen("arm4d_link34", ["--duration", "60", "--out", str(out)], cwd), out)
    deadline = time.monotonic() + 60
    pending = dict(procs)
    while pending and time.monotonic() < deadline:
        for sig, (proc, out) in list(pending.items()):
            if proc.poll() is not None:
                pending.pop(sig)
            elif out.is_dir() and any(p.name.endswith(".partial") for p in out.iterdir()):
                time.sleep(0.3)  # well inside the run
                proc.send_signal(sig)
                pending.pop(sig)
        time.sleep(0.05)
    results = {}
    for sig, (proc, out) in procs.items():
        if proc.poll() is None and sig in pending:
            proc.kill()
        stdout, stderr = proc.communicate(timeout=60)
        results[sig] = (subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr), out)
    return results


@pytest.mark.parametrize("sig", list(STOPS), ids=lambda s: signal.Signals(s).name)
def test_signal_stops_the_run_with_a_valid_log(stopped_runs, sig):
    res, out = stopped_runs[sig]
    assert res.returncode == 128 + sig, (res.returncode, res.stderr[-2000:])
    assert res.stderr.splitlines() == [f"arm4d_link34: {STOPS[sig]}"]
    # the log is complete (summary, footer) and its last record says why it ended
    # the log and its layout; no npz, lock or temporary
    assert sorted(p.name for p in out.iterdir()) == [runtime.MANIFEST_NAME, "iorac.layout.json", "iorac.mcap"]
    assert sorted(runtime.read_manifest(out)["files"]) == ["iorac.layout.json", "iorac.mcap"]
    logs = _log_messages(out / "iorac.mcap")
    level, text = logs[-1]
    assert level == 4 and text.startswith(f"run failed: {STOPS[sig]} at t = "), logs[-1]  # 4: ERROR
    assert 0 < float(text.split("t = ")[1].split()[0]) < 60


def test_stop_signals_raise_interrupted_once_and_restore_the_handlers():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Interrupted) as info, runtime.stop_signals_raise():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1)
        finally:
            os.kill(os.getpid(), signal.SIGTERM)  # a repeat while winding down: ignored
            time.sleep(0.05)
    assert info.value.signum == signal.SIGTERM and info.value.exit_code == 143
    assert str(info.value) == "stopped by SIGTERM" and isinstance(info.value, KeyboardInterrupt)
    assert signal.getsignal(signal.SIGTERM) == before


def test_inside_a_run_the_stop_waits_for_the_next_sample():
    stop = runtime.StopAtNextSample()
    with pytest.raises(Interrupted) as info, runtime.stop_signals_raise():
        with runtime.stop_at_safe_points():
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(0.05)  # not interrupted here (a log writer could be mid-record)
            reached = True
            stop.record(None)  # the next sample: raised here
        reached = False
    assert reached and info.value.signum == signal.SIGHUP
    with pytest.raises(Interrupted), runtime.stop_signals_raise(), runtime.stop_at_safe_points():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
    # ... or, with no sample left, when the block ends (above); without a signal: nothing
    with runtime.stop_signals_raise(), runtime.stop_at_safe_points():
        stop.record(None)


def test_an_ignored_signal_stays_ignored():
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as under nohup
    try:
        with runtime.stop_signals_raise():
            assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(0.05)
    finally:
        signal.signal(signal.SIGHUP, previous)


# ---------------------------------------------------------------------------------------
# Output folders
# ---------------------------------------------------------------------------------------
def test_two_runs_into_one_folder_one_is_refused(tmp_path):
    out = tmp_path / "shared"
    first = _popen("arm4d_link34", ["--duration", "20", "--seed", "1", "--out", str(out)], tmp_path)
    lock = out / runtime.LOCK_NAME
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and first.poll() is None:
        if lock.is_file() and lock.read_text().strip() == str(first.pid):
            break
        time.sleep(0.02)
    assert first.poll() is None, "the first run ended before it was seen holding the folder"
    with ThreadPoolExecutor(max_workers=2) as pool:  # a plain second run, and one with --overwrite
        second, third = pool.map(
            lambda extra: _run("arm4d_link34", ["--duration", "0.2", *extra, "--out", str(out)], tmp_path),
            (["--seed", "2"], ["--seed", "3", "--overwrite"]),
        )
    assert first.poll() is None, "the first run ended before the others were refused: inconclusive"
    stdout, stderr = first.communicate(timeout=120)
    for refused in (second, third):
        assert refused.returncode == 2 and "Traceback" not in refused.stderr
        assert refused.stderr.splitlines() == [
            f"arm4d_link34: error: {out}: output folder in use by another run (pid {first.pid}); "
            "wait for it to end or choose another --out"
        ]
    assert first.returncode == 0, stderr
    # the first run's outputs, intact and consistent: its seed everywhere, nothing else
    assert sorted(p.name for p in out.iterdir()) == [
        runtime.MANIFEST_NAME,
        "figures",
        "iorac.layout.json",
        "iorac.mcap",
        "iorac.npz",
        "metrics.json",
    ]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["config"]["seed"] == 1 and metrics["n_samples"] == 10001
    assert np.load(out / "iorac.npz")["t"].shape == (10001,)
    logs = _log_messages(out / "iorac.mcap")
    options = [json.loads(t.removeprefix("options: ")) for _, t in logs if t.startswith("options: ")]
    assert [o["seed"] for o in options] == [1] and logs[-1][1] == "run finished"


def _arm4d(argv: list[str]) -> int:
    return study_main(Arm4DStudy("link34"))(["--duration", "0.2", "--no-mcap", *argv])


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def test_a_folder_holding_outputs_is_refused_unless_overwrite(tmp_path, capsys):
    out = tmp_path / "run"
    assert _arm4d(["--seed", "1", "--out", str(out)]) == 0
    before = _snapshot(out)
    assert sorted(before) == [runtime.MANIFEST_NAME, "figures/link34.png", "iorac.npz", "metrics.json"]
    capsys.readouterr()
    assert _arm4d(["--seed", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "already holds 3 entries" in err and "--overwrite" in err
    assert _snapshot(out) == before
    # --overwrite replaces the files the earlier run recorded
    assert _arm4d(["--seed", "2", "--overwrite", "--out", str(out)]) == 0
    after = _snapshot(out)
    assert sorted(after) == [runtime.MANIFEST_NAME, "figures/link34.png", "iorac.npz", "metrics.json"]
    assert json.loads(after["metrics.json"])["config"]["seed"] == 2
    assert after["iorac.npz"] != before["iorac.npz"]


def test_overwrite_with_bad_input_keeps_the_old_outputs(tmp_path, capsys):
    out = tmp_path / "run"
    assert _arm4d(["--out", str(out)]) == 0
    before = _snapshot(out)
    capsys.readouterr()
    assert _arm4d(["--overwrite", "--reference", str(tmp_path / "missing.csv"), "--out", str(out)]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert _snapshot(out) == before and sorted(p.name for p in out.iterdir()) == sorted(
        [runtime.MANIFEST_NAME, "figures", "iorac.npz", "metrics.json"]
    )


@pytest.mark.parametrize("where", ["notes", "cwd"])
def test_overwrite_refuses_a_folder_that_is_not_a_run_folder(tmp_path, capsys, monkeypatch, where):
    if where == "notes":
        out = tmp_path / "notes"
        out.mkdir()
        (out / "thesis.tex").write_text("keep me")
        message = "has no such record"
    else:
        out = tmp_path
        (out / "metrics.json").write_text("{}")
        monkeypatch.chdir(tmp_path)
        message = "does not clear the current folder"
    before = _snapshot(out)
    assert _arm4d(["--overwrite", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert _snapshot(out) == before


def test_default_folders_never_collide(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(runtime, "default_out_dir", lambda name: Path("runs") / name / "20240101-000000")
    assert _arm4d([]) == 0 and _arm4d(["--seed", "1"]) == 0
    runs = tmp_path / "runs" / "arm4d_link34"
    assert sorted(p.name for p in runs.iterdir()) == ["20240101-000000", "20240101-000000-2"]
    seeds = [
        json.loads((runs / n / "metrics.json").read_text())["config"]["seed"]
        for n in sorted(os.listdir(runs))
    ]
    assert seeds == [0, 1]


def test_a_users_hidden_file_is_not_a_leftover(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".notes.tmp").write_text("mine")
    with pytest.raises(UserError, match=r"already holds 1 entry \(\.notes\.tmp\)"):
        runtime.OutputDir(out).claim()
    assert (out / ".notes.tmp").read_text() == "mine"


def test_output_dir_lock_and_stale_leftovers(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".iorac.mcap.123-abc.partial").write_bytes(b"left by kill -9")
    (out / ".metrics.json.tmpa1b2c3d4").write_bytes(b"")  # as tempfile.mkstemp names it
    with runtime.OutputDir(out) as held:
        # leftovers removed; the manifest (nothing written yet) and the lock
        assert sorted(p.name for p in out.iterdir()) == [runtime.MANIFEST_NAME, runtime.LOCK_NAME]
        with pytest.raises(UserError, match="in use by another run"):
            runtime.OutputDir(out).claim()
        held.add(runtime.write_json_atomic(held.file("metrics.json"), {"a": 1}))
    assert sorted(p.name for p in out.iterdir()) == [runtime.MANIFEST_NAME, "metrics.json"]  # lock gone
    with runtime.OutputDir(out, overwrite=True):
        pass  # claimable again; the block ended without error: the old outputs are replaced
    assert sorted(p.name for p in out.iterdir()) == [runtime.MANIFEST_NAME]
    assert runtime.read_manifest(out)["files"] == {}


# ---------------------------------------------------------------------------------------
# metrics.json: strict JSON; MuJoCo's log; progress bars
# ---------------------------------------------------------------------------------------
def _strict_load(text: str):
    def refuse(constant: str):
        raise ValueError(f"non-standard JSON constant {constant}")

    return json.loads(text, parse_constant=refuse)


def test_strict_document_nulls_undefined_values_with_the_reason():
    doc = {
        "a": [1.0, math.nan, np.float64(np.inf)],
        "b": {"window": M.window_stats(np.ones((3, 2)), np.zeros(3, bool)), "arr": np.array([-np.inf, 2.0])},
        "c": "text",
        "n": np.int64(3),
    }
    out = M.strict_document(doc)
    assert out["a"] == [1.0, None, None] and out["b"]["arr"] == [None, 2.0] and out["n"] == 3
    assert out["b"]["window"] == {"rms": [None, None], "max": [None, None]}
    reasons = out["undefined"]
    assert reasons["a[1]"].startswith("not a number") and reasons["a[2]"] == "+infinity"
    assert reasons["b.arr[0]"] == "-infinity"
    assert "no sample of the run falls in this window" in reasons["b.window.rms[1]"]
    assert _strict_load(json.dumps(out, allow_nan=False)) == out
    assert "undefined" not in M.strict_document({"x": 1.0})


def test_json_writer_refuses_nan(tmp_path):
    with pytest.raises(ValueError):
        runtime.write_json_atomic(tmp_path / "never.json", {"x": math.nan})
    assert list(tmp_path.iterdir()) == []


class WarningStudy(Study[None, None]):
    """A one-case study whose case makes MuJoCo warn, and whose metrics are undefined."""

    name = "warning_study"
    description = "MuJoCo warns."
    default_duration = 0.1
    default_seed = 0

    def add_options(self, parser) -> None:
        pass

    def configure(self, args):
        return None

    def cases(self, config):
        return ["c"]

    def run_case(self, config, prepared, case, recorders, progress) -> CaseResult:
        model = mujoco.MjModel.from_xml_string(
            "<mujoco><worldbody><body><joint/><geom size='.1'/></body></worldbody></mujoco>"
        )
        data = mujoco.MjData(model)
        data.qvel[0] = np.nan
        mujoco.mj_step(model, data)  # "Nan, Inf or huge value in QVEL": MuJoCo logs it
        return CaseResult(
            case, {"t": np.zeros(1)}, {"late": M.Undefined("the run ended first"), "x": math.inf}
        )

    def metrics(self, config, prepared, results):
        return {"runs": {r.name: r.metrics for r in results}}

    def figures(self, config, prepared, results, out) -> None:
        pass

    def summary(self, config, prepared, results) -> Summary:
        return Summary(tables=[])


@pytest.mark.parametrize("foreign_handler", [False, True], ids=["default", "dm_control-like handler"])
def test_mujoco_log_goes_to_the_run_folder_and_metrics_are_strict(
    tmp_path, monkeypatch, capsys, foreign_handler
):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    before = mujoco.get_mju_user_warning()
    heard: list[str] = []
    if foreign_handler:  # dm_control installs one that logs through absl
        mujoco.set_mju_user_warning(heard.append)
    try:
        assert run_study(WarningStudy(), ["--out", str(out)]) == 0
        assert mujoco.get_mju_user_warning() == (heard.append if foreign_handler else before)
    finally:
        mujoco.set_mju_user_warning(before)
    assert heard == []
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert "Nan, Inf or huge value in QVEL" in (out / runtime.MUJOCO_LOG_NAME).read_text()
    captured = capsys.readouterr()
    assert "MUJOCO_LOG.TXT" in captured.out and "WARNING" not in captured.err  # listed, not printed
    doc = _strict_load((out / "metrics.json").read_text())
    assert doc["runs"]["c"] == {"late": None, "x": None}
    assert doc["undefined"] == {"runs.c.late": "the run ended first", "runs.c.x": "+infinity"}
    # the settings are restored after the run
    config = mujoco.MjLogConfig.get()
    assert config.logfile == "MUJOCO_LOG.TXT" and config.logto_console and config.logto_file


def test_short_tawe_run_writes_strict_metrics(tmp_path):
    from iorac_mj.studies.tawe import TaweStudy

    out = tmp_path / "out"
    assert run_study(TaweStudy(), ["--duration", "0.2", "--no-mcap", "--out", str(out)]) == 0
    doc = _strict_load((out / "metrics.json").read_text())
    assert doc["run"]["tracking_error"]["after_10s"] == {"rms": [None, None], "max": [None, None]}
    assert all(v is not None for v in doc["run"]["tracking_error"]["whole_run"]["rms"])
    assert set(doc["undefined"]) == {
        f"run.tracking_error.after_10s.{k}[{j}]" for k in ("rms", "max") for j in (0, 1)
    }


def test_progress_bar_only_on_a_terminal_unless_asked(tmp_path, capsys, monkeypatch):
    for flag, drawn in (("", False), ("--no-progress", False), ("--progress", True)):
        out = tmp_path / f"out{flag}"
        assert _arm4d(["--out", str(out)] + ([flag] if flag else [])) == 0
        err = capsys.readouterr().err  # a captured stderr: not a terminal
        assert ("arm4d link34 iorac:" in err and "step/s" in err) == drawn, (flag, err)
    args = runtime.common_parser("x", "", 1.0).parse_args([])

    class Terminal:
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(sys, "stderr", Terminal())
    assert runtime.progress_enabled(args)

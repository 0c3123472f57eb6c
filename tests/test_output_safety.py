"""Nothing of the user's is deleted or overwritten: ``--overwrite`` removes exactly the files
a run recorded in its folder's manifest (anything else is refused, named); a folder without
a manifest is never cleared; a run's clean-up removes only its own temporary files; a run
folder inside another run's is refused; replay and layout never write over their input."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from iorac_mj import runtime
from iorac_mj.errors import UserError
from iorac_mj.layout import main as layout_main
from iorac_mj.studies.arm4d import Arm4DStudy
from iorac_mj.studies.base import study_main


def _arm4d(argv: list[str]) -> int:
    return study_main(Arm4DStudy("link34"))(["--duration", "0.2", "--no-mcap", "--no-progress", *argv])


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


@pytest.fixture
def run_folder(tmp_path) -> Path:
    """A finished short Arm4D run's folder (its manifest lists its files)."""
    out = tmp_path / "run"
    assert _arm4d(["--out", str(out)]) == 0
    return out


def test_overwrite_refuses_a_run_folder_holding_the_users_files(run_folder, capsys):
    (run_folder / "thesis.tex").write_text("my thesis")
    (run_folder / "data").mkdir()
    (run_folder / "data" / "raw.csv").write_text("1,2\n")
    (run_folder / "figures" / "mine.png").write_bytes(b"my figure")  # beside a listed output
    before = _snapshot(run_folder)
    capsys.readouterr()
    assert _arm4d(["--seed", "1", "--overwrite", "--out", str(run_folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "3 other entries (data/, figures/mine.png, thesis.tex)" in err and "another --out" in err
    assert _snapshot(run_folder) == before


def test_overwrite_removes_exactly_the_recorded_files(run_folder):
    listed = set(runtime.read_manifest(run_folder)["files"])
    assert listed == {"figures/link34.png", "iorac.npz", "metrics.json"}
    assert _arm4d(["--seed", "1", "--video", "--overwrite", "--out", str(run_folder)]) == 0
    # the --video run's file is recorded too, so a later --overwrite (without video) clears it
    assert "iorac.mp4" in runtime.read_manifest(run_folder)["files"]
    assert _arm4d(["--seed", "2", "--overwrite", "--out", str(run_folder)]) == 0
    assert sorted(_snapshot(run_folder)) == sorted([runtime.MANIFEST_NAME, *listed])
    assert json.loads((run_folder / "metrics.json").read_text())["config"]["seed"] == 2


def test_overwrite_refuses_a_changed_output(run_folder, capsys):
    (run_folder / "metrics.json").write_text('{"edited": "by the user"}\n')
    before = _snapshot(run_folder)
    capsys.readouterr()
    assert _arm4d(["--overwrite", "--out", str(run_folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "metrics.json was changed since the run" in err
    assert _snapshot(run_folder) == before


def test_overwrite_never_clears_a_folder_without_a_manifest(run_folder, capsys):
    """A folder of an older version (its outputs, no manifest): refused, nothing removed."""
    (run_folder / runtime.MANIFEST_NAME).unlink()
    before = _snapshot(run_folder)
    capsys.readouterr()
    assert _arm4d(["--overwrite", "--out", str(run_folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "has no such record" in err and "remove them yourself" in err
    assert _snapshot(run_folder) == before


def test_a_killed_runs_files_are_listed_before_they_are_written(tmp_path):
    out = tmp_path / "out"
    held = runtime.OutputDir(out, program="toy")
    held.claim()
    target = held.file("case.npz")
    assert runtime.read_manifest(out)["files"] == {"case.npz": None}  # listed, not yet written
    target.write_bytes(b"half")
    figure = held.file("figures/x.png")  # its folder made, the figure being written
    figure.with_name(".x.png.tmpabcd1234").write_bytes(b"half a figure")
    held._release()  # as if killed: the lock goes with the process, nothing else runs
    with runtime.OutputDir(out, overwrite=True, program="toy"):
        pass
    assert not target.exists() and not (out / "figures").exists()


def test_a_run_folder_inside_another_run_folder_is_refused(run_folder, tmp_path):
    with pytest.raises(UserError, match=r"inside the output folder of a run of arm4d_link34"):
        runtime.OutputDir(run_folder / "sub").claim()
    assert not (run_folder / "sub").exists()
    running = runtime.OutputDir(tmp_path / "running", program="toy")
    with running, pytest.raises(UserError, match="inside the output folder of a run of toy"):
        runtime.OutputDir(tmp_path / "running" / "deeper" / "sub").claim()


def test_clean_up_removes_only_the_runs_own_temporary_files(tmp_path):
    """A sweep's folder holds its runs' folders: the sweep's clean-up leaves their
    temporary files (a run still writing) alone, and removes its own."""
    sweep = runtime.OutputDir(tmp_path / "sweep", kind="sweep", program="arm4d_link4")
    with sweep:
        with runtime.OutputDir(tmp_path / "sweep" / "runs" / "seed_0", program="arm4d_link4") as run:
            writing = run.file("iorac.mcap").with_name(".iorac.mcap.123-abcd.partial")
            writing.write_bytes(b"being written")
            own = sweep.file("summary.csv").with_name(".summary.csv.tmpabcd1234")
            own.write_bytes(b"")
            sweep.file("summary.csv").write_text("a\n")
        # the run ended, the sweep goes on; a second run is still writing
        with runtime.OutputDir(tmp_path / "sweep" / "runs" / "seed_1", program="arm4d_link4") as second:
            other = second.file("iorac.npz").with_name(".iorac.npz.tmpzz99zz99")
            other.write_bytes(b"being written")
            sweep.__exit__(None, None, None)
            assert other.read_bytes() == b"being written"
            assert not own.exists() and (tmp_path / "sweep" / "summary.csv").is_file()


def test_a_failed_run_that_wrote_nothing_leaves_no_folder_and_no_manifest(tmp_path, capsys):
    out = tmp_path / "a" / "b"
    assert _arm4d(["--reference", str(tmp_path / "missing.csv"), "--out", str(out)]) == 2
    assert not (tmp_path / "a").exists()


def test_resume_continues_only_the_same_kind_and_program(tmp_path):
    with runtime.OutputDir(tmp_path / "s", kind="sweep", program="arm4d_link4") as s:
        s.file("sweep.json").write_text("{}")
    with runtime.OutputDir(tmp_path / "s", kind="sweep", program="arm4d_link4", resume=True) as s:
        s.file("summary.csv").write_text("a\n")
    assert sorted(runtime.read_manifest(tmp_path / "s")["files"]) == ["summary.csv", "sweep.json"]
    with pytest.raises(
        UserError, match="holds the outputs of a sweep of arm4d_link4, not of a sweep of tawe_wki"
    ):
        runtime.OutputDir(tmp_path / "s", kind="sweep", program="tawe_wki", resume=True).claim()
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "a.txt").write_text("mine")
    with pytest.raises(UserError, match="no record of a sweep of arm4d_link4 to continue"):
        runtime.OutputDir(tmp_path / "notes", kind="sweep", program="arm4d_link4", resume=True).claim()


def test_layout_refuses_to_write_over_its_log(tmp_path, capsys):
    log = tmp_path / "run.mcap"
    log.write_bytes(b"not really a log, but it is the input")
    link = tmp_path / "link.mcap"
    os.symlink(log, link)
    for out in (log, link):
        assert layout_main([str(log), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "that is the input" in err, err
    assert log.read_bytes() == b"not really a log, but it is the input"


def test_replay_refuses_to_write_over_its_log(tmp_path, capsys):
    from iorac_mj.replay import main as replay_main

    log = tmp_path / "run.mcap"
    log.write_bytes(b"the input")
    assert replay_main([str(log), "--video", str(log), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("replay: error: --video") and "that is the input" in err
    assert log.read_bytes() == b"the input"


# ---------------------------------------------------------------------------------------
# Sweep and benchmark folders (refused before Ray starts)
# ---------------------------------------------------------------------------------------
def _sweep(argv: list[str]) -> int:
    from iorac_mj.bench import sweep

    return sweep.main(["arm4d_link4", "--seeds", "0", *argv, "--", "--duration", "0.2"])


def _bench(argv: list[str]) -> int:
    from iorac_mj import bench

    return bench.main(["--tasks", "arm4d_link4", "--seeds", "1", "--quick", *argv])


def test_a_sweep_folder_in_use_is_refused(tmp_path, capsys):
    """Two ``sweep --resume`` into one folder: the second is refused (one line, exit 2)."""
    held = runtime.OutputDir(tmp_path / "s", kind="sweep", program="arm4d_link4")
    with held:
        held.file("sweep.json").write_text("{}")
        before = _snapshot(tmp_path / "s")
        assert _sweep(["--resume", "--out", str(tmp_path / "s")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "output folder in use by another run" in err, err
        assert _snapshot(tmp_path / "s") == before


def test_a_sweep_or_benchmark_into_a_run_folder_is_refused(run_folder, capsys):
    before = _snapshot(run_folder)
    capsys.readouterr()
    assert _sweep(["--resume", "--out", str(run_folder)]) == 2
    err = capsys.readouterr().err
    assert (
        err.count("\n") == 1
        and "holds the outputs of a run of arm4d_link34, not of a sweep of arm4d_link4" in err
    )
    for call in (_sweep, _bench):
        assert call(["--out", str(run_folder / "sweep")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "inside the output folder of a run of arm4d_link34" in err, err
    assert _bench(["--out", str(run_folder)]) == 2
    assert "give a new or empty output folder" in capsys.readouterr().err
    assert _snapshot(run_folder) == before


def test_a_benchmark_folder_in_use_is_refused(tmp_path, capsys):
    with runtime.OutputDir(tmp_path / "b", kind="bench", program="bench"):
        assert _bench(["--out", str(tmp_path / "b")]) == 2
        assert "output folder in use by another run" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------
# --video that cannot start: refused before the run, no failed run's log left
# ---------------------------------------------------------------------------------------
def test_a_broken_ffmpeg_is_one_line_before_the_run(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", "/bin/false")
    out = tmp_path / "out"
    assert study_main(Arm4DStudy("link34"))(["--duration", "0.2", "--video", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "/bin/false is not a working ffmpeg" in err, err
    assert not out.exists()


def test_a_renderer_that_cannot_start_leaves_no_log(tmp_path, monkeypatch, capsys):
    from iorac_mj import render

    def no_context(self, *args, **kwargs):
        raise UserError("cannot create an offscreen renderer (test): no GL here")

    monkeypatch.setattr(render.OffscreenRenderer, "__init__", no_context)
    out = tmp_path / "out"
    assert study_main(Arm4DStudy("link34"))(["--duration", "0.2", "--video", "--out", str(out)]) == 2
    assert "no GL here" in capsys.readouterr().err
    assert not out.exists()  # the MCAP log had not started: nothing was written

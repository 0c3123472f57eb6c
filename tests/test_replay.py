"""Video from an MCAP log alone (python -m iorac_mj.replay): the model comes from the log's
attachments, the camera from its metadata; bad input is one line and exit code 2, found
before anything is rendered."""

from __future__ import annotations

import shutil
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from _study_logs import study_logs  # noqa: F401  (fixture)
from _twolink import AdaptivePD, TwoLinkPlant, sine_reference, write_model

from iorac_mj import render
from iorac_mj.logs import McapRecorder
from iorac_mj.render import VideoRecorder
from iorac_mj.replay import main as replay_main
from iorac_mj.sim import simulate

W, H_PX, FPS = 96, 72, 20


def _read(path: Path) -> np.ndarray:
    return iio.imread(path, plugin="FFMPEG").astype(float)


@pytest.fixture(scope="module")
def moved_log(tmp_path_factory):
    """A 1 s run with a video from camera 'side'; its log is copied to another folder and
    the model file it was written with is deleted."""
    folder = tmp_path_factory.mktemp("written")
    model_path = write_model(folder)
    plant = TwoLinkPlant(model_path)
    video = VideoRecorder(folder / "live.mp4", width=W, height=H_PX, fps=FPS, camera="side")
    log = McapRecorder(folder / "run.mcap", model_path=model_path, camera="side")
    simulate(plant, AdaptivePD(), sine_reference(1.0), progress=False, recorders=[video, log])
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    shutil.copy(folder / "run.mcap", elsewhere / "run.mcap")
    shutil.copy(folder / "live.mp4", elsewhere / "live.mp4")
    shutil.rmtree(folder)
    return elsewhere


def test_a_moved_log_replays_with_its_own_model_and_the_video_camera(moved_log, monkeypatch):
    monkeypatch.chdir(moved_log)  # nothing of the checkout is needed
    out = moved_log / "replay.mp4"
    argv = ["run.mcap", "--video", str(out), "--width", str(W), "--height", str(H_PX), "--fps", str(FPS)]
    assert replay_main([*argv, "--no-progress"]) == 0
    live, replayed = _read(moved_log / "live.mp4"), _read(out)
    assert live.shape == replayed.shape
    same = np.abs(live - replayed).mean(axis=(1, 2, 3))
    assert same.max() < 1.0  # the default camera is the video's ('side'), not the free one
    free = moved_log / "free.mp4"
    assert replay_main([*argv[:1], "--video", str(free), *argv[3:], "--free-camera", "--no-progress"]) == 0
    assert np.abs(live - _read(free)).mean() > 5 * same.mean() + 1.0


def _error(capsys, argv) -> str:
    rc = replay_main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.startswith("replay: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


def test_bad_input_is_one_line_before_anything_is_rendered(moved_log, tmp_path, capsys, monkeypatch):
    def no_rendering(*args, **kwargs):
        raise AssertionError("rendering started")

    monkeypatch.setattr(render, "OffscreenRenderer", no_rendering)
    log = str(moved_log / "run.mcap")
    out = tmp_path / "out.mp4"
    # files that are not MCAP logs: text, random bytes, a log cut short
    (tmp_path / "notes.mcap").write_text("just text\n")
    (tmp_path / "noise.mcap").write_bytes(np.random.default_rng(1).bytes(4096))
    (tmp_path / "cut.mcap").write_bytes((moved_log / "run.mcap").read_bytes()[:300])
    for name in ("notes.mcap", "noise.mcap"):
        assert "is not an MCAP file" in _error(capsys, [str(tmp_path / name), "--video", str(out)])
    assert "cut.mcap" in _error(capsys, [str(tmp_path / "cut.mcap"), "--video", str(out)])
    # --video naming a folder, or a log that is a folder
    assert "is a folder" in _error(capsys, [log, "--video", str(tmp_path)])
    assert "not a file" in _error(capsys, [str(tmp_path), "--video", str(out)])
    assert not out.exists() and not list(tmp_path.glob(".*partial"))


def test_a_log_without_a_model_asks_for_one(tmp_path, capsys):
    class NoSpec(TwoLinkPlant):
        def model_spec(self):
            return None

    model_path = write_model(tmp_path)
    simulate(
        NoSpec(model_path),
        AdaptivePD(),
        sine_reference(0.2),
        progress=False,
        recorders=[McapRecorder(tmp_path / "bare.mcap")],
    )
    out = tmp_path / "bare.mp4"
    argv = [str(tmp_path / "bare.mcap"), "--video", str(out), "--width", str(W), "--height", str(H_PX)]
    assert "pass --model" in _error(capsys, argv)
    assert replay_main([*argv, "--model", str(model_path), "--no-progress"]) == 0 and out.is_file()


def test_tawe_log_replays_with_the_attached_model(study_logs, tmp_path):  # noqa: F811
    """TAWE's scene MJCF holds no parameters (Python writes them): only the attached model
    reproduces the logged poses."""
    log = tmp_path / "tawe.mcap"
    shutil.copy(study_logs["tawe_no_wki"][0], log)
    out = tmp_path / "tawe.mp4"
    assert (
        replay_main(
            [str(log), "--video", str(out), "--width", "64", "--height", "48", "--fps", "10", "--no-progress"]
        )
        == 0
    )
    assert len(_read(out)) == 4  # t = 0, 0.1, 0.2, 0.3 s


def test_a_stop_signal_during_replay_is_one_line_and_leaves_no_partial_video(moved_log, monkeypatch, capsys):
    import os
    import signal
    import time

    write = render.VideoWriter.write

    def write_then_stop(self, frame):
        write(self, frame)
        os.kill(os.getpid(), signal.SIGTERM)  # as `kill` or a scheduler would, mid-video
        time.sleep(1)

    monkeypatch.setattr(render.VideoWriter, "write", write_then_stop)
    out = moved_log / "stopped.mp4"
    argv = [str(moved_log / "run.mcap"), "--video", str(out), "--width", str(W), "--height", str(H_PX)]
    assert replay_main([*argv, "--no-progress"]) == 128 + signal.SIGTERM
    assert capsys.readouterr().err == "replay: stopped by SIGTERM\n"
    assert not out.exists() and not [p.name for p in moved_log.iterdir() if p.name.endswith(".partial")]


def test_a_negative_tolerance_is_refused_as_such(moved_log, capsys):
    with pytest.raises(SystemExit) as info:
        replay_main([str(moved_log / "run.mcap"), "--video", str(moved_log / "x.mp4"), "--tolerance", "-1"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1
    assert "--tolerance: must be a positive number, got -1" in err and "another model" not in err


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs /proc")
def test_a_video_path_no_file_can_be_made_at_is_one_line_before_rendering(moved_log, capsys):
    err = _error(capsys, [str(moved_log / "run.mcap"), "--video", "/proc/x.mp4", "--no-progress"])
    assert "cannot write the video /proc/x.mp4" in err

"""Offscreen videos (iorac_mj.render.VideoRecorder) and re-rendering from MCAP logs
(iorac_mj.replay), decoded back with imageio's ffmpeg plugin."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import mujoco
import numpy as np
import pytest
from _twolink import TWO_LINK_XML, AdaptivePD, TwoLinkPlant, sine_reference, write_model

from iorac_mj import render  # noqa: F401  (chooses the headless GL backend)
from iorac_mj.errors import ConfigError, SimulationError, UserError
from iorac_mj.logs import McapRecorder
from iorac_mj.render import OffscreenRenderer, VideoRecorder
from iorac_mj.replay import main as replay_main
from iorac_mj.sim import simulate

W, H_PX, FPS, DURATION = 160, 120, 30, 2.0


def _read(path: Path) -> tuple[np.ndarray, dict]:
    return iio.imread(path, plugin="FFMPEG"), iio.immeta(path, plugin="FFMPEG")


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """A 2 s run recorded as MP4 (camera 'side') and as MCAP."""
    folder = tmp_path_factory.mktemp("video")
    model_path = write_model(folder)
    plant = TwoLinkPlant(model_path)
    video = VideoRecorder(folder / "live.mp4", width=W, height=H_PX, fps=FPS, camera="side")
    simulate(
        plant,
        AdaptivePD(),
        sine_reference(DURATION),
        progress=False,
        recorders=[video, McapRecorder(folder / "run.mcap", model_path=model_path)],
    )
    return folder, video


def test_video_decodes_with_the_right_size_and_frame_count(live):
    folder, video = live
    frames, meta = _read(folder / "live.mp4")
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p")
    assert meta["fps"] == pytest.approx(FPS)
    assert frames.shape[1:] == (H_PX, W, 3)
    assert abs(len(frames) - DURATION * FPS) <= 1
    assert video.frames == len(frames)
    assert not list(folder.glob(".*partial"))


def test_frames_show_a_moving_scene(live):
    frames = _read(live[0] / "live.mp4")[0].astype(float)
    # not blank: each frame has structure (a uniform image has zero spread)
    assert np.all(frames.std(axis=(1, 2, 3)) > 10)
    # the arm moves: frames a third of a second apart differ clearly, far more than
    # consecutive frames of a still scene would through compression noise
    step = np.abs(frames[10:] - frames[:-10]).mean(axis=(1, 2, 3))
    assert step.min() > 0.3 and step.max() > 2.0


def test_replay_from_mcap_matches_the_live_video(live):
    folder, _ = live
    out = folder / "replay.mp4"
    rc = replay_main(
        [
            str(folder / "run.mcap"),
            "--video",
            str(out),
            "--width",
            str(W),
            "--height",
            str(H_PX),
            "--fps",
            str(FPS),
            "--camera",
            "side",
        ]
    )
    assert rc == 0
    a = _read(folder / "live.mp4")[0].astype(float)
    b = _read(out)[0].astype(float)
    assert a.shape == b.shape
    same = np.abs(a - b).mean(axis=(1, 2, 3))
    shifted = np.abs(a[5:] - b[:-5]).mean(axis=(1, 2, 3))  # 1/6 s apart
    assert same.max() < 1.0  # pixel levels of 255; compression noise and sub-ms timing
    assert same.mean() < 0.3 * shifted.mean()


def test_offscreen_buffer_is_raised_for_large_frames(tmp_path):
    model = mujoco.MjModel.from_xml_path(str(write_model(tmp_path)))
    assert model.vis.global_.offwidth == 320
    r = OffscreenRenderer(model, width=640, height=480)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    img = r.render(data)
    r.close()
    assert img.shape == (480, 640, 3) and img.std() > 10
    assert model.vis.global_.offwidth >= 640 and model.vis.global_.offheight >= 480


def test_bad_video_options_are_one_line_config_errors(tmp_path):
    for kwargs in ({"width": 161}, {"height": 0}, {"width": 100.5}, {"fps": 0}):
        with pytest.raises(ConfigError) as err:
            VideoRecorder(tmp_path / "v.mp4", **kwargs)
        assert "\n" not in str(err.value)
    plant = TwoLinkPlant(write_model(tmp_path))
    with pytest.raises(ConfigError, match="unknown camera 'top'.*side"):
        simulate(
            plant,
            AdaptivePD(),
            sine_reference(0.1),
            progress=False,
            recorders=[VideoRecorder(tmp_path / "v.mp4", width=W, height=H_PX, camera="top")],
        )
    with pytest.raises(UserError, match="does not exist"):
        simulate(
            plant,
            AdaptivePD(),
            sine_reference(0.1),
            progress=False,
            recorders=[VideoRecorder(tmp_path / "missing" / "v.mp4", width=W, height=H_PX)],
        )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["two_link.xml"]


def test_failed_run_still_gives_a_playable_video_up_to_the_failure(tmp_path):
    plant = TwoLinkPlant(write_model(tmp_path))
    with pytest.raises(SimulationError):
        simulate(
            plant,
            AdaptivePD(blow_up_at=0.5),
            sine_reference(1.0),
            progress=False,
            recorders=[VideoRecorder(tmp_path / "v.mp4", width=W, height=H_PX)],
        )
    frames, _ = _read(tmp_path / "v.mp4")
    assert abs(len(frames) - 0.5 * FPS) <= 1


def _replay_error(capsys, argv):
    rc = replay_main(argv)
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("replay: error: ") and err.count("\n") == 1
    return err


def test_replay_bad_input(live, tmp_path, capsys):
    log = str(live[0] / "run.mcap")
    out = tmp_path / "out.mp4"
    assert "does not exist" in _replay_error(capsys, [str(tmp_path / "nope.mcap"), "--video", str(out)])
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file")
    assert "junk.mcap" in _replay_error(capsys, [str(tmp_path / "junk.mcap"), "--video", str(out)])
    assert "folder" in _replay_error(capsys, [log, "--video", str(tmp_path / "no" / "out.mp4")])
    assert "camera" in _replay_error(capsys, [log, "--video", str(out), "--camera", "top"])
    assert "even" in _replay_error(capsys, [log, "--video", str(out), "--height", "121"])
    # another model: a renamed body ...
    renamed = tmp_path / "renamed.xml"
    renamed.write_text(TWO_LINK_XML.replace('name="link2"', 'name="forearm"'))
    assert "was written with model" in _replay_error(
        capsys, [log, "--video", str(out), "--model", str(renamed)]
    )
    # ... or the same names with other geometry (the poses cannot be reproduced)
    longer = tmp_path / "longer.xml"
    longer.write_text(
        TWO_LINK_XML.replace('<body name="link2" pos="0.3 0 0">', '<body name="link2" pos="0.35 0 0">')
    )
    assert "another model" in _replay_error(capsys, [log, "--video", str(out), "--model", str(longer)])
    assert not out.exists() and not list(tmp_path.glob(".*partial"))


def test_replay_command_line_exit_code(tmp_path):
    import subprocess
    import sys

    from iorac_mj.paths import PROJECT_ROOT

    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "iorac_mj.replay",
            str(tmp_path / "missing.mcap"),
            "--video",
            str(tmp_path / "x.mp4"),
        ],
        cwd=PROJECT_ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("replay: error: ") and proc.stderr.count("\n") == 1
    assert not (tmp_path / "x.mp4").exists()


def test_qpos_fit_reproduces_body_poses_for_every_joint_type():
    from iorac_mj.replay import QposFromPoses

    xml = """<mujoco><worldbody>
      <body name="target" mocap="true" pos="0.5 0 0"><geom type="box" size=".1 .1 .1"/></body>
      <body name="free" pos="0 0 1"><freejoint/><geom type="box" size=".1 .2 .3"/>
        <body name="ball" pos="0.2 0 0"><joint type="ball"/><geom type="capsule" size=".02" fromto="0 0 0 .2 0 0"/>
          <body name="tip" pos="0.2 0 0"><joint type="slide" axis="1 0 0"/><joint type="hinge" axis="0 0 1"/>
            <geom type="sphere" size=".03"/></body></body></body></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    truth, check = mujoco.MjData(model), mujoco.MjData(model)
    rng = np.random.default_rng(7)
    fit = QposFromPoses(model)
    q = model.qpos0.copy()
    for _ in range(30):  # a random walk, fitted sample after sample as in a replay
        mujoco.mj_integratePos(model, q, rng.normal(0.0, 0.1, model.nv), 1.0)
        truth.qpos[:] = q
        truth.mocap_pos[0] = rng.normal(size=3)
        mujoco.mj_kinematics(model, truth)
        q_fit, err = fit.solve(truth.xpos[1:].copy(), truth.xquat[1:].copy())
        assert err < 1e-9
        check.qpos[:] = q_fit
        check.mocap_pos[:], check.mocap_quat[:] = fit.data.mocap_pos, fit.data.mocap_quat
        mujoco.mj_kinematics(model, check)
        np.testing.assert_allclose(check.xpos, truth.xpos, atol=1e-9)
        np.testing.assert_allclose(np.abs(np.sum(check.xquat * truth.xquat, axis=1)), 1.0, atol=1e-9)


def test_video_temporary_names_are_unique_and_outputs_listed(tmp_path):
    from iorac_mj.render import VideoWriter, check_output_file

    a = VideoWriter(tmp_path / "v.mp4", W, H_PX, FPS)
    b = VideoWriter(tmp_path / "v.mp4", W, H_PX, FPS)  # a second writer of the same file
    try:
        assert a.tmp != b.tmp and a.tmp.parent == b.tmp.parent == tmp_path
    finally:
        a.abort()
        b.abort()
    assert not list(tmp_path.iterdir())
    with pytest.raises(UserError, match="is a folder"):
        check_output_file(tmp_path, "video")
    with pytest.raises(UserError, match="does not exist"):
        check_output_file(tmp_path / "no" / "v.mp4", "video")
    assert VideoRecorder(tmp_path / "v.mp4").outputs() == [tmp_path / "v.mp4"]

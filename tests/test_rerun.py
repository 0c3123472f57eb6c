"""Rerun recordings of run logs (python -m iorac_mj.replay LOG --rerun OUT.rrd): read back
with Rerun's own reader (``rerun.chunk.RrdReader``), checked against the MCAP log read
with the ``mcap`` package and against MuJoCo's kinematics of the logged joint states."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from _study_logs import run_logged_case
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from iorac_mj.layout import layout_for_log
from iorac_mj.logs import rerun_export
from iorac_mj.logs.model_archive import ModelArchive, compile_archive
from iorac_mj.replay import main as replay_main
from iorac_mj.robots.tawe.wrist import split_wrist_rotation

rr = pytest.importorskip("rerun", reason='the rerun extra: pip install -e ".[rerun]"')

#: name -> (study, options, case): a short run of each robot (WAM without sensor noise, so
#: that its joint states are the simulated joint angles)
RUNS = {
    "arm4d": ("arm4d", ["--duration", "0.2"], "iorac"),
    "tawe": ("tawe_wki", ["--duration", "0.2", "--identification", "0.2", "--cases", "tremor_active"], None),
    "wam": ("wam", ["--duration", "1", "--controllers", "computed_torque", "--settings", "clean"], None),
}


def _run(name: str, folder: Path) -> Path:
    """The study's own case recorders, with /tf at every sample (so that every control
    tick's joint state has a /tf sample of the same time)."""
    return run_logged_case(*RUNS[name], folder, tf_rate=1e9)[0]  # rounded to every plant step


@pytest.fixture(scope="module")
def converted(tmp_path_factory) -> dict[str, tuple[Path, Path]]:
    """name -> (log, recording written by the command line)."""
    out = {}
    for name in RUNS:
        log = _run(name, tmp_path_factory.mktemp(name))
        rrd = log.with_suffix(".rrd")
        assert replay_main([str(log), "--rerun", str(rrd)]) == 0
        out[name] = (log, rrd)
    return out


def _mcap(log: Path) -> dict:
    """Topics (message counts, schemas), metadata, attached model and decoded messages."""
    with open(log, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts
        topics = {ch.topic: counts.get(cid, 0) for cid, ch in summary.channels.items()}
        schemas = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}
        meta = next(dict(m.metadata) for m in reader.iter_metadata() if m.name == "iorac_mj.run")
        files, xml = {}, None
        for att in reader.iter_attachments():
            if att.name == "model/model.xml":
                xml = att.data.decode()
            elif att.name.startswith("model/"):
                files[att.name[len("model/") :]] = bytes(att.data)
        messages: dict[str, list] = {}
        for _, channel, message, decoded in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append((message.log_time, decoded))
    return {
        "topics": topics,
        "schemas": schemas,
        "meta": meta,
        "model": compile_archive(ModelArchive(xml=xml, files=files)),
        "messages": messages,
    }


def _recording(rrd: Path) -> dict[str, dict]:
    """entity path -> {'time': [ns] of its temporal rows, 'static': component names,
    'columns': component -> list of temporal values}."""
    reader = rr.chunk.RrdReader(rrd)
    out: dict[str, dict] = {}
    for chunk in reader.stream().to_chunks():
        ent = out.setdefault(chunk.entity_path, {"time": [], "static": set(), "columns": {}})
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if ":" in n]
        if chunk.is_static:
            ent["static"].update(names)
            continue
        ent["time"] += [int(v.value) for v in batch.column("time")]
        for n in names:
            ent["columns"].setdefault(n, []).extend(batch.column(n).to_pylist())
    return out


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "_-." else "_" for c in name)


def _expected_series(log: dict) -> dict[str, int]:
    """Temporal entity -> number of samples, from the MCAP messages."""
    topics, msgs, meta = log["topics"], log["messages"], log["meta"]
    out = {f"/world/{_safe(b)}": topics["/tf"] for b in json.loads(meta["body_names"])[1:]}
    for topic, fields in (
        ("/joint_states", ("position", "velocity", "effort")),
        ("/reference", ("position", "velocity", "acceleration")),
    ):
        first = msgs[topic][0][1]
        for f in fields:
            if all(j.HasField(f) for j in first.joints):
                out.update({f"{topic}/{f}/{_safe(j.name)}": topics[topic] for j in first.joints})
    first = msgs["/control"][0][1]
    for f in ("tracking_error", "feedback_torque", "input", "disturbance"):
        k = len(getattr(first, f))
        names = list(first.joint_names) if len(first.joint_names) == k else None
        if f == "tracking_error" and names is None:
            names = [j.name for j in msgs["/reference"][0][1].joints]
        out.update({f"/control/{f}/{_safe(n)}": topics["/control"] for n in (names or map(str, range(k)))})
    lyapunov = sum(m.HasField("lyapunov") for _, m in msgs["/control"])
    if lyapunov:
        out["/control/lyapunov"] = lyapunov
    out.update({f"/control/diagnostics/{_safe(d.name)}": topics["/control"] for d in first.diagnostics})
    for p in msgs["/estimates"][0][1].parameters if "/estimates" in msgs else ():
        out[f"/estimates/{_safe(p.name)}/estimate"] = topics["/estimates"]
        if p.HasField("true_value"):
            out[f"/estimates/{_safe(p.name)}/true_value"] = topics["/estimates"]
    for topic, schema in log["schemas"].items():
        if schema == "iorac_mj.Wrench":
            out.update({f"{topic}/{q}/{c}": topics[topic] for q in ("force", "moment") for c in "xyz"})
            out[f"/world{topic}/arrow"] = topics[f"{topic}/arrow"]
    if "/markers" in msgs:
        for ent in msgs["/markers"][0][1].entities:
            out[f"/world/{ent.id}"] = topics["/markers"]
    out["/log"] = topics["/log"]
    return out


@pytest.mark.parametrize("name", list(RUNS))
def test_recording_holds_every_entity_and_sample(converted, name):
    log_path, rrd = converted[name]
    log, rec = _mcap(log_path), _recording(rrd)
    expected = _expected_series(log)
    temporal = {path: len(e["time"]) for path, e in rec.items() if e["time"]}
    assert temporal == expected
    m = log["model"]
    epoch = int(log["meta"]["epoch_ns"])
    # every visible geom is drawn in its body
    for g in range(m.ngeom):
        if m.geom_group[g] > 2 or m.geom_rgba[g][3] == 0 and m.geom_matid[g] < 0:
            continue
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g])
        geom = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
        path = f"/world/{_safe(body)}/{_safe(geom)}" if m.geom_bodyid[g] else f"/world/{_safe(geom)}"
        assert any(c.split(":")[0] != "Transform3D" for c in rec[path]["static"]), path
    # the time series carry the logged values at the logged times
    for j, joint in enumerate(log["messages"]["/joint_states"][0][1].joints):
        series = rec[f"/joint_states/position/{_safe(joint.name)}"]
        times = [t - epoch for t, _ in log["messages"]["/joint_states"]]
        values = [msg.joints[j].position for _, msg in log["messages"]["/joint_states"]]
        assert series["time"] == times
        assert [v[0] for v in series["columns"]["Scalars:scalars"]] == values
    assert "TextDocument:text" in rec["/run"]["static"]
    texts = [v[0] for v in rec["/log"]["columns"]["TextLog:text"]]
    assert texts == [m.message for _, m in log["messages"]["/log"]]


def _qpos_of(model: mujoco.MjModel, joints: dict[str, float]) -> np.ndarray:
    """MuJoCo qpos of the logged joint states: the joint of each name; TAWE's study
    coordinates through its wrist split (hinges a, c, a, c) and exo angles."""
    if "q_RUD" in joints:
        a, c = split_wrist_rotation(joints["q_RUD"], joints["q_FE"])
        joints = {"wrist_rud1": a, "wrist_fe1": c, "wrist_rud2": a, "wrist_fe2": c} | {
            f"w{k}": joints[f"q_w{k}"] for k in range(1, 7)
        }
    qpos = model.qpos0.copy()
    assert model.njnt == len(joints)
    for name, value in joints.items():
        qpos[model.jnt_qposadr[model.joint(name).id]] = value
    return qpos


@pytest.mark.parametrize("name", list(RUNS))
def test_poses_are_mujoco_kinematics_of_the_logged_joint_states(converted, name):
    log_path, rrd = converted[name]
    log, rec = _mcap(log_path), _recording(rrd)
    m = log["model"]
    d = mujoco.MjData(m)
    epoch = int(log["meta"]["epoch_ns"])
    bodies = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, m.nbody)]
    poses = {}
    for b, body in enumerate(bodies, start=1):
        e = rec[f"/world/{_safe(body)}"]
        for i, t in enumerate(e["time"]):
            pos = np.array(e["columns"]["Transform3D:translation"][i][0])
            x, y, z, w = e["columns"]["Transform3D:quaternion"][i][0]
            poses.setdefault(t, {})[b] = (pos, np.array([w, x, y, z]))
    compared = 0
    moved = 0.0
    first_xpos = None
    for t_ns, msg in log["messages"]["/joint_states"]:
        d.qpos[:] = _qpos_of(m, {j.name: j.position for j in msg.joints})
        mujoco.mj_kinematics(m, d)
        logged = poses[t_ns - epoch]
        for b in range(1, m.nbody):
            pos, quat = logged[b]
            # Rerun stores poses in single precision
            np.testing.assert_allclose(pos, d.xpos[b], rtol=0, atol=2e-7 * (1 + np.abs(d.xpos[b]).max()))
            assert abs(abs(float(np.dot(quat, d.xquat[b]))) - 1.0) < 1e-6
        first_xpos = d.xpos.copy() if first_xpos is None else first_xpos
        moved = max(moved, float(np.abs(d.xpos - first_xpos).max()))
        compared += 1
    assert compared == len(log["messages"]["/joint_states"]) >= 50
    assert moved > 1e-3  # the bodies move: the comparison is not of one pose


def test_blueprint_has_the_foxglove_layout_panels(converted):
    log_path, rrd = converted["tawe"]
    config = layout_for_log(log_path)["configById"]
    titles = {panel["title"] for key, panel in config.items() if key.startswith("Plot!")}
    reader = rr.chunk.RrdReader(rrd)
    (blueprint,) = reader.blueprints()
    names = set()
    for chunk in reader.stream(store=blueprint).to_chunks():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:display_name" in batch.schema.names:
            names.update(v[0] for v in batch.column("ViewBlueprint:display_name").to_pylist())
    assert names - {"3D scene", "/log", "Run"} == titles
    assert {"Tracking error [rad]", "/interaction: force in the frame of imu2 [N]"} <= titles


def test_converting_twice_gives_the_same_content(converted, tmp_path):
    log_path, rrd = converted["arm4d"]
    again = tmp_path / "again.rrd"
    assert replay_main([str(log_path), "--rerun", str(again)]) == 0
    first, second = rr.chunk.RrdReader(rrd), rr.chunk.RrdReader(again)
    assert first.recordings() == second.recordings()  # the same recording id

    def content(reader) -> list:
        """(entity, time, component, value) of every cell: independent of how Rerun cut
        the data into chunks, without the row ids (time-based unique ids)."""
        cells = []
        for chunk in reader.stream().to_chunks():
            batch = chunk.to_record_batch()
            times = (
                batch.column("time").to_pylist() if "time" in batch.schema.names else [None] * batch.num_rows
            )
            for name in batch.schema.names:
                if ":" not in name:
                    continue
                for t, value in zip(times, batch.column(name).to_pylist(), strict=True):
                    if value is not None:
                        cells.append((chunk.entity_path, str(t), name, json.dumps(value)))
        return sorted(cells)

    a, b = content(first), content(second)
    assert len(a) > 1000 and a == b


def _error(capsys, argv) -> str:
    rc = replay_main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.startswith("replay: error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_bad_output_and_missing_sdk_are_one_line(converted, tmp_path, capsys, monkeypatch):
    log_path = tmp_path / "run.mcap"
    shutil.copy(converted["wam"][0], log_path)
    before = log_path.read_bytes()
    # exactly one of --video, --rerun, --rerun-spawn
    for argv in ([str(log_path)], [str(log_path), "--video", "a.mp4", "--rerun", "b.rrd"]):
        with pytest.raises(SystemExit) as exit_info:
            replay_main(argv)
        assert exit_info.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--rerun" in err, err
    assert "that is the input" in _error(capsys, [str(log_path), "--rerun", str(log_path)])
    assert log_path.read_bytes() == before
    assert "is a folder" in _error(capsys, [str(log_path), "--rerun", str(tmp_path)])
    assert "does not exist" in _error(capsys, [str(log_path), "--rerun", str(tmp_path / "no" / "x.rrd")])
    not_mcap = tmp_path / "notes.mcap"
    not_mcap.write_text("just text\n")
    assert "is not an MCAP file" in _error(capsys, [str(not_mcap), "--rerun", str(tmp_path / "x.rrd")])
    monkeypatch.setitem(sys.modules, "rerun", None)  # as if not installed
    err = _error(capsys, [str(log_path), "--rerun", str(tmp_path / "x.rrd")])
    assert 'pip install -e ".[rerun]"' in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.mcap", "run.mcap"]


def test_a_failure_while_writing_leaves_no_file(converted, tmp_path, monkeypatch):
    log_path = converted["wam"][0]

    def fail(rec, *args, **kwargs):
        rec.log("/partial", rr.TextDocument("half"), static=True)  # something reached the file
        raise RuntimeError("disk full")

    monkeypatch.setattr(rerun_export, "log_recording", fail)
    with pytest.raises(RuntimeError, match="disk full"):
        rerun_export.export_rerun(log_path, tmp_path / "out.rrd")
    assert list(tmp_path.iterdir()) == []


def test_spawn_streams_the_same_recording_to_the_viewer(converted, tmp_path, monkeypatch):
    """--rerun-spawn sends the recording and its blueprint to a spawned viewer; here the
    viewer is replaced by a file sink (no viewer process, no screen)."""
    log_path, rrd = converted["wam"]
    streamed = tmp_path / "streamed.rrd"
    calls = []

    def spawn(self, *, default_blueprint=None, **kwargs):
        calls.append(default_blueprint)
        self.save(streamed, default_blueprint=default_blueprint)

    monkeypatch.setattr(rr.RecordingStream, "spawn", spawn)
    assert replay_main([str(log_path), "--rerun-spawn"]) == 0
    assert len(calls) == 1 and calls[0] is not None
    assert sorted(_recording(streamed)) == sorted(_recording(rrd))
    assert len(rr.chunk.RrdReader(streamed).blueprints()) == 1

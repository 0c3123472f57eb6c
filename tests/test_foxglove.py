"""MCAP run logs (iorac_mj.logs.McapRecorder) read back with the mcap reader.

The expected values are computed here independently: message counts from the duration and
the rates, body poses from MuJoCo kinematics of the recorded joint angles, scene geometry
from the MJCF text of the test model.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
from _twolink import AdaptivePD, TwoLinkPlant, sine_reference, write_model
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

from iorac_mj.errors import ConfigError, SimulationError, UserError
from iorac_mj.logs import (
    DEFAULT_EPOCH_NS,
    LogSettings,
    McapRecorder,
    ReferencePointMarker,
    SiteMarkers,
)
from iorac_mj.paths import FOXGLOVE_DIR
from iorac_mj.sim import ArrayRecorder, simulate

DURATION = 2.0
H = 0.002
TRUE = np.array([1.5, -0.5])


def _run(folder: Path, name: str = "run.mcap", controller=None, duration=DURATION, extra=()):
    model_path = folder / "two_link.xml"
    if not model_path.exists():
        write_model(folder)
    plant = TwoLinkPlant(model_path)
    arrays = ArrayRecorder()
    mcap_rec = McapRecorder(
        folder / name,
        markers=[SiteMarkers(["v1", "v2", "v3"], connect=True), ReferencePointMarker("end")],
        model_path=model_path,
    )
    simulate(
        plant,
        controller or AdaptivePD(),
        sine_reference(duration),
        recorders=[arrays, mcap_rec, *extra],
        progress=False,
        true_parameters=TRUE,
        options={"seed": 3, "gains": np.array([1.0, 2.0])},
    )
    return folder / name, arrays.result(), plant


def _decoded(path: Path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(c.topic, s.name, m, msg) for s, c, m, msg in reader.iter_decoded_messages()]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mcap")
    path, arrays, plant = _run(folder)
    return path, arrays, plant, _decoded(path)


def test_file_is_valid_with_crcs_and_summary(run):
    path = run[0]
    with open(path, "rb") as f:  # full stream read, every CRC checked
        records = list(StreamReader(f, validate_crcs=True).records)
    n_messages = sum(isinstance(r, Message) for r in records)
    with open(path, "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == n_messages
    assert sum(summary.statistics.channel_message_counts.values()) == n_messages
    assert not list(path.parent.glob(".*partial"))


def test_schema_names_and_every_message_decodes(run):
    path, decoded = run[0], run[3]
    expected = {
        "/tf": "foxglove.FrameTransforms",
        "/scene": "foxglove.SceneUpdate",
        "/markers": "foxglove.SceneUpdate",
        "/joint_states": "foxglove.JointStates",
        "/reference": "foxglove.JointStates",
        "/control": "iorac_mj.ControlState",
        "/estimates": "iorac_mj.ParameterEstimates",
        "/log": "foxglove.Log",
    }
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}
    assert topics == expected
    assert all(ch.message_encoding == "protobuf" for ch in summary.channels.values())
    assert len(decoded) == summary.statistics.message_count
    for topic, schema, _, msg in decoded:
        assert schema == expected[topic] == msg.DESCRIPTOR.full_name


def test_message_counts_follow_duration_and_rates(run):
    decoded = run[3]
    counts: dict[str, int] = {}
    for topic, *_ in decoded:
        counts[topic] = counts.get(topic, 0) + 1
    n_steps = round(DURATION / H)
    assert counts["/tf"] == DURATION * 50 + 1  # t = 0, 0.02, ..., 2.0
    assert counts["/markers"] == DURATION * 50 + 1
    assert counts["/estimates"] == DURATION * 50 + 1
    assert counts["/scene"] == DURATION * 1 + 1
    assert counts["/joint_states"] == counts["/reference"] == counts["/control"] == n_steps // 2  # 250 Hz
    assert counts["/log"] == 3  # started, options, finished (every geom type is drawable)


def test_log_times_are_epoch_plus_sim_time_and_monotonic(run):
    decoded = run[3]
    last: dict[str, int] = {}
    for topic, _, m, msg in decoded:
        assert m.log_time >= last.get(topic, 0), topic
        last[topic] = m.log_time
        assert m.publish_time == m.log_time
        assert DEFAULT_EPOCH_NS <= m.log_time <= DEFAULT_EPOCH_NS + int(DURATION * 1e9)
        stamp = msg.timestamp if hasattr(msg, "timestamp") and msg.HasField("timestamp") else None
        if topic == "/tf":
            stamp = msg.transforms[0].timestamp
        if topic in ("/scene", "/markers"):
            stamp = msg.entities[0].timestamp
        assert stamp is not None, topic
        assert stamp.seconds * 1_000_000_000 + stamp.nanos == m.log_time, topic
    js_times = [m.log_time for t, _, m, _ in decoded if t == "/joint_states"]
    assert np.allclose(np.diff(js_times), 4_000_000)  # control period 4 ms
    assert js_times[0] == DEFAULT_EPOCH_NS + 2_000_000  # first tick at t = h


def test_transforms_reproduce_mujoco_poses(run):
    _, arrays, plant, decoded = run
    model = mujoco.MjModel.from_xml_path(str(plant.model_path))
    data = mujoco.MjData(model)
    tfs = [(m.log_time, msg) for t, _, m, msg in decoded if t == "/tf"]
    names = [model.body(b).name for b in range(1, model.nbody)]
    for log_time, msg in tfs[::17]:
        k = int(round((log_time - DEFAULT_EPOCH_NS) * 1e-9 / H))
        data.qpos[:] = arrays["q"][k]
        mujoco.mj_kinematics(model, data)
        assert [tf.child_frame_id for tf in msg.transforms] == names
        for b, tf in enumerate(msg.transforms, start=1):
            assert tf.parent_frame_id == "world"
            p = np.array([tf.translation.x, tf.translation.y, tf.translation.z])
            q_wxyz = np.array([tf.rotation.w, tf.rotation.x, tf.rotation.y, tf.rotation.z])
            np.testing.assert_allclose(p, data.xpos[b], atol=1e-12)
            np.testing.assert_allclose(q_wxyz, data.xquat[b], atol=1e-12)
    # the arm moved: the poses are not all the same
    z = [msg.transforms[1].translation.z for _, msg in tfs]
    assert np.ptp(z) > 0.05


def test_joint_states_control_and_estimates_match_the_run(run):
    _, arrays, _, decoded = run
    by_topic: dict[str, list] = {}
    for topic, _, m, msg in decoded:
        by_topic.setdefault(topic, []).append((int(round((m.log_time - DEFAULT_EPOCH_NS) * 1e-9 / H)), msg))
    for k, msg in by_topic["/joint_states"][::50]:
        assert [j.name for j in msg.joints] == ["j1", "j2"]
        np.testing.assert_allclose([j.position for j in msg.joints], arrays["q"][k], atol=0)
        np.testing.assert_allclose([j.velocity for j in msg.joints], arrays["qd"][k], atol=0)
        np.testing.assert_allclose([j.effort for j in msg.joints], arrays["u"][k], atol=0)
    for k, msg in by_topic["/reference"][::50]:
        np.testing.assert_allclose([j.position for j in msg.joints], arrays["ref"][k], atol=0)
        np.testing.assert_allclose([j.acceleration for j in msg.joints], arrays["ref_dd"][k], atol=0)
    for k, msg in by_topic["/control"][::50]:
        np.testing.assert_allclose(msg.tracking_error, arrays["q"][k] - arrays["ref"][k], atol=1e-15)
        np.testing.assert_allclose(msg.feedback_torque, arrays["u_feedback"][k], atol=0)
        e, ed = arrays["q"][k] - arrays["ref"][k], arrays["qd"][k] - arrays["ref_d"][k]
        assert msg.lyapunov == pytest.approx(0.5 * (ed @ ed + (np.array([30.0, 15.0]) * e) @ e))
        assert [d.name for d in msg.diagnostics] == ["xi[0]", "xi[1]"]
    est = by_topic["/estimates"]
    for k, msg in est[::10]:
        assert [p.name for p in msg.parameters] == ["g1", "g2"]
        np.testing.assert_allclose([p.estimate for p in msg.parameters], arrays["p_hat"][k], atol=0)
        np.testing.assert_allclose([p.true_value for p in msg.parameters], TRUE)
    assert np.ptp([msg.parameters[0].estimate for _, msg in est]) > 0  # the estimates moved


def _quat_apply(q_xyzw, v):
    x, y, z, w = q_xyzw
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.array([w, x, y, z]))
    return mat.reshape(3, 3) @ v


def test_scene_has_every_visual_geom_in_its_body_frame(run):
    decoded = run[3]
    scenes = [msg for t, _, _, msg in decoded if t == "/scene"]
    assert all([e.id for e in s.entities] == [e.id for e in scenes[0].entities] for s in scenes)
    ents = {e.id: e for e in scenes[0].entities}
    assert set(ents) == {"world", "link1", "link2"}
    assert all(e.frame_locked and e.frame_id == e.id for e in ents.values())
    world, link1, link2 = ents["world"], ents["link1"], ents["link2"]
    # plane (2 x 1 m half sizes -> 2 m square) and base cylinder r 0.05, half height 0.05
    assert [tuple(round(v, 9) for v in (c.size.x, c.size.y)) for c in world.cubes] == [(2.0, 2.0)]
    assert [(c.size.x, c.size.z) for c in world.cylinders] == [pytest.approx((0.1, 0.1))]
    # capsule fromto 0..0.3 along x, r 0.025: a cylinder of length 0.3 and caps at both ends;
    # the group-3 sphere is not drawn
    (cyl,) = link1.cylinders
    assert cyl.size.z == pytest.approx(0.3) and cyl.size.x == pytest.approx(0.05)
    caps = sorted(round(s.pose.position.x, 9) for s in link1.spheres)
    assert caps == [0.0, 0.3]
    assert (cyl.color.r, cyl.color.g, cyl.color.b) == pytest.approx((0.2, 0.3, 0.9))  # material colour
    # box half sizes 0.12 0.02 0.02 at x = 0.12
    (box,) = link2.cubes
    assert (box.size.x, box.size.y, box.pose.position.x) == pytest.approx((0.24, 0.04, 0.12))
    # the mesh: points in the primitive's pose must land on the MJCF vertices + geom pos
    (tri,) = link2.triangles
    o = tri.pose.orientation
    points = np.array(
        [
            _quat_apply((o.x, o.y, o.z, o.w), np.array([p.x, p.y, p.z]))
            + [tri.pose.position.x, tri.pose.position.y, tri.pose.position.z]
            for p in tri.points
        ]
    )
    mjcf = np.array([[0.10, 0, 0], [0.16, 0, 0], [0.10, 0.06, 0], [0.10, 0, 0.06]]) + [0.14, 0, 0]
    assert len(points) == 4 and len(tri.indices) == 12
    for v in mjcf:
        assert np.min(np.linalg.norm(points - v, axis=1)) < 1e-6  # mesh_vert is float32
    # ellipsoid + the three site markers; tetrahedron edges as one line list
    assert len(link2.spheres) == 4
    (edges,) = link2.lines
    assert len(edges.points) == 3 and len(edges.indices) == 6


def test_reference_marker_follows_the_reference(run):
    _, arrays, plant, decoded = run
    model = mujoco.MjModel.from_xml_path(str(plant.model_path))
    data = mujoco.MjData(model)
    site = model.site("end").id
    for t, _, m, msg in decoded[::7]:
        if t != "/markers":
            continue
        k = int(round((m.log_time - DEFAULT_EPOCH_NS) * 1e-9 / H))
        data.qpos[:] = arrays["ref"][k]
        mujoco.mj_kinematics(model, data)
        p = msg.entities[0].spheres[0].pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], data.site_xpos[site], atol=1e-12)


def test_log_messages_and_metadata(run):
    path, _, plant, decoded = run
    logs = [msg for t, _, _, msg in decoded if t == "/log"]
    assert "started" in logs[0].message and "two_link_test" in logs[0].message
    assert json.loads(logs[1].message.removeprefix("options: ")) == {"seed": 3, "gains": [1.0, 2.0]}
    assert logs[-1].message == "run finished" and logs[-1].level == 2  # INFO
    with open(path, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    run_meta = meta["iorac_mj.run"]
    assert run_meta["model_name"] == "two_link_test"
    assert Path(run_meta["model_path"]) == plant.model_path.resolve()
    assert json.loads(run_meta["body_names"]) == ["world", "link1", "link2"]


def test_a_big_scene_is_re_sent_less_often(tmp_path):
    plant = TwoLinkPlant(write_model(tmp_path))
    rec = McapRecorder(tmp_path / "big.mcap", scene_bytes_per_second=500.0)
    simulate(plant, AdaptivePD(), sine_reference(2.0), recorders=[rec], progress=False)
    decoded = _decoded(tmp_path / "big.mcap")
    scene = [msg for t, _, _, msg in decoded if t == "/scene"]
    size = scene[0].ByteSize()
    period = round(size / 500.0 / H) * H  # whole plant steps
    assert period > 1.0
    assert len(scene) == int(2.0 / period) + 1
    assert any("re-sent every" in msg.message and msg.level == 3 for t, _, _, msg in decoded if t == "/log")


def test_state_rate_keeps_every_nth_tick(tmp_path):
    plant = TwoLinkPlant(write_model(tmp_path))
    rec = McapRecorder(tmp_path / "slow.mcap", state_rate=50.0)
    simulate(plant, AdaptivePD(), sine_reference(1.0), recorders=[rec], progress=False)
    times = [m.log_time for t, _, m, _ in _decoded(tmp_path / "slow.mcap") if t == "/joint_states"]
    assert len(times) == 50  # 250 Hz ticks, every 5th kept
    assert np.allclose(np.diff(times), 20_000_000)


class _PlainPD(AdaptivePD):
    """No estimated parameters, no extras."""

    parameter_names = ()

    @property
    def parameters(self):
        return np.zeros(0)

    def compute(self, m, ref):
        out = super().compute(m, ref)
        out.extras = {}
        return out


def test_controller_without_parameters_or_lyapunov(tmp_path):
    plant = TwoLinkPlant(write_model(tmp_path))
    simulate(
        plant, _PlainPD(), sine_reference(0.2), recorders=[McapRecorder(tmp_path / "pd.mcap")], progress=False
    )
    decoded = _decoded(tmp_path / "pd.mcap")
    assert "/estimates" not in {t for t, *_ in decoded}
    control = [msg for t, _, _, msg in decoded if t == "/control"]
    # undefined: left out (explicit presence), never NaN
    assert control and all(not msg.HasField("lyapunov") and not msg.diagnostics for msg in control)


def test_estimates_without_true_values_leave_them_out(tmp_path):
    plant = TwoLinkPlant(write_model(tmp_path))
    simulate(
        plant,
        AdaptivePD(),
        sine_reference(0.2),
        recorders=[McapRecorder(tmp_path / "e.mcap")],
        progress=False,
    )
    est = [msg for t, _, _, msg in _decoded(tmp_path / "e.mcap") if t == "/estimates"]
    assert est and all(not p.HasField("true_value") for msg in est for p in msg.parameters)


def test_same_run_gives_byte_identical_file(tmp_path):
    a, _, _ = _run(tmp_path, "a.mcap", duration=0.5)
    b, _, _ = _run(tmp_path, "b.mcap", duration=0.5)
    assert hashlib.sha256(a.read_bytes()).digest() == hashlib.sha256(b.read_bytes()).digest()


def test_failed_run_leaves_a_valid_log_ending_with_the_error(tmp_path):
    with pytest.raises(SimulationError):
        _run(tmp_path, "fail.mcap", controller=AdaptivePD(blow_up_at=0.5))
    path = tmp_path / "fail.mcap"
    with open(path, "rb") as f:
        list(StreamReader(f, validate_crcs=True).records)
    decoded = _decoded(path)
    last_topic, _, last_m, last = decoded[-1]
    assert last_topic == "/log" and last.level == 4  # ERROR
    assert "simulation stopped" in last.message
    tf_times = [m.log_time for t, _, m, _ in decoded if t == "/tf"]
    assert tf_times[-1] <= last_m.log_time < DEFAULT_EPOCH_NS + int(0.6e9)
    assert not list(tmp_path.glob(".*partial"))


class _Interrupt:
    def start(self, info):
        pass

    def record(self, sample):
        if sample.t >= 0.3:
            raise KeyboardInterrupt

    def finish(self, ok, reason):
        pass


def test_interrupted_run_leaves_a_valid_log(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        _run(tmp_path, "int.mcap", extra=[_Interrupt()])
    decoded = _decoded(tmp_path / "int.mcap")
    assert decoded[-1][3].level == 4 and "interrupted" in decoded[-1][3].message


def test_bad_input_gives_one_line_errors_and_no_file(tmp_path):
    write_model(tmp_path)
    plant = TwoLinkPlant(tmp_path / "two_link.xml")
    ref = sine_reference(0.1)
    with pytest.raises(UserError, match="does not exist") as err:
        simulate(
            plant, AdaptivePD(), ref, recorders=[McapRecorder(tmp_path / "no" / "x.mcap")], progress=False
        )
    assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match="no site named 'tip_site'"):
        simulate(
            plant,
            AdaptivePD(),
            ref,
            progress=False,
            recorders=[McapRecorder(tmp_path / "x.mcap", markers=[SiteMarkers(["tip_site"])])],
        )
    for bad in ({"tf_rate": 0}, {"estimates_rate": -1.0}, {"state_rate": float("nan")}, {"scene_period": 0}):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            McapRecorder(tmp_path / "x.mcap", **bad)
        with pytest.raises(ConfigError, match=next(iter(bad))):  # the settings validate themselves
            LogSettings(**bad)
    with pytest.raises(ConfigError, match="compression must be one of"):
        LogSettings(compression="gzip")
    with pytest.raises(ConfigError, match="unknown argument.*tf_hz"):
        McapRecorder(tmp_path / "x.mcap", tf_hz=10)
    # a settings object and single fields as keywords: the keywords replace its fields
    rec = McapRecorder(
        tmp_path / "x.mcap", settings=LogSettings(tf_rate=25.0, batch_period=2.0), batch_period=1.0
    )
    assert (rec.settings.tf_rate, rec.settings.batch_period, rec.tf_rate) == (25.0, 1.0, 25.0)
    with pytest.raises(ConfigError, match="true_parameters"):
        simulate(
            plant,
            AdaptivePD(),
            ref,
            recorders=[McapRecorder(tmp_path / "x.mcap")],
            progress=False,
            true_parameters=[1.0, 2.0, 3.0],
        )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["two_link.xml"]


def test_layout_opens_3d_and_plots_of_logged_topics(run):
    layout = json.loads((FOXGLOVE_DIR / "iorac_layout.json").read_text())
    panels = layout["configById"]
    kinds = {pid.split("!")[0] for pid in panels}
    assert {"3D", "Plot"} <= kinds
    three_d = next(v for k, v in panels.items() if k.startswith("3D!"))
    assert three_d["followTf"] == "world"
    assert three_d["topics"]["/scene"]["visible"]
    logged = {t for t, *_ in run[3]}
    plot_topics = set()
    for pid, cfg in panels.items():
        if pid.startswith("Plot!"):
            for p in cfg["paths"]:
                plot_topics.add(re.match(r"(/[a-z_]+)", p["value"]).group(1))
    assert {"/joint_states", "/reference", "/control", "/estimates"} <= plot_topics
    assert plot_topics <= logged

    # every panel placed in the layout tree (or in a tab of a tab panel) exists
    def leaves(node):
        if isinstance(node, str):
            tabs = panels[node]["tabs"] if node.startswith("Tab!") else []
            return [node] + [leaf for tab in tabs for leaf in leaves(tab["layout"])]
        return leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)


# ---------------------------------------------------------------------------------------
# Bulk encoding (iorac_mj.logs.bulk) against protobuf's own serializer
# ---------------------------------------------------------------------------------------
def _columns_with_edge_values(rng, n):
    """Random doubles with exact zeros, negative zeros, NaN and infinities mixed in."""
    v = rng.normal(size=n)
    v[rng.random(n) < 0.2] = 0.0
    v[rng.random(n) < 0.1] = -0.0
    v[rng.random(n) < 0.05] = np.nan
    v[rng.random(n) < 0.05] = np.inf
    return v


def test_rows_encode_like_protobuf():
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
    from foxglove_schemas_protobuf.JointState_pb2 import JointState
    from foxglove_schemas_protobuf.JointStates_pb2 import JointStates

    from iorac_mj.logs import ControlState
    from iorac_mj.logs.bulk import Rows, timestamp_rows

    rng = np.random.default_rng(5)
    n = 300
    # nanoseconds with whole seconds (nanos = 0: left out) and every varint width
    t_ns = DEFAULT_EPOCH_NS + np.sort(rng.integers(0, 10**12, n))
    t_ns[::7] = (t_ns[::7] // 1_000_000_000) * 1_000_000_000
    t_ns[1::11] = (t_ns[1::11] // 1_000_000_000) * 1_000_000_000 + rng.integers(1, 128, len(t_ns[1::11]))
    names = ["a", "joint_b", "c" * 130]  # a name longer than 127 bytes: 2-byte length
    q, qd = _columns_with_edge_values(rng, (n, 3)), _columns_with_edge_values(rng, (n, 3))
    rows = Rows(n)
    rows.timestamp(1, t_ns)
    for j, name in enumerate(names):
        js = Rows(n)
        js.string(1, name)
        js.double(2, q[:, j], present=True)
        js.double(3, qd[:, j], present=True)
        rows.message(2, js)
    data, lens = rows.encode()
    ends = np.cumsum(lens)
    for i in range(n):
        sec, nsec = divmod(int(t_ns[i]), 1_000_000_000)
        msg = JointStates(
            joints=[JointState(name=nm, position=q[i, j], velocity=qd[i, j]) for j, nm in enumerate(names)]
        )
        msg.timestamp.seconds, msg.timestamp.nanos = sec, nsec
        assert data[ends[i] - lens[i] : ends[i]] == msg.SerializeToString(), i

    # implicit-presence doubles in sub-messages of varying length, one stamp shared
    xyz = _columns_with_edge_values(rng, (n, 3))
    stamp = timestamp_rows(t_ns)
    rows = Rows(n)
    for child in ("l1", "l2"):
        tf = Rows(n)
        tf.message(1, stamp)
        tf.string(2, "world")
        tf.string(3, child)
        tr = Rows(n)
        for c in range(3):
            tr.double(c + 1, xyz[:, c])
        tf.message(4, tr)
        rows.message(1, tf)
    data, lens = rows.encode()
    ends = np.cumsum(lens)
    for i in range(n):
        sec, nsec = divmod(int(t_ns[i]), 1_000_000_000)
        msg = FrameTransforms()
        for child in ("l1", "l2"):
            tf = FrameTransform(parent_frame_id="world", child_frame_id=child)
            tf.timestamp.seconds, tf.timestamp.nanos = sec, nsec
            tf.translation.x, tf.translation.y, tf.translation.z = xyz[i]
            tf.translation.SetInParent()
            msg.transforms.append(tf)
        assert data[ends[i] - lens[i] : ends[i]] == msg.SerializeToString(), i

    # packed repeated doubles, repeated strings, an optional value present on some rows
    err, fb = rng.normal(size=(n, 4)), _columns_with_edge_values(rng, (n, 2))
    lyap = rng.normal(size=n)
    defined = rng.random(n) < 0.6
    rows = Rows(n)
    rows.timestamp(1, t_ns)
    rows.strings(2, ["j1", "j2"])
    rows.packed_doubles(3, err)
    rows.packed_doubles(4, fb)
    rows.packed_doubles(5, np.zeros((n, 0)))  # empty: left out
    rows.double(7, lyap, present=defined)
    data, lens = rows.encode()
    ends = np.cumsum(lens)
    for i in range(n):
        sec, nsec = divmod(int(t_ns[i]), 1_000_000_000)
        msg = ControlState(joint_names=["j1", "j2"], tracking_error=err[i], feedback_torque=fb[i])
        msg.timestamp.seconds, msg.timestamp.nanos = sec, nsec
        if defined[i]:
            msg.lyapunov = lyap[i]
        assert data[ends[i] - lens[i] : ends[i]] == msg.SerializeToString(), i


def test_bulk_writer_file_reads_back_with_indexes_and_crcs(tmp_path):
    from mcap.records import Chunk, MessageIndex

    from iorac_mj.logs.bulk import BulkMcapWriter, Rows, message_records, message_records_of

    rng = np.random.default_rng(2)
    path = tmp_path / "bulk.mcap"
    expected: dict[str, list[tuple[int, bytes]]] = {"/a": [], "/b": []}
    with open(path, "wb") as f:
        w = BulkMcapWriter(f, background=True)
        w.start(library="test")
        sid = w.register_schema("raw", "", b"")
        ca, cb = w.register_channel("/a", "raw", sid), w.register_channel("/b", "raw", sid)
        w.add_metadata("m", {"k": "v"})
        w.add_attachment("x.bin", "application/octet-stream", b"\x00\x01", log_time=1, create_time=1)
        seq_a = 0
        for batch in range(6):
            n = int(rng.integers(1, 40))
            times = 10_000 * batch + np.sort(rng.integers(0, 10_000, n))
            rows = Rows(n)
            rows.double(1, rng.normal(size=n))
            rows.varint(2, rng.integers(0, 300, n))
            part_a = message_records(ca, times, seq_a + np.arange(n), rows)
            data, lens = rows.encode()
            ends = np.cumsum(lens)
            expected["/a"] += [(int(t), data[e - ln : e]) for t, e, ln in zip(times, ends, lens, strict=True)]
            seq_a += n
            payloads = [bytes([batch]) * int(k) for k in range(1, 4)]
            t_b = [10_000 * batch + 5, 10_000 * batch + 1, 10_000 * batch + 9]  # out of order
            part_b = message_records_of(cb, t_b, [3 * batch, 3 * batch + 1, 3 * batch + 2], payloads)
            expected["/b"] += sorted(zip(t_b, payloads, strict=True))
            w.write_chunk([part_b, part_a])
        w.finish()
    with open(path, "rb") as f:  # every record and CRC in file order
        records = list(StreamReader(f, validate_crcs=True, emit_chunks=True).records)
    assert sum(isinstance(r, Chunk) for r in records) == 6
    assert sum(isinstance(r, MessageIndex) for r in records) == 12
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        got = {"/a": [], "/b": []}
        for _, ch, m in reader.iter_messages(log_time_order=True):
            got[ch.topic].append((m.log_time, m.data))
            assert m.publish_time == m.log_time
        assert [a.name for a in reader.iter_attachments()] == ["x.bin"]
        assert {m.name: m.metadata for m in reader.iter_metadata()} == {"m": {"k": "v"}}
    assert got == expected
    assert summary.statistics.message_count == len(expected["/a"]) + len(expected["/b"])
    assert summary.statistics.channel_message_counts == {ca: len(expected["/a"]), cb: len(expected["/b"])}


def test_log_read_from_shared_arrays_equals_the_standalone_log(tmp_path):
    """The log encoded from the study's ArrayRecorder (share_arrays) and the one a recorder
    records alone are the same bytes; batches of 0.3 s give several chunks."""
    from iorac_mj.interfaces import share_arrays

    write_model(tmp_path)
    paths = []
    for name, shared in (("alone.mcap", False), ("shared.mcap", True)):
        plant = TwoLinkPlant(tmp_path / "two_link.xml")
        arrays = ArrayRecorder(extras=("lyapunov",))
        rec = McapRecorder(tmp_path / name, markers=[ReferencePointMarker("end")], batch_period=0.3)
        recorders = share_arrays(arrays, [rec]) if shared else [arrays, rec]
        simulate(
            plant,
            AdaptivePD(),
            sine_reference(1.0),
            recorders=recorders,
            progress=False,
            true_parameters=TRUE,
        )
        paths.append(tmp_path / name)
    a, b = (p.read_bytes() for p in paths)
    assert a == b
    with open(paths[0], "rb") as f:
        assert make_reader(f).get_summary().statistics.chunk_count == 4  # 1.0 s in batches of 0.3 s


class _Boom:
    """A recorder that raises an ordinary exception at t >= 0.7 s."""

    def start(self, info):
        pass

    def record(self, sample):
        if sample.t >= 0.7:
            raise RuntimeError("disk on fire")

    def finish(self, ok, reason):
        pass


def test_exception_mid_run_leaves_the_batches_so_far_and_the_error(tmp_path):
    write_model(tmp_path)
    plant = TwoLinkPlant(tmp_path / "two_link.xml")
    rec = McapRecorder(tmp_path / "boom.mcap", batch_period=0.2)
    with pytest.raises(RuntimeError, match="disk on fire"):
        simulate(plant, AdaptivePD(), sine_reference(2.0), recorders=[rec, _Boom()], progress=False)
    path = tmp_path / "boom.mcap"
    with open(path, "rb") as f:
        list(StreamReader(f, validate_crcs=True).records)
    decoded = _decoded(path)
    last = decoded[-1][3]
    assert decoded[-1][0] == "/log" and last.level == 4 and "RuntimeError: disk on fire" in last.message
    # every sample the recorder saw (t = 0 .. 0.7 s) is in the log, nothing after
    tf_t = [(m.log_time - DEFAULT_EPOCH_NS) * 1e-9 for t, _, m, _ in decoded if t == "/tf"]
    assert len(tf_t) == 36 and tf_t[-1] == pytest.approx(0.7)
    js = [m for t, _, m, _ in decoded if t == "/joint_states"]
    assert len(js) == round(0.7 / H) // 2
    assert not list(tmp_path.glob(".*partial"))


def test_log_carries_its_model_options_seed_and_versions(run, tmp_path):
    """The MJCF and files attached compile, away from the checkout and the model file, into
    the simulated model."""
    import shutil

    from iorac_mj.logs import MODEL_FILES_PREFIX, MODEL_XML_ATTACHMENT
    from iorac_mj.logs.model_archive import ModelArchive, compile_archive, model_differences

    path, _, plant, _ = run
    moved = tmp_path / "elsewhere" / "copy.mcap"
    moved.parent.mkdir()
    shutil.copy(path, moved)
    with open(moved, "rb") as f:
        reader = make_reader(f)
        atts = {a.name: a.data for a in reader.iter_attachments()}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}["iorac_mj.run"]
    assert meta["model_attachment"] == MODEL_XML_ATTACHMENT and meta["model_check"] == ""
    files = {k.removeprefix(MODEL_FILES_PREFIX): v for k, v in atts.items() if k != MODEL_XML_ATTACHMENT}
    model = compile_archive(ModelArchive(atts[MODEL_XML_ATTACHMENT].decode(), files))
    assert model_differences(model, plant.model) == []
    assert json.loads(meta["options"]) == {"seed": 3, "gains": [1.0, 2.0]} and meta["seed"] == "3"
    versions = json.loads(meta["versions"])
    assert versions["mujoco"] == mujoco.__version__ and versions["numpy"] == np.__version__


def test_batches_shrink_to_the_chunk_size(tmp_path):
    """After the first batch (batch_period), each is as long as chunk_bytes allows at the
    bytes per sample so far: chunks near that size, and the same file twice."""
    write_model(tmp_path)
    sizes = []
    for name in ("a.mcap", "b.mcap"):
        rec = McapRecorder(tmp_path / name, batch_period=0.5, chunk_bytes=20_000)
        simulate(
            TwoLinkPlant(tmp_path / "two_link.xml"),
            AdaptivePD(),
            sine_reference(2.0),
            recorders=[rec],
            progress=False,
        )
        with open(tmp_path / name, "rb") as f:
            sizes.append([c.uncompressed_size for c in make_reader(f).get_summary().chunk_indexes])
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()
    first, *rest, last = sizes[0]
    assert first > 40_000  # 0.5 s of messages
    assert rest and all(15_000 < s < 25_000 for s in rest)
    assert last < 25_000


def test_wrench_arrows_follow_their_source_and_site(tmp_path):
    """A WrenchArrow's /wrench messages are its source's values (none where it gives None);
    its arrow starts at the site and points along the force in the world frame."""
    from iorac_mj.logs import Wrench, WrenchArrow

    def source(sample):
        if sample.index % 20 == 10:  # every other /tf sample: nothing
            return None
        q = sample.q
        return np.array([3.0 * np.sin(q[0]), -2.0, 4.0 * q[1], 0.1, -0.2 * q[0], 0.0])

    write_model(tmp_path)
    plant = TwoLinkPlant(tmp_path / "two_link.xml")
    arrays = ArrayRecorder()
    rec = McapRecorder(
        tmp_path / "w.mcap", markers=[WrenchArrow("end", source, topic="/wrench")], batch_period=0.4
    )
    simulate(plant, AdaptivePD(), sine_reference(1.0), recorders=[arrays, rec], progress=False)
    q = arrays.result()["q"]
    decoded = _decoded(tmp_path / "w.mcap")
    wrenches = [(m, msg) for t, _, m, msg in decoded if t == "/wrench"]
    arrows = [(m, msg) for t, _, m, msg in decoded if t == "/wrench/arrow"]
    assert len(wrenches) == len(arrows) == 26  # t = 0, 0.04, ..., 1.0 (of the 51 /tf samples)
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "two_link.xml"))
    data = mujoco.MjData(model)
    site = model.site("end").id
    for (m, w), (m2, arrow) in zip(wrenches, arrows, strict=True):
        assert m.log_time == m2.log_time
        k = int(round((m.log_time - DEFAULT_EPOCH_NS) * 1e-9 / H))
        assert k % 20 == 0
        expected = np.array([3.0 * np.sin(q[k, 0]), -2.0, 4.0 * q[k, 1], 0.1, -0.2 * q[k, 0], 0.0])
        got = [w.force_x, w.force_y, w.force_z, w.moment_x, w.moment_y, w.moment_z]
        np.testing.assert_array_equal(got, expected)
        again = Wrench(frame_id="end", force_x=got[0], force_y=got[1], force_z=got[2])
        again.moment_x, again.moment_y, again.moment_z = got[3:]
        again.timestamp.seconds, again.timestamp.nanos = w.timestamp.seconds, w.timestamp.nanos
        assert again.SerializeToString() == w.SerializeToString()
        data.qpos[:] = q[k]
        mujoco.mj_kinematics(model, data)
        force = data.site_xmat[site].reshape(3, 3) @ expected[:3]
        (ent,) = arrow.entities
        (a,) = ent.arrows
        p, o = a.pose.position, a.pose.orientation
        np.testing.assert_allclose([p.x, p.y, p.z], data.site_xpos[site], atol=1e-12)
        np.testing.assert_allclose(
            _quat_apply((o.x, o.y, o.z, o.w), [1.0, 0, 0]), force / np.linalg.norm(force), atol=1e-12
        )
        assert a.shaft_length + a.head_length == pytest.approx(0.02 * np.linalg.norm(force))

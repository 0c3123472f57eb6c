"""The Foxglove layout written beside every log (iorac_mj.layout): every panel's topic and
every plot path resolves against the messages of that log, read back with the mcap reader
(the path resolver here is independent of the generator)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from _study_logs import study_logs  # noqa: F401  (fixture)
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from iorac_mj.layout import layout_for_log, layout_path_for
from iorac_mj.paths import FOXGLOVE_DIR

PATH = re.compile(r"(/[A-Za-z_]+)((?:\.[A-Za-z_]+|\[\d+\])+)")


def _messages(log: Path) -> dict[str, list]:
    with open(log, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        out: dict[str, list] = {}
        for _, channel, _, msg in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append(msg)
    return out


def _resolve(msg, accessors: str):
    """The value at ``accessors`` (``.field`` and ``[index]``) or a reason it is missing."""
    obj = msg
    for name, index in re.findall(r"\.([A-Za-z_]+)|\[(\d+)\]", accessors):
        if name:
            fields = obj.DESCRIPTOR.fields_by_name
            if name not in fields:
                return None, f"no field {name}"
            field = fields[name]
            if not field.is_repeated and field.has_presence and not obj.HasField(name):
                return None, f"{name} is not set"
            obj = getattr(obj, name)
        else:
            if int(index) >= len(obj):
                return None, f"index {index} of {len(obj)}"
            obj = obj[int(index)]
    return obj, None


def _panels(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])


def _check_layout(layout: dict, messages: dict[str, list]) -> int:
    """Every panel placed exists (tabs included), every topic and plot path resolves on
    the first, a middle and the last message of its topic; returns the number of paths."""
    config = layout["configById"]
    placed = _panels(layout["layout"])
    for pid in list(placed):
        if pid.startswith("Tab!"):
            for tab in config[pid]["tabs"]:
                placed += _panels(tab["layout"])
    assert sorted(placed) == sorted(config)
    n_paths = 0
    for pid, cfg in config.items():
        if pid.startswith("3D!"):
            assert set(cfg["topics"]) <= set(messages), pid
            assert cfg["followTf"] == "world"
        if pid.startswith("RosOut!"):
            assert cfg["topicToRender"] in messages
        if pid.startswith("Plot!"):
            assert cfg["paths"], pid
            for series in cfg["paths"]:
                m = PATH.fullmatch(series["value"])
                assert m, series["value"]
                topic, accessors = m.groups()
                assert topic in messages, f"{pid}: {series['value']}: no topic {topic}"
                msgs = messages[topic]
                for msg in (msgs[0], msgs[len(msgs) // 2], msgs[-1]):
                    value, why = _resolve(msg, accessors)
                    assert why is None, f"{pid}: {series['value']}: {why}"
                    assert isinstance(value, float) and math.isfinite(value), series["value"]
                n_paths += 1
    return n_paths


@pytest.mark.parametrize("name", ["arm4d_link34", "tawe_no_wki", "tawe_wki", "wam"])
def test_every_layout_path_resolves_against_its_log(study_logs, name):  # noqa: F811
    log, arrays, rec = study_logs[name]
    layout_file = layout_path_for(log)
    assert rec.outputs() == [log, layout_file]
    layout = json.loads(layout_file.read_text())
    assert layout == layout_for_log(log)  # the file is the layout of that log
    messages = _messages(log)
    n_paths = _check_layout(layout, messages)
    config = layout["configById"]
    # every joint, every estimate (with its true value where known) is plotted
    js = messages["/joint_states"][0]
    joint_paths = {p["value"] for p in config["Plot!joints"]["paths"]} | {
        p["value"] for p in config.get("Plot!coordinates", {"paths": []})["paths"]
    }
    assert {f"/joint_states.joints[{j}].position" for j in range(len(js.joints))} <= joint_paths
    est_paths = {p["value"] for k, c in config.items() if k.startswith("Plot!estimates") for p in c["paths"]}
    if "/estimates" in messages:
        params = messages["/estimates"][0].parameters
        assert {f"/estimates.parameters[{i}].estimate" for i in range(len(params))} <= est_paths
        true_known = [i for i, p in enumerate(params) if p.HasField("true_value")]
        assert {f"/estimates.parameters[{i}].true_value" for i in true_known} <= est_paths
    else:
        assert not est_paths
    assert n_paths >= len(js.joints) + 2


def test_logs_hold_what_their_robot_has(study_logs):  # noqa: F811
    topics = {name: set(_messages(log)) for name, (log, _, _) in study_logs.items()}
    assert "/markers" in topics["arm4d_link34"] and "/markers" in topics["wam"]
    assert "/markers" not in topics["tawe_no_wki"] and "/markers" not in topics["tawe_wki"]
    assert "/estimates" not in topics["wam"]
    for name in ("tawe_no_wki", "tawe_wki"):  # the interaction wrench: plotted and drawn
        assert {"/interaction", "/interaction/arrow"} <= topics[name]
        config = json.loads(layout_path_for(study_logs[name][0]).read_text())["configById"]
        assert {"Plot!interaction_force", "Plot!interaction_moment"} <= set(config)
        assert set(config["3D!scene"]["topics"]) == {"/scene", "/interaction/arrow"}
    # WAM's controller defines no Lyapunov value: left out of every message, never NaN;
    # IO-RAC's is in every message and finite
    wam = _messages(study_logs["wam"][0])["/control"]
    assert not any(msg.HasField("lyapunov") for msg in wam)
    arm = _messages(study_logs["arm4d_link34"][0])["/control"]
    assert all(msg.HasField("lyapunov") and math.isfinite(msg.lyapunov) for msg in arm)
    for name in ("wam", "arm4d_link34"):
        layout = json.loads(layout_path_for(study_logs[name][0]).read_text())
        assert ("Plot!lyapunov" in layout["configById"]) == (name != "wam")


@pytest.mark.parametrize("name", ["tawe_no_wki", "tawe_wki"])
def test_tawe_control_has_the_tracking_error_in_the_study_coordinates(study_logs, name):  # noqa: F811
    log, arrays, _ = study_logs[name]
    messages = _messages(log)
    ref = messages["/reference"]
    assert [j.name for j in ref[0].joints] == ["q_RUD", "q_FE"]
    names = list(arrays["coordinate_names"]) if "coordinate_names" in arrays else None
    for js, r, ctl in list(zip(messages["/joint_states"], ref, messages["/control"], strict=True))[::25]:
        stamps = {(m.timestamp.seconds, m.timestamp.nanos) for m in (js, r, ctl)}
        assert len(stamps) == 1
        q = {j.name: j.position for j in js.joints}
        expected = [q["q_RUD"] - r.joints[0].position, q["q_FE"] - r.joints[1].position]
        assert list(ctl.tracking_error) == pytest.approx(expected, abs=1e-15)
    if names is not None:
        assert names[:2] == ["q_RUD", "q_FE"]
    # and against the run's own arrays: (q_RUD, q_FE) - r at the ticks
    k = np.arange(1, len(arrays["ref"]), 2)[: len(messages["/control"])]
    err = np.array([list(m.tracking_error) for m in messages["/control"]])
    np.testing.assert_allclose(err, arrays["q"][k, :2] - arrays["ref"][k], atol=1e-15)


def test_shipped_layout_is_the_arm4d_layout(study_logs):  # noqa: F811
    log = study_logs["arm4d_link34"][0]
    shipped = json.loads((FOXGLOVE_DIR / "iorac_layout.json").read_text())
    _check_layout(shipped, _messages(log))
    assert shipped == layout_for_log(log)


def test_diagnostic_plots_pair_estimates_with_their_true_values():
    """The viewers' grouping of /control's diagnostics (the Foxglove layout and the Rerun
    blueprint share it): vector entries together, ``<kind>_<x>`` with ``true_<x>``, the
    tracking error only where it has no plot of its own, a true value without its estimate
    on its own."""
    from iorac_mj.logs.schemas import diagnostic_plots

    names = ["wki_q[0]", "wki_q[1]", "true_q[0]", "true_q[1]", "xi[0]", "tracking_error[0]", "true_c", "lyap"]
    assert diagnostic_plots(names, tracking_error_plotted=True) == [
        ("wki_q and true_q", "wki_q", [0, 1, 2, 3]),
        ("xi", "xi", [4]),
        ("true_c", "true_c", [6]),
        ("lyap", "lyap", [7]),
    ]
    titles = [title for title, _, _ in diagnostic_plots(names, tracking_error_plotted=False)]
    assert titles == ["wki_q and true_q", "xi", "tracking_error", "true_c", "lyap"]

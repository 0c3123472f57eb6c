"""Foxglove layouts made for one run log: every panel shows what that log holds.

:func:`layout_for_log` reads a log's summary (its topics and message counts), its run
metadata and the first message of each topic (joint names, the length of every vector,
which optional values are defined, the estimates and the controller's diagnostics), and
returns a layout (Foxglove's layout JSON: ``configById`` and a mosaic ``layout`` tree):

* left: the 3D panel following ``world`` (``/scene`` and, when logged, ``/markers``) above
  the ``/log`` panel;
* right, in tabs: *Tracking* (joint angles against the reference, measured coordinates
  without a reference, tracking error, feedback torque, controller input, the Lyapunov
  value when the controller defines one), *Estimates* (every estimate with its true value
  when known, a few per plot) and *Diagnostics* (the controller's other extras, an
  estimate ``<name>_<x>`` plotted with its true value ``true_<x>``) and *Interaction*
  (every wrench topic: force and moment in their site's frame, e.g. TAWE's hand).

Every plot path is a message path into a topic the log has (``/control.tracking_error[0]``,
``/joint_states.joints[2].position``, ...), written only when the first message has that
element. :func:`write_layout` writes ``<log stem>.layout.json`` beside the log (the
experiments do so for every log; *Layout → Import from file…* in Foxglove).
"""

from __future__ import annotations

import json
import os
import re
import struct
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from iorac_mj.errors import UserError

__all__ = ["layout_for_log", "layout_path_for", "write_layout"]

#: most estimates per plot (the estimates are spread evenly over as few plots as that allows)
ESTIMATES_PER_PLOT = 12


def layout_path_for(log_path: str | os.PathLike) -> Path:
    """``<folder>/<stem>.layout.json`` for ``<folder>/<stem>.mcap``."""
    path = Path(log_path)
    return path.with_name(f"{path.stem}.layout.json")


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    if compression == "":
        return data
    raise ValueError(f"unknown chunk compression {compression!r}")


def _first_messages(path: Path) -> tuple[dict[str, int], dict[str, str], dict[str, Any]]:
    """The message count and schema name of every topic, and the first message of each
    (decoded; not of the 3D scene topics), found
    through the summary's chunk and message indexes (one chunk is read per topic at most,
    not the whole log)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise UserError(f"{path} has no summary (an unfinished log?)")
            counts = summary.statistics.channel_message_counts
            topics = {ch.topic: counts.get(cid, 0) for cid, ch in summary.channels.items()}
            schemas = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}
            chunks = sorted(summary.chunk_indexes, key=lambda c: (c.message_start_time, c.chunk_start_offset))
            factory = DecoderFactory()
            cache: dict[int, bytes] = {}
            first: dict[str, Any] = {}
            for cid, channel in summary.channels.items():
                if not counts.get(cid) or schemas[channel.topic] == "foxglove.SceneUpdate":
                    continue  # scenes and markers: only their topic matters here
                index = next((c for c in chunks if cid in c.message_index_offsets), None)
                if index is None:
                    continue
                f.seek(index.message_index_offsets[cid])
                _, length = struct.unpack("<BQ", f.read(9))
                body = f.read(length)
                _, offset = struct.unpack_from("<QQ", body, 6)  # the first entry
                if index.chunk_start_offset not in cache:
                    f.seek(index.chunk_start_offset + 9)
                    head = f.read(8 + 8 + 8 + 4 + 4)
                    size = struct.unpack_from("<Q", head, 16)[0]
                    name_len = struct.unpack_from("<I", head, 28)[0]
                    compression = f.read(name_len).decode()
                    (data_len,) = struct.unpack("<Q", f.read(8))
                    cache[index.chunk_start_offset] = _decompress(compression, f.read(data_len), size)
                raw = cache[index.chunk_start_offset]
                (record_len,) = struct.unpack_from("<Q", raw, offset + 1)
                data = raw[offset + 9 + 22 : offset + 9 + record_len]
                decoder = factory.decoder_for(channel.message_encoding, summary.schemas[channel.schema_id])
                first[channel.topic] = decoder(data)
    except UserError:
        raise
    except (McapError, OSError, ValueError, KeyError, EOFError, struct.error) as exc:
        raise UserError(f"cannot read the log {path}: {type(exc).__name__}: {exc}") from None
    return topics, schemas, first


def _series(path: str, label: str) -> dict[str, Any]:
    return {"value": path, "enabled": True, "timestampMethod": "receiveTime", "label": label}


def _plot(title: str, series: Sequence[dict[str, Any]]) -> dict[str, Any]:
    return {
        "title": title,
        "paths": list(series),
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "showLegend": True,
        "legendDisplay": "floating",
        "showPlotValuesInLegend": False,
        "isSynced": True,
        "xAxisVal": "timestamp",
        "sidebarDimension": 240,
    }


def _stack(ids: Sequence[str], direction: str = "column") -> Any:
    """A mosaic tree holding ``ids`` in equal parts along ``direction``."""
    if len(ids) == 1:
        return ids[0]
    half = len(ids) // 2
    return {
        "direction": direction,
        "first": _stack(ids[:half], direction),
        "second": _stack(ids[half:], direction),
        "splitPercentage": round(100.0 * half / len(ids), 3),
    }


def _grid(ids: Sequence[str]) -> Any:
    """Up to three plots in a column, more in two columns."""
    if len(ids) <= 3:
        return _stack(ids)
    half = (len(ids) + 1) // 2
    return {
        "direction": "row",
        "first": _stack(ids[:half]),
        "second": _stack(ids[half:]),
        "splitPercentage": 50,
    }


def _three_d(topics: dict[str, int], schemas: dict[str, str], first: dict[str, Any]) -> dict[str, Any]:
    target, distance = [0.0, 0.0, 0.3], 1.8
    tf = first.get("/tf")
    if tf is not None and len(tf.transforms):
        pts = [(t.translation.x, t.translation.y, t.translation.z) for t in tf.transforms]
        lo = [min(p[i] for p in pts) for i in range(3)]
        hi = [max(p[i] for p in pts) for i in range(3)]
        target = [round(0.5 * (a + b), 4) for a, b in zip(lo, hi, strict=True)]
        extent = max(max(b - a for a, b in zip(lo, hi, strict=True)), 0.2)
        distance = round(3.0 * extent, 3)
    shown = {t: {"visible": True} for t, n in topics.items() if n and schemas[t] == "foxglove.SceneUpdate"}
    return {
        "cameraState": {
            "distance": distance,
            "perspective": True,
            "phi": 60,
            "thetaOffset": 45,
            "fovy": 45,
            "near": 0.01,
            "far": 100,
            "target": target,
            "targetOffset": [0, 0, 0],
            "targetOrientation": [0, 0, 0, 1],
        },
        "followMode": "follow-none",
        "followTf": "world",
        "scene": {"transforms": {"showLabel": False, "axisScale": 0.4}},
        "transforms": {},
        "topics": shown,
        "layers": {
            "grid": {
                "layerId": "foxglove.Grid",
                "instanceId": "grid",
                "label": "Grid (1 m, z = 0)",
                "visible": True,
                "frameLocked": True,
                "frameId": "world",
                "size": 2,
                "divisions": 20,
                "lineWidth": 1,
                "color": "#248eff80",
                "position": [0, 0, 0],
                "rotation": [0, 0, 0],
                "order": 1,
            }
        },
    }


def _tracking_plots(first: dict[str, Any]) -> dict[str, dict[str, Any]]:
    plots: dict[str, dict[str, Any]] = {}
    js, ref, ctl = first.get("/joint_states"), first.get("/reference"), first.get("/control")
    joints = [j.name for j in js.joints] if js is not None else []
    refs = [j.name for j in ref.joints] if ref is not None else []
    if joints or refs:
        series, matched = [], set()
        for name in refs:
            if name in joints:
                j = joints.index(name)
                matched.add(j)
                series.append(_series(f"/joint_states.joints[{j}].position", name))
        if not matched:  # the reference has its own coordinates: plot all of both
            series = [_series(f"/joint_states.joints[{j}].position", n) for j, n in enumerate(joints)]
        series += [_series(f"/reference.joints[{i}].position", f"{n} reference") for i, n in enumerate(refs)]
        plots["Plot!joints"] = _plot("Joint angles q and reference r [rad]", series)
        rest = [j for j in range(len(joints)) if j not in matched] if matched else []
        if rest:
            plots["Plot!coordinates"] = _plot(
                "Measured coordinates without a reference [rad]",
                [_series(f"/joint_states.joints[{j}].position", joints[j]) for j in rest],
            )
    if ctl is not None:
        n_err = len(ctl.tracking_error)
        if n_err:
            names = (
                refs
                if len(refs) == n_err
                else joints
                if len(joints) == n_err
                else [str(i) for i in range(n_err)]
            )
            plots["Plot!error"] = _plot(
                "Tracking error [rad]",
                [_series(f"/control.tracking_error[{i}]", f"e {names[i]}") for i in range(n_err)],
            )
        if len(ctl.feedback_torque):
            plots["Plot!torque"] = _plot(
                "Feedback torque [N m]",
                [
                    _series(f"/control.feedback_torque[{i}]", f"u_fb{i}")
                    for i in range(len(ctl.feedback_torque))
                ],
            )
        if len(ctl.input):
            plots["Plot!input"] = _plot(
                "Controller input u [N m]",
                [_series(f"/control.input[{i}]", f"u{i}") for i in range(len(ctl.input))],
            )
        if ctl.HasField("lyapunov"):
            plots["Plot!lyapunov"] = _plot("Lyapunov value", [_series("/control.lyapunov", "V")])
    return plots


def _estimate_plots(first: dict[str, Any]) -> dict[str, dict[str, Any]]:
    est = first.get("/estimates")
    if est is None or not len(est.parameters):
        return {}
    plots = {}
    params = list(est.parameters)
    n_plots = -(-len(params) // ESTIMATES_PER_PLOT)
    per_plot = -(-len(params) // n_plots)  # as even as possible
    for start in range(0, len(params), per_plot):
        part = range(start, min(start + per_plot, len(params)))
        series = [_series(f"/estimates.parameters[{i}].estimate", params[i].name) for i in part]
        series += [
            _series(f"/estimates.parameters[{i}].true_value", f"{params[i].name} true")
            for i in part
            if params[i].HasField("true_value")
        ]
        title = f"Parameter estimates {part.start + 1}-{part.stop} of {len(params)}"
        if any(params[i].HasField("true_value") for i in part):
            title += " and true values"
        plots[f"Plot!estimates{start // per_plot + 1}"] = _plot(title, series)
    return plots


def _diagnostic_plots(first: dict[str, Any]) -> dict[str, dict[str, Any]]:
    ctl = first.get("/control")
    if ctl is None or not len(ctl.diagnostics):
        return {}
    from iorac_mj.logs.schemas import diagnostic_plots

    names = [item.name for item in ctl.diagnostics]
    plots = {}
    for title, base, indices in diagnostic_plots(names, tracking_error_plotted=bool(len(ctl.tracking_error))):
        series = [_series(f"/control.diagnostics[{i}].value", names[i]) for i in indices]
        safe = re.sub(r"[^A-Za-z0-9_]", "_", base)
        plots[f"Plot!diag_{safe}"] = _plot(title, series)
    return plots


def _wrench_plots(first: dict[str, Any]) -> dict[str, dict[str, Any]]:
    plots = {}
    for topic, msg in first.items():
        if msg.DESCRIPTOR.full_name != "iorac_mj.Wrench":
            continue
        safe = re.sub(r"[^A-Za-z0-9_]", "_", topic.strip("/"))
        frame = msg.frame_id or "its site"
        for quantity, unit in (("force", "N"), ("moment", "N m")):
            plots[f"Plot!{safe}_{quantity}"] = _plot(
                f"{topic}: {quantity} in the frame of {frame} [{unit}]",
                [_series(f"{topic}.{quantity}_{c}", f"{quantity} {c}") for c in "xyz"],
            )
    return plots


def layout_for_log(path: str | os.PathLike) -> dict[str, Any]:
    """The Foxglove layout of the log at ``path`` (see the module docstring).

    Raises:
        UserError: the file is not a readable, finished MCAP log.
    """
    path = Path(path)
    topics, schemas, first = _first_messages(path)
    config: dict[str, Any] = {
        "3D!scene": _three_d(topics, schemas, first),
        "RosOut!log": {
            "topicToRender": "/log",
            "searchTerms": [],
            "minLogLevel": 1,
        },
    }
    tabs = []
    for title, plots in (
        ("Tracking", _tracking_plots(first)),
        ("Estimates", _estimate_plots(first)),
        ("Diagnostics", _diagnostic_plots(first)),
        ("Interaction", _wrench_plots(first)),
    ):
        if plots:
            config.update(plots)
            tabs.append({"title": title, "layout": _grid(list(plots))})
    left = {"direction": "column", "first": "3D!scene", "second": "RosOut!log", "splitPercentage": 75}
    if tabs:
        config["Tab!plots"] = {"activeTabIdx": 0, "tabs": tabs}
        tree: Any = {"direction": "row", "first": left, "second": "Tab!plots", "splitPercentage": 50}
    else:
        tree = left
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "linkedGlobalVariables": [],
        "playbackConfig": {"speed": 1, "messageOrder": "receiveTime"},
        "layout": tree,
    }


def write_layout(log_path: str | os.PathLike, layout_path: str | os.PathLike | None = None) -> Path:
    """Write the layout of ``log_path`` (default ``<stem>.layout.json`` beside it),
    atomically; returns its path."""
    target = Path(layout_path) if layout_path is not None else layout_path_for(log_path)
    text = json.dumps(layout_for_log(log_path), indent=2) + "\n"
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m iorac_mj.layout LOG.mcap [--out LAYOUT.json]``: write a log's layout."""
    from iorac_mj.runtime import OneLineParser, refuse_input_as_output, run_main

    parser = OneLineParser(
        prog="python -m iorac_mj.layout", description="Write the Foxglove layout of an MCAP log."
    )
    parser.add_argument("log", help="MCAP log written by an experiment")
    parser.add_argument(
        "--out", default=None, help="layout file (default: <log stem>.layout.json beside the log)"
    )

    def run(arguments: Sequence[str] | None) -> int:
        args = parser.parse_args(arguments)
        target = Path(args.out) if args.out is not None else layout_path_for(args.log)
        refuse_input_as_output(target, [args.log], "--out")
        if target.is_dir():
            raise UserError(f"--out {target}: is a folder; give a file name")
        if not target.parent.is_dir():
            raise UserError(f"--out {target}: the folder {target.parent} does not exist")
        try:
            path = write_layout(args.log, target)
        except OSError as exc:
            raise UserError(f"{exc.filename or args.log}: {exc.strerror or exc}") from None
        print(f"wrote {path}")
        return 0

    return run_main(run, argv, prog=parser.prog)


if __name__ == "__main__":
    raise SystemExit(main())

"""The run logs' topics and message schemas: Foxglove's (``foxglove-schemas-protobuf``)
and the project's own (``/control``, ``/estimates``, ``/interaction``), built as protobuf
descriptors at import so that one ``mcap_protobuf`` decoder reads every message of a log.
The topics and their rates are listed in :mod:`iorac_mj.logs.recorder`."""

from __future__ import annotations

import re
from collections.abc import Sequence

from foxglove_schemas_protobuf.Log_pb2 import Log
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2

#: 2024-01-01T00:00:00Z in ns: the fixed epoch of simulated time zero.
DEFAULT_EPOCH_NS = 1_704_067_200 * 1_000_000_000
#: MCAP metadata record holding the run and model description.
METADATA_NAME = "iorac_mj.run"
#: Name of the root frame (MuJoCo's body 0).
WORLD_FRAME = "world"

TOPIC_TF = "/tf"
TOPIC_SCENE = "/scene"
TOPIC_MARKERS = "/markers"
TOPIC_JOINT_STATES = "/joint_states"
TOPIC_REFERENCE = "/reference"
TOPIC_CONTROL = "/control"
TOPIC_ESTIMATES = "/estimates"
TOPIC_LOG = "/log"

LOG_LEVELS = {"debug": Log.DEBUG, "info": Log.INFO, "warning": Log.WARNING, "error": Log.ERROR}


# ---------------------------------------------------------------------------------------
# Custom protobuf schemas (/control, /estimates), built from descriptors at import
# ---------------------------------------------------------------------------------------
def build_custom_messages() -> dict[str, type]:
    F = descriptor_pb2.FieldDescriptorProto
    fdp = descriptor_pb2.FileDescriptorProto(
        name="iorac_mj/run_log.proto",
        package="iorac_mj",
        syntax="proto3",
        dependency=["google/protobuf/timestamp.proto"],
    )

    def add_message(name: str, fields: list[tuple[str, int, int, str | None]]) -> None:
        msg = fdp.message_type.add(name=name)
        for fname, ftype, label, type_name in fields:
            presence = label == maybe
            f = msg.field.add(
                name=fname, number=len(msg.field) + 1, type=ftype, label=label if not presence else one
            )
            if type_name:
                f.type_name = type_name
            if presence:  # proto3 'optional': a synthetic one-field oneof
                f.proto3_optional = True
                f.oneof_index = len(msg.oneof_decl)
                msg.oneof_decl.add(name=f"_{fname}")

    one, many, maybe = F.LABEL_OPTIONAL, F.LABEL_REPEATED, -1
    ts = ".google.protobuf.Timestamp"
    # proto3 fields; a value that may be undefined is 'optional' (explicit presence, as in
    # Foxglove's own schemas) and left out where undefined, never NaN.
    add_message("NamedValue", [("name", F.TYPE_STRING, one, None), ("value", F.TYPE_DOUBLE, one, None)])
    add_message(
        "ControlState",
        [
            ("timestamp", F.TYPE_MESSAGE, one, ts),
            ("joint_names", F.TYPE_STRING, many, None),
            ("tracking_error", F.TYPE_DOUBLE, many, None),  # q - r [rad]
            ("feedback_torque", F.TYPE_DOUBLE, many, None),  # feedback part of the input
            ("input", F.TYPE_DOUBLE, many, None),  # controller input held over the tick
            ("disturbance", F.TYPE_DOUBLE, many, None),  # added to the input by the run
            ("lyapunov", F.TYPE_DOUBLE, maybe, None),  # extras["lyapunov"]; absent: undefined
            ("diagnostics", F.TYPE_MESSAGE, many, ".iorac_mj.NamedValue"),  # other extras
        ],
    )
    add_message(
        "ParameterEstimate",
        [
            ("name", F.TYPE_STRING, one, None),
            ("estimate", F.TYPE_DOUBLE, one, None),
            ("true_value", F.TYPE_DOUBLE, maybe, None),  # absent: unknown
        ],
    )
    add_message(
        "ParameterEstimates",
        [
            ("timestamp", F.TYPE_MESSAGE, one, ts),
            ("parameters", F.TYPE_MESSAGE, many, ".iorac_mj.ParameterEstimate"),
        ],
    )
    pool = descriptor_pool.DescriptorPool()
    ts_file = descriptor_pb2.FileDescriptorProto()
    timestamp_pb2.DESCRIPTOR.CopyToProto(ts_file)
    pool.Add(ts_file)
    pool.Add(fdp)
    # /interaction (WrenchArrow) in a file of its own, so that the schemas above (and the
    # logs of runs without a WrenchArrow) stay byte-identical: force [N] on the body and
    # moment [N m] about the site's origin, both in the site's frame (frame_id = the site)
    wrench_file = descriptor_pb2.FileDescriptorProto(
        name="iorac_mj/wrench.proto",
        package="iorac_mj",
        syntax="proto3",
        dependency=["google/protobuf/timestamp.proto"],
    )
    msg = wrench_file.message_type.add(name="Wrench")
    fields = [("timestamp", F.TYPE_MESSAGE, ts), ("frame_id", F.TYPE_STRING, None)]
    fields += [(f"{q}_{c}", F.TYPE_DOUBLE, None) for q in ("force", "moment") for c in "xyz"]
    for fname, ftype, type_name in fields:
        f = msg.field.add(name=fname, number=len(msg.field) + 1, type=ftype, label=one)
        if type_name:
            f.type_name = type_name
    pool.Add(wrench_file)
    return {
        name: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"iorac_mj.{name}"))
        for name in ("NamedValue", "ControlState", "ParameterEstimate", "ParameterEstimates", "Wrench")
    }


CUSTOM_MESSAGES = build_custom_messages()
ControlState = CUSTOM_MESSAGES["ControlState"]
ParameterEstimates = CUSTOM_MESSAGES["ParameterEstimates"]
ParameterEstimate = CUSTOM_MESSAGES["ParameterEstimate"]
NamedValue = CUSTOM_MESSAGES["NamedValue"]
Wrench = CUSTOM_MESSAGES["Wrench"]
CustomTimestamp = ControlState.DESCRIPTOR.fields_by_name["timestamp"].message_type._concrete_class


def diagnostic_plots(names: Sequence[str], tracking_error_plotted: bool) -> list[tuple[str, str, list[int]]]:
    """How the viewers (the Foxglove layout, the Rerun blueprint) plot ``/control``'s
    diagnostics of ``names``: one plot per base name (entries ``x[0]``, ``x[1]``, ... of a
    vector together), an estimate ``<kind>_<x>`` with its true value ``true_<x>`` in one plot,
    ``tracking_error`` left out when it has its own plot. Returns ``(title, base name,
    indices into names)`` per plot, in the names' order."""
    groups: dict[str, list[int]] = {}
    for i, name in enumerate(names):
        groups.setdefault(re.sub(r"\[\d+\]$", "", name), []).append(i)
    plots = []
    used: set[str] = set()
    for base in groups:
        if base in used or (base == "tracking_error" and tracking_error_plotted):
            continue  # the tracking error has its own plot
        members = [base]
        if "_" in base and not base.startswith("true_"):
            partner = "true_" + base.split("_", 1)[1]
            if partner in groups:
                members.append(partner)
        elif base.startswith("true_") and any(g.endswith("_" + base[5:]) and g != base for g in groups):
            continue  # plotted with its estimate
        used.update(members)
        plots.append((" and ".join(members), base, [i for m in members for i in groups[m]]))
    return plots

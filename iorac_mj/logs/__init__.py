"""Run logs: MCAP files that open in Foxglove (:mod:`~iorac_mj.logs.recorder`, with its
topics' schemas :mod:`~iorac_mj.logs.schemas`, the scene :mod:`~iorac_mj.logs.scene`, the
bulk encoding :mod:`~iorac_mj.logs.bulk`, the attached model
:mod:`~iorac_mj.logs.model_archive` and the metadata :mod:`~iorac_mj.logs.metadata`).

The names a study or a reader of the logs needs are importable from here.
"""

from iorac_mj.logs.metadata import MODEL_FILES_PREFIX, MODEL_XML_ATTACHMENT, package_versions
from iorac_mj.logs.recorder import LogSettings, McapRecorder, mujoco_warnings
from iorac_mj.logs.scene import (
    ReferencePointMarker,
    SiteMarkers,
    WrenchArrow,
    body_frame_names,
    build_scene_entities,
    model_name,
)
from iorac_mj.logs.schemas import (
    DEFAULT_EPOCH_NS,
    METADATA_NAME,
    TOPIC_CONTROL,
    TOPIC_ESTIMATES,
    TOPIC_JOINT_STATES,
    TOPIC_LOG,
    TOPIC_MARKERS,
    TOPIC_REFERENCE,
    TOPIC_SCENE,
    TOPIC_TF,
    WORLD_FRAME,
    ControlState,
    NamedValue,
    ParameterEstimate,
    ParameterEstimates,
    Wrench,
)

__all__ = [
    "DEFAULT_EPOCH_NS",
    "METADATA_NAME",
    "MODEL_FILES_PREFIX",
    "MODEL_XML_ATTACHMENT",
    "TOPIC_CONTROL",
    "TOPIC_ESTIMATES",
    "TOPIC_JOINT_STATES",
    "TOPIC_LOG",
    "TOPIC_MARKERS",
    "TOPIC_REFERENCE",
    "TOPIC_SCENE",
    "TOPIC_TF",
    "WORLD_FRAME",
    "ControlState",
    "LogSettings",
    "McapRecorder",
    "NamedValue",
    "ParameterEstimate",
    "ParameterEstimates",
    "ReferencePointMarker",
    "SiteMarkers",
    "Wrench",
    "WrenchArrow",
    "body_frame_names",
    "build_scene_entities",
    "model_name",
    "mujoco_warnings",
    "package_versions",
]

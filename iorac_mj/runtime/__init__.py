"""Run plumbing shared by every command: the options and their types (:mod:`~iorac_mj.runtime.options`),
the output folder with its lock and manifest (:mod:`~iorac_mj.runtime.output`), atomic writers
(:mod:`~iorac_mj.runtime.atomic`), MuJoCo's log (:mod:`~iorac_mj.runtime.mujoco_log`), the printed
summary (:mod:`~iorac_mj.runtime.summary`) and the entry wrapper with the stop signals
(:mod:`~iorac_mj.runtime.entry`). The pipeline that uses them is
:func:`iorac_mj.studies.base.run_study`."""

from iorac_mj.runtime.atomic import (
    save_figure_atomic,
    write_atomic,
    write_json_atomic,
    write_npz_atomic,
    write_text_atomic,
)
from iorac_mj.runtime.entry import (
    EXIT_BAD_INPUT,
    EXIT_DIVERGED,
    STOP_SIGNALS,
    StopAtNextSample,
    raise_pending_stop,
    run_main,
    stop_at_safe_points,
    stop_signals_raise,
)
from iorac_mj.runtime.mujoco_log import (
    MUJOCO_LOG_NAME,
    mujoco_log,
)
from iorac_mj.runtime.options import (
    MAX_RUNS,
    MAX_SEED,
    OneLineParser,
    common_parser,
    default_out_dir,
    output_folder,
    positive_float,
    progress_enabled,
    seed_value,
)
from iorac_mj.runtime.output import (
    FOLDER_KINDS,
    LOCK_NAME,
    MANIFEST_NAME,
    OutputDir,
    read_manifest,
    refuse_input_as_output,
    remove_recorded_outputs,
)
from iorac_mj.runtime.summary import (
    format_table,
    print_outputs,
)

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_DIVERGED",
    "FOLDER_KINDS",
    "LOCK_NAME",
    "MANIFEST_NAME",
    "MAX_RUNS",
    "MAX_SEED",
    "MUJOCO_LOG_NAME",
    "OneLineParser",
    "OutputDir",
    "STOP_SIGNALS",
    "StopAtNextSample",
    "common_parser",
    "default_out_dir",
    "format_table",
    "mujoco_log",
    "output_folder",
    "positive_float",
    "print_outputs",
    "progress_enabled",
    "raise_pending_stop",
    "read_manifest",
    "refuse_input_as_output",
    "remove_recorded_outputs",
    "run_main",
    "save_figure_atomic",
    "seed_value",
    "stop_at_safe_points",
    "stop_signals_raise",
    "write_atomic",
    "write_json_atomic",
    "write_npz_atomic",
    "write_text_atomic",
]

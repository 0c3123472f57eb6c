"""The study protocol and the one pipeline that runs any study from the command line.

A *study* is a set of simulated runs, its *cases* (the controllers compared, or
(controller, setting) pairs), and what is made of them: arrays, metrics, figures, a
printed summary. :class:`Study` is what a study module implements; :func:`run_study` is
the pipeline every experiment goes through:

1. options: the common ones (:func:`iorac_mj.runtime.common_parser`) and the study's own
   (:meth:`Study.add_options`), turned into the study's typed config
   (:meth:`Study.configure`, which rejects bad input with a one-line
   :class:`~iorac_mj.errors.ConfigError` or :class:`~iorac_mj.errors.UserError` before
   anything is written: the helpers :func:`check_run_length` (a run shorter than one
   control period, or longer than the memory its arrays need) and
   :func:`compile_checked` (a model that does not compile, e.g. a corrupt mesh) are for
   that);
2. the output folder (``--out``, default ``runs/<name>/<timestamp>[-<n>]``), claimed for
   the run (:class:`iorac_mj.runtime.OutputDir`): created, locked against a second run,
   refused when it already holds files unless ``--overwrite``; removed again (or put
   back as it was) when the run fails before writing anything;
3. :meth:`Study.prepare`: what the cases share (a reference, gains tuned on a nominal
   model, an identification phase whose estimates start every case); it validates the
   input files first and may write files;
4. for each case of :meth:`Study.cases`: the file recorders (``<case>.mcap`` unless
   ``--no-mcap``, ``<case>.mp4`` with ``--video``, set up as :meth:`Study.log_setup`
   says), :meth:`Study.run_case`, and the case's arrays written to ``<case>.npz``; a stop
   signal (Ctrl-C, SIGTERM, SIGHUP) ends a case between two samples, every log finished
   with an error record saying why;
5. ``metrics.json`` (:meth:`Study.metrics`, written as strict JSON: undefined values are
   ``null``, the reasons under ``"undefined"``), then :meth:`Study.figures`;
6. the summary (:meth:`Study.summary`): its tables and notes, the outputs listing, its
   closing lines.

MuJoCo's own log (``MUJOCO_LOG.TXT``, its warnings) goes into the output folder, never
into the current one, and not on the console.

A case's files are named after the case, ``/`` replaced by ``_`` (case
``computed_torque/noisy`` → ``computed_torque_noisy.npz``).

An experiment script is then a few lines::

    from iorac_mj.studies.base import study_main
    from iorac_mj.studies.tawe import TaweStudy

    main = study_main(TaweStudy())
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeVar

import numpy as np

from iorac_mj import runtime
from iorac_mj.errors import ConfigError, UserError
from iorac_mj.interfaces import FileRecorder, Recorder
from iorac_mj.scenarios.core import NOT_RECORDED, CaseResult, recorded_fields
from iorac_mj.scenarios.metrics import strict_document

__all__ = [
    "NOT_RECORDED",
    "CaseResult",
    "LogSetup",
    "Study",
    "Summary",
    "case_file_stem",
    "available_memory",
    "case_recorders",
    "check_run_length",
    "compile_checked",
    "fit_time_axis",
    "format_bytes",
    "legend_outside",
    "print_summary",
    "recorded_fields",
    "runner_bytes_per_sample",
    "run_study",
    "study_main",
    "study_parser",
]

ConfigT = TypeVar("ConfigT")
M = TypeVar("M")
PreparedT = TypeVar("PreparedT")


# ---------------------------------------------------------------------------------------
# Records passed between a study and the pipeline
# ---------------------------------------------------------------------------------------
@dataclass
class LogSetup:
    """How the pipeline sets up a case's MCAP log and video.

    Attributes:
        markers: :class:`~iorac_mj.logs.SiteMarkers` and
            :class:`~iorac_mj.logs.ReferencePointMarker` drawn in the MCAP log.
        model_path: the plant's MJCF file, named in the log for replay.
        log_lines: info lines written into the log's ``/log`` topic before the run.
        camera: the video's camera (``None``: MuJoCo's free camera).
        multisampling: the video's anti-aliasing samples (``None``: the model's).
        reference_names: names of the reference coordinates in the log (``None``: the
            measured coordinates' names when the reference has as many); measured
            coordinates' names give the log the tracking error in those coordinates.
    """

    markers: Sequence[Any] = ()
    model_path: Path | None = None
    log_lines: Sequence[str] = ()
    camera: str | None = None
    multisampling: int | None = None
    reference_names: Sequence[str] | None = None


@dataclass
class Summary:
    """What the pipeline prints once a study's files are written.

    Attributes:
        tables: ``(title, table)`` pairs, each printed after a blank line; a table is a
            list of rows (dicts, formatted by :func:`iorac_mj.runtime.format_table`) or
            preformatted text.
        notes: lines printed after the tables.
        closing: lines printed after the outputs listing (e.g. wall times).
    """

    tables: Sequence[tuple[str, Sequence[Mapping[str, Any]] | str]]
    notes: Sequence[str] = ()
    closing: Sequence[str] = ()


# ---------------------------------------------------------------------------------------
# The protocol
# ---------------------------------------------------------------------------------------
class Study(Protocol[ConfigT, PreparedT]):
    """What a study provides to :func:`run_study`.

    ``ConfigT`` is the study's typed config (``<Name>Config``: everything that changes
    the numbers); ``PreparedT`` whatever :meth:`prepare` hands to the cases. A study may
    subclass this protocol to inherit the defaults of :meth:`prepare`, :meth:`log_setup`
    and :meth:`figures`.
    """

    #: command name (``prog``); the default output folder is ``runs/<name>/<timestamp>``
    name: str
    #: the ``--help`` description
    description: str
    #: default of ``--duration`` [s]
    default_duration: float
    #: default of ``--seed``
    default_seed: int

    def add_options(self, parser: argparse.ArgumentParser) -> None:
        """Add the study's own options to the common parser."""

    def configure(self, args: argparse.Namespace) -> ConfigT:
        """The typed config from the parsed options; raises ConfigError/UserError (one
        line) on bad input, before anything is written."""

    def prepare(self, config: ConfigT, out: runtime.OutputDir, progress: bool) -> PreparedT:
        """What every case needs (validates input files before anything is written; may
        run a preparation phase and write its files, adding them to ``out``)."""
        return None  # type: ignore[return-value]

    def cases(self, config: ConfigT) -> Sequence[str]:
        """Names of the cases, in the order they run."""

    def log_setup(self, config: ConfigT, prepared: PreparedT, case: str) -> LogSetup:
        """Markers, model file, camera of a case's MCAP log and video."""
        return LogSetup()

    def run_case(
        self,
        config: ConfigT,
        prepared: PreparedT,
        case: str,
        recorders: Sequence[Recorder],
        progress: bool,
    ) -> CaseResult:
        """Simulate one case, handing every sample to ``recorders`` as well."""

    def metrics(self, config: ConfigT, prepared: PreparedT, results: Sequence[CaseResult]) -> dict[str, Any]:
        """The metrics.json document."""

    def figures(
        self, config: ConfigT, prepared: PreparedT, results: Sequence[CaseResult], out: runtime.OutputDir
    ) -> None:
        """Write the figures (and other files made from the results), adding them to
        ``out``."""

    def summary(self, config: ConfigT, prepared: PreparedT, results: Sequence[CaseResult]) -> Summary:
        """The printed summary."""


# ---------------------------------------------------------------------------------------
# Helpers for study modules
# ---------------------------------------------------------------------------------------
def case_file_stem(case: str) -> str:
    """The file name (without suffix) of a case's outputs: ``/`` becomes ``_``."""
    return case.replace("/", "_")


def runner_bytes_per_sample(
    *, n_coordinates: int, n_inputs: int, n_reference: int, n_parameters: int = 0, n_extras: int = 0
) -> int:
    """Bytes one sample of a run costs in memory: the reference's row (t, r, ṙ, r̈,
    disturbance) and the :class:`~iorac_mj.sim.ArrayRecorder` row (t, q, q̇, u,
    u_feedback, disturbance, the reference again, p̂ and ``n_extras`` extra values), float64."""
    reference = 1 + 3 * n_reference + n_inputs
    recorded = 1 + 2 * n_coordinates + 3 * n_inputs + 3 * n_reference + n_parameters + n_extras
    return 8 * (reference + recorded)


def available_memory() -> int | None:
    """Memory this process may still allocate [bytes]: MemAvailable of /proc/meminfo (else
    the physical memory), capped by a cgroup v2 limit and RLIMIT_AS/RLIMIT_DATA; ``None``
    when unknown."""
    found: int | None = None
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    found = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        found = None
    if found is None:
        try:
            found = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (AttributeError, ValueError, OSError):
            found = None
    # a container's memory limit (cgroup v2), which /proc/meminfo does not show
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit != "max":
            used = int(Path("/sys/fs/cgroup/memory.current").read_text().strip())
            room = max(0, int(limit) - used)
            found = room if found is None else min(found, room)
    except (OSError, ValueError):
        pass
    try:
        import resource

        for limit in (resource.RLIMIT_AS, resource.RLIMIT_DATA):
            soft = resource.getrlimit(limit)[0]
            if soft != resource.RLIM_INFINITY and soft > 0:
                found = soft if found is None else min(found, soft)
    except (ImportError, OSError, ValueError):
        pass
    return found


def format_bytes(n: float) -> str:
    """``1.5 GB`` (powers of 1000)."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1000
    return f"{n:.3g} PB"  # pragma: no cover


def check_run_length(
    duration: float,
    *,
    timestep: float,
    control_period: float,
    bytes_per_sample: int,
    runs: int = 1,
    option: str = "--duration",
    memory: int | None = None,
) -> int:
    """Refuse (ConfigError, one line) a run length that cannot give a meaningful run or
    that the memory cannot hold, before anything is allocated; return its sample count.

    Args:
        duration: simulated length of one run [s].
        timestep: plant step [s].
        control_period: controller period [s]; a run must be at least this long (no
            control tick otherwise).
        bytes_per_sample: memory one sample costs (:func:`runner_bytes_per_sample`).
        runs: how many runs' arrays are held at once (the study keeps every case's).
        option: the option named in the message.
        memory: bytes available (default :func:`available_memory`).
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"{option}: must be a positive number of seconds, got {duration:g}")
    if duration < control_period * (1 - 1e-9):
        raise ConfigError(
            f"{option} {duration:g} s is shorter than one control period ({control_period:g} s): "
            "the controller would never act"
        )
    samples = duration / timestep + 1  # float: 1e308 s must not overflow an int conversion
    if not samples < 1e18:
        raise ConfigError(
            f"{option} {duration:g} s: far too long (more than 1e18 samples of {timestep:g} s); "
            "choose a shorter duration"
        )
    n = int(round(samples))
    needed = float(samples) * bytes_per_sample * max(1, runs)
    memory = available_memory() if memory is None else memory
    if memory is not None and needed > 0.8 * memory:  # leave room for the models, figures, ...
        raise ConfigError(
            f"{option} {duration:g} s: the arrays of the run need about {format_bytes(needed)} of memory "
            f"({samples:.3g} samples x {format_bytes(bytes_per_sample * max(1, runs))}), more than the "
            f"{format_bytes(memory)} available; choose a shorter duration"
        )
    return n


def compile_checked(load: Callable[[], M], what: str) -> M:
    """``load()`` with MuJoCo's compile errors (a corrupt or unreadable mesh file, a bad
    MJCF) as a one-line UserError naming ``what`` (e.g. ``"--cad-meshes"``)."""
    try:
        return load()
    except ValueError as exc:
        if isinstance(exc, UserError):
            raise
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        first = lines[0].removeprefix("Error:").strip() if lines else type(exc).__name__
        raise UserError(f"{what}: the model does not compile: {first}") from None


def legend_outside(ax: Any, **kwargs: Any) -> Any:
    """The legend of ``ax`` to the right of its plot area, so that it never hides a curve
    (constrained or tight layout makes room for it)."""
    kwargs.setdefault("fontsize", 7)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kwargs)


def fit_time_axis(ax: Any, t: np.ndarray) -> None:
    """x axis from the first to the last sample time of the run drawn (``t`` [s])."""
    t = np.asarray(t, float)
    if t.size and t[-1] > t[0]:
        ax.set_xlim(float(t[0]), float(t[-1]))


# ---------------------------------------------------------------------------------------
# The pipeline
# ---------------------------------------------------------------------------------------
def study_parser(study: Study[Any, Any]) -> runtime.OneLineParser:
    """The common options and the study's own."""
    parser = runtime.common_parser(study.name, study.description, study.default_duration, study.default_seed)
    study.add_options(parser)
    return parser


def case_recorders(
    study: Study[ConfigT, PreparedT],
    config: ConfigT,
    prepared: PreparedT,
    case: str,
    out: runtime.OutputDir,
    *,
    mcap: bool,
    video: bool,
) -> list[FileRecorder]:
    """The MCAP and video recorders of one case (``<case>.mcap``, ``<case>.mp4``)."""
    if not (mcap or video):
        return []
    setup = study.log_setup(config, prepared, case)
    stem = case_file_stem(case)
    recorders: list[FileRecorder] = []
    if video:  # started first: a renderer that cannot start then leaves no MCAP log behind
        try:
            from iorac_mj.render import VideoRecorder
        except ImportError as exc:
            raise UserError(f"--video needs iorac_mj.render ({exc})") from None
        recorders.append(
            VideoRecorder(out.file(f"{stem}.mp4"), camera=setup.camera, multisampling=setup.multisampling)
        )
    if mcap:
        from iorac_mj.layout import layout_path_for
        from iorac_mj.logs import McapRecorder

        log_path = out.file(f"{stem}.mcap")
        out.file(layout_path_for(log_path).name)  # written beside the log when it ends: listed now
        log = McapRecorder(
            log_path,
            markers=list(setup.markers),
            model_path=setup.model_path,
            reference_names=setup.reference_names,
            camera=setup.camera,
            multisampling=setup.multisampling,
        )
        for line in setup.log_lines:
            log.log(line, level="info")
        recorders.append(log)
    return recorders


def print_summary(summary: Summary, out: runtime.OutputDir) -> None:
    """Print the summary's tables and notes, the outputs listing and the closing lines."""
    for title, table in summary.tables:
        print(f"\n{title}")
        print(table if isinstance(table, str) else runtime.format_table(table))
    for line in summary.notes:
        print(line)
    runtime.print_outputs(out.path, out.written)
    for line in summary.closing:
        print(line)


def run_study(study: Study[Any, Any], argv: Sequence[str] | None = None) -> int:
    """Run ``study`` with the command-line arguments ``argv`` (default ``sys.argv[1:]``).

    Returns 0. Raises ConfigError/UserError on bad input (nothing left in ``--out`` then;
    see :func:`study_main` for the one-line message and exit code 2) and SimulationError
    when a run diverges; argparse exits with code 2 on malformed options.

    MuJoCo's log goes to ``<out>/MUJOCO_LOG.TXT`` (listed with the outputs when MuJoCo
    wrote one), never into the current folder; ``metrics.json`` is strict JSON
    (:func:`iorac_mj.scenarios.metrics.strict_document`).
    """
    parser = study_parser(study)
    args = parser.parse_args(argv)
    with runtime.mujoco_log(None):  # nothing MuJoCo says before the folder exists lands in the cwd
        config = study.configure(args)
        out = runtime.OutputDir(
            args.out or runtime.default_out_dir(study.name),
            overwrite=args.overwrite,
            unique=args.out is None,
            kind="run",
            program=study.name,
        )
        progress = runtime.progress_enabled(args)
        with out:
            mujoco_log = out.file(runtime.MUJOCO_LOG_NAME)  # listed: MuJoCo may write it any time
            with runtime.mujoco_log(mujoco_log):
                prepared = study.prepare(config, out, progress)
                out.commit()  # past the input checks: what --overwrite replaces is gone now
                results: list[CaseResult] = []
                for case in study.cases(config):
                    recorders = case_recorders(
                        study, config, prepared, case, out, mcap=not args.no_mcap, video=args.video
                    )
                    # a stop signal ends the run between two samples, never inside a log write
                    with runtime.stop_at_safe_points():
                        result = study.run_case(
                            config, prepared, case, [runtime.StopAtNextSample(), *recorders], progress
                        )
                    results.append(result)
                    out.add(
                        runtime.write_npz_atomic(out.file(f"{case_file_stem(case)}.npz"), **result.arrays)
                    )
                    out.add(*(p for r in recorders for p in r.outputs()))
                metrics = strict_document(study.metrics(config, prepared, results))
                out.add(runtime.write_json_atomic(out.file("metrics.json"), metrics))
                study.figures(config, prepared, results, out)
            if mujoco_log.is_file():
                out.add(mujoco_log)
            print_summary(study.summary(config, prepared, results), out)
    return 0


def study_main(study: Study[Any, Any]) -> Callable[[Sequence[str] | None], int]:
    """An experiment's ``main(argv=None) -> int``: :func:`run_study`, with bad input and
    missing files reported as ``<name>: error: <one line>`` on stderr and exit code 2."""

    def main(argv: Sequence[str] | None = None) -> int:
        return runtime.run_main(lambda a: run_study(study, a), argv, prog=study.name)

    main.__doc__ = f"Run the {study.name} experiment (options: ``--help``)."
    return main

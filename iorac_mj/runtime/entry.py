"""The entry wrapper of every command (:func:`run_main`): bad input one line and exit 2, a
diverged run exit 3, SIGINT/SIGTERM/SIGHUP stop it as Ctrl-C does (logs finalised), exit
128 + signal; and the stop-signal handling the runs share."""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from iorac_mj.errors import Interrupted, SimulationError, UserError, describe_signal

try:  # POSIX only; elsewhere a folder is not locked
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]


#: exit code of bad input (an option, a file, a folder): one line on stderr says what
EXIT_BAD_INPUT = 2
#: exit code of a run that diverged or failed numerically (one line says where)
EXIT_DIVERGED = 3


# ---------------------------------------------------------------------------------------
# Entry point
# ---------------------------------------------------------------------------------------
#: the signals that stop a run like Ctrl-C (SIGHUP: the terminal went away)
STOP_SIGNALS = tuple(
    s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s
)


class _StopState:
    """What the stop-signal handler knows (one per process: signal handlers are global)."""

    stopping = False  # a stop was raised: repeats are ignored while the run winds down
    deferred = 0  # depth of stop_at_safe_points blocks
    pending: int | None = None  # a signal that came inside such a block, not raised yet
    received: list[int] = []  # every stop signal that came (run_main's exit code follows it)


_STOP = _StopState()


def _stop_handler(signum: int, frame: Any) -> None:
    _STOP.received.append(signum)
    if _STOP.stopping:
        return
    if _STOP.deferred:
        if _STOP.pending is None:
            _STOP.pending = signum
        return
    _STOP.stopping = True
    raise Interrupted(signum)


def raise_pending_stop() -> None:
    """Raise :class:`~iorac_mj.errors.Interrupted` when a stop signal came inside a
    :func:`stop_at_safe_points` block (and none was raised yet)."""
    if _STOP.pending is not None and not _STOP.stopping:
        _STOP.stopping = True
        raise Interrupted(_STOP.pending)


@contextlib.contextmanager
def stop_at_safe_points() -> Iterator[None]:
    """Within the block a stop signal does not interrupt whatever runs (it could cut a log
    writer in the middle of a record); it is raised at the next sample by
    :class:`StopAtNextSample` among the run's recorders, or at the end of the block."""
    _STOP.deferred += 1
    try:
        yield
    finally:
        _STOP.deferred -= 1
    raise_pending_stop()


class StopAtNextSample:
    """Recorder (put it before the file recorders) that ends a run at the next sample once
    a stop signal came inside :func:`stop_at_safe_points`: the runner then finishes every
    log with the reason."""

    def start(self, info: Any) -> None:
        raise_pending_stop()

    def record(self, sample: Any) -> None:
        raise_pending_stop()

    def finish(self, ok: bool, reason: str | None) -> None:
        pass


@contextlib.contextmanager
def stop_signals_raise() -> Iterator[None]:
    """Within the block SIGINT, SIGTERM and SIGHUP raise :class:`~iorac_mj.errors.Interrupted`
    (a ``KeyboardInterrupt``), so the runner finishes every log with an error record saying
    why and the output folder is released; inside :func:`stop_at_safe_points` the raise
    waits for the next sample. Repeated signals while the run winds down are ignored (so
    that a second Ctrl-C does not cut a log short; SIGKILL still ends it).

    A signal that is ignored when the block starts (``nohup``, a background job) stays
    ignored; off the main thread nothing is installed.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _STOP.stopping, _STOP.deferred, _STOP.pending, _STOP.received = False, 0, None, []
    previous = {}
    for sig in STOP_SIGNALS:
        if signal.getsignal(sig) is not signal.SIG_IGN:
            previous[sig] = signal.signal(sig, _stop_handler)
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, signal.SIG_DFL if old is None else old)  # None: set outside Python
        _STOP.stopping, _STOP.deferred, _STOP.pending = False, 0, None


def _say(line: str) -> None:
    try:
        print(line, file=sys.stderr, flush=True)
    except (OSError, ValueError):  # stderr gone (SIGHUP: the terminal closed)
        pass


def run_main(
    main: Callable[[Sequence[str] | None], int],
    argv: Sequence[str] | None = None,
    prog: str | None = None,
) -> int:
    """Run ``main(argv)`` and return its exit code (``prog``, default the script's name,
    starts every message):

    * :data:`EXIT_BAD_INPUT` (2): bad input, ``<prog>: error: <one line>`` on stderr;
    * :data:`EXIT_DIVERGED` (3): a run diverged or failed numerically
      (:class:`~iorac_mj.errors.SimulationError`, a singular matrix, a floating-point
      error), one line;
    * ``128 + signal``: stopped by SIGINT, SIGTERM or SIGHUP (see
      :func:`stop_signals_raise`), ``<prog>: <why>``; also when a signal came but the
      code it interrupted swallowed it (never 0 after a stop signal);
    * 1: a full disk or exhausted memory (one line), or ``main``'s own non-zero code.
    """
    if prog is None:
        prog = Path(sys.argv[0]).stem if sys.argv and sys.argv[0] else "iorac-mj"
    try:
        with stop_signals_raise():
            code = int(main(argv) or 0)
            received = list(_STOP.received)
        if received and code < 128:  # the stop was caught on its way (a library's except)
            _say(f"{prog}: {describe_signal(received[0])}")
            return 128 + received[0]
        return code
    except SimulationError as exc:
        _say(f"{prog}: error: {exc}")
        return EXIT_DIVERGED
    except (np.linalg.LinAlgError, FloatingPointError) as exc:
        _say(f"{prog}: error: the computation failed numerically ({type(exc).__name__}: {exc})")
        return EXIT_DIVERGED
    except UserError as exc:
        _say(f"{prog}: error: {exc}")
        return EXIT_BAD_INPUT
    except (FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError) as exc:
        _say(f"{prog}: error: {exc.filename or ''}: {exc.strerror}")
        return EXIT_BAD_INPUT
    except Interrupted as exc:
        _say(f"{prog}: {exc}")
        return exc.exit_code
    except KeyboardInterrupt:
        _say(f"{prog}: interrupted by the user")
        return 130
    except MemoryError:
        _say(f"{prog}: error: out of memory (try a shorter --duration)")
        return 1
    except OSError as exc:  # e.g. no space left on the device
        where = f"{exc.filename}: " if exc.filename else ""
        _say(f"{prog}: error: {where}{exc.strerror or exc}")
        return 1

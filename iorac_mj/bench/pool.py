"""Independent jobs on a Ray cluster: the machinery shared by :mod:`iorac_mj.sweep` and
:mod:`iorac_mj.bench`.

* :func:`cluster`: a local Ray cluster on this machine's cores (``workers`` caps it),
  bound to the loopback interface, without dashboard and with the workers' output kept
  out of the terminal; or, with ``address``, an existing cluster joined (``ray start
  --head`` on one machine, ``ray start --address HEAD:6379`` on the others). A cluster
  started here is shut down at the end; one already running in this process (a test
  fixture) is used as it is.
* :func:`run_jobs`: calls ``fn(payload)`` in the workers, one CPU each, at most
  ``capacity`` at a time, handing every outcome to a callback as it arrives; Ctrl-C and
  SIGTERM stop it cleanly (running jobs are cancelled, what finished is kept).

Jobs build their MuJoCo models inside the worker: only the payload (plain data) and the
result travel.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from iorac_mj.errors import UserError

__all__ = ["JobOutcome", "RunReport", "check_address", "cluster", "one_line", "run_jobs"]

#: Ray reads it at import: ``0`` makes a local cluster bind every server to 127.0.0.1
_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
#: the object store holds only payloads and results (small dicts)
_OBJECT_STORE_BYTES = 128 * 1024 * 1024
#: after Ctrl-C, how long cancelled jobs get to finish before they are killed [s]
_GRACE_S = 10.0


@dataclass
class JobOutcome:
    """What came back from one job.

    Attributes:
        key: the job's key.
        status: ``ok`` (``fn`` returned ``value``), ``failed`` (it raised, or its worker
            died: ``error``) or ``interrupted`` (cancelled by Ctrl-C/SIGTERM).
        value: what ``fn`` returned.
        error: one-line message when not ok.
        timed_out: the job ran past the per-job time limit and was stopped (``failed``).
    """

    key: str
    status: str
    value: Any = None
    error: str | None = None
    timed_out: bool = False


@dataclass
class RunReport:
    """How :func:`run_jobs` ended: ``signal`` is the number of the signal that stopped it
    (``None``: every job ran) and ``not_finished`` the keys of the jobs that did not."""

    signal: int | None = None
    not_finished: list[str] = field(default_factory=list)


def one_line(exc: BaseException) -> str:
    """``Type: message`` on one line (the first line of the message)."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _import_ray():
    try:
        import ray
    except ImportError:
        raise UserError("sweeps and benchmarks run on Ray: pip install 'iorac-mj[sweep]'") from None
    return ray


#: how long :func:`check_address` waits for the cluster's head to answer [s]
ADDRESS_TIMEOUT_S = 5.0


def check_address(address: str, timeout_s: float = ADDRESS_TIMEOUT_S) -> None:
    """Refuse (UserError, one line) an ``--address`` whose head does not accept a TCP
    connection within ``timeout_s``: ``ray.init`` would otherwise retry for minutes.
    ``HOST:PORT`` and ``ray://HOST:PORT`` are probed; ``auto`` (a cluster found by Ray
    itself) is left to Ray."""
    import socket

    text = address.strip()
    if text == "auto":
        return
    bare = text.removeprefix("ray://")
    host, sep, port_text = bare.rpartition(":")
    host = host.strip("[]")  # [::1]:6379
    if not sep or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise UserError(f"--address {address!r}: expected HOST:PORT (e.g. 10.0.0.1:6379) or auto")
    try:
        with socket.create_connection((host, int(port_text)), timeout=timeout_s):
            pass
    except TimeoutError:
        raise UserError(
            f"--address {address}: no answer within {timeout_s:g} s (is `ray start --head` running there?)"
        ) from None
    except OSError as exc:
        raise UserError(
            f"--address {address}: cannot reach the Ray cluster ({exc.strerror or exc}; is `ray start --head` "
            "running there?)"
        ) from None


def _package_root() -> str:
    """The folder holding this ``iorac_mj`` (workers import the same copy)."""
    return str(Path(__file__).resolve().parents[2])


@contextlib.contextmanager
def cluster(workers: int | None = None, address: str | None = None) -> Iterator[int]:
    """Start (or join, or reuse) a Ray cluster; yields how many jobs to run at once:
    ``workers`` if given, else the cluster's CPUs (at most those).

    Raises:
        UserError: Ray is not installed, or the cluster at ``address`` cannot be joined.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage reports leave the machine
    if address is None:
        os.environ.setdefault(_LOOPBACK_ENV, "0")
    ray = _import_ray()
    owned = False
    if not ray.is_initialized():
        quiet: dict[str, Any] = {"log_to_driver": False, "logging_level": logging.ERROR}
        if address is not None:
            try:
                ray.init(address=address, **quiet)
            except Exception as exc:  # ConnectionError, ValueError, RuntimeError, by Ray version
                raise UserError(f"cannot join the Ray cluster at {address}: {one_line(exc)}") from None
        else:
            # the workers import the same iorac_mj as this process (a checkout, not only
            # the installed copy); the raylet and its workers inherit the environment
            saved = os.environ.get("PYTHONPATH")
            os.environ["PYTHONPATH"] = os.pathsep.join([_package_root(), *([saved] if saved else [])])
            try:
                ray.init(
                    address="local",
                    num_cpus=workers or os.cpu_count() or 1,
                    include_dashboard=False,
                    object_store_memory=_OBJECT_STORE_BYTES,
                    **quiet,
                )
            finally:
                if saved is None:
                    os.environ.pop("PYTHONPATH", None)
                else:
                    os.environ["PYTHONPATH"] = saved
        owned = True
    try:
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        yield max(1, min(workers or cpus, cpus))
    finally:
        if owned:
            ray.shutdown()


def _execute(
    fn: Callable[[Any], Any], payload: Any, search_path: Sequence[str]
) -> tuple[str, Any, str | None]:
    """The remote side of a job: ``fn(payload)``, with the driver's import path appended
    (user modules given as ``MODULE:FACTORY`` import in the workers as in the driver)."""
    for entry in search_path:
        if entry not in sys.path:
            sys.path.append(entry)
    try:
        return "ok", fn(payload), None
    except KeyboardInterrupt:
        return "interrupted", None, "interrupted"
    except Exception as exc:
        return "failed", None, one_line(exc)


_remote_execute = None


def _remote():
    global _remote_execute
    if _remote_execute is None:
        ray = _import_ray()
        _remote_execute = ray.remote(num_cpus=1, max_retries=0)(_execute)
    return _remote_execute


def _collect(ray, ref, key: str) -> JobOutcome:
    try:
        status, value, error = ray.get(ref)
    except ray.exceptions.TaskCancelledError:
        return JobOutcome(key, "interrupted", error="interrupted")
    except ray.exceptions.RayError as exc:  # the worker died (crash, out of memory)
        return JobOutcome(key, "failed", error=one_line(exc))
    return JobOutcome(key, status, value, error)


def run_jobs(
    fn: Callable[[Any], Any],
    jobs: Sequence[tuple[str, Any]],
    *,
    capacity: int,
    on_outcome: Callable[[JobOutcome], None],
    on_submit: Callable[[str], None] | None = None,
    progress: bool = False,
    desc: str = "runs",
    timeout_s: float | None = None,
) -> RunReport:
    """Run ``fn(payload)`` for every ``(key, payload)`` of ``jobs`` on the cluster of
    :func:`cluster`, at most ``capacity`` at a time, in the given order.

    ``on_submit(key)`` is called just before a job is handed to the cluster and
    ``on_outcome`` with every :class:`JobOutcome` as it arrives (in the driver). On Ctrl-C
    or SIGTERM the jobs not started are dropped, the running ones cancelled (a
    KeyboardInterrupt in the worker; those that still finish within a grace period are
    reported as usual), and the report names what did not finish. A job running longer
    than ``timeout_s`` [s of wall-clock time] is stopped (its worker killed) and reported
    as ``failed``, ``timed_out``; the others go on.
    """
    ray = _import_ray()
    remote = _remote()
    search_path = [p for p in (os.getcwd(), *sys.path) if p]
    queue = deque(jobs)
    running: dict[Any, str] = {}
    started: dict[Any, float] = {}  # when each running job was submitted (monotonic) [s]
    report = RunReport()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc=desc, unit="run", file=sys.stderr, dynamic_ncols=True)

    def deliver(outcome: JobOutcome) -> None:
        on_outcome(outcome)
        if bar is not None:
            bar.update(1)

    received: list[int] = []

    def on_sigterm(signum, frame):
        received.append(signum)
        raise KeyboardInterrupt  # Ray's wait re-raises it as a plain KeyboardInterrupt anyway

    installed, previous = False, None
    with contextlib.suppress(ValueError):  # not the main thread: Ctrl-C only
        previous = signal.signal(signal.SIGTERM, on_sigterm)
        installed = True
    try:
        try:
            while queue or running:
                while queue and len(running) < capacity:
                    key, payload = queue.popleft()
                    if on_submit is not None:
                        on_submit(key)
                    ref = remote.remote(fn, payload, search_path)
                    running[ref] = key
                    started[ref] = time.monotonic()
                done, _ = ray.wait(list(running), num_returns=1, timeout=0.5)
                for ref in done:
                    started.pop(ref, None)
                    outcome = _collect(ray, ref, running.pop(ref))
                    if outcome.status == "interrupted":  # its worker got the terminal's Ctrl-C
                        report.not_finished.append(outcome.key)
                    else:
                        deliver(outcome)
                if timeout_s is not None:
                    now = time.monotonic()
                    for ref in [r for r, t in started.items() if now - t > timeout_s and r in running]:
                        with contextlib.suppress(Exception):
                            ray.cancel(ref, force=True)
                        started.pop(ref)
                        deliver(
                            JobOutcome(
                                running.pop(ref),
                                "failed",
                                error=f"timed out: stopped after {timeout_s:g} s (the per-run time limit)",
                                timed_out=True,
                            )
                        )
        except KeyboardInterrupt:
            report.signal = received[0] if received else signal.SIGINT
            report.not_finished.extend(key for key, _ in queue)
            queue.clear()
            for ref in running:
                ray.cancel(ref, force=False)
            deadline = time.monotonic() + _GRACE_S
            try:
                while running and time.monotonic() < deadline:
                    done, _ = ray.wait(list(running), num_returns=1, timeout=0.5)
                    for ref in done:
                        outcome = _collect(ray, ref, running.pop(ref))
                        if outcome.status == "interrupted":
                            report.not_finished.append(outcome.key)
                        else:
                            deliver(outcome)
            except KeyboardInterrupt:  # a second Ctrl-C: stop waiting
                pass
            for ref, key in running.items():
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
                report.not_finished.append(key)
            running.clear()
    finally:
        if installed:
            signal.signal(signal.SIGTERM, previous)
        if bar is not None:
            bar.close()
    return report

"""MuJoCo's own log (``MUJOCO_LOG.TXT``) into the run's folder, never into the current one."""

from __future__ import annotations

import contextlib
import datetime as _dt
import os
from collections.abc import Iterator
from pathlib import Path

try:  # POSIX only; elsewhere a folder is not locked
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]


#: name of MuJoCo's log in a run's output folder
MUJOCO_LOG_NAME = "MUJOCO_LOG.TXT"


# ---------------------------------------------------------------------------------------
# MuJoCo's log
# ---------------------------------------------------------------------------------------
@contextlib.contextmanager
def mujoco_log(path: str | os.PathLike | None) -> Iterator[None]:
    """Within the block MuJoCo's log goes to ``path`` only: its warnings (such as "Nan, Inf
    or huge value in QACC", which MuJoCo otherwise prints on the console and appends to
    ``MUJOCO_LOG.TXT`` in the *current* folder) and its errors; nothing on the console (a
    run reports them in its own log and messages). The warnings are intercepted with
    ``mujoco.set_mju_user_warning`` (so also when another library, e.g. dm_control,
    installed its own handler), the rest through ``mujoco.MjLogConfig``.

    ``path=None``: no log file at all (the console and any installed warning handler stay
    as they are). The previous settings are restored after the block.
    """
    import mujoco

    previous = mujoco.MjLogConfig.get()
    saved = (previous.logfile, previous.logto_file, previous.logto_console)
    previous_warning = mujoco.get_mju_user_warning()
    config = mujoco.MjLogConfig.get()
    config.logto_file = path is not None
    if path is not None:
        target = Path(path).resolve()
        try:
            config.logfile = os.fspath(target)
        except (TypeError, UnicodeError):
            # a name MuJoCo cannot take (undecodable bytes in the C locale): its errors are
            # exceptions here anyway, and its warnings reach the file through the handler below
            config.logto_file = False
        config.logto_console = False

        def warning(message: str) -> None:
            try:
                with open(target, "a") as fh:
                    fh.write(f"WARNING {_dt.datetime.now().ctime()}: {message}\n\n")
            except OSError:  # the folder is gone: nowhere to write it
                pass

        mujoco.set_mju_user_warning(warning)
    config.set()
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous_warning)
        config = mujoco.MjLogConfig.get()
        config.logfile, config.logto_file, config.logto_console = saved
        config.set()

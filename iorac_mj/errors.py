"""Exceptions that carry a one-line, user-facing message.

Command-line entry points catch :class:`UserError` (and ``ValueError`` raised while
validating input) and print ``error: <message>`` on stderr with exit code 2, without a
traceback. :class:`Interrupted` is what a run sees when it is stopped by a signal
(Ctrl-C, SIGTERM, SIGHUP): a ``KeyboardInterrupt``, so every ``except KeyboardInterrupt``
and ``finally`` block that finalises a log also runs for ``timeout``, Slurm and
``docker stop``.
"""

from __future__ import annotations

import signal


class UserError(Exception):
    """An error caused by the user's input (path, option, file contents)."""


class ConfigError(UserError, ValueError):
    """Invalid parameters, gains or options."""


class SimulationError(UserError):
    """A simulation that diverged or left its sane range.

    Attributes:
        time: simulated time [s] at which the problem was detected.
        quantity: name of the offending quantity (e.g. ``"qvel[j3]"``).
    """

    def __init__(self, time: float, quantity: str, reason: str):
        self.time = float(time)
        self.quantity = quantity
        self.reason = reason
        super().__init__(f"simulation stopped at t = {self.time:.3f} s: {quantity} {reason}")


class Interrupted(KeyboardInterrupt):
    """A run stopped by the signal ``signum`` (raised by the handlers that
    :func:`iorac_mj.runtime.run_main` installs).

    ``str()`` says why, in the words a log's closing error record uses: ``"interrupted by
    the user"`` for SIGINT (Ctrl-C), ``"stopped by SIGTERM"`` otherwise.

    Attributes:
        signum: the signal number.
        exit_code: ``128 + signum``, the shell's convention for a process ended by a signal.
    """

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(describe_signal(self.signum))

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def signal_name(signum: int) -> str:
    """``"SIGTERM"`` for 15 (the number as text when the platform does not name it)."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def describe_signal(signum: int) -> str:
    """Why a run stopped, for logs and messages (see :class:`Interrupted`)."""
    if signum == signal.SIGINT:
        return "interrupted by the user"
    return f"stopped by {signal_name(signum)}"

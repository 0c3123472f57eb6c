"""Exceptions that carry a one-line, user-facing message.

Command-line entry points catch :class:`UserError` (and ``ValueError`` raised while
validating input) and print ``error: <message>`` on stderr with exit code 2, without a
traceback.
"""

from __future__ import annotations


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

"""Distinct exit codes of every command (docs/safety.md#exit-codes): bad input 2, a run that
diverged or failed numerically 3, stopped by a signal 128 + signal, never 0 after a stop
signal, also when the code it interrupted swallowed the KeyboardInterrupt."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from iorac_mj import runtime
from iorac_mj.errors import SimulationError, UserError


def _raises(exc: BaseException):
    def main(argv):
        raise exc

    return main


@pytest.mark.parametrize(
    "exc, code, text",
    [
        (UserError("--seed: bad"), 2, "prog: error: --seed: bad"),
        (
            SimulationError(1.5, "qvel[j3]", "is not finite"),
            3,
            "prog: error: simulation stopped at t = 1.500 s",
        ),
        (np.linalg.LinAlgError("Singular matrix"), 3, "prog: error: the computation failed numerically"),
    ],
)
def test_bad_input_and_divergence_have_their_own_codes(exc, code, text, capsys):
    assert runtime.run_main(_raises(exc), [], prog="prog") == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(text), err


def test_a_signal_swallowed_on_its_way_still_gives_128_plus_signal(capsys):
    """A stop signal that lands in code catching KeyboardInterrupt (a library's cleanup,
    the last moments of a run) is not lost: the exit code says the run was stopped."""

    def main(argv):
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1)
        except KeyboardInterrupt:
            pass  # swallowed, as a library might
        return 0

    assert runtime.run_main(main, [], prog="prog") == 128 + signal.SIGTERM
    assert capsys.readouterr().err == "prog: stopped by SIGTERM\n"
    # and without a signal: main's code
    assert runtime.run_main(lambda argv: 0, [], prog="prog") == 0

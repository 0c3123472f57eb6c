"""The options every experiment and tool shares, and their argparse types (one-line
errors: :class:`OneLineParser`)."""

from __future__ import annotations

import argparse
import datetime as _dt
import sys
from pathlib import Path

import numpy as np

try:  # POSIX only; elsewhere a folder is not locked
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]


#: the largest accepted ``--seed`` (numpy's SeedSequence takes any non-negative integer;
#: 2**63 - 1 keeps it an int64 wherever a seed is stored)
MAX_SEED = 2**63 - 1
#: the most runs one sweep or benchmark plans (each run has a status record, a summary
#: row and a folder: more is a typo rather than a plan, and would fill memory and disk
#: before the first run ends)
MAX_RUNS = 100_000


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are a single line on stderr (exit code 2).

    Attributes:
        long_options: every ``--name`` option added so far, by its name without ``--``,
            also those added to an argument group (tools such as the sweep check option
            names against it).
    """

    @property
    def long_options(self) -> dict[str, argparse.Action]:
        # argparse's own table: an option added through a group is in it too
        return {
            option[2:]: action
            for option, action in self._option_string_actions.items()
            if option.startswith("--")
        }

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


# ---------------------------------------------------------------------------------------
# Option types
# ---------------------------------------------------------------------------------------
def positive_float(text: str) -> float:
    """A finite number > 0 (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def seed_value(text: str) -> int:
    """A seed: an integer 0 ≤ seed ≤ :data:`MAX_SEED` (argparse type)."""
    try:
        value = int(text.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be between 0 and 2**63 - 1, got {text.strip()}")
    return value


def output_folder(text: str) -> Path:
    """An output folder name, not empty (an empty ``--out`` would write into the current
    folder) (argparse type)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(
            "give a folder name (an empty name would write into the current folder)"
        )
    if "\0" in text:
        raise argparse.ArgumentTypeError("the folder name contains a NUL character")
    return Path(text).expanduser()


def common_parser(
    prog: str, description: str, default_duration: float, default_seed: int = 0
) -> OneLineParser:
    """Parser with the options shared by every experiment."""
    p = OneLineParser(prog=prog, description=description)
    p.add_argument(
        "--duration",
        type=positive_float,
        default=default_duration,
        help=f"simulated duration per run [s] (default {default_duration:g})",
    )
    p.add_argument(
        "--seed",
        type=seed_value,
        default=default_seed,
        help="seed (0 to 2**63 - 1) of the numpy Generator drawing references and disturbances "
        f"(default {default_seed})",
    )
    p.add_argument(
        "--reference",
        type=Path,
        default=None,
        metavar="CSV",
        help="reference CSV (t, r_*, rd_*, rdd_*[, w_*]) replacing the generated one "
        "(w_* columns replace the disturbance)",
    )
    p.add_argument(
        "--out",
        type=output_folder,
        default=None,
        metavar="DIR",
        help=f"output folder (default runs/{prog}/<timestamp>); refused while another run uses it "
        "or when it already holds files (see --overwrite)",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the outputs an earlier run recorded in --out (its .iorac-manifest.json); a folder "
        "holding anything else is refused, nothing else is ever removed (docs/safety.md)",
    )
    bar = p.add_mutually_exclusive_group()
    bar.add_argument(
        "--progress", action="store_true", help="progress bar even when stderr is not a terminal"
    )
    bar.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--video", action="store_true", help="also render <out>/<run>.mp4 (offscreen, EGL)")
    p.add_argument("--no-mcap", action="store_true", help="do not write <out>/<run>.mcap")
    return p


def progress_enabled(args: argparse.Namespace) -> bool:
    """Progress bars: ``--progress`` forces them, ``--no-progress`` turns them off, and by
    default they are drawn only when stderr is a terminal (a bar written into a log file
    is a stream of carriage returns)."""
    if args.progress:
        return True
    if args.no_progress:
        return False
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # closed or replaced stderr
        return False


def default_out_dir(name: str) -> Path:
    """``runs/<name>/<timestamp>``; :class:`OutputDir` with ``unique=True`` adds ``-2``,
    ``-3``, ... when a run started in the same second already took the name."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / name / stamp

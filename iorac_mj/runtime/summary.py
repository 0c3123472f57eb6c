"""The summary an experiment prints when it ends: its tables and where its outputs are."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

try:  # POSIX only; elsewhere a folder is not locked
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]


# ---------------------------------------------------------------------------------------
# Printed summary
# ---------------------------------------------------------------------------------------
def format_table(
    rows: Sequence[dict[str, Any]], columns: Sequence[str] | None = None, floatfmt: str = ".4g"
) -> str:
    """A plain-text table (first row's keys as columns unless given); an undefined value
    (``None``, NaN) is shown as ``-``."""
    if not rows:
        return "(no rows)"
    columns = list(columns or rows[0].keys())

    def fmt(v: Any) -> str:
        if v is None:
            return "-"
        if isinstance(v, (float, np.floating)):
            return "-" if np.isnan(v) else format(float(v), floatfmt)
        return str(v)

    cells = [[fmt(r.get(c, "")) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    line = "  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=False))
    sep = "  ".join("-" * w for w in widths)
    body = ["  ".join(v.rjust(w) for v, w in zip(row, widths, strict=False)) for row in cells]
    return "\n".join([line, sep, *body])


def print_outputs(out_dir: Path, files: Iterable[Path]) -> None:
    """Print the output folder and the files written in it (relative to it)."""
    root = Path(out_dir).resolve()
    print(f"\noutputs in {root}")
    for f in files:
        path = Path(f).resolve()
        try:
            print(f"  {path.relative_to(root)}")
        except ValueError:
            print(f"  {path}")

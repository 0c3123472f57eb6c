"""Reference trajectories and disturbances: harmonic signals with random amplitudes, and
a CSV format for user-supplied references.

The IO-RAC study's recipe ("genFreq", docs/arm4d.md A7, docs/tawe.md T12.1): every channel is

    y(t) = Σ_i a_s,i sin(2π f_i t) + a_c,i cos(2π f_i t),   a ~ A·(U(0,1) − 0.5)

drawn channel by channel, the N sine amplitudes first, then the N cosine amplitudes. The
first and second derivatives are analytic. Every draw goes through the numpy Generator
passed in (the original used an unseeded global stream).

CSV layout (one row per plant step, header required)::

    t, r_1..r_n, rd_1..rd_n, rdd_1..rdd_n[, w_1..w_m]

``w_j`` is the disturbance applied at input j [N·m], as applied (scaling included).
"""

from __future__ import annotations

import csv
import itertools
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iorac_mj.errors import UserError
from iorac_mj.interfaces import Reference


@dataclass(frozen=True)
class HarmonicSignal:
    """Sums of sines and cosines, one row of amplitudes per channel.

    Attributes:
        frequencies: (F,) [Hz].
        sin_amplitudes, cos_amplitudes: (n, F).
    """

    frequencies: np.ndarray
    sin_amplitudes: np.ndarray
    cos_amplitudes: np.ndarray

    @property
    def dim(self) -> int:
        return self.sin_amplitudes.shape[0]

    def evaluate(self, t: np.ndarray | float, derivative: int = 0) -> np.ndarray:
        """Value (derivative 0), rate (1) or acceleration (2) at times ``t`` -> (len(t), n)."""
        if derivative not in (0, 1, 2):
            raise ValueError("derivative must be 0, 1 or 2")
        return self.evaluate_all(t, derivative + 1)[derivative]

    def evaluate_all(self, t: np.ndarray | float, count: int = 3) -> tuple[np.ndarray, ...]:
        """The value, rate and acceleration (the first ``count`` of them) at times ``t``,
        each (len(t), n), from one evaluation of the sines and cosines (the same numbers
        as :meth:`evaluate` of each derivative)."""
        t = np.atleast_1d(np.asarray(t, float))
        w = 2.0 * math.pi * np.asarray(self.frequencies, float)
        phase = np.outer(t, w)
        s, c = np.sin(phase), np.cos(phase)
        a, b = self.sin_amplitudes, self.cos_amplitudes
        out = [s @ a.T + c @ b.T]
        if count > 1:
            out.append((c * w) @ a.T - (s * w) @ b.T)
        if count > 2:
            w2 = w * w
            out.append(-(s * w2) @ a.T - (c * w2) @ b.T)
        return tuple(out)


def random_harmonic(
    rng: np.random.Generator, dim: int, amplitude: float, frequencies: Sequence[float]
) -> HarmonicSignal:
    """The study's genFreq: for each channel in order, N sine then N cosine amplitudes
    ``amplitude·(U − 0.5)``, U ~ U(0, 1) from ``rng``."""
    f = np.asarray(frequencies, float)
    if dim < 1 or f.ndim != 1 or f.size == 0:
        raise ValueError("random_harmonic needs dim >= 1 and at least one frequency")
    draws = amplitude * (rng.uniform(size=(dim, 2 * f.size)) - 0.5)
    return HarmonicSignal(f, draws[:, : f.size].copy(), draws[:, f.size :].copy())


def harmonic_reference(
    signal: HarmonicSignal,
    t: np.ndarray,
    scale: Sequence[float] | np.ndarray | None = None,
    offset: Sequence[float] | np.ndarray | None = None,
    disturbance: np.ndarray | None = None,
) -> Reference:
    """``r = diag(scale) y + offset`` with ``ṙ, r̈`` scaled likewise, sampled at ``t``."""
    n = signal.dim
    scale = np.ones(n) if scale is None else np.asarray(scale, float)
    offset = np.zeros(n) if offset is None else np.asarray(offset, float)
    y, yd, ydd = signal.evaluate_all(t)
    r = y * scale + offset
    rd = yd * scale
    rdd = ydd * scale
    return Reference(np.asarray(t, float), r, rd, rdd, disturbance)


def sample_times(n_samples: int, timestep: float) -> np.ndarray:
    """t_k = k h, k = 0..n_samples−1."""
    return np.arange(n_samples) * timestep


# ------------------------------------------------------------------------------ CSV
#: Largest magnitude accepted per column kind of a reference CSV (SI units: s, rad, rad/s,
#: rad/s², N·m). Far beyond any motion of these robots: a larger value is a unit or typing
#: error, and one like 1e300 would overflow the simulation and its metrics.
CSV_MAX_ABS = {"t": 1e9, "r": 100.0, "rd": 1e3, "rdd": 1e5, "w": 1e4}
_CSV_UNITS = {"t": "s", "r": "rad", "rd": "rad/s", "rdd": "rad/s^2", "w": "N m"}
#: a field longer than this is refused (Python's csv module refuses above 128 KiB too, with
#: an error naming no row)
_CSV_FIELD_LIMIT = 1 << 17


def write_reference_csv(path: str | os.PathLike, reference: Reference) -> Path:
    """Write ``reference`` in the CSV layout above (atomically: a unique temporary name in
    the same folder, then renamed)."""
    path = Path(path)
    n = reference.dim
    header = ["t"] + [f"r_{j + 1}" for j in range(n)] + [f"rd_{j + 1}" for j in range(n)]
    header += [f"rdd_{j + 1}" for j in range(n)]
    cols = [reference.t[:, None], reference.r, reference.rd, reference.rdd]
    if reference.disturbance is not None:
        m = reference.disturbance.shape[1]
        header += [f"w_{j + 1}" for j in range(m)]
        cols.append(reference.disturbance)
    table = np.hstack(cols)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.tmp", dir=path.parent)
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            fh.write(",".join(header) + "\n")
            np.savetxt(fh, table, delimiter=",", fmt="%.17g")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _column_kind(name: str) -> tuple[str, int] | None:
    """``("rd", 3)`` for ``rd_3``; None for a name outside the layout."""
    if name == "t":
        return ("t", 0)
    prefix, sep, index = name.partition("_")
    if sep and prefix in ("r", "rd", "rdd", "w") and index.isdigit() and int(index) >= 1 and index[0] != "0":
        return (prefix, int(index))
    return None


def _check_header(where: str, header: list[str], dim: int, n_inputs: int | None) -> None:
    if not header or header[0] != "t":
        raise UserError(f"{where}: header must start with column 't', got {header[:1]}")
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise UserError(f"{where}: column '{name}' appears twice in the header")
        seen.add(name)
    needed = ["t"] + [f"{p}_{j + 1}" for p in ("r", "rd", "rdd") for j in range(dim)]
    for name in needed:
        if name not in seen:
            raise UserError(f"{where}: missing column '{name}'")
    for name in header:
        kind = _column_kind(name)
        if kind is None:
            raise UserError(
                f"{where}: unknown column '{name}' (the layout is t, r_1..r_{dim}, rd_1..rd_{dim}, "
                f"rdd_1..rdd_{dim}[, w_1..w_m])"
            )
        prefix, j = kind
        if prefix in ("r", "rd", "rdd") and j > dim:
            raise UserError(
                f"{where}: column '{name}': this experiment's reference has {dim} coordinates "
                f"(r_1..r_{dim}); the file has more"
            )
        if prefix == "w" and n_inputs is not None and j > n_inputs:
            raise UserError(
                f"{where}: column '{name}': the plant has {n_inputs} inputs (w_1..w_{n_inputs}), the file has more"
            )


def check_csv_file(path: str | os.PathLike, kind: str) -> Path:
    """``path`` as a Path when it names a regular file; else one-line :class:`UserError`
    naming the ``kind`` of CSV expected (``"reference"``, ``"tremor"``)."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{path}: is a folder, not a {kind} CSV file")
    if not path.exists():
        raise UserError(f"{path}: {kind} CSV not found")
    if not path.is_file():
        raise UserError(f"{path}: not a regular file (a {kind} CSV file is needed)")
    return path


def read_reference_csv(
    path: str | os.PathLike,
    *,
    dim: int,
    timestep: float,
    n_samples: int,
    n_inputs: int | None = None,
) -> Reference:
    """Read a reference CSV for a run of ``n_samples`` samples at ``timestep``.

    The header must name exactly the layout's columns for ``dim`` coordinates (and at most
    ``n_inputs`` disturbance columns); every value must be a finite number no larger in
    magnitude than :data:`CSV_MAX_ABS` allows for its column. Rows after the first
    ``n_samples`` are not read.

    Raises:
        UserError: one line naming the file and the row or column at fault.
    """
    path = check_csv_file(path, "reference")
    where = str(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:  # -sig: a leading BOM is no header text
            reader = csv.reader(fh)
            try:
                header = [h.strip() for h in next(reader)]
            except StopIteration:
                raise UserError(f"{where}: file is empty (a header row is required)") from None
            _check_header(where, header, dim, n_inputs)
            rows = list(itertools.islice(reader, n_samples))
    except UnicodeDecodeError:
        raise UserError(f"{where}: not a text CSV file") from None
    except csv.Error as exc:
        line = reader.line_num
        detail = str(exc)
        if "field larger than field limit" in detail:
            detail = f"a field is longer than {_CSV_FIELD_LIMIT // 1024} KiB"
        raise UserError(f"{where}: line {line}: not a valid CSV row ({detail})") from None
    w_cols = [h for h in header if h.startswith("w_")]
    if w_cols:
        m = n_inputs if n_inputs is not None else len(w_cols)
        for j in range(m):
            if f"w_{j + 1}" not in header:
                raise UserError(f"{where}: missing column 'w_{j + 1}' (w columns must cover all {m} inputs)")
    if len(rows) < n_samples:
        raise UserError(
            f"{where}: has {len(rows)} data rows, the run needs {n_samples} (duration / timestep + 1)"
        )
    index = {h: i for i, h in enumerate(header)}
    limits = [CSV_MAX_ABS[_column_kind(h)[0]] for h in header]  # type: ignore[index]
    data = np.empty((n_samples, len(header)))
    for k in range(n_samples):
        row = rows[k]
        if len(row) != len(header):
            raise UserError(f"{where}: row {k + 2} has {len(row)} fields, the header has {len(header)}")
        for i, cell in enumerate(row):
            try:
                value = float(cell)
            except ValueError:
                shown = cell if len(cell) <= 40 else cell[:37] + "..."
                raise UserError(
                    f"{where}: row {k + 2}, column '{header[i]}': not a number ({shown!r})"
                ) from None
            if not math.isfinite(value):
                raise UserError(f"{where}: row {k + 2}, column '{header[i]}': value is {cell.strip()}")
            if abs(value) > limits[i]:
                kind = _column_kind(header[i])[0]  # type: ignore[index]
                raise UserError(
                    f"{where}: row {k + 2}, column '{header[i]}': {value:g} {_CSV_UNITS[kind]} is not a "
                    f"physical value here (|value| <= {limits[i]:g} {_CSV_UNITS[kind]})"
                )
            data[k, i] = value
    t = data[:, index["t"]]
    expected = np.arange(n_samples) * timestep
    bad = np.flatnonzero(np.abs(t - (t[0] + expected)) > 1e-6 * timestep + 1e-9)
    if bad.size:
        k = int(bad[0])
        step = t[k] - t[k - 1] if k else t[0]
        raise UserError(
            f"{where}: row {k + 2}, column 't': time step {step:g} s differs from the plant step {timestep:g} s"
        )
    if abs(t[0]) > 1e-9:
        raise UserError(f"{where}: row 2, column 't': the first sample must be at t = 0, got {t[0]:g}")

    def cols(prefix: str, m: int) -> np.ndarray:
        return data[:, [index[f"{prefix}_{j + 1}"] for j in range(m)]]

    disturbance = None
    if w_cols:
        disturbance = cols("w", n_inputs if n_inputs is not None else len(w_cols))
    return Reference(expected, cols("r", dim), cols("rd", dim), cols("rdd", dim), disturbance)

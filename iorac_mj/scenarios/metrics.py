"""Metrics shared by the studies, and the strict-JSON form of a metrics document.

A metric that a run does not define (the "after 10 s" window of a 5-s run) is an
:class:`Undefined` value: a NaN float (arithmetic and the printed tables go on working)
that carries the reason. :func:`strict_document` turns a metrics document into strict
JSON (RFC 8259 has no NaN or Infinity): every undefined or non-finite number becomes
``null`` and the document's ``"undefined"`` entry maps its place (``runs.iorac.rms[0]``)
to the reason.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

#: key of a metrics document's map ``place -> reason`` of the values written as null
UNDEFINED_KEY = "undefined"


class Undefined(float):
    """NaN with the reason it is undefined (``reason``)."""

    reason: str

    def __new__(cls, reason: str) -> Undefined:
        value = super().__new__(cls, math.nan)
        value.reason = reason
        return value

    def __repr__(self) -> str:
        return f"Undefined({self.reason!r})"


def window_stats(error: np.ndarray, mask: np.ndarray) -> dict[str, list[float]]:
    """Per-column RMS and maximum absolute value of ``error`` (N, n) over the samples where
    ``mask`` (N,) is true; :class:`Undefined` when the window is empty (e.g. a window after
    10 s of a shorter run)."""
    e = error[mask]
    if e.size == 0:
        why = Undefined("no sample of the run falls in this window (the run is shorter)")
        return {"rms": [why] * error.shape[1], "max": [why] * error.shape[1]}
    return {"rms": np.sqrt(np.mean(e**2, axis=0)).tolist(), "max": np.max(np.abs(e), axis=0).tolist()}


def _reason(value: float) -> str:
    if isinstance(value, Undefined):
        return value.reason
    if math.isnan(value):
        return "not a number (undefined for this run)"
    return f"{'+' if value > 0 else '-'}infinity"


def strict_document(doc: Mapping[str, Any]) -> dict[str, Any]:
    """``doc`` with every NaN, infinity and :class:`Undefined` (also inside numpy arrays and
    scalars) replaced by ``None``, plus ``doc["undefined"] = {place: reason}`` when there
    were any (places as ``key.key[index]``)."""
    undefined: dict[str, str] = {}

    def walk(obj: Any, place: str) -> Any:
        if isinstance(obj, np.ndarray):
            obj = obj.tolist()
        elif isinstance(obj, np.generic):
            obj = obj.item()
        if isinstance(obj, bool) or obj is None or isinstance(obj, (int, str)):
            return obj
        if isinstance(obj, float):
            if math.isfinite(obj):
                return obj
            undefined[place] = _reason(obj)
            return None
        if isinstance(obj, Mapping):
            return {k: walk(v, f"{place}.{k}" if place else str(k)) for k, v in obj.items()}
        if isinstance(obj, (list, tuple)):
            return [walk(v, f"{place}[{i}]") for i, v in enumerate(obj)]
        return obj  # paths and the like: the JSON writer's default handles them

    out = walk(dict(doc), "")
    if undefined:
        out[UNDEFINED_KEY] = {**out.get(UNDEFINED_KEY, {}), **undefined}
    return out

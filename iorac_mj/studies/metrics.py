"""Metrics shared by the studies."""

from __future__ import annotations

import math

import numpy as np


def window_stats(error: np.ndarray, mask: np.ndarray) -> dict[str, list[float]]:
    """Per-column RMS and maximum absolute value of ``error`` (N, n) over the samples where
    ``mask`` (N,) is true; NaN when the window is empty."""
    e = error[mask]
    if e.size == 0:
        return {"rms": [math.nan] * error.shape[1], "max": [math.nan] * error.shape[1]}
    return {"rms": np.sqrt(np.mean(e**2, axis=0)).tolist(), "max": np.max(np.abs(e), axis=0).tolist()}

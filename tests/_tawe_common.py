"""Shared by the TAWE test modules: the fixture of the original model and the
relative-error measure used with it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

FIXTURE = json.loads((Path(__file__).parent / "fixtures" / "tawe_dynamics.json").read_text())
SAMPLES = FIXTURE["samples"]


def rel_err(actual, expected) -> float:
    """max |actual − expected| relative to the largest |expected| entry."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    return float(np.abs(actual - expected).max() / max(np.abs(expected).max(), 1e-300))

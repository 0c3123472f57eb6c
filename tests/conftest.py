"""Fixtures shared by the test modules.

* compiled robot models, built once per session: ``arm4d_model`` (the study's
  ``original`` plant), ``arm4d_rigid_model``, ``tawe_model``, ``wam_model`` (each robot's
  default parameter set, through :func:`iorac_mj.robots.load`). They are shared: a test
  must not change them (copy one with ``copy.deepcopy`` first, or load its own);
* the reference values of tests/fixtures: ``arm4d_fixture`` (arm4d_dynamics.json) and
  ``tawe_fixture`` (tawe_dynamics.json), parsed once;
* ``rel_err``: the one relative-error measure of the tests (:func:`rel_err` below).

Module-level code (a ``parametrize`` list) cannot take fixtures: iterate over the samples
inside the test, or parametrize over an index range and take the sample from the fixture.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

FIXTURES = Path(__file__).parent / "fixtures"


def rel_err(actual, expected, *, scale: float | None = None, floor: float = 1e-300) -> float:
    """``max |actual − expected|`` relative to ``scale`` (default: the largest
    ``|expected|`` entry), the denominator never below ``floor``.

    ``floor`` matters only when ``expected`` is (close to) all zeros: the default leaves
    the absolute error practically unscaled, a larger floor (e.g. 1e-12) accepts absolute
    errors up to ``floor × tolerance`` there.
    """
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    denominator = np.abs(expected).max() if scale is None else abs(float(scale))
    return float(np.abs(actual - expected).max() / max(denominator, floor))


@functools.cache
def load_fixture(name: str) -> dict[str, Any]:
    """Parsed JSON of ``tests/fixtures/<name>`` (cached: treat it as read-only)."""
    return json.loads((FIXTURES / name).read_text())


@pytest.fixture(scope="session", name="rel_err")
def rel_err_fixture():
    """The :func:`rel_err` function."""
    return rel_err


@pytest.fixture(scope="session")
def arm4d_fixture() -> dict[str, Any]:
    """tests/fixtures/arm4d_dynamics.json (keys ``meta``, ``theta_star``, ``states``)."""
    return load_fixture("arm4d_dynamics.json")


@pytest.fixture(scope="session")
def tawe_fixture() -> dict[str, Any]:
    """tests/fixtures/tawe_dynamics.json (keys ``meta``, ``samples``)."""
    return load_fixture("tawe_dynamics.json")


@pytest.fixture(scope="session")
def arm4d_model() -> mujoco.MjModel:
    """The Arm4D ``original`` plant (mass at the joint points, weight at the COMs)."""
    from iorac_mj import robots

    return robots.load("arm4d", plant="original")


@pytest.fixture(scope="session")
def arm4d_rigid_model() -> mujoco.MjModel:
    """The Arm4D ``rigid`` plant (consistent rigid bodies)."""
    from iorac_mj import robots

    return robots.load("arm4d", plant="rigid")


@pytest.fixture(scope="session")
def tawe_model() -> mujoco.MjModel:
    """The TAWE model with its default (plant) parameters."""
    from iorac_mj import robots

    return robots.load("tawe")


@pytest.fixture(scope="session")
def wam_model() -> mujoco.MjModel:
    """The WAM model with its default (nominal) parameters."""
    from iorac_mj import robots

    return robots.load("wam")


@pytest.fixture(scope="session")
def ray_cluster():
    """One local Ray cluster of 2 workers for the whole test session: the benchmark's and
    the sweeps' tests share it (``pool.cluster`` reuses a running cluster), so it starts
    once; yields its address."""
    from iorac_mj.bench import pool

    with pool.cluster(workers=2):
        import ray

        yield ray.get_runtime_context().gcs_address

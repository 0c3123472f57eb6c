"""The benchmark's and the sweeps' statistics (iorac_mj.bench.stats) against values
worked out by hand from their formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm, t

from iorac_mj.bench.stats import failure_rate, mean_ci, median_iqr, paired_difference


def wilson(k: int, n: int) -> tuple[float, float]:
    """The Wilson score interval written out (z of the two-sided 95 % level)."""
    z = norm.ppf(0.975)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


@pytest.mark.parametrize("k, n", [(0, 8), (1, 8), (3, 8), (8, 8), (1, 4), (5, 40)])
def test_failure_rate_is_the_wilson_interval(k, n):
    out = failure_rate(k, n)
    low, high = wilson(k, n)
    assert out["rate"] == k / n and out["n_failed"] == k and out["n_runs"] == n
    assert out["low"] == pytest.approx(max(low, 0.0), abs=1e-12)
    assert out["high"] == pytest.approx(min(high, 1.0), abs=1e-12)
    assert 0.0 <= out["low"] <= out["rate"] <= out["high"] <= 1.0
    if k == 0:
        assert out["low"] == 0.0 and out["high"] > 0.25  # no failures in 8 runs is no proof of 0 %


def test_failure_rate_of_no_runs_and_bad_counts():
    assert math.isnan(failure_rate(0, 0)["rate"])
    with pytest.raises(ValueError):
        failure_rate(3, 2)


def test_paired_difference_uses_only_shared_finite_seeds():
    a = {0: 1.0, 1: 2.0, 2: 4.0, 3: 7.0, 4: math.nan}
    ref = {0: 0.5, 1: 1.0, 2: 3.5, 3: 5.0, 5: 1.0}
    out = paired_difference(a, ref)
    d = np.array([0.5, 1.0, 0.5, 2.0])  # seeds 0-3 (4 is NaN, 5 has no pair)
    assert out["n"] == 4 and out["mean"] == pytest.approx(d.mean())
    assert out["ci95"] == pytest.approx(t.ppf(0.975, 3) * d.std(ddof=1) / 2.0)
    tstat = d.mean() / (d.std(ddof=1) / 2.0)
    assert out["p"] == pytest.approx(2 * t.sf(abs(tstat), 3))


def test_pairing_removes_the_shared_seed_effect():
    """Two controllers whose scores move together with the seed: the unpaired intervals
    overlap, the paired difference is clearly away from zero (the reason to pair)."""
    rng = np.random.default_rng(0)
    seed_effect = rng.normal(0, 1.0, 8)
    a = {s: 1.0 + v + rng.normal(0, 0.05) for s, v in enumerate(seed_effect)}
    b = {s: 1.3 + v + rng.normal(0, 0.05) for s, v in enumerate(seed_effect)}
    ma, mb = mean_ci(list(a.values())), mean_ci(list(b.values()))
    assert abs(ma["mean"] - mb["mean"]) < ma["ci95"] + mb["ci95"]
    diff = paired_difference(b, a)
    assert diff["mean"] - diff["ci95"] > 0.2 and diff["p"] < 1e-4


def test_median_iqr():
    out = median_iqr([5.0, 1.0, math.inf, 3.0, 2.0, 4.0, 100.0])
    assert out == {"median": 3.5, "q1": 2.25, "q3": 4.75}
    assert math.isnan(median_iqr([math.nan])["median"])

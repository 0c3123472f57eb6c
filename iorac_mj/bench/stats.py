"""Statistics and tables shared by the sweeps and the benchmark.

* :func:`flatten_metrics`: a metrics.json document as ``{path: number}`` (``a.b[2]``);
* :func:`mean_ci`: mean and the half-width of the 95 % confidence interval of the mean
  (Student t with n − 1 degrees of freedom);
* :func:`failure_rate`: the share of failed runs with its Wilson score interval;
* :func:`paired_difference`: the mean difference of two controllers over the seeds both
  completed, with its t interval and the paired t test's p value;
* :func:`median_iqr`: median and interquartile range (heavy-tailed scores);
* :func:`format_value`, :func:`markdown_table`: the Markdown summaries;
* :func:`json_safe`: NaN and infinities as ``null`` (strict JSON).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "failure_rate",
    "flatten_metrics",
    "format_estimate",
    "format_value",
    "json_safe",
    "markdown_table",
    "mean_ci",
    "median_iqr",
    "paired_difference",
]

#: confidence level of every interval the project reports
CONFIDENCE = 0.95


def flatten_metrics(doc: Any, prefix: str = "", skip: Iterable[str] = ()) -> dict[str, float | int]:
    """The numbers of a JSON document, keyed by their path: ``a.b`` for objects, ``a[2]``
    for lists; booleans, strings and ``null`` are left out; top-level keys in ``skip``
    (e.g. ``config``: the options, not results) too. Order: the document's."""
    skip = set(skip)
    out: dict[str, float | int] = {}

    def walk(node: Any, path: str) -> None:
        if isinstance(node, bool) or node is None or isinstance(node, str):
            return
        if isinstance(node, (int, float)):
            out[path] = node
        elif isinstance(node, Mapping):
            for key, value in node.items():
                if not path and key in skip:
                    continue
                walk(value, f"{path}.{key}" if path else str(key))
        elif isinstance(node, (list, tuple)):
            for i, value in enumerate(node):
                walk(value, f"{path}[{i}]")

    walk(doc, prefix)
    return out


def mean_ci(values: Sequence[float] | np.ndarray) -> dict[str, float]:
    """``{"n", "mean", "std", "ci95"}`` of a sample: the mean of the finite ``values`` and
    the half-width of its 95 % confidence interval, ``t_{0.975, n−1} s / √n`` with ``s``
    the sample standard deviation (``ddof=1``); ``ci95`` and ``std`` are NaN for fewer
    than two values, ``mean`` NaN for none."""
    from scipy.stats import t as student_t

    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    n = int(x.size)
    mean = float(np.mean(x)) if n else math.nan
    if n < 2:
        return {"n": n, "mean": mean, "std": math.nan, "ci95": math.nan}
    std = float(np.std(x, ddof=1))
    half = float(student_t.ppf(0.5 + CONFIDENCE / 2, n - 1) * std / math.sqrt(n))
    return {"n": n, "mean": mean, "std": std, "ci95": half}


def failure_rate(failed: int, runs: int) -> dict[str, float | int]:
    """``{"n_failed", "n_runs", "rate", "low", "high"}``: the share of failed runs and its
    95 % Wilson score interval (scipy's ``binomtest(...).proportion_ci(method="wilson")``;
    it stays inside [0, 1] and is not empty at 0 or n failures, unlike the normal
    approximation). No runs: NaN rate and interval."""
    from scipy.stats import binomtest

    failed, runs = int(failed), int(runs)
    if not 0 <= failed <= runs:
        raise ValueError(f"failure_rate: {failed} failed of {runs} runs")
    if runs == 0:
        return {"n_failed": 0, "n_runs": 0, "rate": math.nan, "low": math.nan, "high": math.nan}
    ci = binomtest(failed, runs).proportion_ci(confidence_level=CONFIDENCE, method="wilson")
    return {
        "n_failed": failed,
        "n_runs": runs,
        "rate": failed / runs,
        "low": float(ci.low),
        "high": float(ci.high),
    }


def paired_difference(values: Mapping[int, float], reference: Mapping[int, float]) -> dict[str, float]:
    """``values − reference`` over the seeds where both are finite (runs that share a seed
    share its reference, disturbance and plant): ``{"n", "mean", "ci95", "p"}``, the
    mean paired difference, the half-width of its 95 % t interval and the two-sided p
    value of the paired t test (scipy's ``ttest_rel``); NaN where fewer than two pairs or
    no spread."""
    from scipy.stats import ttest_rel

    seeds = sorted(s for s in values if s in reference)
    pairs = [(float(values[s]), float(reference[s])) for s in seeds]
    pairs = [(a, b) for a, b in pairs if math.isfinite(a) and math.isfinite(b)]
    diff = np.array([a - b for a, b in pairs])
    est = mean_ci(diff)
    p = math.nan
    if len(pairs) >= 2 and np.std(diff) > 0:
        a, b = np.array(pairs).T
        p = float(ttest_rel(a, b).pvalue)
    return {"n": est["n"], "mean": est["mean"], "ci95": est["ci95"], "p": p}


def median_iqr(values: Sequence[float] | np.ndarray) -> dict[str, float]:
    """``{"median", "q1", "q3"}`` of the finite ``values`` (NumPy's linear quantiles); NaN
    for none."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if not x.size:
        return {"median": math.nan, "q1": math.nan, "q3": math.nan}
    q1, median, q3 = np.quantile(x, [0.25, 0.5, 0.75])
    return {"median": float(median), "q1": float(q1), "q3": float(q3)}


def format_value(value: float | None, digits: int = 3) -> str:
    """``value`` with ``digits`` significant digits; ``–`` for missing or NaN."""
    if value is None or not math.isfinite(value):
        return "–"
    return f"{value:.{digits}g}"


def format_estimate(est: Mapping[str, Any] | None, digits: int = 3) -> str:
    """``mean ± ci95`` (``mean`` alone when there is no interval)."""
    if est is None or est.get("mean") is None or not math.isfinite(est["mean"]):
        return "–"
    ci = est.get("ci95")
    if ci is None or not math.isfinite(ci):
        return format_value(est["mean"], digits)
    return f"{format_value(est['mean'], digits)} ± {format_value(ci, 2)}"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub-flavoured Markdown table (``|`` in cells escaped)."""

    def cell(text: str) -> str:
        return str(text).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def json_safe(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by ``None`` and numpy scalars and
    arrays made plain (strict JSON: ``json.dumps(..., allow_nan=False)`` accepts it)."""
    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj

"""The experiments' figures on short runs: every axes is scaled to the data the
run drew (nothing clipped by a fixed range, no curve squeezed into a sliver of the axes),
every labelled axis carries a unit, and no legend sits on the plot area.

Each figure is checked as drawn, just before it is saved (``save_figure_atomic`` wrapped).
"""

from __future__ import annotations

import re

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from matplotlib.axes import Axes  # noqa: E402
from mpl_toolkits.mplot3d import Axes3D  # noqa: E402

from iorac_mj import runtime  # noqa: E402
from iorac_mj.studies import wam as wam_study  # noqa: E402
from iorac_mj.studies.arm4d import Arm4DStudy  # noqa: E402
from iorac_mj.studies.base import run_study  # noqa: E402
from iorac_mj.studies.tawe import TaweStudy  # noqa: E402
from iorac_mj.studies.tawe_wki import TaweWkiStudy  # noqa: E402

UNIT = re.compile(r"\[[^\]]+\]")
RUNS = {
    "arm4d_link4": (lambda: Arm4DStudy("link4"), ["--duration", "0.3"]),
    "arm4d_link34": (lambda: Arm4DStudy("link34"), ["--duration", "0.3"]),
    "arm4d_disturbance": (lambda: Arm4DStudy("disturbance"), ["--duration", "0.3"]),
    "tawe_no_wki": (TaweStudy, ["--duration", "0.3"]),
    "tawe_wki": (TaweWkiStudy, ["--duration", "0.3", "--identification", "0.2"]),
    "wam_joint_control": (
        wam_study.WamStudy,
        ["--duration", "1", "--controllers", "computed_torque"],  # (the EKF figure needs it)
    ),
}


def _visible_ticklabels(labels) -> bool:
    return any(t.get_visible() and t.get_text() for t in labels)


def _data_values(ax: Axes) -> tuple[np.ndarray, np.ndarray]:
    """The x and the y values drawn in data coordinates (an axhline counts for y, an
    axvline for x)."""
    xs, ys = [], []
    for line in ax.get_lines():
        transform = line.get_transform()
        x = np.asarray(line.get_xdata(), float)
        y = np.asarray(line.get_ydata(), float)
        if transform in (ax.transData, ax.get_xaxis_transform()):
            xs.append(x[np.isfinite(x)])
        if transform in (ax.transData, ax.get_yaxis_transform()):
            ys.append(y[np.isfinite(y)])
    empty = np.zeros(0)
    return (np.concatenate(xs) if xs else empty), (np.concatenate(ys) if ys else empty)


def check_figure(fig, name: str) -> list[str]:
    """What is wrong with a drawn figure (empty when nothing)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    problems = []
    axes = [ax for ax in fig.axes if ax.axison]
    for k, ax in enumerate(axes):
        where = f"{name} axes {k} ({ax.get_title() or ax.get_ylabel()})"
        if isinstance(ax, Axes3D):
            for label in (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()):
                if not UNIT.search(label):
                    problems.append(f"{where}: 3D axis label {label!r} has no unit")
            continue
        if not UNIT.search(ax.get_ylabel()):
            problems.append(f"{where}: y label {ax.get_ylabel()!r} has no unit")
        if _visible_ticklabels(ax.get_xticklabels()) and not UNIT.search(ax.get_xlabel()):
            problems.append(f"{where}: x label {ax.get_xlabel()!r} has no unit")
        xs, ys = _data_values(ax)
        (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
        tol_x, tol_y = 1e-9 * max(1.0, abs(x1 - x0)), 1e-9 * max(1.0, abs(y1 - y0))
        if xs.size and (xs.min() < x0 - tol_x or xs.max() > x1 + tol_x):
            problems.append(f"{where}: x data [{xs.min():g}, {xs.max():g}] outside the axis [{x0:g}, {x1:g}]")
        if ys.size:
            if ax.get_yscale() == "linear":
                if ys.min() < y0 - tol_y or ys.max() > y1 + tol_y:
                    problems.append(
                        f"{where}: y data [{ys.min():g}, {ys.max():g}] clipped by the axis [{y0:g}, {y1:g}]"
                    )
                span = ys.max() - ys.min()
                if span > 0 and span < 0.5 * (y1 - y0):
                    problems.append(
                        f"{where}: y data [{ys.min():g}, {ys.max():g}] fill less than half the axis [{y0:g}, {y1:g}]"
                    )
            elif ys.max() > y1 * (1 + 1e-9):
                problems.append(f"{where}: the peak {ys.max():g} is above the log axis top {y1:g}")
        legend = ax.get_legend()
        if legend is not None:
            box = legend.get_window_extent(renderer)
            for other in axes:
                if box.overlaps(other.get_window_extent(renderer)):
                    problems.append(f"{where}: its legend lies on a plot area")
                    break
    return problems


@pytest.mark.parametrize("experiment", list(RUNS))
def test_figures_fit_the_run_have_units_and_legends_beside(experiment, tmp_path, monkeypatch):
    found: dict[str, list[str]] = {}
    save = runtime.save_figure_atomic

    def checked_save(fig, path, *args, **kwargs):
        found[str(path)] = check_figure(fig, path.name)
        return save(fig, path, *args, **kwargs)

    monkeypatch.setattr(runtime, "save_figure_atomic", checked_save)
    make, argv = RUNS[experiment]
    out = tmp_path / "out"
    assert run_study(make(), [*argv, "--no-mcap", "--no-progress", "--out", str(out)]) == 0
    pngs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert pngs and sorted(found) == sorted(str(out / "figures" / n) for n in pngs)
    problems = [p for ps in found.values() for p in ps]
    assert not problems, "\n".join(problems)


def test_the_check_catches_a_clipped_unlabelled_figure_with_a_legend_on_the_curves():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    t = np.linspace(0, 0.3, 50)
    ax.plot(t, 0.2 * np.sin(20 * t), label="e")
    ax.set_ylim(-0.05, 0.05)  # a fixed range from the paper
    ax.set_ylabel("rad")
    ax.legend(loc="upper right")
    problems = check_figure(fig, "bad")
    plt.close(fig)
    assert any("clipped" in p for p in problems)
    assert any("has no unit" in p for p in problems)
    assert any("legend lies on a plot area" in p for p in problems)

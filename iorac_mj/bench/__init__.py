"""The benchmark and the sweeps: scenarios scored across seeds, on Ray.

* :mod:`iorac_mj.bench.benchmark`: the benchmark command (``python -m iorac_mj.bench``):
  controllers scored on the tasks, the leaderboard;
* :mod:`iorac_mj.bench.tasks`: the benchmark's tasks, built from the scenario registry
  (:mod:`iorac_mj.scenarios`), and their metrics;
* :mod:`iorac_mj.bench.sweep`: an experiment over seeds and a grid of its options
  (``python -m iorac_mj.sweep``);
* :mod:`iorac_mj.bench.pool`: independent jobs on a Ray cluster (local or joined);
* :mod:`iorac_mj.bench.stats`: flattened metrics, intervals, paired differences, failure
  rates, Markdown tables.

The speed scripts of the project are elsewhere (benchmarks/, docs/speed.md).
"""

from iorac_mj.bench.benchmark import main, parser

__all__ = ["main", "parser"]

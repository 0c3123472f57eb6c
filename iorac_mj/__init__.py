"""iorac-mj: MuJoCo simulation environments for model-based control of rehabilitation
exoskeletons (IO-RAC on Arm4D and TAWE) and of a Barrett WAM arm.

Pipeline: robots (models, parameters) -> dynamics (model-side terms) -> estimation ->
control -> sim (one runner) -> recorders (arrays, MCAP, video) -> experiments.
"""

__version__ = "0.1.0"

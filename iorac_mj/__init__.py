"""iorac-mj: MuJoCo simulation environments for model-based control of rehabilitation
exoskeletons (IO-RAC on Arm4D and TAWE) and of a Barrett WAM arm.

Pipeline: robots (models, parameters) -> dynamics (model-side terms) -> estimation ->
control -> sim (one runner) -> recorders (arrays, MCAP, video) -> experiments.
"""

from iorac_mj.environment import prepare_environment as _prepare_environment

__version__ = "0.1.0"

# before any library reads them: environment variables that would make an import fail
# are refused in one line (or given a working fallback); see iorac_mj.environment
_prepare_environment()

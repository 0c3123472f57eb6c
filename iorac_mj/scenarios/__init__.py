"""What a run is, for every surface: one module per scenario family (its configuration, the
reference, disturbance and tremor drawn from the seed, the study's controllers and their
options, the plant and its attachment, timing, θ* and the run's metrics), the run assembly
(:mod:`~iorac_mj.scenarios.core`) and the one registry the experiments, the benchmark, the
environments and the sweeps derive from (:mod:`~iorac_mj.scenarios.registry`)."""

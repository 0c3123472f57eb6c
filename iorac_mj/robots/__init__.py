"""Robot models: parameter sets, MjSpec loading and plant wrappers."""

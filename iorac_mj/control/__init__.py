"""Controllers (iorac_mj.sim.Controller protocol)."""

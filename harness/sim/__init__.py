"""Flying a run: the run object, the worlds (unicycle, JSBSim), the law's side of a step, the
lockstep loop, and the monitors that measure it (separation, agents, inner loops, approaches)."""

from harness.sim.numba_cache import configure as _configure_numba_cache

_configure_numba_cache()  # before any kernel of harness.sim is defined (see numba_cache)

"""Flying a run: the run object, the worlds (unicycle, JSBSim), the law's side of a step, the
lockstep loop, and the monitors that measure it (separation, agents, inner loops, approaches)."""

"""The inner loops on paper: linear closed loops around JSBSim's linearization, successive-loop-
closure design, margins and checks against JSBSim, and ``harness gains``' report."""

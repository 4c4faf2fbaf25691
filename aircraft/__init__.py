"""Plants: the unicycle model (and, later, JSBSim fixed-wing aircraft).

Every plant presents the same interface: arrays over all agents, stepped one
integer tick at a time, time derived as ``tick * dt``.
"""

"""Control laws: pure, vectorized functions over all agents.

Nothing here imports a plant or the harness. Angles are the paper's ``theta``
(counter-clockwise from east, radians); lengths in metres, speeds in m/s.
"""

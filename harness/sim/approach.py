"""Why an intrusion happened: per-agent running sums over each pair's approach.

When a pair intrudes, the stretch from the moment its surface distance fell
below Ra (the avoidance-only zone) to the intrusion is examined for both
agents: the fraction of time the turn-rate or bank limit cut the command,
how far the achieved turn rate lagged the realisable command (the command
within the turn-rate envelope), and the fraction of time the law already held
minimum speed. The cause named is the first that holds of: the limit
(limited >= 50 % of the approach), ``inner-loop lag`` (mean lag >= 25 % of
the mean realisable command), ``speed band`` (at Vmin >= 50 %), else ``law``
(the law itself let them close).
"""

import numpy as np

from harness.results.summary import AgentDiagnosis, Diagnosis

# tolerance of the at-Vmin test: the law's speed is Vmax - (Vmax - Vmin) w, exact at w = 1 to rounding
AT_VMIN_MPS = 1e-9


class ApproachLog:
    LIMITED, LAG, SPEED = 0.5, 0.25, 0.5

    def __init__(self, n: int, limit_name: str, v_min_mps: np.ndarray, compiled: bool = False):
        """``compiled``: the sums kept by :func:`harness.sim.kernels.monitors.approach_interval`
        (the same arrays, updated in place either way)."""
        self.limit_name = limit_name
        self.compiled = compiled
        self.v_min_mps = np.array(v_min_mps, dtype=float)
        # running sums per agent: ticks, limited ticks, |lag| x ticks, |realisable cmd| x ticks, at-Vmin ticks
        self.total = np.zeros((n, 5))
        self.before = self.total.copy()  # the sums as of the previous sample
        self._start: dict[int, np.ndarray] = {}  # pair index -> both agents' sums when its approach began

    def observe_interval(self, interval):
        """The interval since the last sample (a :class:`harness.sim.loop.Interval`)."""
        ticks = interval.ticks
        realisable = interval.u_applied_rad_s
        if self.compiled:
            from harness.sim.kernels.monitors import approach_interval

            approach_interval(ticks, interval.obs.turn_rate_rad_s, realisable, interval.v_cmd_mps, interval.limited_ticks,
                              self.v_min_mps, self.total, self.before)
            return
        lag = np.abs(interval.obs.turn_rate_rad_s - realisable)
        at_vmin = interval.v_cmd_mps <= self.v_min_mps + AT_VMIN_MPS
        self.before[:] = self.total
        self.total += np.stack(
            (np.full(len(lag), ticks), interval.limited_ticks, lag * ticks, np.abs(realisable) * ticks, at_vmin * ticks), axis=1
        )

    def begin(self, p: int, i: int, j: int):
        """Pair ``p`` came within Ra during the last interval: its approach starts at the previous sample."""
        self._start[p] = self.before[[i, j]].copy()

    def diagnose(self, p: int, i: int, j: int, since_s: float | None) -> Diagnosis:
        window = self.total[[i, j]] - self._start.get(p, self.before[[i, j]])
        agents = []
        for ticks, limited, lag, cmd, vmin in window:
            ticks = max(ticks, 1.0)
            agents.append(AgentDiagnosis(float(limited / ticks), float(lag / cmd) if cmd > 0 else 0.0, float(vmin / ticks)))
        if any(a.limited_fraction >= self.LIMITED for a in agents):
            cause = self.limit_name
        elif any(a.lag_ratio >= self.LAG for a in agents):
            cause = "inner-loop lag"
        elif any(a.at_vmin_fraction >= self.SPEED for a in agents):
            cause = "speed band"
        else:
            cause = "law"
        return Diagnosis(since_s, tuple(agents), cause)

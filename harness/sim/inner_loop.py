"""How well the 6-DOF aircraft realised the law's commands, per aircraft, before arrival.

Sampled at law steps, except the bank: JSBSim's autopilot system watches it
every frame (the largest |bank| and the frames above the bank limit), so an
exceedance of the bank limit is reported with its frame-by-frame peak and
duration however short it is.
"""

import numpy as np

from harness.results.summary import BankExceedance, InnerLoopRecord

ERRORS = ("turn", "realisable_turn", "speed", "altitude")


class InnerLoopMonitor:
    def __init__(self, n: int, tick_rate_hz: int, altitude_ref_m: np.ndarray, bank_limit_rad: np.ndarray):
        self.tick_rate_hz = tick_rate_hz
        self.altitude_ref_m = altitude_ref_m
        self.bank_limit_rad = bank_limit_rad
        self.samples = np.zeros(n, dtype=np.int64)
        # one row per error of ERRORS: updated with one numpy call each, whatever their number
        self.sq = np.zeros((len(ERRORS), n))
        self.max = np.zeros((len(ERRORS), n))
        self._errors = np.empty((len(ERRORS), n))
        self.bank_limited_ticks = np.zeros(n, dtype=np.int64)
        self.ticks = np.zeros(n, dtype=np.int64)
        self.max_load_factor = np.full(n, -np.inf)
        self.max_bank_rad = np.zeros(n)
        self._episodes: list[list[BankExceedance]] = [[] for _ in range(n)]
        self._open: dict[int, list] = {}  # agent -> [start tick, end tick, frames above, peak]

    def observe_interval(self, interval):
        """The achieved state at a law step against the command held since the last one."""
        obs, active = interval.obs, interval.active
        errors = self._errors  # rows in the order of ERRORS
        np.subtract(obs.turn_rate_rad_s, interval.u_cmd_rad_s, out=errors[0])
        np.subtract(obs.turn_rate_rad_s, interval.u_applied_rad_s, out=errors[1])
        np.subtract(obs.speed_mps, interval.v_cmd_mps, out=errors[2])
        np.subtract(obs.altitude_m, self.altitude_ref_m, out=errors[3])
        e = np.where(active, errors, 0.0)
        self.sq += e * e
        np.maximum(self.max, np.abs(e), out=self.max)
        self.samples += active
        self.bank_limited_ticks += np.where(active, interval.limited_ticks, 0)
        self.ticks += np.where(active, interval.ticks, 0)
        self.max_load_factor = np.where(active, np.maximum(self.max_load_factor, obs.load_factor), self.max_load_factor)
        peak = interval.bank_peak_rad
        self.max_bank_rad = np.where(active, np.maximum(self.max_bank_rad, peak), self.max_bank_rad)
        over = np.where(active, interval.bank_over_limit_frames, 0)
        if not self._open and not over.any():  # the common case: no exceedance open or starting
            return
        end, start = obs.tick, obs.tick - interval.ticks
        for k in np.flatnonzero(over > 0):
            episode = self._open.setdefault(int(k), [start, end, 0, 0.0])
            episode[1], episode[2], episode[3] = end, episode[2] + int(over[k]), max(episode[3], float(peak[k]))
        for k in [k for k in self._open if over[k] == 0]:
            self._close(k)

    def episode(self, k: int, start_tick: int, end_tick: int, frames: int, peak_rad: float, closed: bool):
        """Aircraft ``k``'s exceedance as compiled code tracked it (its start and end ticks,
        the frames above the limit, the peak): closed now, or still open."""
        self._open[k] = [start_tick, end_tick, frames, peak_rad]
        if closed:
            self._close(k)

    def _close(self, k: int):
        start, end, frames, peak = self._open.pop(k)
        hz = self.tick_rate_hz
        self._episodes[k].append(BankExceedance(start / hz, end / hz, frames / hz, peak))

    def finish(self):
        for k in list(self._open):
            self._close(k)

    def records(self) -> list[InnerLoopRecord]:
        n = np.maximum(self.samples, 1)
        rms = dict(zip(ERRORS, np.sqrt(self.sq / n)))
        largest = dict(zip(ERRORS, self.max))
        out = []
        for a in range(len(self.samples)):
            out.append(InnerLoopRecord(
                turn_rate_error_rms_rad_s=float(rms["turn"][a]),
                turn_rate_error_max_rad_s=float(largest["turn"][a]),
                realisable_turn_rate_error_rms_rad_s=float(rms["realisable_turn"][a]),
                realisable_turn_rate_error_max_rad_s=float(largest["realisable_turn"][a]),
                speed_error_rms_mps=float(rms["speed"][a]),
                speed_error_max_mps=float(largest["speed"][a]),
                bank_limited_fraction=float(self.bank_limited_ticks[a] / max(self.ticks[a], 1)),
                max_bank_rad=float(self.max_bank_rad[a]),
                bank_limit_rad=float(self.bank_limit_rad[a]),
                bank_limit_exceedances=tuple(self._episodes[a]),
                altitude_deviation_rms_m=float(rms["altitude"][a]),
                altitude_deviation_max_m=float(largest["altitude"][a]),
                max_load_factor=float(self.max_load_factor[a]) if np.isfinite(self.max_load_factor[a]) else None,
            ))
        return out


class NoWorldMetrics:
    """The unicycle world's: nothing beyond what every world reports."""

    def observe_interval(self, interval):
        pass

    def finish(self):
        pass

    def records(self):
        return None

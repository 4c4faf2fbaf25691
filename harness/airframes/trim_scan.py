"""Where a JSBSim model flies: level FULL trims over a range of speeds at one altitude.

Each speed is trimmed exactly as a run trims its aircraft (``aircraft.linear_model.trimmed_fleet``:
same adapter, same initial-condition order, FULL trim). JSBSim's complaint when a trim
fails ("Sorry, udot doesn't appear to be trimmable") is held off the console by the
adapter and handed over in its error (``SetupError.complaint``): it lands in the result.
The model's load-time warnings, which JSBSim's logger prints on ``sys.stderr`` at every
load (a scan loads the model once per speed), are not about the trim: they are dropped.
"""

import contextlib
import io
import math
from dataclasses import dataclass

from aircraft.geodesy import FT_M
from aircraft.jsbsim_fleet import JSBSimModel, SetupError
from aircraft.linear_model import DesignPoint, trimmed_fleet

FDM_DT_S = 1.0 / 120.0  # the run's default FDM step (harness.config.scenario.Simulation)
WINGSPAN = "metrics/bw-ft"  # the model's <metrics><wingspan>
ELEVATOR_DEG = "fcs/elevator-pos-deg"  # not every model's FCS names its elevator position so


@dataclass(frozen=True)
class TrimResult:
    """One level FULL trim; the flight figures are nan where it failed."""

    speed_mps: float
    trimmed: bool
    throttle: float  # fcs/throttle-cmd-norm, 0-1
    alpha_deg: float
    pitch_trim: float  # fcs/pitch-trim-cmd-norm: the elevator command the trim sets, -1..1
    elevator_deg: float  # the elevator's deflection (nan where the model has no fcs/elevator-pos-deg)
    complaint: str  # JSBSim's words when the trim failed ("" when it trimmed)


@dataclass(frozen=True)
class TrimScan:
    model: JSBSimModel
    altitude_m: float
    wingspan_m: float
    results: tuple[TrimResult, ...]

    @property
    def band(self) -> tuple[float, float] | None:
        """(lowest, highest) speed of the widest run of consecutive scanned speeds that all trim."""
        best, run = None, []
        for r in self.results:
            run = run + [r.speed_mps] if r.trimmed else []
            if run and (best is None or run[-1] - run[0] > best[1] - best[0]):
                best = (run[0], run[-1])
        return best

    def gaps(self) -> tuple[float, ...]:
        """Speeds that fail to trim between two that trim elsewhere in the scan (outside the band or inside)."""
        ok = [r.speed_mps for r in self.results if r.trimmed]
        if not ok:
            return ()
        return tuple(r.speed_mps for r in self.results if not r.trimmed and ok[0] < r.speed_mps < ok[-1])


def _load_warnings_dropped():
    return contextlib.redirect_stderr(io.StringIO())  # where jsbsim_fleet's logger prints them


def trim_at(model: JSBSimModel, speed_mps: float, altitude_m: float) -> tuple[TrimResult, float]:
    """(the trim at this speed and altitude, the model's wingspan in m); a model that does not
    load raises :class:`aircraft.jsbsim_fleet.SetupError` (its cause says why)."""
    nan = math.nan
    try:
        with _load_warnings_dropped():
            fleet = trimmed_fleet(model, DesignPoint(speed_mps, altitude_m), FDM_DT_S)
    except SetupError as exc:
        if exc.speed_mps is None:  # not a trim: the model did not load, or lacks a property
            raise
        said = exc.complaint or "the trim did not converge (JSBSim gave no reason)"
        return TrimResult(speed_mps, False, nan, nan, nan, nan, said), nan
    fdm = fleet.fdms[0]
    pm = fdm.get_property_manager()
    elevator = fdm[ELEVATOR_DEG] if pm.hasNode(ELEVATOR_DEG) else nan
    span = fdm[WINGSPAN] * FT_M if pm.hasNode(WINGSPAN) else nan
    result = TrimResult(speed_mps, True, fdm["fcs/throttle-cmd-norm"], fdm["aero/alpha-deg"], fdm["fcs/pitch-trim-cmd-norm"], elevator, "")
    return result, span


def scan_speeds(lo_mps: float, hi_mps: float, step_mps: float) -> tuple[float, ...]:
    n = int(math.floor((hi_mps - lo_mps) / step_mps + 1e-9))
    return tuple(round(lo_mps + k * step_mps, 6) for k in range(n + 1))


def trim_scan(model: JSBSimModel, altitude_m: float, speeds_mps, progress=None) -> TrimScan:
    """Trim ``model`` level at ``altitude_m`` at each speed; ``progress(fraction)`` after each."""
    results, span = [], math.nan
    for k, v in enumerate(speeds_mps):
        result, s = trim_at(model, float(v), altitude_m)
        results.append(result)
        span = s if math.isnan(span) else span
        if progress:
            progress((k + 1) / len(speeds_mps))
    if math.isnan(span):  # no speed trimmed: the span is read off the loaded model all the same
        span = wingspan_m(model)
    return TrimScan(model, altitude_m, span, tuple(results))


def wingspan_m(model: JSBSimModel) -> float:
    from aircraft.jsbsim_fleet import _new_fdm

    with _load_warnings_dropped():
        fdm = _new_fdm(model, FDM_DT_S)
    pm = fdm.get_property_manager()
    return fdm[WINGSPAN] * FT_M if pm.hasNode(WINGSPAN) else math.nan

"""Where a JSBSim model flies: level FULL trims over a range of speeds at one altitude.

Each speed is trimmed exactly as a run trims its aircraft (``aircraft.linear_model.trimmed_fleet``:
same adapter, same initial-condition order, FULL trim). JSBSim's trim states its
complaint ("Sorry, udot doesn't appear to be trimmable") through its logger, which
the adapter prints on ``sys.stderr``, or, without a logger, with C++ I/O on file
descriptor 1, past Python's ``sys.stdout``. The scan holds both during each trim, so
the complaint lands in the result instead of on the console.
"""

import contextlib
import ctypes
import io
import math
import os
import sys
import tempfile
from dataclasses import dataclass

from aircraft.geodesy import FT_M
from aircraft.jsbsim_fleet import JSBSimModel, SetupError
from aircraft.linear_model import DesignPoint, trimmed_fleet

FDM_DT_S = 1.0 / 120.0  # the run's default FDM step (harness.config.scenario.Simulation)
WINGSPAN = "metrics/bw-ft"  # the model's <metrics><wingspan>
ELEVATOR_DEG = "fcs/elevator-pos-deg"  # not every model's FCS names its elevator position so
_LIBC = ctypes.CDLL(None)


@contextlib.contextmanager
def captured_output():
    """Everything JSBSim says inside the block (``sys.stderr`` and file descriptor 1), as
    ``lines``: a list filled on exit."""
    lines: list[str] = []
    sys.stdout.flush()
    _LIBC.fflush(None)
    said = io.StringIO()
    with tempfile.TemporaryFile() as sink, contextlib.redirect_stderr(said):
        saved = os.dup(1)
        os.dup2(sink.fileno(), 1)
        try:
            yield lines
        finally:
            _LIBC.fflush(None)  # C stdio buffers a non-terminal fd 1: push it into the sink first
            os.dup2(saved, 1)
            os.close(saved)
            sink.seek(0)
            text = said.getvalue() + "\n" + sink.read().decode("utf-8", "replace")
            lines += [line.strip() for line in text.splitlines() if line.strip()]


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

    def at(self, speed_mps: float) -> TrimResult:
        return min(self.results, key=lambda r: abs(r.speed_mps - speed_mps))


def trim_at(model: JSBSimModel, speed_mps: float, altitude_m: float) -> tuple[TrimResult, float]:
    """(the trim at this speed and altitude, the model's wingspan in m); a model that does not
    load raises :class:`aircraft.jsbsim_fleet.SetupError` (its cause says why)."""
    nan = math.nan
    with captured_output() as printed:
        try:
            fleet = trimmed_fleet(model, DesignPoint(speed_mps, altitude_m), FDM_DT_S)
        except SetupError as exc:
            if not exc.cause.startswith("trim failed"):
                raise
            fleet = None
    if fleet is None:
        # the trim's own words; a model's load-time warnings, printed alongside, are not about the trim
        said = "; ".join(dict.fromkeys(line for line in printed if "trim" in line.lower())) or "the trim did not converge (JSBSim gave no reason)"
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

    with captured_output():
        fdm = _new_fdm(model, FDM_DT_S)
    pm = fdm.get_property_manager()
    return fdm[WINGSPAN] * FT_M if pm.hasNode(WINGSPAN) else math.nan

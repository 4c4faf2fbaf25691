"""Step convergence as a reported figure: how far the headline moves at twice the rates.

The unicycle integrates exactly, so its only discretisation is the zero-order
hold of the law's commands at ``sensing.rate_hz``; the 6-DOF world adds
JSBSim's integration step and the autopilot's rate. ``harness run
--check-step`` flies the run again with the tick, law and autopilot rates
doubled and compares every headline figure against a tolerance stated with
it (the constants below): a run whose figures stay within them is converged at
its rates.
"""

import dataclasses
from dataclasses import dataclass

from harness.output.tables import cell, text_table
from harness.results.records import to_json

# Margins and separations: 1 % of the closest pair's contact distance r_i + r_j (2 cm for
# the paper's 1 m agents, 1 m for Aerosondes): a hundredth of what an intrusion costs, and
# above the 1 cm the paper's scenarios move when converged. Times: two law periods of the
# coarse run (the acceptance and blocked tests run at the law rate), or 1 % of the duration
# for blocked time, which sums many stretches each quantised to a law period.
MARGIN_FRACTION_OF_CONTACT = 0.01
TIME_LAW_PERIODS = 2
BLOCKED_FRACTION_OF_DURATION = 0.01
# Times are tick / rate at both rates, so a change of exactly two law periods can come out a
# few ulp above it: 1 ns, far below any period, keeps that case within.
TIME_ROUNDING_S = 1e-9


@dataclass(frozen=True)
class FigureChange:
    figure: str
    coarse: float | int | str | None
    fine: float | int | str | None
    change: float | None
    tolerance: str
    within: bool


@dataclass(frozen=True)
class StepCheck:
    coarse_rates_hz: dict[str, int]  # tick, law, autopilot
    fine_rates_hz: dict[str, int]
    figures: tuple[FigureChange, ...]

    @property
    def converged(self) -> bool:
        return all(f.within for f in self.figures)

    def to_json(self) -> dict:
        return to_json(self) | {"converged": self.converged}

    def brief(self) -> dict:
        """What a baseline keeps of it: the verdict, the rates, how far the margin moved, what moved."""
        margin = next((f.change for f in self.figures if f.figure == "min margin m"), None)
        return {"converged": self.converged, "fine_rates_hz": self.fine_rates_hz, "min_margin_change_m": margin,
                "moved": [f.figure for f in self.figures if not f.within]}


def refined(scenario, factor: int = 2):
    """The scenario with its tick, law and autopilot rates multiplied by ``factor``."""
    sim, sensing, sixdof = scenario.simulation, scenario.sensing, scenario.sixdof
    return dataclasses.replace(
        scenario,
        simulation=dataclasses.replace(sim, tick_rate_hz=factor * sim.tick_rate_hz),
        sensing=dataclasses.replace(sensing, rate_hz=factor * sensing.rate_hz),
        sixdof=dataclasses.replace(sixdof, autopilot_rate_hz=factor * sixdof.autopilot_rate_hz),
    )


def _rates(setup) -> dict[str, int]:
    r = setup.rates
    return {"tick": r.tick_hz, "law": r.law_hz} | ({"autopilot": r.autopilot_hz} if r.autopilot_hz else {})


def _world_figures(prefix, coarse, fine, law_period_s: float, duration_s: float) -> list[FigureChange]:
    out = []

    def same(name, a, b):
        out.append(FigureChange(prefix + name, a, b, None, "equal", a == b))

    def near(name, a, b, tol, tol_text):
        if a is None or b is None:
            same(name, a, b)
            return
        out.append(FigureChange(prefix + name, a, b, b - a, f"|change| <= {tol_text}", abs(b - a) <= tol))

    same("status", coarse.status, fine.status)
    same("intrusions", coarse.intrusions, fine.intrusions)
    same("all arrived", coarse.all_arrived, fine.all_arrived)
    contact = (coarse.min_separation_m - coarse.min_margin_m) if coarse.min_margin_m is not None else 0.0
    tol = MARGIN_FRACTION_OF_CONTACT * contact
    tol_text = f"{tol:.3g} m ({MARGIN_FRACTION_OF_CONTACT:.0%} of r_i + r_j)"
    near("min margin m", coarse.min_margin_m, fine.min_margin_m, tol, tol_text)
    near("min separation m", coarse.min_separation_m, fine.min_separation_m, tol, tol_text)
    latest = [max((a.arrival_time_s for a in w.agents), default=None) if w.all_arrived else None for w in (coarse, fine)]
    t_tol = TIME_LAW_PERIODS * law_period_s
    near("latest arrival s", latest[0], latest[1], t_tol + TIME_ROUNDING_S, f"{t_tol:g} s ({TIME_LAW_PERIODS} law periods)")
    blocked = [max(a.blocked_s for a in w.agents) for w in (coarse, fine)]
    b_tol = max(t_tol, BLOCKED_FRACTION_OF_DURATION * duration_s)
    near("longest blocked s", blocked[0], blocked[1], b_tol + TIME_ROUNDING_S,
         f"{b_tol:g} s ({TIME_LAW_PERIODS} law periods or {BLOCKED_FRACTION_OF_DURATION:.0%} of the duration)")
    return out


def compare(setup, fine_setup, summary, fine) -> StepCheck:
    """The step check of ``summary`` (flown by ``setup``) against ``fine``, its flight at
    twice the rates (:func:`harness.flight.check_step` flies it)."""
    law_period_s = 1.0 / setup.rates.law_hz
    duration_s = setup.flown.simulation.duration_s
    figures = _world_figures("", summary.world, fine.world, law_period_s, duration_s)
    if summary.twin is not None:
        figures += _world_figures("twin: ", summary.twin.unicycle, fine.twin.unicycle, law_period_s, duration_s)
    return StepCheck(_rates(setup), _rates(fine_setup), tuple(figures))


def render_step_check(check: StepCheck) -> str:
    rates = lambda r: " / ".join(f"{k} {v} Hz" for k, v in r.items())  # noqa: E731
    rows = [
        [f.figure, cell(f.coarse, ".4f"), cell(f.fine, ".4f"), "-" if f.change is None else f"{f.change:+.4g}", f.tolerance, "ok" if f.within else "MOVED"]
        for f in check.figures
    ]
    head = f"step check: {rates(check.coarse_rates_hz)} against {rates(check.fine_rates_hz)}: " + ("converged" if check.converged else "NOT converged")
    return "\n".join([head, *text_table(["figure", "coarse", "fine", "change", "tolerance", ""], rows)])

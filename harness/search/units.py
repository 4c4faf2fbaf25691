"""The length unit a search's margins are in: the runs' own.

A 6-DOF run, and a unicycle run of a scenario in physical units, measures in
metres. A unicycle run of a scenario in the paper's units (collision radius 1,
the shipped scenarios) measures in paper units; its 6-DOF twin would map one
paper unit onto L metres (``sixdof.length_scale_m``, else the largest collision
radius of the fleet's aircraft: :mod:`harness.config.volumes`, which scales
the separation volumes by the same L). A margin is printed in the run's unit,
with its metres at that L beside it, as a run's console prints its volumes.
"""

import math
from dataclasses import dataclass

METRES = "m"
PAPER_UNITS = "paper units"


@dataclass(frozen=True)
class LengthUnit:
    name: str  # METRES or PAPER_UNITS
    length_scale_m: float | None = None  # paper units: metres per unit, L (None: no aircraft to take it from)
    scale_source: str | None = None  # where L comes from

    @property
    def paper(self) -> bool:
        return self.name == PAPER_UNITS

    def text(self, value, spec: str = "+.3f") -> str:
        """``value`` with its unit: "+7.617 paper units (x L = 50 m: +381 m)", "+0.520 m"."""
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return "-"
        if math.isinf(value):
            return f"{value:+} ({'no pair came within reach' if value > 0 else 'unbounded'})"
        shown = f"{format(value, spec)} {self.name}"
        if self.paper and self.length_scale_m is not None:
            shown += f" (x L = {self.length_scale_m:g} m: {metres_text(value * self.length_scale_m)} m)"
        return shown

    def axis(self) -> str:
        """An axis label's unit: "paper units (L = 50 m)" or "m"."""
        if self.paper and self.length_scale_m is not None:
            return f"{self.name} (L = {self.length_scale_m:g} m)"
        return self.name

    def note(self) -> str | None:
        """The line saying what a paper unit is, where lengths are in paper units."""
        if not self.paper:
            return None
        if self.length_scale_m is None:
            return "lengths in paper units (collision radius 1): the agents name no aircraft to map them onto metres"
        return f"lengths in paper units (collision radius 1), metres = units x L: L = {self.length_scale_m:g} m, {self.scale_source}"

    def to_json(self) -> dict:
        return {"name": self.name, "length_scale_m": self.length_scale_m, "scale_source": self.scale_source}


def metres_text(x: float) -> str:
    """Metres to three significant figures, whole metres from 100 m up (not "+3.81e+02")."""
    return f"{x:+.0f}" if abs(x) >= 100 else f"{x:+.3g}"


def length_unit(setup) -> LengthUnit:
    """The length unit of a run's margins (``setup``: its :class:`harness.sim.setup.RunSetup`)."""
    from harness.config.schema import ConfigError
    from harness.config.volumes import length_scale  # the scale the run's volumes are divided by

    scenario = setup.scenario
    if setup.mode != "unicycle" or scenario.sixdof.units == "physical":
        return LengthUnit(METRES)
    try:
        scale, source = length_scale(scenario, setup.source)
    except ConfigError:  # its agents name no aircraft
        return LengthUnit(PAPER_UNITS)
    return LengthUnit(PAPER_UNITS, scale, source)

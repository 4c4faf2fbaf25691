"""The limit state g(x) as OpenTURNS sees it: a batch of points flown at once on the executors.

OpenTURNS asks for g on a whole sample (a block), in the algorithm's process
(:mod:`harness.reliability.algorithm`); :class:`LimitState` turns each sample into
points (``(key, value)`` pairs, values exactly as drawn) and flies them with
:meth:`harness.campaigns.points.PointRunner.evaluate`, so a block's runs fly in parallel
and a run asked for again (a resumed estimate replaying its seeded draws) is read back.
Every evaluation is recorded in order with the stage it belongs to.

A run's limit state is its row's column. A run that did not complete (status
``failed``: a 6-DOF ground impact, a non-finite state or command) counts with the
margin it reached before it ended, and is counted as diverged; a run in error (its
scenario did not load, the harness broke) stops the estimate. A margin of None means
no pair came within the monitor's reach (a fleet of more than 64 agents observes only
the pairs its neighbour finder gives, :mod:`harness.sim.volumes`): no event, g = +inf.
"""

import math
from dataclasses import dataclass

from harness.campaigns.points import PointRunner

COMPLETED = "completed"


class BudgetExhausted(Exception):
    """The method asked for more runs than ``--budget`` allows."""


class RunFailed(Exception):
    """A run gave no limit state (it is in error, or the column is missing); ``row`` is its row."""

    def __init__(self, row: dict, column: str):
        self.row = row
        if row.get("status") == "error":
            why = f"a run is in error: {row.get('error')}"
        else:
            why = f"a run gave no limit state: no {column} in its row (is the volume checked in this mode?)"
        super().__init__(f"{why}\n  rerun it alone: {row.get('command')}")


@dataclass(frozen=True)
class Evaluation:
    stage: str  # "monte_carlo", "stage 1", ..., "final", "level 0", ...
    values: tuple[float, ...]
    g: float  # the limit state (the column's value; +inf: no pair came within reach); the event is g < 0
    status: str  # the run's: "completed" or "failed" (diverged)
    command: str


def limit_state_of(row: dict, column: str) -> float:
    """g of one run's row: RunFailed for a run in error or a row without the column."""
    if row.get("status") == "error" or column not in row:
        raise RunFailed(row, column)
    value = row[column]
    g = math.inf if value is None else float(value)  # None: no pair came within the monitor's reach
    if math.isnan(g):
        raise RunFailed(row, column)
    return g


class LimitState:
    """g on batches of points; ``budget`` caps the runs asked for (None: no cap)."""

    def __init__(self, runner: PointRunner, keys: tuple[str, ...], column: str, budget: int | None = None, progress=None):
        self.runner = runner
        self.keys = keys
        self.column = column
        self.budget = budget
        self.progress = progress  # progress(evaluations so far, total or None, stage, diverged so far)
        self.total = budget  # the runs the progress line counts towards
        self.stage = "monte_carlo"
        self.evaluations: list[Evaluation] = []

    @property
    def diverged(self) -> int:
        return sum(e.status != COMPLETED for e in self.evaluations)

    def evaluate(self, xs: list[tuple[float, ...]]) -> list[list[float]]:
        """g at each point, flying those not stored; recorded in order."""
        if self.budget is not None and len(self.evaluations) + len(xs) > self.budget:
            raise BudgetExhausted(f"{self.stage}: the next batch of {len(xs)} runs would pass the budget of {self.budget} runs "
                                  f"({len(self.evaluations)} flown); raise --budget or lower --stage-size")
        rows = self.runner.evaluate([tuple(zip(self.keys, x)) for x in xs])
        gs = [limit_state_of(row, self.column) for row in rows]  # all checked before any is recorded
        for x, g, row in zip(xs, gs, rows):
            self.evaluations.append(Evaluation(self.stage, x, g, row["status"], row["command"]))
        if self.progress:
            self.progress(len(self.evaluations), self.total, self.stage, self.diverged)
        return [[g] for g in gs]

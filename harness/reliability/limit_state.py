"""The limit state g(x) as OpenTURNS sees it: a batch of points flown at once on the executors.

OpenTURNS asks for g on a whole sample (a block); :class:`LimitState` turns each
sample into points (``(key, value)`` pairs, values exactly as drawn) and flies them with
:meth:`harness.campaigns.points.PointRunner.evaluate`, so a block's runs fly in parallel
and a run asked for again (a resumed estimate replaying its seeded draws) is read back.
Every evaluation is recorded in order with the stage it belongs to.

An exception inside a callback reaches OpenTURNS' C++ core and comes back as a bare
``RuntimeError``; the original (an interrupt, a stopped campaign, the budget) is kept
and raised again by :meth:`LimitState.reraise`.
"""

import math
from dataclasses import dataclass

from harness.campaigns.points import PointRunner, limit_state


class BudgetExhausted(Exception):
    """The method asked for more runs than ``--budget`` allows."""


class RunFailed(Exception):
    """A run gave no limit state (it erred, or the column is missing); ``row`` is its row."""

    def __init__(self, row: dict, column: str):
        self.row = row
        why = row.get("error") or f"no {column} in its row (is the volume checked in this mode?)"
        super().__init__(f"a run gave no limit state: {why}\n  rerun it alone: {row.get('command')}")


@dataclass(frozen=True)
class Evaluation:
    stage: str  # "monte_carlo", "stage 1", ..., "final", "level 0", ...
    values: tuple[float, ...]
    g: float  # the limit state (the column's value); the event is g < 0
    status: str
    command: str


class LimitState:
    """g on batches of points; ``budget`` caps the runs asked for (None: no cap)."""

    def __init__(self, runner: PointRunner, keys: tuple[str, ...], column: str, budget: int | None = None, progress=None):
        self.runner = runner
        self.keys = keys
        self.column = column
        self.budget = budget
        self.progress = progress  # progress(evaluations so far, batch size, stage)
        self.stage = "monte_carlo"
        self.evaluations: list[Evaluation] = []
        self.pending: BaseException | None = None

    def __deepcopy__(self, memo):
        # OpenTURNS deep-copies a PythonFunction's callable when it copies the function (into a
        # random vector, an event): every copy must record into this one object
        return self

    def __call__(self, sample) -> list[list[float]]:
        try:
            return self._evaluate([tuple(float(v) for v in x) for x in sample])
        except BaseException as exc:  # noqa: BLE001 (kept whole, raised again past OpenTURNS)
            self.pending = exc
            raise

    def _evaluate(self, xs: list[tuple[float, ...]]) -> list[list[float]]:
        if self.budget is not None and len(self.evaluations) + len(xs) > self.budget:
            raise BudgetExhausted(f"{self.stage}: the next batch of {len(xs)} runs would pass the budget of {self.budget} runs "
                                  f"({len(self.evaluations)} flown); raise --budget or lower --stage-size")
        rows = self.runner.evaluate([tuple(zip(self.keys, x)) for x in xs])
        out = []
        for x, row in zip(xs, rows):
            g = limit_state(row, self.column)
            if not math.isfinite(g):
                raise RunFailed(row, self.column)
            self.evaluations.append(Evaluation(self.stage, x, g, row["status"], row["command"]))
            out.append([g])
        if self.progress:
            self.progress(len(self.evaluations), len(xs), self.stage)
        return out

    def function(self):
        """The OpenTURNS function of dimension len(keys) -> 1 evaluating whole samples."""
        import openturns as ot

        f = ot.PythonFunction(len(self.keys), 1, func_sample=self)
        f.setInputDescription(list(self.keys))
        f.setOutputDescription([self.column])
        return f

    def reraise(self):
        """Raise the callback's own exception, if one ended the method."""
        if self.pending is not None:
            exc, self.pending = self.pending, None
            raise exc

"""What an estimate is of: a sweep file's declared distribution, its base scenario, the event.

The file is a sweep file (:mod:`harness.config.sweepfile`) with a ``[distribution]``
design (independent marginals per key) or a ``[random]`` design of float ranges (read
as uniform marginals). The scenario seed stays the file's ``seed`` for every run
(``seeds`` must be 1): the limit state is then a deterministic function of the
declared inputs, and the sensor-noise draws are common random numbers across
samples. Everything is checked here, before any run is flown.
"""

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path

from harness.campaigns.points import (
    PointBase,
    check_limit_state,
    limit_state_column,
    load_base,
    with_volume,
)
from harness.campaigns.sweep import read_sweep_file
from harness.config.schema import ABSENT, ConfigError, Problem
from harness.config.sweepfile import SweepFile, is_range


@dataclass(frozen=True)
class EstimateStudy:
    name: str
    source: str  # the file as named
    event: str  # intrusion, nmac, well_clear or a volume's name
    column: str  # the limit-state column of a run's row (the event is column < 0)
    keys: tuple[str, ...]  # the declared inputs, in file order
    marginals: tuple[tuple, ...]  # per key: (NAME, parameters...) as declared
    samples: int  # the file's sample count: the default budget
    seed: int  # the file's seed: the scenario seed of every run
    base: PointBase  # the runs' base (the volume the event needs checked)


def _marginals(sweep: SweepFile, source: str) -> tuple[tuple[str, ...], tuple[tuple, ...]]:
    if sweep.distribution is not None:
        d = sweep.distribution.marginals
        return tuple(d), tuple(tuple(v) for v in d.values())
    if sweep.random is not None:
        bad = [k for k, v in sweep.random.ranges.items() if not (is_range(v) and all(isinstance(x, float) for x in v))]
        if bad:
            raise ConfigError(source, [Problem(f"random.{k}", list(sweep.random.ranges[k]), "[low, high] of floats (a uniform distribution) for an estimate; "
                                                "integer ranges and lists of choices declare no density: use [distribution]") for k in bad])
        r = sweep.random.ranges
        return tuple(r), tuple(("uniform", *v) for v in r.values())
    where = "grid" if sweep.grid is not None else "distribution"
    raise ConfigError(source, [Problem(where, ABSENT, 'a [distribution] table (KEY = ["normal", MEAN, SD], ...) or a [random] design of float ranges: '
                                       "an estimate needs the distribution of the encounters", note=True)])


def representative_points(keys, marginals) -> list[tuple]:
    """Points every run's scenario must load at: each marginal's median, and each key in turn at
    its 1e-9 and 1 - 1e-9 quantiles (the others at their medians): out-of-range tails show now."""
    from harness.campaigns.sweep import frozen_marginal

    dists = [frozen_marginal(m) for m in marginals]
    medians = [float(d.ppf(0.5)) for d in dists]
    points = [tuple(zip(keys, medians))]
    for k, d in enumerate(dists):
        for q in (1e-9, 1.0 - 1e-9):
            values = list(medians)
            values[k] = float(d.ppf(q))
            points.append(tuple(zip(keys, values)))
    return points


def load_study(path, event: str = "intrusion", mode: str | None = None, sets=(), aircraft_path=()) -> EstimateStudy:
    """Read the file and check everything an estimate needs; ConfigError naming the key otherwise."""
    path = Path(path)
    source = str(path)
    sweep, base_path = read_sweep_file(path)
    if sweep.seeds != 1:
        raise ConfigError(source, [Problem("seeds", sweep.seeds, "1 for an estimate: every run flies the file's seed, so the limit state is a function of the "
                                           "declared inputs alone (the sensor noise is then common to every sample); declare a varied input as a distribution instead")])
    keys, marginals = _marginals(sweep, source)
    base = load_base(base_path, mode or sweep.mode, (*sweep.set, f"seed={sweep.seed}", *sets), aircraft_path)
    # commands name the base as reached from where the file was named, as a sweep's do
    base = dataclasses.replace(base, base_text=os.path.normpath(os.path.join(os.path.dirname(source), sweep.base)))
    check_limit_state(event, base, "--event")
    base = with_volume(base, event)
    for point in representative_points(keys, marginals):
        base.check(point, "distribution")
    return EstimateStudy(
        name=sweep.name, source=source, event=event, column=limit_state_column(event), keys=keys, marginals=marginals,
        samples=sweep.n_points, seed=sweep.seed, base=base,
    )


def reference_base(base: PointBase) -> PointBase:
    """The same runs flown by the ``navigation_only`` reference (the risk ratio's denominator)."""
    return dataclasses.replace(base, fixed=base.fixed + ('law.kind="navigation_only"',))


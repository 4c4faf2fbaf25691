"""Sweep files: one base scenario, a design over its keys, seeds per design point.

A sweep file (``scenarios/sweeps/*.toml``) names a base scenario (a file,
possibly an ``[encounter]``), a mode, fixed overrides, a design (a ``[grid]``
of values per key, a seeded ``[random]`` design of ranges, or a seeded
``[distribution]`` design drawn from declared marginals) and a number of
seeds per design point. It is validated by the same schema machinery as a
scenario (:mod:`harness.config.sweepfile`), and every design point's scenario is
validated for the mode before the first run. Every run is the base scenario with ``--set``
overrides only, so any row reruns alone:
``harness run BASE --mode MODE --set KEY=VALUE ...`` (the ``command`` column).

Replicate k of every design point uses scenario seed ``seed + k``: common
random numbers, so differences between design points are not seed noise.
The design is generated lazily, point by point: its size is known (and
bounded) before anything is built.
"""

import os
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness.campaigns.keys import digest, fleet_digest, run_key
from harness.config.files import read_table
from harness.config.scenario import scenario_from_table
from harness.config.schema import ABSENT, ConfigError, Problem, build, toml_literal
from harness.config.sweepfile import DistributionDesign, RandomDesign, SweepFile, is_range

FLEET_KEYS_KEPT = 4096  # design points whose fleet digest is remembered (runs come point by point)


def value_text(value) -> str:
    """A swept value as tables and plots show it: every digit, as the sweep file writes it
    (0.6155 and 0.616 stay apart), strings bare, "-" for none."""
    if value is None:
        return "-"
    return value if isinstance(value, str) else toml_literal(value)


@dataclass(frozen=True)
class RunSpec:
    index: int
    point: int
    replicate: int
    values: tuple  # ((key, value), ...) of the design point
    overrides: tuple[str, ...]  # every --set of this run, seed included


@dataclass(frozen=True)
class Campaign:
    name: str
    description: str
    base: Path  # resolved
    base_text: str  # the base as the user reaches it: relative to where the sweep was named
    base_table: dict  # the base file's table, read once
    mode: str
    seed: int
    seeds: int
    fixed: tuple[str, ...]
    keys: tuple[str, ...]  # swept keys, in file order
    design: str  # "grid", "random", "distribution" or "single"
    columns: tuple[tuple, ...]  # grid: the values per key; random, distribution: the drawn column per key
    n_points: int
    base_digest: str
    aircraft_path: tuple[str, ...] = ()  # --aircraft-path: searched after the base's folder
    _fleet_keys: dict = field(default_factory=dict, init=False, repr=False, compare=False)  # point -> fleet_key

    def prepare(self, point: int):
        """Design point ``point``'s run, as its runs load it (its aircraft found along the base's folder,
        then ``aircraft_path``, ...): a :class:`harness.sim.setup.RunSetup`, or ConfigError."""
        from harness.config.search import search_path
        from harness.sim.setup import prepare_run

        spec = self.spec(point * self.seeds)
        dirs = search_path(self.base.parent, self.aircraft_path)
        scenario = scenario_from_table(self.base_table, str(self.base), spec.overrides, dirs)
        return prepare_run(scenario, self.mode, str(self.base), spec.overrides)

    def fleet_key(self, point: int) -> str | None:
        """Digest of the profiles design point ``point``'s aircraft fly (:func:`fleet_digest`), None
        when no aircraft fly (unicycle). A point's profiles do not depend on the replicate's seed."""
        if self.mode == "unicycle":
            return None
        if point not in self._fleet_keys:
            if len(self._fleet_keys) >= FLEET_KEYS_KEPT:
                self._fleet_keys.clear()
            self._fleet_keys[point] = fleet_digest(self.prepare(point).profiles)
        return self._fleet_keys[point]

    def point(self, p: int) -> tuple:
        """Design point ``p``'s values, in ``keys`` order (the grid in row-major order)."""
        if self.design in ("random", "distribution"):
            return tuple(column[p] for column in self.columns)
        values, rest = [], p
        for column in reversed(self.columns):
            rest, k = divmod(rest, len(column))
            values.append(column[k])
        return tuple(reversed(values))

    @property
    def n_runs(self) -> int:
        return self.n_points * self.seeds

    def spec(self, index: int) -> RunSpec:
        p, r = divmod(index, self.seeds)
        pairs = tuple(zip(self.keys, self.point(p)))
        sets = self.fixed + tuple(f"{k}={toml_literal(v)}" for k, v in pairs) + (f"seed={self.seed + r}",)
        return RunSpec(index, p, r, pairs, sets)

    def runs(self):
        """Every run, point by point, seeds within: generated as they are asked for."""
        return (self.spec(k) for k in range(self.n_runs))

    def run_key(self, spec: RunSpec) -> str:
        """What a stored run must match to be reused: the base file, the mode, the overrides (and
        the search directories, when given), and where aircraft fly the profiles they fly as
        flown (their tables, their models' files), wherever those were found."""
        return run_key(self.base_digest, self.mode, spec.overrides, self.aircraft_path, self.fleet_key(spec.point))

    def command(self, spec: RunSpec) -> str:
        sets = " ".join(f"--set {shlex.quote(s)}" for s in spec.overrides)
        dirs = "".join(f" --aircraft-path {shlex.quote(d)}" for d in self.aircraft_path)
        return f"harness run {shlex.quote(self.base_text)} --mode {self.mode}{dirs} {sets}"


def _draw(design: RandomDesign, seed: int) -> tuple[tuple, ...]:
    """One column of ``samples`` values per key, from one generator seeded by the sweep's seed."""
    rng = np.random.default_rng([seed, 0x5EED])
    columns = []
    for values in design.ranges.values():
        if is_range(values):
            low, high = values
            if isinstance(low, int) and isinstance(high, int):
                columns.append(tuple(int(x) for x in rng.integers(low, high, design.samples, endpoint=True)))
            else:
                columns.append(tuple(float(x) for x in rng.uniform(low, high, design.samples)))
        else:
            columns.append(tuple(values[int(c)] for c in rng.integers(0, len(values), design.samples)))
    return tuple(columns)


def frozen_marginal(values):
    """A declared marginal ``[NAME, parameters...]`` (validated) as a frozen scipy.stats distribution."""
    from scipy import stats

    name, *p = values
    p = [float(v) for v in p]
    if name == "normal":
        return stats.norm(p[0], p[1])
    if name == "uniform":
        return stats.uniform(p[0], p[1] - p[0])
    if name == "truncated_normal":
        mean, sd, low, high = p
        return stats.truncnorm((low - mean) / sd, (high - mean) / sd, loc=mean, scale=sd)
    if name == "lognormal":
        return stats.lognorm(p[1], scale=float(np.exp(p[0])))
    low, mode, high = p  # triangular
    return stats.triang((mode - low) / (high - low), loc=low, scale=high - low)


# Points per draw of a [distribution] design: harness estimate's default --batch, the block its
# Monte Carlo draws at a time, so a sweep flies the points that estimate would
DISTRIBUTION_BLOCK = 100


def openturns_marginal(values):
    """A declared marginal ``[NAME, parameters...]`` (validated) as an OpenTURNS distribution."""
    import openturns as ot

    name, *p = values
    p = [float(v) for v in p]
    if name == "normal":
        return ot.Normal(p[0], p[1])
    if name == "uniform":
        return ot.Uniform(p[0], p[1])
    if name == "truncated_normal":
        return ot.TruncatedNormal(*p)
    if name == "lognormal":
        return ot.LogNormal(p[0], p[1])  # mu_log, sigma_log: the normal's parameters of log(x)
    if name == "triangular":
        return ot.Triangular(*p)
    raise ValueError(f"unknown distribution {name!r}")


def openturns_joint(keys, marginals):
    """The declared marginals as one OpenTURNS distribution (independent: the independent copula), described by their keys."""
    import openturns as ot

    dist = ot.JointDistribution([openturns_marginal(m) for m in marginals])
    dist.setDescription(list(keys))
    return dist


def draw_distribution(design: DistributionDesign, seed: int) -> tuple[tuple, ...]:
    """One column of ``samples`` values per key: the joint distribution of the marginals (independent)
    sampled by OpenTURNS' generator seeded with the sweep's seed, in blocks of :data:`DISTRIBUTION_BLOCK`:
    the points, in order, that ``harness estimate --method monte_carlo`` draws from the same file at its
    default ``--seed`` and ``--batch``."""
    import openturns as ot

    dist = openturns_joint(design.marginals, design.marginals.values())
    ot.RandomGenerator.SetSeed(seed)
    rows = []
    for start in range(0, design.samples, DISTRIBUTION_BLOCK):
        rows += [tuple(float(v) for v in x) for x in dist.getSample(min(DISTRIBUTION_BLOCK, design.samples - start))]
    return tuple(tuple(r[k] for r in rows) for k in range(len(design.marginals)))


def read_sweep_file(path) -> tuple[SweepFile, Path]:
    """A sweep file, validated, and its base scenario file resolved; ConfigError naming the key otherwise."""
    path = Path(path)
    problems: list[Problem] = []
    sweep = build(SweepFile, read_table(path, "sweep"), "", problems)
    if sweep is None:
        raise ConfigError(str(path), problems)
    base = (path.parent / sweep.base).resolve()
    if not base.is_file():
        raise ConfigError(str(path), [Problem("base", sweep.base, f"an existing scenario file, relative to this sweep file (looked for {base})")])
    return sweep, base


def load_sweep(path, aircraft_path=()) -> Campaign:
    """Read and validate a sweep file and every design point's scenario (aircraft found along
    the base's folder, then ``aircraft_path``, ...); ConfigError on any problem."""
    source = str(path)
    sweep, base = read_sweep_file(path)
    if sweep.grid is not None:
        keys, columns, design = tuple(sweep.grid), tuple(sweep.grid.values()), "grid"
    elif sweep.random is not None:
        keys, columns, design = tuple(sweep.random.ranges), _draw(sweep.random, sweep.seed), "random"
    elif sweep.distribution is not None:
        keys, columns, design = tuple(sweep.distribution.marginals), draw_distribution(sweep.distribution, sweep.seed), "distribution"
    else:
        keys, columns, design = (), (), "single"
    campaign = Campaign(
        name=sweep.name, description=sweep.description, base=base,
        base_text=os.path.normpath(os.path.join(os.path.dirname(source), sweep.base)),
        base_table=read_table(base, "scenario"), mode=sweep.mode, seed=sweep.seed, seeds=sweep.seeds,
        fixed=sweep.set, keys=keys, design=design, columns=columns, n_points=sweep.n_points, base_digest=digest(base.read_bytes()),
        aircraft_path=tuple(str(Path(d).resolve()) for d in aircraft_path),
    )
    _check_design_points(campaign, source)
    return campaign


def _check_design_points(campaign: Campaign, source: str):
    """Bad keys or values show now, before hours of runs: every design point's scenario, for the mode."""
    for p in range(campaign.n_points):
        spec = campaign.spec(p * campaign.seeds)
        where = f"design point {p}" + (f" ({', '.join(f'{k}={toml_literal(v)}' for k, v in spec.values)})" if spec.values else "")
        try:
            campaign.prepare(p)
        except ConfigError as exc:
            detail = "; ".join(exc.render().splitlines())
            raise ConfigError(source, [Problem(where, ABSENT, detail, note=True)]) from None


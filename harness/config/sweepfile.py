"""Sweep files: the schema a campaign's file is validated by (the campaign itself is
:mod:`harness.campaigns.sweep`).

The same declared settings as scenarios (:mod:`harness.config.schema`): unknown keys with
a "did you mean" hint, types and ranges, all reported at once; the design's size is
computed from the file, before anything is generated, and bounded.
"""

import difflib
import json
import math
from dataclasses import dataclass

from harness.config.overrides import KeyPathError, parse_key_path, split_override
from harness.config.scenario import MODES
from harness.config.schema import NAME_DOC, NAME_PATTERN
from harness.config.schema import ABSENT, INT64, Scalar, setting

# Each run keeps a row (about a kilobyte) in memory and a file on disk: a million runs is
# about a gigabyte of rows, and days of CPU even at a fraction of a second per run.
MAX_RUNS = 1_000_000


def _key_problem(key: str):
    """Why ``key`` cannot be swept, or None."""
    try:
        tokens = parse_key_path(key)
    except KeyPathError as exc:
        return f"a key path such as law.K_per_s ({exc})"
    if tokens[0] == "seed":
        return "a scenario key other than seed: the sweep's own seed and seeds give every run its seed"
    return None


@dataclass(frozen=True, kw_only=True)
class RandomDesign:
    samples: int = setting(ge=1, le=100_000, doc="design points to draw")
    ranges: dict[str, tuple[Scalar, ...]] = setting(
        {}, rest=True, min_items=1,
        doc='KEY = [low, high]: uniform in [low, high] (integers if both are); KEY = ["a", "b", ...] (or 3 or more numbers): one of them',
    )

    def cross_checks(self):
        if not self.ranges:
            yield "ranges", ABSENT, "at least one KEY = [low, high] to draw"
        for key, values in self.ranges.items():
            if (why := _key_problem(key)) is not None:
                yield json.dumps(key), key, why
            elif is_range(values) and not values[0] < values[1]:
                yield json.dumps(key), list(values), "[low, high] with low < high (uniform), or a list of choices"


# The marginals a [distribution] design declares: KEY = [NAME, parameters...], in this order.
DISTRIBUTIONS = {
    "normal": ("mean", "sd"),
    "uniform": ("low", "high"),
    "truncated_normal": ("mean", "sd", "low", "high"),
    "lognormal": ("mu_log", "sigma_log"),
    "triangular": ("low", "mode", "high"),
}


def distribution_problem(values) -> str | None:
    """Why ``values`` is not a marginal ``[NAME, parameters...]``, or None."""
    forms = "; ".join(f'["{n}", {", ".join(p.upper() for p in ps)}]' for n, ps in DISTRIBUTIONS.items())
    if not values or not isinstance(values[0], str):
        return f"a distribution: one of {forms}"
    name, params = values[0], values[1:]
    if name not in DISTRIBUTIONS:
        close = difflib.get_close_matches(name, DISTRIBUTIONS, n=1)
        hint = f' (did you mean "{close[0]}"?)' if close else ""
        return f"a distribution named one of {', '.join(DISTRIBUTIONS)}{hint}"
    names = DISTRIBUTIONS[name]
    shown = f'["{name}", {", ".join(p.upper() for p in names)}]'
    if len(params) != len(names) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in params):
        return f"{shown}: {len(names)} numbers after the name"
    p = dict(zip(names, (float(v) for v in params)))
    if p.get("sd", 1.0) <= 0 or p.get("sigma_log", 1.0) <= 0:
        return f"{shown} with {'sd' if 'sd' in p else 'sigma_log'} > 0"
    if "low" in p and not p["low"] < p["high"]:
        return f"{shown} with low < high"
    if name == "triangular" and not p["low"] <= p["mode"] <= p["high"]:
        return f"{shown} with low <= mode <= high"
    if name == "truncated_normal":
        # the mass kept must be representable: beyond 30 sd the normal's tail underflows
        z_low, z_high = (p["low"] - p["mean"]) / p["sd"], (p["high"] - p["mean"]) / p["sd"]
        if z_high < -30 or z_low > 30:
            return f"{shown} whose [low, high] holds some of the normal's mass (it lies {min(abs(z_low), abs(z_high)):.3g} sd from the mean)"
    return None


@dataclass(frozen=True, kw_only=True)
class DistributionDesign:
    samples: int = setting(ge=1, le=100_000, doc="design points to draw (`harness sweep`; `harness estimate`'s default budget)")
    marginals: dict[str, tuple[Scalar, ...]] = setting(
        {}, rest=True, min_items=1,
        doc='KEY = ["normal", MEAN, SD], ["uniform", LOW, HIGH], ["truncated_normal", MEAN, SD, LOW, HIGH], '
        '["lognormal", MU_LOG, SIGMA_LOG] or ["triangular", LOW, MODE, HIGH]: independent marginals',
    )

    def cross_checks(self):
        if not self.marginals:
            yield "marginals", ABSENT, 'at least one KEY = ["normal", MEAN, SD] (or another distribution) to draw'
        for key, values in self.marginals.items():
            if (why := _key_problem(key) or distribution_problem(values)) is not None:
                yield json.dumps(key), list(values), why


def is_range(values) -> bool:
    return len(values) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


@dataclass(frozen=True, kw_only=True)
class SweepFile:
    name: str = setting(pattern=NAME_PATTERN, pattern_doc=NAME_DOC, max_length=100, doc="campaign name: output goes to `OUT/<name>/`")
    description: str = setting("", max_length=1000, doc="one line shown in the report")
    base: str = setting(max_length=4096, doc="the base scenario file, relative to this sweep file")
    mode: str = setting("unicycle", choices=MODES, doc="the world every run flies in")
    seed: int = setting(1, ge=0, lt=INT64, doc="replicate k of every design point flies scenario seed `seed + k`")
    seeds: int = setting(1, ge=1, le=100_000, doc="runs per design point")
    set: tuple[str, ...] = setting((), doc='"KEY=VALUE" overrides for every run (as `--set`)')
    grid: dict[str, tuple[Scalar, ...]] | None = setting(None, min_items=1, doc="KEY = [values, ...]: every combination")
    random: RandomDesign | None = setting(None, doc="a seeded random design (below), instead of a grid")
    distribution: DistributionDesign | None = setting(None, doc="a seeded design drawn from declared distributions (below), instead of a grid")

    def cross_checks(self):
        if self.grid is not None and self.random is not None:
            yield "random", ABSENT, "either [grid] or [random], not both"
        if self.distribution is not None and (self.grid is not None or self.random is not None):
            yield "distribution", ABSENT, "one design: [grid], [random] or [distribution], not two"
        for k, text in enumerate(self.set):
            try:
                tokens, _ = split_override(text)
            except KeyPathError as exc:
                yield f"set[{k}]", text, f'"KEY=VALUE" ({exc})'
                continue
            if tokens[0] == "seed":
                yield f"set[{k}]", text, "an override of a key other than seed: the sweep's own seed and seeds give every run its seed"
        for key in (self.grid or {}):
            if (why := _key_problem(key)) is not None:
                yield f"grid.{json.dumps(key)}", key, why
        if self.seed + self.seeds > INT64:
            yield "seeds", self.seeds, f"at most {INT64 - self.seed} from seed {self.seed}: seeds stay below 2^63"
        n = self.n_points * self.seeds
        if n > MAX_RUNS:
            yield "seeds", self.seeds, (
                f"a campaign of at most {MAX_RUNS:,} runs: this one has {self.n_points:,} design points x {self.seeds:,} seeds = {n:.3g} runs "
                f"(about {n * 1e3 / 1e9:.3g} GB of rows); split it or draw a [random] design"
            )

    @property
    def n_points(self) -> int:
        if self.grid is not None:
            return math.prod(len(v) for v in self.grid.values())
        if self.random is not None:
            return self.random.samples
        if self.distribution is not None:
            return self.distribution.samples
        return 1

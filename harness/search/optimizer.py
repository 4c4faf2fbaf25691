"""A seeded black-box minimisation over a box, one batch of points at a time.

``search(objective_batch, space, budget, method, seed, population)`` asks
``objective_batch`` for the objective of a list of points (a generation, flown
in parallel) until ``budget`` points are evaluated, and returns every evaluation
in order. Two methods:

- ``cmaes``: CMA-ES (pycma, N. Hansen's reference implementation) in the box's
  search coordinates (:mod:`harness.search.space`), started at the centre with a
  step of a quarter of the box, bounds handled by pycma's boundary transformation
  and integer keys by its integer handling; when pycma stops (the step collapsed,
  a flat generation) it restarts from a uniformly drawn point of the box.
- ``random``: points uniform in the box, in batches of ``population``: the
  baseline a search has to beat at the same budget.

Both draw their randomness from generators seeded by ``seed`` alone (pycma's
use of numpy's global generator is given a state of its own), and neither depends on the budget, so a search cut
at k evaluations is the first k evaluations of the same search run to n: a
resumed search asks for exactly the points it asked for before.

An objective may be NaN (the point's run had no value, e.g. its scenario did
not load): it never becomes the best point, and CMA-ES ranks it below every
other point of its generation (it is told the generation's largest finite value
plus one; CMA-ES uses only the ranks of the values it is told). It may be +inf
(a run in which no pair came within reach): it is a value, the best only when
every other is +inf or NaN, and CMA-ES is told the largest finite value plus one
for it (NaN then gets plus two: below every +inf).
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from harness.search.space import Point, Space

METHODS = ("cmaes", "random")
SIGMA0 = 0.25  # initial step, in fractions of the box: pycma's advice, about a quarter of the domain's width


@dataclass(frozen=True)
class Evaluation:
    index: int  # 0-based, in the order asked
    generation: int  # 0-based batch
    point: Point
    objective: float  # NaN when the point had none


@dataclass(frozen=True)
class SearchResult:
    method: str
    seed: int
    population: int
    budget: int
    evaluations: tuple[Evaluation, ...]
    restarts: int = 0  # CMA-ES restarts from a random point

    @property
    def best(self) -> Evaluation | None:
        """The evaluation with the lowest objective (the first of equals); None when none has one."""
        finite = [e for e in self.evaluations if not math.isnan(e.objective)]
        return min(finite, key=lambda e: e.objective) if finite else None

    def best_so_far(self) -> list[float]:
        out, best = [], math.nan
        for e in self.evaluations:
            if not math.isnan(e.objective) and not e.objective >= best:
                best = e.objective
            out.append(best)
        return out


def default_population(n_dims: int) -> int:
    """pycma's default population, 4 + floor(3 ln n)."""
    return 4 + int(3 * math.log(n_dims))


def search(objective_batch: Callable[[list[Point]], Sequence[float]], space: Space, budget: int,
           method: str = "cmaes", seed: int = 0, population: int | None = None) -> SearchResult:
    if method not in METHODS:
        raise ValueError(f"method {method!r}: expected one of {', '.join(METHODS)}")
    population = population or default_population(len(space.dims))
    if budget < 1 or population < 2:
        raise ValueError("budget >= 1 and population >= 2")
    run = _cmaes if method == "cmaes" else _random
    evaluations, restarts = run(objective_batch, space, budget, seed, population)
    return SearchResult(method, seed, population, budget, tuple(evaluations), restarts)


def _evaluate(objective_batch, points: list[Point], evaluations: list[Evaluation], generation: int) -> list[float]:
    values = [float(v) for v in objective_batch(points)]
    if len(values) != len(points):
        raise ValueError(f"objective_batch returned {len(values)} values for {len(points)} points")
    for point, value in zip(points, values):
        evaluations.append(Evaluation(len(evaluations), generation, point, value))
    return values


def _random(objective_batch, space: Space, budget: int, seed: int, population: int):
    import numpy as np

    rng = np.random.default_rng(seed)
    evaluations: list[Evaluation] = []
    generation = 0
    while len(evaluations) < budget:
        n = min(population, budget - len(evaluations))
        points = [space.point(u) for u in rng.random((n, len(space.dims)))]
        _evaluate(objective_batch, points, evaluations, generation)
        generation += 1
    return evaluations, 0


class _Coordinates:
    """CMA-ES's coordinates for a box: a real key's fraction of its range, an integer key's value
    (pycma rounds integer coordinates; its step there is scaled by the number of values). pycma
    does not run in one dimension, so a one-key box gets a second coordinate that no point reads."""

    def __init__(self, space: Space):
        self.space = space
        self.integer = [i for i, d in enumerate(space.dims) if d.integer]
        self.lower = [d.low - 0.5 if d.integer else 0.0 for d in space.dims]
        self.upper = [d.high + 0.5 if d.integer else 1.0 for d in space.dims]
        self.stds = [float(d.levels) if d.integer else 1.0 for d in space.dims]
        if len(space.dims) == 1:  # the unused coordinate
            self.lower, self.upper, self.stds = self.lower + [0.0], self.upper + [1.0], self.stds + [1.0]

    def centre(self) -> list[float]:
        return [0.5 * (lo + hi) for lo, hi in zip(self.lower, self.upper)]

    def uniform(self, rng) -> list[float]:
        return [lo + u * (hi - lo) for lo, hi, u in zip(self.lower, self.upper, rng.random(len(self.lower)))]

    def point(self, x) -> Point:
        out = []
        for d, v in zip(self.space.dims, x):
            if d.integer:
                out.append((d.key, int(min(max(round(float(v)), d.low), d.high))))
            else:
                out.append((d.key, d.value_of_fraction(float(v))))
        return tuple(out)


def _told(values: list[float]) -> list[float]:
    """What CMA-ES is told: the finite values, then +inf and NaN as finite stand-ins above them, in
    that order (pycma wants finite values; it uses only their ranks)."""
    finite = [v for v in values if math.isfinite(v)]
    top = (max(finite) if finite else 0.0) + 1.0
    nan = top + 1.0 if math.inf in values else top  # below every +inf; as before where there is none
    return [v if math.isfinite(v) else top if v == math.inf else nan if math.isnan(v) else v for v in values]


def _strategy(coords: _Coordinates, x0, population: int, rng):
    import cma

    options = {
        "bounds": [coords.lower, coords.upper],
        "popsize": population,
        "CMA_stds": coords.stds,
        "integer_variables": coords.integer,
        # the search's own generators (its integer handling uses numpy's global one: see _GlobalRandom)
        "randn": lambda *shape: rng.standard_normal(shape),
        "seed": math.nan,
        "verbose": -9, "verb_disp": 0, "verb_log": 0,  # no console output, no outcmaes/ files
    }
    return cma.CMAEvolutionStrategy(x0, SIGMA0, options)


class _GlobalRandom:
    """numpy's global generator as the search's own while pycma runs: its integer handling draws
    from it, and what else in the process draws from it must not move the search."""

    def __init__(self, seed: int):
        import numpy as np

        self.state = np.random.RandomState(seed).get_state()

    def __enter__(self):
        import numpy as np

        self.saved = np.random.get_state()
        np.random.set_state(self.state)

    def __exit__(self, *exc):
        import numpy as np

        self.state = np.random.get_state()
        np.random.set_state(self.saved)


def _cmaes(objective_batch, space: Space, budget: int, seed: int, population: int):
    import warnings

    import numpy as np

    rng = np.random.default_rng(seed)
    own = _GlobalRandom(seed)
    coords = _Coordinates(space)
    evaluations: list[Evaluation] = []
    generation, restarts = 0, 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pycma warns of flat generations and bound repairs: restarts handle both
        with own:
            es = _strategy(coords, coords.centre(), population, rng)
        while len(evaluations) < budget:
            with own:
                if es.stop():
                    es = _strategy(coords, coords.uniform(rng), population, rng)
                    restarts += 1
                xs = es.ask()
            n = min(len(xs), budget - len(evaluations))
            values = _evaluate(objective_batch, [coords.point(x) for x in xs[:n]], evaluations, generation)
            generation += 1
            if n < len(xs):
                break  # the budget ends inside this generation: nothing more to learn from it
            with own:
                es.tell(xs, _told(values))
    return evaluations, restarts

"""The box a search explores: ``--over KEY=LOW:HIGH`` per scenario key, and its search coordinates.

A real key (``law.K_per_s=0.2:1.5``) is searched on the unit interval, 0 at LOW and
1 at HIGH. An integer key (``seed=1:50``) takes the integers LOW..HIGH; CMA-ES
searches it on its own integer coordinate (the value itself, which pycma's integer
handling rounds), random sampling draws each integer with equal probability.

:func:`parse_over` reads the text alone, so it can only go by how the bounds are
written (both integers: an integer key); a falsification then types each key as
its setting is (:func:`harness.search.falsify.typed_space`): ``encounter.angle_deg=20:160``
is a real range there.
"""

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

from harness.config.overrides import KeyPathError, key_name, parse_key_path
from harness.config.schema import ABSENT, ConfigError, Problem, toml_literal

Point = tuple[tuple[str, object], ...]

_INTEGER = re.compile(r"[+-]?[0-9]+")


@dataclass(frozen=True)
class Dimension:
    key: str  # a scenario key path, as --set takes it
    low: float
    high: float
    integer: bool = False

    @property
    def levels(self) -> int:
        """How many values an integer key takes."""
        return int(self.high - self.low) + 1

    def value_of_fraction(self, u: float):
        """The value at fraction ``u`` in [0, 1] of the box; an integer key splits [0, 1] into equal cells."""
        u = min(max(float(u), 0.0), 1.0)
        if self.integer:
            return int(self.low) + min(int(math.floor(u * self.levels)), self.levels - 1)
        return self.low + u * (self.high - self.low)

    def fraction_of_value(self, value) -> float:
        if self.integer:
            return (int(value) - int(self.low) + 0.5) / self.levels  # the middle of its cell
        return (float(value) - self.low) / (self.high - self.low)


@dataclass(frozen=True)
class Space:
    dims: tuple[Dimension, ...]

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(d.key for d in self.dims)

    def point(self, fractions: Sequence[float]) -> Point:
        """The point at ``fractions`` (one per key, each in [0, 1])."""
        return tuple((d.key, d.value_of_fraction(u)) for d, u in zip(self.dims, fractions))

    def fractions(self, point: Point) -> list[float]:
        values = dict(point)
        return [d.fraction_of_value(values[d.key]) for d in self.dims]

    def centre(self) -> Point:
        return tuple((d.key, (int(d.low + d.high) // 2) if d.integer else 0.5 * (d.low + d.high)) for d in self.dims)

    def checkpoints(self, max_corners: int = 256) -> list[tuple[str, Point]]:
        """The points checked before a search flies, each with where it is in the box ("the box's
        centre (...)", "the corner ... (LOW), ... (HIGH)"): the centre and every corner (beyond
        ``max_corners`` corners, each key's two ends with the others at the centre)."""
        n = len(self.dims)
        centre = self.centre()
        out = [(f"the box's centre ({_shown(centre)})", centre)]
        if 2**n <= max_corners:
            for mask in range(2**n):
                ends = [(d, "HIGH" if mask >> i & 1 else "LOW") for i, d in enumerate(self.dims)]
                point = tuple((d.key, _typed(d, d.high if end == "HIGH" else d.low)) for d, end in ends)
                out.append(("the corner " + ", ".join(f"{k}={toml_literal(v)} ({end})" for (k, v), (_, end) in zip(point, ends)), point))
        else:
            for d in self.dims:
                for end, value in (("LOW", d.low), ("HIGH", d.high)):
                    point = tuple((e.key, _typed(d, value) if e is d else v) for e, (_, v) in zip(self.dims, centre))
                    out.append((f"{d.key}={toml_literal(_typed(d, value))} ({end}), the other keys at the box's centre", point))
        return out


def _typed(d: Dimension, value):
    return int(value) if d.integer else value


def _shown(point: Point) -> str:
    return ", ".join(f"{k}={toml_literal(v)}" for k, v in point)


def _number(text: str):
    text = text.strip()
    if _INTEGER.fullmatch(text):
        return int(text)
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def parse_over(texts: Sequence[str], where: str = "--over") -> Space:
    """``["law.K_per_s=0.2:1.5", "seed=1:50"]`` -> a Space; every bad one named in one ConfigError."""
    problems, dims, seen = [], [], set()
    if not texts:
        problems.append(Problem(where, ABSENT, "at least one KEY=LOW:HIGH, e.g. --over encounter.angle_deg=20.0:160.0"))
    for text in texts:
        key, sep, bounds = text.partition("=")
        low_text, colon, high_text = bounds.partition(":")
        if not sep or not colon:
            problems.append(Problem(where, text, "KEY=LOW:HIGH, e.g. encounter.angle_deg=20.0:160.0"))
            continue
        try:
            key = key_name(parse_key_path(key.strip()))
        except KeyPathError as exc:
            problems.append(Problem(where, text, f"a scenario key path such as law.K_per_s or agents[1].heading_deg ({exc})"))
            continue
        low, high = _number(low_text), _number(high_text)
        if low is None or high is None:
            problems.append(Problem(f"{where} {key}", bounds, "LOW:HIGH, two finite numbers, e.g. 20.0:160.0"))
            continue
        if not low < high:
            problems.append(Problem(f"{where} {key}", bounds, "LOW < HIGH"))
            continue
        if key in seen:
            problems.append(Problem(f"{where} {key}", bounds, "each key once"))
            continue
        seen.add(key)
        integer = isinstance(low, int) and isinstance(high, int)
        dims.append(Dimension(key, low if integer else float(low), high if integer else float(high), integer))
    if problems:
        raise ConfigError("harness falsify", problems)
    return Space(tuple(dims))

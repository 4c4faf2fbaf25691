"""Strict, declarative settings read from TOML tables.

A settings class is a frozen, keyword-only dataclass whose fields are declared
with :func:`setting` (default, unit, allowed range, one line of doc). One
generic builder turns a TOML table into an instance and collects every
problem (unknown key, wrong type, out of range) with its full key path, so a
user sees all mistakes of a file at once. The same declarations generate the
README's scenario reference, so the documentation cannot drift from the code.
"""

import difflib
import json
import math
import re
import types
import typing
from dataclasses import MISSING, dataclass, field, fields, is_dataclass


@dataclass(frozen=True)
class Setting:
    unit: str = ""
    doc: str = ""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    choices: tuple[str, ...] | None = None
    pattern: str | None = None
    min_items: int = 0


def setting(default=MISSING, **constraints):
    """Declare a field: ``setting(0.6, gt=0, unit="1/s", doc="...")``; no default = required."""
    meta = {"setting": Setting(**constraints)}
    if default is MISSING:
        return field(metadata=meta)
    if is_dataclass(default):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Problem:
    key: str
    value: typing.Any
    expected: str
    unknown: bool = False  # the key itself is not allowed (``expected`` lists what is)


ABSENT = object()  # marks a missing value in a Problem
_ABSENT = ABSENT


class ConfigError(Exception):
    """Every problem found in one source (a file, plus its command-line overrides)."""

    def __init__(self, source: str, problems: list[Problem], overridden: frozenset[str] = frozenset()):
        self.source = source
        self.problems = problems
        self.overridden = overridden
        super().__init__(self.render())

    def render(self) -> str:
        lines = []
        for p in self.problems:
            if not p.key:  # a problem with the source as a whole (missing file, TOML syntax)
                lines.append(f"{self.source}: {p.expected}")
                continue
            where = f"{p.key} (set by --set)" if p.key in self.overridden else p.key
            if p.unknown:
                lines.append(f"{self.source}: {where}: unknown key{p.expected}")
                continue
            got = "missing" if p.value is _ABSENT else f"got {_show(p.value)}"
            lines.append(f"{self.source}: {where}: {got}; expected {p.expected}")
        return "\n".join(lines)


def _show(value) -> str:
    """The value as it would be written in TOML (strings in double quotes, true/false)."""
    try:
        text = json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _describe_type(tp) -> str:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe_type(a) for a in args if a is not type(None))
    if origin is tuple and args and args[-1] is Ellipsis:
        inner = args[0]
        if typing.get_origin(inner) is tuple:
            return f"an array of {len(typing.get_args(inner))}-number arrays"
        return "an array of " + {float: "numbers", int: "integers", str: "strings"}.get(inner, "tables")
    if origin is tuple:
        return f"an array of {len(args)} numbers"
    if is_dataclass(tp):
        return "a table"
    return str(tp)


def _bounds(s: Setting) -> str:
    parts = []
    for op, bound in ((">=", s.ge), (">", s.gt), ("<=", s.le), ("<", s.lt)):
        if bound is not None:
            parts.append(f"{op} {bound:g}")
    return " and ".join(parts)


def expected_text(tp, s: Setting) -> str:
    if s.choices:
        return "one of " + ", ".join(f'"{c}"' for c in s.choices)
    text = _describe_type(tp)
    if bounds := _bounds(s):
        text += " " + bounds
    if s.unit:
        text += f" ({s.unit})"
    return text


def _coerce(tp, value, key, s: Setting, problems: list[Problem]):
    """Check ``value`` against type ``tp`` and constraints; return it coerced, or _ABSENT."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)

    def fail():
        problems.append(Problem(key, value, expected_text(tp, s)))
        return _ABSENT

    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        return _coerce(inner[0], value, key, s, problems)
    if is_dataclass(tp):
        if not isinstance(value, dict):
            return fail()
        return build(tp, value, key, problems)
    if origin is tuple:
        if not isinstance(value, list):
            return fail()
        variadic = bool(args) and args[-1] is Ellipsis
        item_types = [args[0]] * len(value) if variadic else list(args)
        if len(item_types) != len(value) or len(value) < s.min_items:
            if variadic:
                problems.append(Problem(key, value, f"{_describe_type(tp)} with at least {s.min_items} item(s)"))
            else:
                problems.append(Problem(key, value, expected_text(tp, s)))
            return _ABSENT
        item_setting = Setting() if variadic else s
        items = [_coerce(t, v, f"{key}[{n}]", item_setting, problems) for n, (t, v) in enumerate(zip(item_types, value))]
        return _ABSENT if any(v is _ABSENT for v in items) else tuple(items)
    if tp is bool:
        return value if isinstance(value, bool) else fail()
    if tp is str:
        if not isinstance(value, str):
            return fail()
        if s.choices and value not in s.choices:
            return fail()
        if s.pattern and not re.fullmatch(s.pattern, value):
            problems.append(Problem(key, value, f"a string matching {s.pattern}"))
            return _ABSENT
        return value
    if tp in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return fail()
        if tp is int and not isinstance(value, int):
            return fail()
        if not math.isfinite(value):
            return fail()
        in_range = (
            (s.ge is None or value >= s.ge)
            and (s.gt is None or value > s.gt)
            and (s.le is None or value <= s.le)
            and (s.lt is None or value < s.lt)
        )
        return tp(value) if in_range else fail()
    raise TypeError(f"unsupported setting type {tp!r} at {key}")


def build(cls, table: dict, prefix: str, problems: list[Problem], key_of=None, provided=None, also_allowed=()):
    """Build a settings dataclass from a TOML table, appending to ``problems``.

    ``key_of(name)`` gives the key path reported for a field (defaults to
    ``prefix.name``); ``provided`` holds fields the caller parsed itself.
    Returns None when any problem was found in this table.
    """
    key_of = key_of or (lambda name: f"{prefix}.{name}" if prefix else name)
    provided = provided or {}
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in fields(cls) if f.init and f.name not in provided}
    allowed = [f.name for f in fields(cls) if f.init] + list(also_allowed)
    count = len(problems)
    for name in table:
        if name not in known:
            close = difflib.get_close_matches(name, allowed, n=1)
            hint = f' (did you mean "{close[0]}"?)' if close else ""
            problems.append(Problem(key_of(name), table[name], f"{hint}; allowed keys: {', '.join(allowed)}", unknown=True))
    values = {}
    for name, f in known.items():
        s = f.metadata.get("setting", Setting())
        if name not in table:
            if f.default is MISSING and f.default_factory is MISSING:
                problems.append(Problem(key_of(name), _ABSENT, expected_text(hints[name], s)))
            continue
        value = _coerce(hints[name], table[name], key_of(name), s, problems)
        if value is not _ABSENT:
            values[name] = value
    if len(problems) > count:
        return None
    instance = cls(**values, **provided)
    for name, value, expected in getattr(instance, "cross_checks", lambda: [])():
        problems.append(Problem(key_of(name), value, expected))
    return None if len(problems) > count else instance


def to_table(instance) -> dict:
    """The inverse of :func:`build`: plain TOML/JSON-ready values, defaults included."""
    out = {}
    for f in fields(instance):
        value = getattr(instance, f.name)
        if value is None:
            continue
        out[f.name] = _plain(value)
    return out


def _plain(value):
    if is_dataclass(value):
        return to_table(value)
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def reference_rows(cls, prefix: str = ""):
    """Rows (key, type, default, allowed, doc) describing every setting, for the README."""
    hints = typing.get_type_hints(cls)
    for f in fields(cls):
        s = f.metadata.get("setting", Setting())
        tp = hints[f.name]
        key = f"{prefix}{f.name}"
        args = typing.get_args(tp)
        if is_dataclass(tp):
            yield from reference_rows(tp, f"{key}.")
            continue
        if typing.get_origin(tp) is tuple and args and is_dataclass(args[0]):
            yield from reference_rows(args[0], f"{key}[].")
            continue
        if f.default is not MISSING:
            default = "none" if f.default is None else toml_literal(f.default)
        else:
            default = "required"
        allowed = expected_text(tp, s)
        yield key, default, allowed, s.doc


def toml_literal(value) -> str:
    """A scalar as TOML source (strings as JSON strings, which TOML reads alike)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float):
        return repr(value)
    return str(value)

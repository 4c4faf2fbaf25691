"""Strict, declarative settings read from TOML tables.

A settings class is a frozen, keyword-only dataclass whose fields are declared
with :func:`setting` (default, unit, allowed range, how the value scales from
the paper's units, one line of doc). One generic builder turns a table into
an instance and collects every problem (unknown key, with a "did you mean"
hint; wrong type; out of range) with its full key path, so a user sees all
mistakes of a file at once. The same declarations generate the README's
reference, so the documentation cannot drift from the code.
"""

import difflib
import json
import math
import re
import types
import typing
from dataclasses import MISSING, dataclass, field, fields, is_dataclass

# One metadata format for scenario settings and law parameters (a law declares its own
# with controllers.lawkit.parameter, without importing the harness).
from controllers.lawkit import METADATA_KEY, SCALES, Setting  # noqa: F401 (SCALES: read from here too)

INT64 = 2**63  # integers are held in 64 bits by numpy and JSON readers alike
# A name that becomes a file or folder name (a run, a campaign, a profile, a model): no path
# separators, no leading dot.
NAME_PATTERN = r"[A-Za-z0-9][A-Za-z0-9_.-]*"
NAME_DOC = "letters, digits, _ . - (starting with a letter or digit)"

# A TOML scalar: what a design point may set a key to.
Scalar = typing.Union[bool, int, float, str]


def setting(default=MISSING, **constraints):
    """Declare a field: ``setting(0.6, gt=0, unit="1/s", doc="...")``; no default = required."""
    meta = {METADATA_KEY: Setting(**constraints)}
    if default is MISSING:
        return field(metadata=meta)
    if is_dataclass(default) or isinstance(default, dict):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


def setting_of(f) -> Setting:
    return f.metadata.get(METADATA_KEY, Setting())


@dataclass(frozen=True)
class Problem:
    key: str
    value: typing.Any
    expected: str
    unknown: bool = False  # the key itself is not allowed (``expected`` lists what is)
    note: bool = False  # ``expected`` is a whole sentence about the key (no "got ...; expected")


ABSENT = object()  # marks a missing value in a Problem


class ConfigError(Exception):
    """Every problem found in one source (a file, plus its command-line overrides)."""

    def __init__(self, source: str, problems: list[Problem], overridden: frozenset[str] = frozenset()):
        self.source = source
        self.problems = problems
        self.overridden = overridden
        super().__init__(self.render())

    def set_by_override(self, key: str) -> bool:
        """Whether an override set ``key``, a key inside it (the problem at ``profiles.X`` of
        ``--set profiles.X.gains.roll_kp=...``) or a table holding it (``--set 'law={...}'``)."""
        return any(
            key == o or o.startswith((f"{key}.", f"{key}[")) or key.startswith((f"{o}.", f"{o}["))
            for o in self.overridden
        )

    def render(self) -> str:
        lines = []
        for p in self.problems:
            if not p.key:  # a problem with the source as a whole (missing file, TOML syntax)
                lines.append(f"{self.source}: {p.expected}")
                continue
            where = f"{p.key} (set by --set)" if self.set_by_override(p.key) else p.key
            if p.unknown:
                lines.append(f"{self.source}: {where}: unknown key{p.expected}")
            elif p.note:
                lines.append(f"{self.source}: {where}: {p.expected}")
            else:
                got = "missing" if p.value is ABSENT else f"got {show(p.value)}"
                lines.append(f"{self.source}: {where}: {got}; expected {p.expected}")
        return "\n".join(lines)


def show(value) -> str:
    """The value as it would be written in TOML (strings in double quotes, true/false), shortened."""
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
    if tp == Scalar:
        return "a number, string or boolean"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe_type(a) for a in args if a is not type(None))
    if origin is dict:
        return "a table"
    if origin is tuple and args and args[-1] is Ellipsis:
        inner = args[0]
        if typing.get_origin(inner) is tuple:
            return f"an array of {len(typing.get_args(inner))}-number arrays"
        return "an array of " + {float: "numbers", int: "integers", str: "strings"}.get(inner, "values" if inner == Scalar else "tables")
    if origin is tuple:
        return f"an array of {len(args)} numbers"
    if is_dataclass(tp):
        return "a table"
    return str(tp)


def _bounds(s: Setting) -> str:
    parts = []
    for op, bound in ((">=", s.ge), (">", s.gt), ("<=", s.le), ("<", s.lt)):
        if bound is not None:
            parts.append(f"{op} {'2^63' if bound == INT64 else format(bound, 'g')}")
    return " and ".join(parts)


def expected_text(tp, s: Setting) -> str:
    if s.choices:
        return "one of " + ", ".join(f'"{c}"' for c in s.choices)
    text = _describe_type(tp)
    if s.pattern_doc:
        text += f" of {s.pattern_doc}"
    if s.max_length:
        text += f" of at most {s.max_length} characters"
    if bounds := _bounds(s):
        text += " " + bounds
    if s.max_items is not None:
        text += f" (at most {s.max_items} items)"
    if s.unit:
        text += f" ({s.unit})"
    return text


def _is_optional(tp) -> bool:
    return typing.get_origin(tp) in (typing.Union, types.UnionType) and type(None) in typing.get_args(tp)


def _coerce(tp, value, key, s: Setting, problems: list[Problem]):
    """Check ``value`` against type ``tp`` and constraints; return it coerced, or ABSENT."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)

    def fail():
        problems.append(Problem(key, value, expected_text(tp, s)))
        return ABSENT

    if tp == Scalar:
        if isinstance(value, bool) or isinstance(value, str):
            return value
        return _coerce(float if isinstance(value, float) else int, value, key, Setting(), problems) if isinstance(value, (int, float)) else fail()
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        return _coerce(inner[0], value, key, s, problems)
    if is_dataclass(tp):
        if not isinstance(value, dict):
            return fail()
        return build(tp, value, key, problems)
    if origin is dict:
        if not isinstance(value, dict):
            return fail()
        item_type = args[1]
        items = {k: _coerce(item_type, v, f"{key}.{_quoted(k)}" if key else _quoted(k), Setting(min_items=s.min_items), problems) for k, v in value.items()}
        return ABSENT if any(v is ABSENT for v in items.values()) else items
    if origin is tuple:
        if not isinstance(value, list):
            return fail()
        variadic = bool(args) and args[-1] is Ellipsis
        item_types = [args[0]] * len(value) if variadic else list(args)
        too_many = s.max_items is not None and len(value) > s.max_items
        if len(item_types) != len(value) or len(value) < s.min_items or too_many:
            if variadic:
                limits = f"at least {s.min_items}" + (f" and at most {s.max_items}" if s.max_items is not None else "")
                problems.append(Problem(key, value, f"{_describe_type(tp)} with {limits} item(s)"))
            else:
                problems.append(Problem(key, value, expected_text(tp, s)))
            return ABSENT
        # bounds and string rules hold for every item (and the items of items)
        item_setting = Setting(ge=s.ge, gt=s.gt, le=s.le, lt=s.lt, pattern=s.pattern, pattern_doc=s.pattern_doc, max_length=s.max_length)
        items = [_coerce(t, v, f"{key}[{n}]", item_setting, problems) for n, (t, v) in enumerate(zip(item_types, value))]
        return ABSENT if any(v is ABSENT for v in items) else tuple(items)
    if tp is bool:
        return value if isinstance(value, bool) else fail()
    if tp is str:
        if not isinstance(value, str):
            return fail()
        if s.choices and value not in s.choices:
            close = difflib.get_close_matches(value, s.choices, n=1)
            hint = f' (did you mean "{close[0]}"?)' if close else ""
            problems.append(Problem(key, value, expected_text(tp, s) + hint))
            return ABSENT
        if s.max_length is not None and len(value) > s.max_length:
            return fail()
        if s.pattern and not re.fullmatch(s.pattern, value):
            problems.append(Problem(key, value, f"a string of {s.pattern_doc}" if s.pattern_doc else f"a string matching {s.pattern}"))
            return ABSENT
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
        if not in_range:
            return fail()
        if isinstance(value, int) and not -INT64 <= value < INT64:
            problems.append(Problem(key, value, expected_text(tp, s) + " that fits in 64 bits"))
            return ABSENT
        return tp(value)
    raise TypeError(f"unsupported setting type {tp!r} at {key}")


def _quoted(name: str) -> str:
    """A table key as written in a key path: quoted when it holds a dot or bracket."""
    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else json.dumps(name)


def build(cls, table: dict, prefix: str, problems: list[Problem], key_of=None, provided=None, also_allowed=()):
    """Build a settings dataclass from a table, appending to ``problems``.

    ``key_of(name)`` gives the key path reported for a field (defaults to
    ``prefix.name``); ``provided`` holds fields the caller parsed itself.
    Returns None when any problem was found in this table.
    """
    key_of = key_of or (lambda name: f"{prefix}.{name}" if prefix else name)
    provided = provided or {}
    hints = typing.get_type_hints(cls)
    declared = [f for f in fields(cls) if f.init and not setting_of(f).derived]
    rest = next((f for f in declared if setting_of(f).rest and f.name not in provided), None)
    known = {f.name: f for f in declared if f.name not in provided and f is not rest}
    allowed = [f.name for f in declared if f is not rest] + list(also_allowed)
    count = len(problems)
    extra = {}
    for name in table:
        if name in known or name in provided or name in also_allowed:
            continue
        if rest is not None:
            extra[name] = table[name]
            continue
        close = difflib.get_close_matches(name, allowed, n=1, cutoff=0.5)
        hint = f' (did you mean "{close[0]}"?)' if close else ""
        problems.append(Problem(key_of(name), table[name], f"{hint}; allowed keys: {', '.join(allowed)}", unknown=True))
    values = {}
    for name, f in known.items():
        s = setting_of(f)
        if name not in table:
            if f.default is MISSING and f.default_factory is MISSING:
                problems.append(Problem(key_of(name), ABSENT, expected_text(hints[name], s)))
            continue
        if table[name] is None and _is_optional(hints[name]):
            continue  # JSON's null: the setting's "absent"
        value = _coerce(hints[name], table[name], key_of(name), s, problems)
        if value is not ABSENT:
            values[name] = value
    if rest is not None:
        value = _coerce(hints[rest.name], extra, prefix, setting_of(rest), problems)
        if value is not ABSENT:
            values[rest.name] = value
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
        if value is None or setting_of(f).derived:
            continue
        if setting_of(f).rest:  # a table's undeclared keys (a dict), or a law's own parameters (a dataclass)
            out.update(to_table(value) if is_dataclass(value) else {k: _plain(v) for k, v in value.items()})
            continue
        out[f.name] = _plain(value)
    return out


def _plain(value):
    if is_dataclass(value):
        return to_table(value)
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def reference_rows(cls, prefix: str = ""):
    """Rows (key, default, allowed, scale, doc) describing every setting, for the README."""
    hints = typing.get_type_hints(cls)
    for f in fields(cls):
        s = setting_of(f)
        if s.derived:
            continue
        tp = hints[f.name]
        key = f"{prefix}{f.name}"
        args = typing.get_args(tp)
        if is_dataclass(tp):
            yield from reference_rows(tp, f"{key}.")
            continue
        if _is_optional(tp) and is_dataclass(args[0]):
            yield from reference_rows(args[0], f"{key}.")
            continue
        if typing.get_origin(tp) is tuple and args and is_dataclass(args[0]):
            yield from reference_rows(args[0], f"{key}[].")
            continue
        if typing.get_origin(tp) is dict and is_dataclass(args[1]):  # named tables: [key.NAME]
            yield key, "{}", "tables `[" + key + ".NAME]`", s.scale or "", s.doc
            yield from reference_rows(args[1], f"{key}.NAME.")
            continue
        if f.default is not MISSING:
            default = "none" if f.default is None else toml_literal(f.default)
        elif f.default_factory is not MISSING:
            default = "{}"
        else:
            default = "required"
        yield (f"{prefix}*" if s.rest else key), default, expected_text(tp, s), s.scale or "", s.doc


def scale_of(cls, path: list) -> str | None:
    """The ``scale`` declared for the setting at ``path`` (tokens of a key path) below ``cls``."""
    tp = cls
    s = Setting()
    for token in path:
        if isinstance(token, int):
            continue
        if not is_dataclass(tp):
            return None
        hints = typing.get_type_hints(tp)
        f = next((f for f in fields(tp) if f.name == token), None)
        if f is None:
            return None
        s, tp = setting_of(f), hints[token]
        args = typing.get_args(tp)
        if _is_optional(tp):
            tp = args[0]
        elif typing.get_origin(tp) is tuple and args and is_dataclass(args[0]):
            tp = args[0]
    return s.scale


def toml_literal(value) -> str:
    """A scalar as TOML source (strings as JSON strings, which TOML reads alike)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(toml_literal(v) for v in value) + "]"
    return str(value)

"""One codec between frozen result dataclasses and JSON.

A result is a tree of frozen dataclasses; :func:`to_json` writes it as plain
JSON values field by field, in declaration order, and :func:`from_json`
reads it back by the type hints. Two field markers shape the JSON:
``optional()`` (a value that only some runs have: left out when None) and
``flattened()`` (a nested record whose keys sit in its parent's table).
A figure that is not finite (NaN, infinity) has no JSON form and is written
as null; the result types keep such values out of what they report.
"""

import math
import types
import typing
from dataclasses import MISSING, field, fields, is_dataclass


def optional():
    """A field present in some runs only (6-DOF, twin, scaled): left out of the JSON when None."""
    return field(default=None, metadata={"omit_none": True})


def flattened():
    """A nested record written into its parent's table (and optional: left out when None)."""
    return field(default=None, metadata={"flatten": True, "omit_none": True})


def to_json(value):
    if is_dataclass(value):
        out = {}
        for f in fields(value):
            v = getattr(value, f.name)
            if v is None and f.metadata.get("omit_none"):
                continue
            if f.metadata.get("flatten"):
                out.update(to_json(v))
            else:
                out[f.name] = to_json(v)
        return out
    if isinstance(value, (tuple, list)):
        return [to_json(v) for v in value]
    if isinstance(value, dict):
        return {str(k): to_json(v) for k, v in value.items()}
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):  # a numpy scalar
        return to_json(value.item())
    return value


def from_json(tp, data):
    """``data`` (parsed JSON) as an instance of type ``tp``."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if data is None:
        return None
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return from_json(inner[0], data)
        return data  # a union of scalars (an expectation's actual value)
    if is_dataclass(tp):
        hints = typing.get_type_hints(tp)
        values = {}
        for f in fields(tp):
            if f.metadata.get("flatten"):
                inner = next(a for a in typing.get_args(hints[f.name]) if a is not type(None))  # Optional[Record]
                own = {g.name for g in fields(inner)}
                if own & set(data):
                    values[f.name] = from_json(inner, {k: v for k, v in data.items() if k in own})
            elif f.name in data:
                values[f.name] = from_json(hints[f.name], data[f.name])
            elif f.default is MISSING and f.default_factory is MISSING:
                raise ValueError(f"{tp.__name__}: {f.name} missing")
        return tp(**values)
    if origin is tuple:
        if args and args[-1] is Ellipsis:
            return tuple(from_json(args[0], v) for v in data)
        return tuple(from_json(a, v) for a, v in zip(args, data))
    if origin is dict:
        return {k: from_json(args[1], v) for k, v in data.items()}
    if tp is float and isinstance(data, int) and not isinstance(data, bool):
        return float(data)
    return data

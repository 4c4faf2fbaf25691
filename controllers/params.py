"""Validation shared by the parameter dataclasses of the laws.

Parameters may be scalars or per-agent arrays (heterogeneous fleets); they are
stored as float arrays so the laws broadcast them against agent arrays.
"""

from dataclasses import fields

import numpy as np


class ParameterError(ValueError):
    """A law parameter outside its allowed range; ``name`` is the dataclass field."""

    def __init__(self, name: str, value, expected: str):
        self.name = name
        self.value = value
        self.expected = expected
        super().__init__(f"{name} = {value!r}: expected {expected}")


def as_float_arrays(instance) -> None:
    """Freeze every field of a frozen dataclass as a read-only float array."""
    for f in fields(instance):
        value = np.array(getattr(instance, f.name), dtype=float)
        value.setflags(write=False)
        object.__setattr__(instance, f.name, value)


def require(instance, name: str, ok, expected: str) -> None:
    """Raise ParameterError unless ``ok`` holds for every agent."""
    if not np.all(ok):
        value = np.asarray(getattr(instance, name))  # array fields, or scalars (SensorErrors)
        shown = value.item() if value.ndim == 0 else value.tolist()
        raise ParameterError(name, shown, expected)


def per_agent(value: np.ndarray, n: int) -> np.ndarray:
    """A parameter as one value per agent (cheap when it already is)."""
    return value if value.shape == (n,) else np.full(n, value)

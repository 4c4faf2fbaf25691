"""A scenario table written back as a TOML file that reads back to the same table.

A search's worst case is the base file's table with the point's overrides
applied: written whole (no reference to the base), it loads and flies on its own.
Floats are written as ``repr`` writes them, which reads back to the same double,
so the file flies the run the search flew, bit for bit.
"""

import json
import re

from harness.config.schema import toml_literal

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else _string(key)


def _string(value: str) -> str:
    """A TOML basic string. Not toml_literal's: its ASCII-only JSON writes a character beyond the
    Basic Multilingual Plane as a surrogate pair of escapes, which TOML refuses. Written with its
    characters as they are instead, DEL is the one character TOML wants escaped that JSON leaves."""
    return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")


def _literal(value) -> str:
    """``value`` as TOML: numbers and booleans as toml_literal writes them (a float's repr, nan and
    inf included, reads back to the same double); strings, arrays and inline tables here, since they
    may hold strings and tables, which toml_literal does not write."""
    if isinstance(value, (bool, int, float)):
        return toml_literal(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_literal(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_literal(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {type(value).__name__} as TOML: {value!r}")


def _is_table_array(value) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _body(table: dict, path: str, lines: list[str]) -> None:
    """``table``'s values, then its tables and arrays of tables under ``path``."""
    for k, v in table.items():
        if not isinstance(v, dict) and not _is_table_array(v):
            lines.append(f"{_key(k)} = {_literal(v)}")
    for k, v in table.items():
        name = f"{path}.{_key(k)}" if path else _key(k)
        if isinstance(v, dict):
            lines.extend(["", f"[{name}]"])
            _body(v, name, lines)
        elif _is_table_array(v):
            for item in v:
                lines.extend(["", f"[[{name}]]"])
                _body(item, name, lines)


def render_toml(table: dict, header: list[str] = ()) -> str:
    """``table`` as TOML source, after ``header`` as comment lines."""
    lines = [f"# {line}".rstrip() for line in header]
    if lines:
        lines.append("")
    _body(table, "", lines)
    while lines and lines[0] == "":
        lines.pop(0)
    return "\n".join(lines) + "\n"

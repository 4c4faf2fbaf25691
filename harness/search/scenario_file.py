"""A scenario table written back as a TOML file that reads back to the same table.

A search's worst case is the base file's table with the point's overrides
applied: written whole (no reference to the base), it loads and flies on its own.
Floats are written as ``repr`` writes them, which reads back to the same double,
so the file flies the run the search flew, bit for bit.
"""

import json
import math
import re

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else json.dumps(key, ensure_ascii=False)


def _literal(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a JSON string is a TOML basic string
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

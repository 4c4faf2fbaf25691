"""Reading a settings file: the one path by which scenarios, sweeps and profiles are loaded.

Every way a file can be unreadable becomes a :class:`ConfigError` naming the
file and what was expected, never a traceback: missing, a folder, not UTF-8,
not TOML (or JSON, by a ``.json`` suffix in any case), not a table at the
top, nested deeper than any settings file needs.
"""

import json
import tomllib
from pathlib import Path

from harness.config.schema import ABSENT, ConfigError, Problem

MAX_DEPTH = 32  # settings files nest a few levels; far deeper is a mistake (or an attack on the parser)
BOM = "\ufeff"


def is_json(path) -> bool:
    return Path(path).suffix.lower() == ".json"


def read_table(path, kind: str = "settings") -> dict:
    """The top-level table of a TOML or JSON file; ``kind`` names the file in messages."""
    source = str(path)
    fmt = "JSON" if is_json(path) else "TOML"
    a = "an" if kind[:1].lower() in "aeiou" else "a"  # "an aircraft profile file", "a scenario ... file"

    def fail(expected):
        return ConfigError(source, [Problem("", ABSENT, expected)])

    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise fail(f"no such file (expected {a} {kind} file)") from None
    except IsADirectoryError:
        raise fail(f"is a directory, expected {a} {kind} file") from None
    except PermissionError:
        raise fail(f"cannot be read (permission denied); expected a readable {kind} file") from None
    except OSError as exc:
        raise fail(f"cannot be read ({exc.strerror}); expected {a} {kind} file") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise fail(f"not valid {fmt}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})") from None
    text = text.removeprefix(BOM)  # some editors start UTF-8 files with a byte-order mark
    try:
        table = json.loads(text) if fmt == "JSON" else tomllib.loads(text)
    except RecursionError:
        raise fail(f"not {a} {kind} file: nested more than {MAX_DEPTH} levels deep") from None
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise fail(f"not valid {fmt}: {exc}") from None
    if not isinstance(table, dict):
        raise fail(f"a {fmt} object (a table of keys) at the top level, got {type(table).__name__}")
    if _depth(table) > MAX_DEPTH:
        raise fail(f"not {a} {kind} file: nested more than {MAX_DEPTH} levels deep")
    return table


def _depth(value) -> int:
    """Nesting depth of tables and arrays, without recursion."""
    deepest, todo = 0, [(value, 1)]
    while todo:
        node, depth = todo.pop()
        deepest = max(deepest, depth)
        if depth > MAX_DEPTH:
            break
        children = node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
        todo.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))
    return deepest

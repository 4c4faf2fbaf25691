"""``--set KEY=VALUE``: a key path into a file's table, and a TOML literal for its value.

Paths name tables by key and arrays by decimal index: ``law.K_per_s``,
``agents[1].v_min_mps`` (or ``agents.1.v_min_mps``). Every override is either
applied or reported: a path that runs into a value, indexes a table or names
a key in an array is a problem, never silently skipped.
"""

import re
import tomllib

from harness.config.schema import ABSENT, Problem

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_-]*|[0-9]+)|\[([^\]]*)\]|(\.)")


class KeyPathError(ValueError):
    pass


def parse_key_path(path: str) -> list:
    """``law.K_per_s`` -> ["law", "K_per_s"]; ``agents[1].heading_deg`` or ``agents.1.heading_deg`` -> [.., 1, ..]."""
    tokens, pos, expect_name = [], 0, True
    while pos < len(path):
        m = _TOKEN.match(path, pos)
        if m is None:
            raise KeyPathError(f"unexpected {path[pos]!r} at position {pos}")
        name, index, dot = m.groups()
        if dot is not None:
            if expect_name:
                raise KeyPathError(f"empty key at position {pos}")
            expect_name = True
        elif index is not None:
            if expect_name or not re.fullmatch(r"[0-9]+", index):
                raise KeyPathError(f"[{index}]: an array index is a non-negative decimal number after a key, e.g. agents[0]")
            tokens.append(int(index))
        else:
            if not expect_name:
                raise KeyPathError(f"missing '.' before {name!r}")
            tokens.append(int(name) if name.isdigit() else name)
            expect_name = False
        pos = m.end()
    if expect_name or not tokens:
        raise KeyPathError("ends without a key")
    if isinstance(tokens[0], int):
        raise KeyPathError("starts with an index: name a table first, e.g. agents[0]")
    return tokens


def key_name(tokens) -> str:
    out = ""
    for t in tokens:
        out += f"[{t}]" if isinstance(t, int) else (f".{t}" if out else t)
    return out


def parse_value(text: str):
    """A TOML literal (``0.8``, ``true``, ``[1, 2]``, ``"x"``); anything else is a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def split_override(text: str):
    """``KEY=VALUE`` -> (tokens, value); raises KeyPathError with the reason."""
    key, sep, value_text = text.partition("=")
    if not sep:
        raise KeyPathError("no '=': expected KEY=VALUE with a key path such as law.K_per_s")
    return parse_key_path(key.strip()), parse_value(value_text.strip())


def apply_overrides(raw: dict, overrides, problems: list[Problem]) -> frozenset[str]:
    """Apply ``key=value`` overrides to ``raw`` in place; report each that cannot be applied."""
    overridden = set()
    for text in overrides:
        try:
            tokens, value = split_override(text)
        except KeyPathError as exc:
            problems.append(Problem("", ABSENT, f"--set {text!r}: {exc}"))
            continue
        where = _descend(raw, tokens, text, problems)
        if where is None:
            continue
        node, last = where
        node[last] = value
        overridden.add(key_name(tokens))
    return frozenset(overridden)


def _descend(raw: dict, tokens: list, text: str, problems: list[Problem]):
    """The container and key/index the override's last token addresses, creating missing tables."""
    node = raw
    for depth, token in enumerate(tokens):
        here = key_name(tokens[:depth]) or "the file"
        last = depth == len(tokens) - 1
        if isinstance(token, int):
            if not isinstance(node, list):
                what = "a table: name a key, not an index" if isinstance(node, dict) else "a value, not an array"
                problems.append(Problem("", ABSENT, f"--set {text!r}: {here} is {what}"))
                return None
            if token >= len(node):
                problems.append(Problem("", ABSENT, f"--set {text!r}: {key_name(tokens[:depth + 1])} does not exist ({len(node)} item(s))"))
                return None
        elif not isinstance(node, dict):
            what = f"an array: index it, e.g. {here}[0]" if isinstance(node, list) else "a value, not a table"
            problems.append(Problem("", ABSENT, f"--set {text!r}: {here} is {what}"))
            return None
        if last:
            return node, token
        if isinstance(node, dict) and token not in node:
            node[token] = [] if isinstance(tokens[depth + 1], int) else {}
        node = node[token]
    return None

"""The proposed profile as a file: the shipped profiles' layout and key order, a comment per value.

The text is parsed back before it is written and must give the very table and
gains it was made from; it is then written atomically (the old file, if any,
stays whole until the new one is complete).
"""

import dataclasses
import tomllib
from pathlib import Path

from aircraft.jsbsim_fleet import JSBSimModel
from harness.config.profiles import Gains, Profile
from harness.config.schema import ConfigError, Problem, build, toml_literal
from harness.output.files import write_text_atomic

SECTIONS = ("model", "envelope", "defaults", "limits", "gains", "design")
COMMENT_COLUMN = 26  # where c172p.toml's comments start


def profile_of(table: dict, gains: Gains, source: str, model: JSBSimModel, overridden: frozenset = frozenset()) -> Profile:
    """The table (with ``gains``) checked by the profile schema, flying ``model`` (the one
    the search found)."""
    problems: list[Problem] = []
    profile = build(Profile, dict(table, gains=dataclasses.asdict(gains)), "", problems)
    if problems:
        raise ConfigError(source, problems, overridden)
    return dataclasses.replace(profile, jsbsim=model)


def _line(key: str, value, why: str | None) -> str:
    text = f"{key} = {toml_literal(value)}"
    return f"{text:<{COMMENT_COLUMN - 2}}  # {why}" if why else text


def render_profile(table: dict, gains: Gains, why: dict, header: list[str], gains_note: str) -> str:
    lines = [f"# {h}" for h in header]
    lines += [_line("name", table["name"], None), _line("description", table["description"], None)]
    for section in SECTIONS:
        lines.append("")
        if section == "gains":
            lines.append(f"{'[gains]':<{COMMENT_COLUMN - 2}}  # {gains_note}")
            lines += [_line(f.name, getattr(gains, f.name), None) for f in dataclasses.fields(Gains)]
            continue
        lines.append(f"[{section}]")
        lines += [_line(k, v, why.get(f"{section}.{k}")) for k, v in table[section].items()]
    return "\n".join(lines) + "\n"


def write_profile(path: Path, text: str, table: dict, gains: Gains) -> None:
    parsed = tomllib.loads(text)
    expected = dict(table, gains=dataclasses.asdict(gains))
    if parsed != expected:
        raise ConfigError(str(path), [Problem("", parsed, f"the proposed table {expected} after writing")])
    write_text_atomic(path, text)

"""The proposed profile as a file: the shipped profiles' layout and key order, a comment per value.

The text is parsed back before it is written and must give the very table and
gains it was made from; it is then written atomically (the old file, if any,
stays whole until the new one is complete).
"""

import dataclasses
import tomllib
from pathlib import Path

from aircraft.jsbsim_fleet import JSBSimModel
from harness.config.profiles import Gains, Model, Profile
from harness.config.schema import ConfigError, Problem, build, setting_of, toml_literal
from harness.output.files import write_text_atomic

SECTIONS = ("model", "envelope", "defaults", "limits", "gains", "design")
COMMENT_COLUMN = 26  # where c172p.toml's comments start


@dataclasses.dataclass(frozen=True, kw_only=True)
class LocatedProfile(Profile):
    """A profile flying the model the search found (a model on the search path included)."""

    located: JSBSimModel | None = None

    def jsbsim_model(self) -> JSBSimModel:
        return self.located or super().jsbsim_model()


def profile_of(table: dict, gains: Gains, source: str, model: JSBSimModel, overridden: frozenset = frozenset()) -> Profile:
    """The table (with ``gains``) checked by the profile schema, flying ``model``.

    A model on the search path is checked by the search that found it: its
    ``[model]`` table is read as the schema's own sources allow."""
    raw = dict(table, gains=dataclasses.asdict(gains))
    allowed = setting_of(next(f for f in dataclasses.fields(Model) if f.name == "source")).choices
    if raw["model"]["source"] not in allowed:
        raw["model"] = dict(raw["model"], source="bundled")
    problems: list[Problem] = []
    profile = build(Profile, raw, "", problems)
    if problems:
        raise ConfigError(source, problems, overridden)
    profile = dataclasses.replace(profile, model=Model(**table["model"]))
    return LocatedProfile(**{f.name: getattr(profile, f.name) for f in dataclasses.fields(Profile)}, located=model)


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

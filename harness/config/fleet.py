"""Which profile each agent flies: its aircraft's, found on the search path, with the scenario's overrides.

A scenario may override any profile key but ``name`` and ``model``, for every
agent of a type (``[profiles.aerosonde.gains]``) or for one agent
(``[agents.profile.gains]``, which wins over its type's). Each override is
validated exactly as a profile file is, and every problem is named by its
key path in the scenario. A summary's recorded profiles (``aircraft`` in
``summary.json``) replace the search for the types it flew, so a rerun flies
the same aircraft wherever the profile files are now.
"""

import dataclasses
import difflib
import re

from harness.config.profiles import Profile, load_profile_file, override_profile, profile_of_record
from harness.config.schema import Problem
from harness.config.search import NotFound, find_profile

_PLAIN_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _key(name: str) -> str:
    return name if _PLAIN_KEY.fullmatch(name) else f'"{name}"'


def resolve_fleet(agents, aircraft_keys, type_overrides, search_dirs, recorded, problems: list[Problem]):
    """``(agents with flown_profile set, {type: profile with its [profiles.TYPE] overrides})``,
    or ``(None, None)`` with ``problems`` saying why.

    ``aircraft_keys[k]`` is the key path that named agent k's aircraft (``agents[k].aircraft``
    or ``agent_defaults.aircraft``); ``recorded`` is a summary's ``aircraft`` table, or None."""
    count = len(problems)
    if not isinstance(type_overrides, dict):
        problems.append(Problem("profiles", type_overrides, "a table of aircraft types, e.g. [profiles.aerosonde.gains]"))
        type_overrides = {}
    if recorded is not None and not isinstance(recorded, dict):
        problems.append(Problem("aircraft", recorded, "a table of recorded profiles per aircraft type (as `harness run` writes it)"))
        recorded = None
    flown_types = list(dict.fromkeys(a.aircraft for a in agents))
    for name in type_overrides:
        if name not in flown_types:
            flying = ", ".join(f'"{t}"' for t in flown_types)
            close = difflib.get_close_matches(name, flown_types, n=1)
            hint = f' (did you mean "{close[0]}"?)' if close else ""
            problems.append(Problem(
                f"profiles.{_key(name)}", type_overrides[name],
                f"overrides an aircraft no agent flies{hint} (the agents fly {flying}): an override is applied or refused, never ignored",
                note=True,
            ))
    by_type: dict[str, Profile] = {}
    reported = set()
    for k, agent in enumerate(agents):
        name = agent.aircraft
        if name in by_type or name in reported:
            continue
        base = _base_profile(name, aircraft_keys[k], search_dirs, recorded, problems)
        reported.add(name)
        if base is None:
            continue
        typed = override_profile(base, type_overrides.get(name, {}), f"profiles.{_key(name)}", problems)
        if typed is not None:
            by_type[name] = typed
    flown = []
    for k, agent in enumerate(agents):
        typed = by_type.get(agent.aircraft)
        own = None if typed is None else override_profile(typed, agent.profile, f"agents[{k}].profile", problems)
        flown.append(dataclasses.replace(agent, flown_profile=own))
    if len(problems) > count:
        return None, None
    return tuple(flown), by_type


def _base_profile(name: str, key: str, search_dirs, recorded, problems) -> Profile | None:
    if recorded is not None and name in recorded:
        return profile_of_record(name, recorded[name], f"aircraft.{_key(name)}", search_dirs, problems)
    try:
        path = find_profile(name, search_dirs)
    except NotFound as exc:
        problems.append(Problem(key, name, exc.expected()))
        return None
    return load_profile_file(path, search_dirs)  # a broken profile file: its own ConfigError, naming it


def _leaf_keys(table: dict, prefix: str = "") -> list[str]:
    keys = []
    for name, value in table.items():
        key = f"{prefix}{name}"
        keys += _leaf_keys(value, f"{key}.") if isinstance(value, dict) and value else [key]
    return keys


def profile_override_keys(scenario) -> list[str]:
    """Every profile key the scenario overrides, as its key path (``profiles.aerosonde.gains.roll_kp``,
    ``agents[1].profile.gains.turn_ki``)."""
    keys = [f"profiles.{_key(name)}.{k}" for name, table in scenario.profiles.items() for k in _leaf_keys(table)]
    for n, agent in enumerate(scenario.agents):
        keys += [f"agents[{n}].profile.{k}" for k in _leaf_keys(agent.profile)]
    return keys


def unflown_overrides_note(scenario, mode: str, most: int = 3) -> str | None:
    """What ``check`` and ``run`` say when a mode that flies no aircraft is given profile
    overrides: validated, but they change nothing this run flies."""
    keys = profile_override_keys(scenario) if mode == "unicycle" else []
    if not keys:
        return None
    shown = ", ".join(keys[:most]) + (f" and {len(keys) - most} more" if len(keys) > most else "")
    return f"note: the profile overrides ({shown}) are valid, but affect only 6dof and twin runs: a unicycle run flies no aircraft"


def describe_fleet(scenario, most: int = 5) -> list[str]:
    """One line per aircraft type: the files its profile and model came from, and what the scenario overrides."""
    from harness.config.search import model_file

    lines = []
    for name, profile in (scenario.aircraft_profiles or {}).items():
        flying = [k for k, a in enumerate(scenario.agents) if a.aircraft == name]
        where = "(unknown file)" if profile.source_file is None else str(profile.source_file)
        if profile.recorded:
            where += " as the summary recorded it"
        lines.append(f"aircraft {name} ({len(flying)} agent{'s' if len(flying) != 1 else ''}): profile {where}, model {model_file(profile.jsbsim_model())}")
        typed = scenario.profiles.get(name, {})
        if typed:
            lines.append(f"  overridden for all: {', '.join(_leaf_keys(typed))}")
        own = [k for k in flying if scenario.agents[k].profile]
        for k in own[:most]:
            lines.append(f"  overridden for agents[{k}] ({scenario.agents[k].id}): {', '.join(_leaf_keys(scenario.agents[k].profile))}")
        if len(own) > most:
            lines.append(f"  and {len(own) - most} more agents with overrides of their own")
    return lines

"""Named separation volumes: the standard cylinders a run checks besides the collision radius.

A volume is a horizontal size H and a vertical size V (metres); a pair,
centre to centre, is inside it when its horizontal distance is below H and
its vertical distance below V. The standard ones:

- ``nmac``: near mid-air collision, 500 ft horizontally and 100 ft vertically
  (the FAA/ICAO NMAC definition, the event ACAS X and TCAS validation count);
- ``well_clear_suas``: loss of well clear for small unmanned aircraft, 2000 ft
  horizontally and 250 ft vertically (ASTM F3442/F3442M, Standard
  Specification for Detect and Avoid System Performance Requirements).

A scenario names the volumes it checks (``volumes``) and may define its own
(``[custom_volumes.NAME]``). Volumes are in metres: a unicycle run in the
paper's units checks them only after dividing by the length scale the 6-DOF
mapping would use (:func:`checked_volumes`).
"""

import difflib
from dataclasses import dataclass

from harness.config.schema import ABSENT, ConfigError, Problem, _quoted, setting

FT_M = 0.3048  # the international foot


@dataclass(frozen=True)
class StandardVolume:
    name: str
    horizontal_m: float
    vertical_m: float
    source: str


STANDARD_VOLUMES = {
    v.name: v for v in (
        StandardVolume("nmac", 500 * FT_M, 100 * FT_M, "near mid-air collision: 500 ft / 100 ft (FAA/ICAO NMAC, as in ACAS X validation)"),
        StandardVolume("well_clear_suas", 2000 * FT_M, 250 * FT_M, "small-UAS loss of well clear: 2000 ft / 250 ft (ASTM F3442/F3442M)"),
    )
}
# What aircraft check when a scenario names none; a unicycle run checks none by default
# (its lengths are the paper's units, not metres).
DEFAULT_AIRCRAFT_VOLUMES = ("nmac", "well_clear_suas")
# A volume's name heads campaign columns (NAME_min_margin_m): a plain identifier.
VOLUME_NAME_PATTERN = r"[A-Za-z_][A-Za-z0-9_]*"
VOLUME_NAME_DOC = "letters, digits and _, not starting with a digit"


@dataclass(frozen=True, kw_only=True)
class CustomVolume:
    """``[custom_volumes.NAME]``: a cylinder of the scenario's own."""

    horizontal_m: float = setting(gt=0, le=1e7, unit="m", doc="inside when the horizontal centre distance is below this")
    vertical_m: float = setting(gt=0, le=1e7, unit="m", doc="... and the vertical centre distance below this")


@dataclass(frozen=True)
class CheckedVolume:
    """A volume as one run checks it: in the run's own length unit (``scale``: how metres were turned into it)."""

    name: str
    horizontal_m: float
    vertical_m: float
    length_scale_m: float | None  # metres per run length unit it was divided by (None: checked in metres)
    scale_source: str | None  # where that scale came from


def custom_volume_problems(custom: dict):
    """(key, value, expected) for each custom volume's name that is not a plain identifier or is a standard one."""
    for name in custom:
        if name in STANDARD_VOLUMES:
            yield f"custom_volumes.{name}", name, f"a name other than the standard volumes' ({', '.join(STANDARD_VOLUMES)})"
        elif not _is_identifier(name):
            yield f"custom_volumes.{_quoted(name)}", name, f"a name of {VOLUME_NAME_DOC}"


def volume_problems(names, custom: dict, key: str = "volumes"):
    """(key, value, expected) for each name of ``names`` that is neither standard nor in ``custom``, or listed twice."""
    custom = [name for name in custom if name not in STANDARD_VOLUMES]
    known = [*STANDARD_VOLUMES, *custom]
    for n, name in enumerate(names or ()):
        if name not in known:
            close = difflib.get_close_matches(name, known, n=1, cutoff=0.5)
            hint = f' (did you mean "{close[0]}"?)' if close else ""
            yield f"{key}[{n}]", name, f"a standard volume ({', '.join(STANDARD_VOLUMES)}) or one of [custom_volumes] ({', '.join(custom) or 'none'}){hint}"
        elif name in names[:n]:
            yield f"{key}[{n}]", name, "a volume not already listed"


def _is_identifier(name: str) -> bool:
    import re

    return re.fullmatch(VOLUME_NAME_PATTERN, name) is not None


def names_checked(scenario, world: str) -> tuple[str, ...]:
    """The volumes ``world`` ("unicycle" or "6dof") checks: the scenario's, or the world's default."""
    if scenario.volumes is not None:
        return scenario.volumes
    return DEFAULT_AIRCRAFT_VOLUMES if world == "6dof" else ()


def checked_volumes(scenario, world: str, source: str) -> tuple[CheckedVolume, ...]:
    """The volumes ``world`` checks, in its length unit: metres for aircraft and for a unicycle
    scenario in physical units; a unicycle scenario in the paper's units divides them by the
    length scale its 6-DOF twin would use (``sixdof.length_scale_m``, else the largest collision
    radius of the fleet's aircraft). ConfigError when no scale can be found."""
    names = names_checked(scenario, world)
    if not names:
        return ()
    scale, where = None, None
    if world == "unicycle" and scenario.sixdof.units == "paper":
        scale, where = length_scale(scenario, source)
    out = []
    for name in names:
        v = STANDARD_VOLUMES.get(name) or scenario.custom_volumes[name]
        h, z = v.horizontal_m, v.vertical_m
        if scale is not None:
            h, z = h / scale, z / scale
        out.append(CheckedVolume(name, h, z, scale, where))
    return tuple(out)


def length_scale(scenario, source: str) -> tuple[float, str]:
    """The 6-DOF mapping's metres per paper unit, and where it comes from."""
    if scenario.sixdof.length_scale_m is not None:
        return scenario.sixdof.length_scale_m, "sixdof.length_scale_m"
    profiles = [a.flown_profile for a in scenario.agents]
    if any(p is None for p in profiles):
        raise ConfigError(source, [Problem(
            "sixdof.length_scale_m", ABSENT,
            "metres per paper unit, to check the volumes (in metres) on a unicycle run in paper units: its agents name no aircraft "
            'profile to take the collision radius from (or set sixdof.units = "physical")',
        )])
    biggest = max(profiles, key=lambda p: p.defaults.collision_radius_m)
    return biggest.defaults.collision_radius_m, f"the collision radius of {biggest.name} (defaults.collision_radius_m), the largest in the fleet"

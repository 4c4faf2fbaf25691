"""Aircraft profiles: one TOML file per aircraft type in ``aircraft/profiles/``.

A profile names the JSBSim model and gives what the harness needs to fly it
under the law: the speed band and speed scale, bank and bank-rate limits,
default collision radius and altitude, divergence limits and the inner-loop
gains. The turn-rate limit is derived, never stored: ``g tan(phi_max) / V``.
"""

import math
import tomllib
from dataclasses import dataclass, fields
from functools import cache
from pathlib import Path

import aircraft
from aircraft.jsbsim_fleet import JSBSimModel
from controllers.envelope import lateral_accel_max_mps2, turn_rate_limit_rad_s
from controllers.autopilot import AutopilotGains
from harness.output.files import write_text_atomic
from harness.config.files import read_table
from harness.config.schema import ABSENT, ConfigError, Problem, build, setting

AIRCRAFT_DIR = Path(aircraft.__file__).resolve().parent
PROFILE_DIR = AIRCRAFT_DIR / "profiles"
MODEL_DIR = AIRCRAFT_DIR / "models"


@dataclass(frozen=True, kw_only=True)
class Model:
    jsbsim_name: str = setting(doc="JSBSim model name")
    source: str = setting("bundled", choices=("bundled", "project"), doc="`bundled` with the jsbsim package, or `project`: aircraft/models/")


@dataclass(frozen=True, kw_only=True)
class Envelope:
    v_min_mps: float = setting(gt=0, unit="m/s", doc="lowest airspeed the autopilot may be asked to hold")
    v_max_mps: float = setting(gt=0, unit="m/s", doc="highest airspeed the autopilot may be asked to hold")
    cruise_mps: float = setting(gt=0, unit="m/s", doc="speed scale: the paper's Vmax = 1 maps to this")
    bank_max_deg: float = setting(gt=0, lt=90, unit="deg", doc="bank limit of the turn command")
    bank_rate_max_dps: float = setting(gt=0, unit="deg/s", doc="bank-rate limit of the turn command")

    def cross_checks(self):
        if not self.v_min_mps <= self.cruise_mps <= self.v_max_mps:
            yield "cruise_mps", self.cruise_mps, f"a number in [v_min_mps, v_max_mps] = [{self.v_min_mps:g}, {self.v_max_mps:g}] (m/s)"


@dataclass(frozen=True, kw_only=True)
class Defaults:
    collision_radius_m: float = setting(gt=0, unit="m", doc="collision radius; also the paper's length unit for this aircraft")
    altitude_m: float = setting(gt=0, unit="m", doc="cruise altitude above the ellipsoid")


@dataclass(frozen=True, kw_only=True)
class Limits:
    min_agl_m: float = setting(ge=0, unit="m", doc="below this height above ground: ground impact")
    max_bank_deg: float = setting(gt=0, le=180, unit="deg", doc="attitude limit: a larger bank is a loss of control")
    max_pitch_deg: float = setting(gt=0, le=90, unit="deg", doc="attitude limit on pitch")
    max_load_factor: float = setting(gt=1, doc="structural limit, positive g")
    min_load_factor: float = setting(lt=1, doc="structural limit, negative g")


@dataclass(frozen=True, kw_only=True)
class Gains:
    turn_ki: float = setting(ge=0, unit="1/s", doc="bank per accumulated turn-rate error")
    roll_kp: float = setting(ge=0, unit="1/rad")
    roll_ki: float = setting(ge=0, unit="1/(rad s)")
    roll_kd: float = setting(ge=0, unit="s/rad")
    pitch_kp: float = setting(ge=0, unit="1/rad")
    pitch_kd: float = setting(ge=0, unit="s/rad")
    pitch_max_deg: float = setting(gt=0, lt=90, unit="deg")
    altitude_kp: float = setting(ge=0, unit="rad/m")
    altitude_ki: float = setting(ge=0, unit="rad/(m s)")
    airspeed_kp: float = setting(ge=0, unit="1/(m/s)")
    airspeed_ki: float = setting(ge=0, unit="1/m")
    yaw_kr: float = setting(ge=0, unit="s/rad")


@dataclass(frozen=True, kw_only=True)
class Design:
    """Targets of the inner-loop design (``harness gains``), successive loop closure.

    Each loop is a second-order closed loop of the given natural frequency
    and damping on a reduced model of the aircraft; an outer loop is slower
    than its inner loop by the separation factor."""

    roll_bandwidth_rad_s: float = setting(gt=0, unit="rad/s", doc="natural frequency of the bank loop")
    roll_damping: float = setting(gt=0, doc="damping ratio of the bank loop")
    roll_integral_ratio: float = setting(10.0, ge=1, doc="the bank PI zero sits this factor below the roll bandwidth")
    turn_separation: float = setting(gt=1, doc="roll bandwidth / bandwidth of the turn-rate integral")
    pitch_bandwidth_rad_s: float = setting(gt=0, unit="rad/s", doc="natural frequency of the pitch loop")
    pitch_damping: float = setting(gt=0, doc="damping ratio of the pitch loop")
    altitude_separation: float = setting(gt=1, doc="pitch bandwidth / altitude bandwidth")
    altitude_damping: float = setting(gt=0, doc="damping ratio of the altitude loop")
    airspeed_bandwidth_rad_s: float = setting(gt=0, unit="rad/s", doc="natural frequency of the airspeed loop")
    airspeed_damping: float = setting(gt=0, doc="damping ratio of the airspeed loop")
    dutch_roll_damping: float = setting(gt=0, lt=1, doc="Dutch-roll damping ratio the yaw damper sets")


@dataclass(frozen=True, kw_only=True)
class Profile:
    name: str = setting(doc="profile name, as agents name it in `aircraft`")
    description: str = setting("")
    model: Model = setting()
    envelope: Envelope = setting()
    defaults: Defaults = setting()
    limits: Limits = setting()
    gains: Gains = setting()
    design: Design = setting()

    def turn_rate_limit_rad_s(self, speed_mps: float) -> float:
        """Steady coordinated turn at the bank limit: g tan(phi_max) / V."""
        accel = lateral_accel_max_mps2(math.radians(self.envelope.bank_max_deg))
        return float(turn_rate_limit_rad_s(speed_mps, math.inf, accel))

    def jsbsim_model(self) -> JSBSimModel:
        if self.model.source == "bundled":
            return JSBSimModel(self.model.jsbsim_name)
        return JSBSimModel(self.model.jsbsim_name, MODEL_DIR / "aircraft", MODEL_DIR / "engine")

    def autopilot_gains(self, gains: Gains | None = None) -> AutopilotGains:
        """The profile's gains (or ``gains``) with its bank and bank-rate limits."""
        g, e = gains or self.gains, self.envelope
        same_name = {f.name: getattr(g, f.name) for f in fields(Gains) if f.name != "pitch_max_deg"}
        return AutopilotGains(
            bank_max_rad=math.radians(e.bank_max_deg),
            bank_rate_max_rad_s=math.radians(e.bank_rate_max_dps),
            pitch_max_rad=math.radians(g.pitch_max_deg),
            **same_name,
        )


def available_profiles() -> tuple[str, ...]:
    return tuple(sorted(p.stem for p in PROFILE_DIR.glob("*.toml")))


def load_profile_file(path: Path) -> Profile:
    return _build_profile(read_table(path, "aircraft profile"), Path(path))


def _build_profile(raw: dict, path: Path) -> Profile:
    problems: list[Problem] = []
    profile = build(Profile, raw, "", problems)
    if profile is not None and profile.name != path.stem:
        problems.append(Problem("name", profile.name, f'the file stem "{path.stem}"'))
    if problems:
        raise ConfigError(str(path), problems)
    return profile


@cache
def load_profile(name: str) -> Profile:
    return load_profile_file(PROFILE_DIR / f"{name}.toml")


def write_gains(path: Path, gains: Gains, comment: str) -> None:
    """Replace the ``[gains]`` table of a profile file in place, keeping every other line.

    The new text is parsed first and must give back ``gains``; it is then
    written to a temporary file and renamed, so a failure leaves the old
    profile whole."""
    lines = path.read_text().splitlines()
    start = next((k for k, line in enumerate(lines) if line.split("#")[0].strip() == "[gains]"), None)
    if start is None:
        raise ConfigError(str(path), [Problem("gains", ABSENT, "a [gains] table to write into")])
    end = next((k for k in range(start + 1, len(lines)) if lines[k].lstrip().startswith("[")), len(lines))
    while end > start + 1 and not lines[end - 1].strip():
        end -= 1
    table = [f"[gains]{' ' * 19}# {comment}"] + [f"{f.name} = {getattr(gains, f.name)!r}" for f in fields(Gains)]
    text = "\n".join(lines[:start] + table + lines[end:]) + "\n"
    written = _build_profile(tomllib.loads(text), path)
    if written.gains != gains:
        raise ConfigError(str(path), [Problem("gains", written.gains, f"{gains} after writing")])
    write_text_atomic(path, text)
    load_profile.cache_clear()


"""JSBSim fixed-wing aircraft flying together in one local ENU frame.

One ``FGFDMExec`` per aircraft (a second model in one instance aborts the
process), stepped in lockstep. Every conversion from JSBSim's feet, knots and
clockwise-from-north headings happens here, once; callers see SI arrays and
the paper's ``theta`` (counter-clockwise from east).

Initial conditions follow the order JSBSim needs: latitude and longitude
first, then altitude and heading, then airspeed (setting latitude after the
airspeed changes the airspeed), then ``run_ic``, engines running, full trim.
"""

import dataclasses
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aircraft import jsbsim_autopilot
from aircraft.geodesy import FT_M, LocalFrame, geodetic_above, north_convergence_rad
from controllers.autopilot import heading_rate

os.environ.setdefault("JSBSIM_DEBUG", "0")  # before the first instance: no banner
import jsbsim  # noqa: E402

KT_MPS = 1852.0 / 3600.0

# READ: the state, at every law step; TRIM: the controls the trim sets (and
# the autopilot then drives) and the trim pitch, read after the trim. Checked
# once at start: a typo'd name would otherwise read 0.0 or create a new property.
READ = (
    "position/ecef-x-ft",
    "position/ecef-y-ft",
    "position/ecef-z-ft",
    "position/lat-geod-rad",
    "position/long-gc-rad",
    "position/h-sl-ft",
    "position/h-agl-ft",
    "flight-path/psi-gt-rad",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
    "velocities/vt-fps",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "accelerations/Nz",
)
AUTOPILOT_READ = (jsbsim_autopilot.LIMITED_STEPS,)
TRIM = ("fcs/throttle-cmd-norm", "fcs/aileron-cmd-norm", "fcs/rudder-cmd-norm", "fcs/elevator-cmd-norm", "attitude/theta-rad")


@dataclass(frozen=True)
class JSBSimModel:
    """Where a model comes from: the wheel's bundled aircraft, or a project folder."""

    name: str
    aircraft_dir: Path | None = None  # None: bundled with the jsbsim package
    engine_dir: Path | None = None

    @property
    def aircraft_path(self) -> Path:
        """The folder holding ``<name>/<name>.xml``."""
        return Path(self.aircraft_dir or Path(jsbsim.get_default_root_dir()) / "aircraft")

    @property
    def engine_path(self) -> Path:
        return Path(self.engine_dir or Path(jsbsim.get_default_root_dir()) / "engine")


@dataclass(frozen=True)
class Trim:
    """Trimmed state per aircraft: the feed-forward the autopilot keeps."""

    throttle: np.ndarray
    aileron: np.ndarray
    rudder: np.ndarray
    elevator: np.ndarray
    pitch_rad: np.ndarray


class SetupError(Exception):
    """An aircraft could not be set up (failed trim, missing property)."""

    def __init__(self, agent: str, cause: str):
        self.agent = agent
        self.cause = cause
        super().__init__(f"{agent}: {cause}")


class _QuietLogger(jsbsim.FGLogger):
    """Keeps JSBSim's warnings and errors, drops its informational chatter."""

    def set_level(self, level):
        self._show = level >= jsbsim.LogLevel.WARN

    def file_location(self, filename, line):
        pass

    def message(self, message):
        if getattr(self, "_show", False):
            print(message, end="", flush=True, file=sys.stderr)

    def format(self, fmt):
        pass

    def flush(self):
        pass


_LOGGER_SET = False


def _silence():
    global _LOGGER_SET
    if not _LOGGER_SET and hasattr(jsbsim, "set_logger"):
        jsbsim.set_logger(_QuietLogger())
        _LOGGER_SET = True


def _new_fdm(model: JSBSimModel, dt_s: float):
    _silence()
    root = jsbsim.get_default_root_dir()
    fdm = jsbsim.FGFDMExec(root)
    fdm.set_debug_level(0)
    loaded = fdm.load_model_with_paths(model.name, str(model.aircraft_path), str(model.engine_path), os.path.join(root, "systems"))
    if not loaded:  # JSBSim reports a missing or broken model by returning False
        raise ValueError(f"JSBSim could not load model {model.name!r} from {model.aircraft_path}")
    for k in range(8):  # bundled models write JSBout*.csv into the working directory
        try:
            fdm.set_output_filename(k, os.devnull)
        except Exception:  # noqa: BLE001 - JSBSim raises a bare error past the last output
            break
    fdm.set_dt(dt_s)
    return fdm


class JSBSimFleet:
    """N trimmed aircraft in one ENU frame; arrays in, arrays out.

    With ``autopilot`` (the default) every model carries the inner loops of
    ``controllers/autopilot_system.xml``, disengaged until
    :meth:`engage_autopilot`; after that the fleet takes the law's (u, v) by
    :meth:`command`, and :meth:`step` flies autopilots and FDMs together."""

    def __init__(self, ids, models, frame: LocalFrame, start_en_m, altitude_m, heading_enu_rad, speed_mps, dt_s: float, seeds, autopilot: bool = True):
        self.ids = tuple(ids)
        self.autopilot = autopilot
        self.frame = frame
        self.dt_s = dt_s
        start_en_m = np.asarray(start_en_m, dtype=float)
        altitude_m = np.broadcast_to(np.asarray(altitude_m, dtype=float), (len(self.ids),)).copy()
        lat, lon, _ = geodetic_above(frame, start_en_m[:, 0], start_en_m[:, 1], altitude_m)
        convergence = north_convergence_rad(frame, np.radians(lat), np.radians(lon))
        self.fdms = []
        trims = []
        for k, agent in enumerate(self.ids):
            try:
                fdm = _new_fdm(jsbsim_autopilot.with_autopilot(models[k]) if autopilot else models[k], dt_s)
            except ValueError as exc:
                raise SetupError(agent, str(exc)) from None
            pm = fdm.get_property_manager()
            missing = [p for p in READ + TRIM + (AUTOPILOT_READ if autopilot else ()) if not pm.hasNode(p)]
            if missing:
                raise SetupError(agent, f"model {models[k].name} lacks properties {', '.join(missing)}")
            fdm["ic/lat-geod-deg"] = float(lat[k])
            fdm["ic/long-gc-deg"] = float(lon[k])
            fdm["ic/h-sl-ft"] = float(altitude_m[k]) / FT_M
            # heading in the frame -> local true heading (meridians converge)
            fdm["ic/psi-true-deg"] = math.degrees(float(heading_enu_rad[k]) - float(convergence[k])) % 360.0
            fdm["ic/vt-kts"] = float(speed_mps[k]) / KT_MPS
            fdm.run_ic()
            fdm["propulsion/set-running"] = -1
            try:
                fdm["simulation/do_simple_trim"] = 1
            except jsbsim.TrimFailureError:
                raise SetupError(
                    agent, f"trim failed for {models[k].name} at {float(speed_mps[k]):.1f} m/s, {altitude_m[k]:.0f} m"
                ) from None
            fdm.set_dt(dt_s)
            # Every instance seeds its turbulence with 0 unless told otherwise.
            fdm["simulation/randomseed"] = int(seeds[k])
            trims.append([fdm[p] for p in TRIM])
            self.fdms.append(fdm)
        trims = np.array(trims)
        self.trim = Trim(*(trims[:, c].copy() for c in range(trims.shape[1])))
        self._managers = [f.get_property_manager() for f in self.fdms]
        self._columns = READ + (AUTOPILOT_READ if autopilot else ())
        # bound methods, per aircraft: a comprehension reads the whole fleet
        self._getters_of = [tuple(pm.get_node(p).get_double_value for p in self._columns) for pm in self._managers]
        self._command_setters = []  # per aircraft, once engaged
        self._runs = [f.run for f in self.fdms]
        self.raw = None
        self.read()

    def set_air(self, wind_east_mps: float, wind_north_mps: float, turbulence_severity: int):
        """Steady wind and turbulence, from now on.

        JSBSim's trim re-runs the initial conditions, which reset the wind, so
        the air is set after the trim: the aircraft start trimmed in still air
        and meet the wind at t = 0 as a gust front, which the autopilot rides
        out (the airspeed transient is the wind speed). Turbulence uses each
        instance's own seed (set after the trim as well)."""
        for fdm in self.fdms:
            fdm["atmosphere/wind-east-fps"] = wind_east_mps / FT_M
            fdm["atmosphere/wind-north-fps"] = wind_north_mps / FT_M
            if turbulence_severity:
                fdm["atmosphere/turb-type"] = 3  # milspec (Dryden); type 1 does nothing
                fdm["atmosphere/turbulence/milspec/severity"] = int(turbulence_severity)
                # the low-altitude model needs a surface wind: MIL-F-8785C's 15/30/45 kt for light/moderate/severe
                fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = (15.0, 30.0, 45.0)[min(2, (turbulence_severity - 1) // 2)] * KT_MPS / FT_M

    def read(self):
        """Read every aircraft's state into ``self.raw`` (N, columns) and derived SI arrays."""
        return self._state(np.array([g() for getters in self._getters_of for g in getters]).reshape(len(self.fdms), len(self._columns)))

    def fly(self, u_rad_s, v_mps, n_ticks: int):
        """Command each aircraft's autopilot, run it ``n_ticks`` and read its state, aircraft
        by aircraft: the same numbers as :meth:`command`, :meth:`step`, :meth:`read`, with
        each instance's memory touched once per call instead of three times."""
        self._require_engaged()
        raw = []
        ticks = range(n_ticks)
        for (set_u, set_v), run, getters, u, v in zip(
            self._command_setters, self._runs, self._getters_of, np.asarray(u_rad_s, dtype=float).tolist(), np.asarray(v_mps, dtype=float).tolist()
        ):
            set_u(u)
            set_v(v)
            for _ in ticks:
                run()
            raw += [g() for g in getters]
        return self._state(np.array(raw).reshape(len(self.fdms), len(self._columns)))

    def _state(self, raw):
        self.raw = raw
        ecef = raw[:, 0:3] * FT_M
        enu = self.frame.ecef_to_enu(ecef)
        lat, lon = raw[:, 3], raw[:, 4]
        convergence = north_convergence_rad(self.frame, lat, lon)
        course_frame = raw[:, 7] + convergence
        phi, theta = raw[:, 8], raw[:, 9]
        p, q, r = raw[:, 12], raw[:, 13], raw[:, 14]
        return FleetState(
            position_enu_m=enu,
            altitude_m=raw[:, 5] * FT_M,
            agl_m=raw[:, 6] * FT_M,
            theta_rad=np.pi / 2 - course_frame,  # the paper's heading: direction of motion, CCW from east
            yaw_rad=np.pi / 2 - (raw[:, 10] + convergence),  # where the nose points, CCW from east
            airspeed_mps=raw[:, 11] * FT_M,
            bank_rad=phi,
            pitch_rad=theta,
            p_rad_s=p,
            q_rad_s=q,
            r_rad_s=r,
            turn_rate_rad_s=-heading_rate(q, r, phi, theta),  # paper frame: u = -psi'
            load_factor=raw[:, 15],
            bank_limited_steps=raw[:, len(READ)].astype(np.int64) if self.autopilot else None,
        )

    def engage_autopilot(self, gains, altitude_ref_m, frames_per_step: int):
        """Hand the controls to the autopilots: ``gains`` (AutopilotGains, scalars or
        per-aircraft arrays) at one step every ``frames_per_step`` FDM steps, holding
        ``altitude_ref_m``."""
        if not self.autopilot:
            raise RuntimeError("this fleet was built without the autopilot system")
        gains_of, trim_of = self._per_aircraft(gains), self._per_aircraft(self.trim)
        for fdm, g, t, h in zip(self.fdms, gains_of, trim_of, self._per_aircraft(altitude_ref_m)):
            jsbsim_autopilot.engage(fdm, g, t, h, frames_per_step, self.dt_s)
        self._command_setters = [tuple(pm.get_node(p).set_double_value for p in jsbsim_autopilot.COMMAND) for pm in self._managers]

    def _per_aircraft(self, values):
        """A scalar or per-aircraft array as one float per aircraft; a dataclass of them as
        one ``{field: float}`` per aircraft."""
        n = len(self.fdms)
        if dataclasses.is_dataclass(values):
            columns = {f.name: self._per_aircraft(getattr(values, f.name)) for f in dataclasses.fields(values)}
            return [{name: column[k] for name, column in columns.items()} for k in range(n)]
        return np.broadcast_to(np.asarray(values, dtype=float), (n,)).tolist()

    def _require_engaged(self):
        if not self._command_setters:
            raise RuntimeError("the autopilots take commands only once engaged (engage_autopilot)")

    def set_altitude_ref(self, altitude_ref_m):
        for fdm, h in zip(self.fdms, self._per_aircraft(altitude_ref_m)):
            fdm[jsbsim_autopilot.ALTITUDE_REF] = h

    def command(self, u_rad_s, v_mps):
        """The law's turn rate (paper frame) and airspeed, held by the autopilots until the next call."""
        self._require_engaged()
        for (set_u, set_v), u, v in zip(self._command_setters, np.asarray(u_rad_s, dtype=float).tolist(), np.asarray(v_mps, dtype=float).tolist()):
            set_u(u)
            set_v(v)

    def step(self, n_ticks: int = 1):
        """Advance every aircraft ``n_ticks`` FDM steps.

        Aircraft-major: each instance runs its ticks while its memory is hot.
        The instances do not interact between two calls, so this gives the
        same numbers as tick-major lockstep, bit for bit, at less cache cost.
        """
        for run in self._runs:
            for _ in range(n_ticks):
                run()

@dataclass(frozen=True, eq=False)
class FleetState:
    position_enu_m: np.ndarray  # (N, 3)
    altitude_m: np.ndarray  # above the ellipsoid (JSBSim h-sl)
    agl_m: np.ndarray
    theta_rad: np.ndarray
    yaw_rad: np.ndarray
    airspeed_mps: np.ndarray  # true airspeed
    bank_rad: np.ndarray
    pitch_rad: np.ndarray
    p_rad_s: np.ndarray
    q_rad_s: np.ndarray
    r_rad_s: np.ndarray
    turn_rate_rad_s: np.ndarray
    load_factor: np.ndarray
    bank_limited_steps: np.ndarray | None = None  # autopilot steps so far on which a bank limit cut the demand

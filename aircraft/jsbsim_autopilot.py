"""The inner loops flown inside JSBSim: ``controllers/autopilot_system.xml`` on any model.

JSBSim loads a ``<system>`` only when the aircraft file names it, and the
bundled models are not ours to edit, so each model is flown as a variant: a
copy of its aircraft file naming the autopilot system, in a per-process
directory, beside links to the model's other files. The variant differs
from the model in that one line; with the autopilot disengaged it flies
identically (its channels do not run), which is how a fleet trims.
"""

import atexit
import shutil
import tempfile
from functools import cache
from pathlib import Path
from xml.etree import ElementTree


SYSTEM_FILE = Path(__file__).resolve().parent.parent / "controllers" / "autopilot_system.xml"
SYSTEM_NAME = "harness_autopilot"
INCLUDE = f'<system file="{SYSTEM_NAME}"/>'

ENGAGED = "harness/ap/engaged"
FRAMES_PER_STEP = "harness/ap/frames-per-step"
DT = "harness/ap/dt-s"
ALTITUDE_REF = "harness/ap/altitude-ref-m"
COMMAND = ("harness/ap/turn-rate-cmd-rad_sec", "harness/ap/airspeed-cmd-mps")  # the law's (u, v)
LIMITED_STEPS = "harness/ap/bank-limited-steps"
# the bank monitor, every frame: frames above the bank limit so far, and the largest |bank|
# since the last command (a new EPOCH, written with each command, starts it afresh)
BANK_OVER_FRAMES = "harness/ap/bank-over-limit-frames"
BANK_PEAK = "harness/ap/bank-peak-rad"
EPOCH = "harness/ap/command-epoch"
# the state the Python specification carries as AutopilotState, by its field names
STATE = {
    "bank_cmd_rad": "harness/ap/bank-cmd-rad",
    "turn_integral": "harness/ap/turn-integral",
    "roll_integral": "harness/ap/roll-integral",
    "altitude_integral": "harness/ap/altitude-integral",
    "airspeed_integral": "harness/ap/airspeed-integral",
}
SURFACES = ("harness/ap/aileron", "harness/ap/elevator", "harness/ap/rudder", "harness/ap/throttle")


def gain_property(field: str) -> str:
    return f"harness/ap/gain/{field}"


def trim_property(field: str) -> str:
    return f"harness/ap/trim/{field}"


_VARIANTS: dict = {}
_ROOT: Path | None = None


def _variants_root() -> Path:
    global _ROOT
    if _ROOT is None:
        _ROOT = Path(tempfile.mkdtemp(prefix="harness-models-"))
        atexit.register(shutil.rmtree, _ROOT, True)
    return _ROOT


def with_autopilot(model):
    """``model`` (a :class:`aircraft.jsbsim_fleet.JSBSimModel`) with the autopilot system added."""
    if model in _VARIANTS:
        return _VARIANTS[model]
    source_dir = model.aircraft_path / model.name
    source = source_dir / f"{model.name}.xml"
    try:
        text = source.read_text()
    except OSError as exc:
        raise ValueError(f"JSBSim model {model.name!r}: cannot read {source}: {exc.strerror}") from None
    end = text.rfind("</fdm_config>")
    if end < 0:
        raise ValueError(f"JSBSim model {model.name!r}: {source} has no </fdm_config>")
    # JSBSim loads every <system> before the flight control, wherever it stands,
    # so the autopilot's commands reach the model's own FCS in the same frame
    aircraft_root = Path(tempfile.mkdtemp(dir=_variants_root()))
    target = aircraft_root / model.name
    (target / "Systems").mkdir(parents=True)
    for entry in source_dir.iterdir():
        if entry.name not in (source.name, "Systems"):
            (target / entry.name).symlink_to(entry)
    if (source_dir / "Systems").is_dir():
        for entry in (source_dir / "Systems").iterdir():
            (target / "Systems" / entry.name).symlink_to(entry)
    shutil.copyfile(SYSTEM_FILE, target / "Systems" / f"{SYSTEM_NAME}.xml")
    (target / source.name).write_text(text[:end] + f"  {INCLUDE}\n" + text[end:])
    variant = type(model)(model.name, aircraft_root, model.engine_path)
    _VARIANTS[model] = variant
    return variant


@cache
def _system_properties() -> tuple[str, ...]:
    """Every property the system file reads (``<p>``), declares or writes (component names, ``<output>``)."""
    root = ElementTree.parse(SYSTEM_FILE).getroot()
    names = {e.text.strip() for e in root.iter("p")} | {e.text.strip() for e in root.iter("output")} | {e.text.strip() for e in root.iter("property")}
    names |= {e.get("name") for e in root.iter("fcs_function")}
    names |= {e.get("execute") for e in root.iter("channel") if e.get("execute")}
    return tuple(sorted(names))


def missing_properties(fdm, gains: dict, trim: dict) -> list[str]:
    """The properties engaging would write or the system reads that the loaded model lacks.

    JSBSim reads an unknown property as 0.0 and creates one on a write, so a
    property renamed on one side would otherwise fly as a silent zero gain."""
    pm = fdm.get_property_manager()
    written = [gain_property(n) for n in gains] + [trim_property(n) for n in trim]
    written += [ENGAGED, FRAMES_PER_STEP, DT, ALTITUDE_REF, *COMMAND, EPOCH, LIMITED_STEPS, BANK_OVER_FRAMES, BANK_PEAK, *STATE.values(), *SURFACES]
    return [p for p in dict.fromkeys([*written, *_system_properties()]) if not pm.hasNode(p)]


def engage(fdm, gains: dict, trim: dict, altitude_ref_m: float, frames_per_step: int, dt_s: float):
    """Load one aircraft's gains and trim (``{field: value}`` of AutopilotGains and Trim)
    into its autopilot and engage it.

    The first autopilot step runs in the next frame, then one every
    ``frames_per_step`` frames; its integrators start at zero and its bank
    command at wings level."""
    for values, prop in ((gains, gain_property), (trim, trim_property)):
        for name, value in values.items():
            fdm[prop(name)] = value
    fdm[ALTITUDE_REF] = altitude_ref_m
    fdm[FRAMES_PER_STEP] = float(frames_per_step)
    fdm[DT] = frames_per_step * dt_s
    fdm[ENGAGED] = 1.0

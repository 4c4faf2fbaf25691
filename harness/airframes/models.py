"""Finding a JSBSim model by name: on the aircraft search path, then among JSBSim's bundled models.

A search directory D holds models as ``D/models/aircraft/MODEL/MODEL.xml`` (engines in
``D/models/engine/``). The directories are searched in order: those given with
``--aircraft-path``, then ``HARNESS_AIRCRAFT_PATH`` (``os.pathsep``-separated), then the
package's ``aircraft/``; last come the models bundled with the jsbsim package.
"""

import os
from dataclasses import dataclass
from pathlib import Path

from aircraft.jsbsim_fleet import JSBSimModel
from harness.config.profiles import AIRCRAFT_DIR

SEARCH_PATH_ENV = "HARNESS_AIRCRAFT_PATH"


@dataclass(frozen=True)
class FoundModel:
    model: JSBSimModel
    source: str  # the profile's [model] source: "bundled", "project" (the package's models) or "path"
    file: Path


def search_dirs(aircraft_path=()) -> tuple[Path, ...]:
    env = [Path(p) for p in os.environ.get(SEARCH_PATH_ENV, "").split(os.pathsep) if p]
    return tuple(Path(p) for p in aircraft_path) + tuple(env) + (AIRCRAFT_DIR,)


def find_model(name: str, aircraft_path=()) -> tuple[FoundModel | None, tuple[Path, ...]]:
    """(the model, or None; every file looked at, in order)."""
    looked = []
    for d in search_dirs(aircraft_path):
        file = d / "models" / "aircraft" / name / f"{name}.xml"
        looked.append(file)
        if file.is_file():
            source = "project" if d.resolve() == AIRCRAFT_DIR else "path"
            return FoundModel(JSBSimModel(name, (d / "models" / "aircraft").resolve(), (d / "models" / "engine").resolve()), source, file), tuple(looked)
    bundled = JSBSimModel(name)
    file = bundled.aircraft_path / name / f"{name}.xml"
    looked.append(file)
    if file.is_file():
        return FoundModel(bundled, "bundled", file), tuple(looked)
    return None, tuple(looked)


def bundled_models() -> tuple[str, ...]:
    root = JSBSimModel("").aircraft_path
    return tuple(sorted(p.name for p in root.iterdir() if (p / f"{p.name}.xml").is_file()))

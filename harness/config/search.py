"""Where aircraft come from: a search path of directories, each laid out like the package's ``aircraft/``.

In every search directory D a profile NAME is ``D/profiles/NAME.toml`` and a
JSBSim model MODEL is ``D/models/aircraft/MODEL/MODEL.xml``, with its engines
in ``D/models/engine/``. The path is searched in order and the first match
wins: the scenario file's own folder, the ``--aircraft-path`` directories,
the entries of ``HARNESS_AIRCRAFT_PATH`` (``os.pathsep``-separated), then the
package's own ``aircraft/``. Models bundled with JSBSim are named by profiles
with ``[model] source = "bundled"`` and need no directory.
"""

import difflib
import os
from pathlib import Path

import aircraft
from aircraft.jsbsim_fleet import JSBSimModel

ENV_VAR = "HARNESS_AIRCRAFT_PATH"
PACKAGE_DIR = Path(aircraft.__file__).resolve().parent  # the package's own search directory


def profile_file(directory: Path, name: str) -> Path:
    return Path(directory) / "profiles" / f"{name}.toml"


def model_of(directory: Path, name: str) -> JSBSimModel:
    """Model ``name`` as search directory ``directory`` would hold it (whether or not it does)."""
    models = Path(directory) / "models"
    return JSBSimModel(name, models / "aircraft", models / "engine")


def model_file(model: JSBSimModel) -> Path:
    return model.aircraft_path / model.name / f"{model.name}.xml"


def extra_dirs(texts, source: str = "--aircraft-path") -> tuple[Path, ...]:
    """Directories given on the command line: each must exist (a typo would otherwise search nothing)."""
    from harness.config.schema import ConfigError, Problem

    dirs = tuple(Path(t) for t in texts or ())
    missing = [str(d) for d in dirs if not d.is_dir()]
    if missing:
        raise ConfigError(source, [Problem("", m, f"{m}: not a directory; expected a search directory holding profiles/ and models/") for m in missing])
    return dirs


def environment_dirs() -> tuple[Path, ...]:
    """The directories ``HARNESS_AIRCRAFT_PATH`` names, in order (empty entries skipped)."""
    return tuple(Path(entry) for entry in os.environ.get(ENV_VAR, "").split(os.pathsep) if entry.strip())


def search_path(scenario_dir=None, extra_dirs=()) -> tuple[Path, ...]:
    """The directories searched for profiles and models, first match first: ``scenario_dir``
    (the scenario file's folder), ``extra_dirs`` (``--aircraft-path``), ``HARNESS_AIRCRAFT_PATH``,
    the package's ``aircraft/``. Absolute, each once (at its first place)."""
    dirs = [] if scenario_dir is None else [Path(scenario_dir)]
    dirs += [Path(d) for d in extra_dirs] + list(environment_dirs()) + [PACKAGE_DIR]
    return tuple(dict.fromkeys(d.expanduser().resolve() for d in dirs))


def own_directory(profile_path: Path) -> Path:
    """The search directory a profile file sits in: the folder above its ``profiles/``
    (or its own folder, for a file kept elsewhere)."""
    folder = Path(profile_path).resolve().parent
    return folder.parent if folder.name == "profiles" else folder


class NotFound(LookupError):
    """A profile or model that no directory searched holds: what was looked for, where, and what there is."""

    def __init__(self, what: str, name: str, layout: str, searched, available, place: str = "on the search path"):
        self.what, self.name, self.layout, self.place = what, name, layout, place
        self.searched, self.available = tuple(searched), tuple(available)
        super().__init__(f"{what} {name!r} not found")

    def expected(self) -> str:
        """What would have been found, for a :class:`harness.config.schema.Problem`."""
        close = difflib.get_close_matches(self.name, self.available, n=1)
        hint = f' (did you mean "{close[0]}"?)' if close else ""
        known = ", ".join(f'"{a}"' for a in self.available) or "none"
        where = ", ".join(str(d) for d in self.searched)
        return f"{self.what} {self.place}{hint}: one of {known} ({self.layout} in each of: {where})"


def available_profiles(search_dirs=None) -> tuple[str, ...]:
    """Every profile name the search path holds (default: ``search_path()``), sorted."""
    dirs = search_path() if search_dirs is None else search_dirs
    return tuple(sorted({p.stem for d in dirs for p in (Path(d) / "profiles").glob("*.toml") if p.is_file()}))


def find_profile(name: str, search_dirs) -> Path:
    """The first ``D/profiles/NAME.toml`` along ``search_dirs``; :class:`NotFound` when none holds it."""
    for d in search_dirs:
        path = profile_file(d, name)
        if path.is_file():
            return path
    raise NotFound("an aircraft profile", name, "NAME is D/profiles/NAME.toml", search_dirs, available_profiles(search_dirs))


def path_models(search_dirs) -> tuple[str, ...]:
    """Every model name the search path holds, sorted."""
    found = set()
    for d in search_dirs:
        root = Path(d) / "models" / "aircraft"
        if root.is_dir():
            found |= {m.name for m in root.iterdir() if (m / f"{m.name}.xml").is_file()}
    return tuple(sorted(found))


def find_model(name: str, search_dirs) -> JSBSimModel:
    """The first ``D/models/aircraft/NAME/NAME.xml`` along ``search_dirs`` (engines in
    ``D/models/engine/``); :class:`NotFound` when none holds it."""
    for d in search_dirs:
        model = model_of(d, name)
        if model_file(model).is_file():
            return model
    raise NotFound("a JSBSim model", name, "MODEL is D/models/aircraft/MODEL/MODEL.xml", search_dirs, path_models(search_dirs))


def bundled_model(name: str) -> JSBSimModel:
    """A model bundled with the jsbsim package; :class:`NotFound` listing the bundled ones."""
    model = JSBSimModel(name)
    if model_file(model).is_file():
        return model
    root = model.aircraft_path
    bundled = tuple(sorted(m.name for m in root.iterdir() if (m / f"{m.name}.xml").is_file())) if root.is_dir() else ()
    raise NotFound("a JSBSim model", name, "MODEL/MODEL.xml", (root,), bundled, place="bundled with JSBSim")

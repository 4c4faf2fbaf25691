"""The content keys of a campaign's stored files: what a stored run or analysis must match to be reused.

A key is a short digest of everything the stored result was computed from that
a user may change between two passes: files' contents, profiles as flown, the
JSBSim version and a project model's files. It does not cover code (the
harness's own, or a law's module): after changing that, start in a fresh
output folder.
"""

import dataclasses
import hashlib
import json
from functools import cache
from pathlib import Path

# The profile tables a flight reads: not its description (shown in reports) nor its
# [design] (what `harness gains --write` designs gains from).
FLOWN_PROFILE_TABLES = ("name", "model", "envelope", "defaults", "limits", "gains")


def digest(data: bytes) -> str:
    """The short content hash that keys campaign files and runs."""
    return hashlib.sha256(data).hexdigest()[:16]


def model_digest(model) -> str:
    """What the model is: a bundled one is the JSBSim version's; a project model's files are hashed
    (again whenever one of them changes, within one process too)."""
    import jsbsim

    if model.aircraft_dir is None:
        return f"jsbsim {jsbsim.__version__}"
    files = []
    for folder in (Path(model.aircraft_dir) / model.name, Path(model.engine_dir)):
        for path in sorted(p for p in folder.rglob("*") if p.is_file()):
            stat = path.stat()
            files.append((str(path), str(path.relative_to(folder)), stat.st_mtime_ns, stat.st_size))
    return _files_digest(jsbsim.__version__, tuple(files))


@cache
def _files_digest(version: str, files: tuple) -> str:
    h = hashlib.sha256(f"jsbsim {version}".encode())
    for path, name, _, _ in files:
        h.update(name.encode() + b"\0" + Path(path).read_bytes())
    return h.hexdigest()[:16]


def flown_profile(profile) -> dict:
    """A profile as a flight reads it: its tables and its model's digest."""
    tables = {f: getattr(profile, f) for f in FLOWN_PROFILE_TABLES}
    return {f: dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v for f, v in tables.items()} | {
        "model_files": model_digest(profile.jsbsim_model())
    }


def fleet_digest(profiles) -> str:
    """Digest of the profiles a run's agents fly, in agent order."""
    return digest(json.dumps([flown_profile(p) for p in profiles], sort_keys=True).encode())


def run_key(base_digest: str, mode: str, overrides, aircraft_path=(), fleet: str | None = None) -> str:
    """The key of one run of a base file with overrides: what a stored run must match to be reused
    (with ``fleet``, the profiles its aircraft fly, :func:`fleet_digest`; None where none fly)."""
    extra = [list(aircraft_path)] if aircraft_path else []  # keys of runs without them stay as they were
    if fleet is not None:  # a unicycle run's key stays as it was: it reads no profile
        extra.append({"profiles": fleet})
    return digest(json.dumps([base_digest, mode, list(overrides), *extra]).encode())


def stored_run(path: Path, key: str) -> dict | None:
    """The run stored at ``path`` if it is readable and of this ``key``; None otherwise (it is to be flown)."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("key") != key or not isinstance(doc.get("status"), str):
        return None
    return doc

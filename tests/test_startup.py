"""Commands that fly nothing start without the heavy libraries: each is imported only by
the commands that use it (``harness bench`` measures nothing here; the modules loaded are
what this asserts, in a fresh interpreter, since any earlier import in this one would hide
a regression)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# third-party libraries that cost tens to hundreds of milliseconds to import
HEAVY_LIBRARIES = ("jsbsim", "numba", "scipy", "rerun", "matplotlib", "pandas", "pyarrow", "dask", "control")
# the loop and the worlds (and the compiled kernels below them): validation needs none of them
FLYING_MODULES = ("harness.sim.loop", "harness.sim.worlds", "harness.sim.separation", "harness.sim.guidance", "harness.flight")

PROBE = """
import contextlib, io, json, sys
from harness.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    try:
        status = main(sys.argv[1:])
    except SystemExit as exc:
        status = exc.code
print(json.dumps({"status": status, "stdout": out.getvalue(), "modules": sorted(sys.modules)}))
"""


def loaded_by(*argv) -> dict:
    done = subprocess.run([sys.executable, "-c", PROBE, *argv], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def heavy(modules) -> list[str]:
    return sorted(m for m in modules if m.split(".")[0] in HEAVY_LIBRARIES or m in FLYING_MODULES)


def test_help_imports_no_heavy_library():
    probe = loaded_by("--help")
    assert probe["status"] == 0
    assert "usage: harness" in probe["stdout"]  # the probe ran the real command
    assert heavy(probe["modules"]) == []


@pytest.mark.parametrize("mode", ["unicycle", "6dof", "twin"])
@pytest.mark.parametrize("scenario", ["paper_head_on.toml", "circle_swap_8.toml"])
def test_check_imports_no_heavy_library(scenario, mode):
    probe = loaded_by("check", str(ROOT / "scenarios" / scenario), "--mode", mode)
    assert probe["status"] == 0
    assert f"ok for {mode}" in probe["stdout"]
    assert heavy(probe["modules"]) == []

"""The command line as a user meets it: real processes, real files, exit codes."""

import json
import os
import re
import subprocess
import sys

import pytest

from harness.reference import scenario_reference

from conftest import ROOT, SCENARIOS

MALFORMED = sorted((ROOT / "tests" / "malformed").glob("*.toml"))
FAST = ["--set", "simulation.tick_rate_hz=20"]  # unicycle results hold at any tick rate; 20 Hz is 6x quicker


def harness(*args, cwd=ROOT):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "harness", *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env)


def test_run_writes_a_summary_and_prints_a_table(tmp_path):
    r = harness("run", SCENARIOS / "paper_head_on.toml", "--out", tmp_path, *FAST)
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "paper_head_on" / "summary.json").read_text())
    assert summary["intrusions"] == 0 and summary["all_arrived"]
    assert "min margin" in r.stdout and "west - east" in r.stdout and "expect: PASS" in r.stdout
    assert summary["seed"] == 1 and summary["law"] == "roelofsen2015"
    assert summary["scenario"]["law"]["K_per_s"] == 0.6  # parameters travel with the result
    assert summary["overrides"] == ["simulation.tick_rate_hz=20"]


def test_failed_expectation_exits_1(tmp_path):
    r = harness("run", SCENARIOS / "paper_head_on.toml", "--out", tmp_path, *FAST, "--set", "law.kind=navigation_only")
    assert r.returncode == 1
    assert "expect: FAIL" in r.stdout
    assert json.loads((tmp_path / "paper_head_on" / "summary.json").read_text())["expect"]["passed"] is False


def test_same_scenario_and_seed_give_the_same_summary_bit_for_bit(tmp_path):
    for out in ("a", "b"):
        assert harness("run", SCENARIOS / "paper_five_crossing.toml", "--out", tmp_path / out, *FAST).returncode == 0
    a = (tmp_path / "a" / "paper_five_crossing" / "summary.json").read_bytes()
    b = (tmp_path / "b" / "paper_five_crossing" / "summary.json").read_bytes()
    assert a == b


def test_a_summary_reruns_to_the_same_numbers(tmp_path):
    assert harness("run", SCENARIOS / "paper_head_on.toml", "--out", tmp_path / "a", *FAST).returncode == 0
    first = tmp_path / "a" / "paper_head_on" / "summary.json"
    assert harness("run", first, "--out", tmp_path / "b").returncode == 0
    a, b = json.loads(first.read_text()), json.loads((tmp_path / "b" / "paper_head_on" / "summary.json").read_text())
    for key in ("source", "overrides"):
        a.pop(key), b.pop(key)
    assert a == b


@pytest.mark.parametrize("path", MALFORMED, ids=[p.stem for p in MALFORMED])
def test_malformed_scenarios_exit_2_naming_file_and_key(path):
    expected_key = re.search(r"# expect-key: (.+)", path.read_text()).group(1).strip()
    for command in (["check"], ["run", "--out", "/nonexistent-never-written"]):
        r = harness(*command, path)
        assert r.returncode == 2, r.stdout
        assert "Traceback" not in r.stderr
        assert str(path) in r.stderr
        assert expected_key in r.stderr, r.stderr


def test_there_are_at_least_fifteen_malformed_cases():
    assert len(MALFORMED) >= 15


@pytest.mark.parametrize(
    "override, message",
    [
        ("law.K_per_s=-1", "law.K_per_s (set by --set): got -1"),
        ("agents[7].heading_deg=0", "agents[7] does not exist"),
        ("nonsense", "expected KEY=VALUE"),
        ("law.gain=2", "law.gain (set by --set): unknown key"),
        ("sensing.alpha_s_deg=fov", 'sensing.alpha_s_deg (set by --set): got "fov"'),
    ],
)
def test_bad_overrides_exit_2_and_leave_earlier_results_intact(tmp_path, override, message):
    assert harness("run", SCENARIOS / "paper_head_on.toml", "--out", tmp_path, *FAST).returncode == 0
    run_dir = tmp_path / "paper_head_on"
    before = {p.name: p.read_bytes() for p in run_dir.iterdir()}
    assert sorted(before) == ["recording.rrd", "summary.json"]
    r = harness("run", SCENARIOS / "paper_head_on.toml", "--out", tmp_path, "--set", override)
    assert r.returncode == 2
    assert message in r.stderr and "Traceback" not in r.stderr
    # bad input is caught before anything is opened: both files intact, no temporary left
    assert {p.name: p.read_bytes() for p in run_dir.iterdir()} == before


def test_missing_file_and_bad_arguments_exit_2():
    r = harness("check", "scenarios/does_not_exist.toml")
    assert r.returncode == 2 and "no such file" in r.stderr
    r = harness("run", SCENARIOS / "paper_head_on.toml", "--mode", "warp")
    assert r.returncode == 2 and "invalid choice" in r.stderr


def test_unwritable_output_exits_2_without_traceback(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    r = harness("run", SCENARIOS / "paper_head_on.toml", "--out", blocker, *FAST)
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_every_shipped_scenario_checks():
    for path in SCENARIOS.glob("*.toml"):
        r = harness("check", path)
        assert r.returncode == 0, r.stderr
        assert path.stem in path.read_text()  # shipped scenarios are named after their file


def test_readme_reference_is_the_generated_one():
    readme = (ROOT / "README.md").read_text()
    assert scenario_reference() in readme, "README's scenario reference is stale: paste `harness reference`"

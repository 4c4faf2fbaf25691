"""The command line as a user meets it: in-process through main(), and one real process per exit status."""

import json
import os
import re
import signal
import subprocess
import sys

import pytest

from harness.config.reference import profile_reference, scenario_reference, sweep_reference

from conftest import FAST, MALFORMED, ROOT, SCENARIOS, cli, harness_popen, harness_process

HEAD_ON = SCENARIOS / "paper_head_on.toml"
SET_FAST = [a for s in FAST for a in ("--set", s)]


def _summary(out, name="paper_head_on"):
    return json.loads((out / name / "summary.json").read_text())


# -- one real process per exit status ----------------------------------------

def test_exit_0_a_run_that_holds_its_expect(tmp_path):
    r = harness_process("run", HEAD_ON, "--out", tmp_path, *SET_FAST)
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""  # no chatter on a run that went well
    assert "min margin" in r.stdout and "west - east" in r.stdout and "expect: PASS" in r.stdout
    assert _summary(tmp_path)["intrusions"] == 0


def test_exit_1_a_failed_expectation(tmp_path):
    r = harness_process("run", HEAD_ON, "--out", tmp_path, *SET_FAST, "--set", "law.kind=navigation_only")
    assert r.returncode == 1
    assert "expect: FAIL" in r.stdout and "Traceback" not in r.stderr
    assert _summary(tmp_path)["expect"]["passed"] is False


def test_exit_2_bad_input_without_a_traceback():
    path = ROOT / "tests" / "malformed" / "unknown_law_key.toml"
    r = harness_process("run", path, "--out", "/nonexistent-never-written")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"{path}: law.K: unknown key" in r.stderr


def test_exit_3_view_without_a_display(tmp_path):
    assert cli("run", HEAD_ON, "--out", tmp_path, *SET_FAST)[0] == 0
    env_without_display = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "harness", "view", str(tmp_path / "paper_head_on")], capture_output=True, text=True,
                       cwd=ROOT, env=env_without_display | {"PYTHONPATH": str(ROOT)}, timeout=60)
    assert r.returncode == 3, r.stderr
    assert "no display" in r.stderr and "--web" in r.stderr and "127.0.0.1" in r.stderr and "Traceback" not in r.stderr


def test_a_closed_pipe_ends_the_output_quietly(tmp_path):
    # `harness run ... | head -1`: the reader goes away; the run's files are written, no error is printed
    proc = harness_popen("run", HEAD_ON, "--out", tmp_path, *SET_FAST)
    proc.stdout.readline()
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 0
    assert "Broken pipe" not in err and "Traceback" not in err and "Exception ignored" not in err
    assert _summary(tmp_path)["status"] == "completed"


# -- in-process ---------------------------------------------------------------

def test_run_writes_a_summary_and_prints_a_table(tmp_path):
    code, out, err = cli("run", HEAD_ON, "--out", tmp_path, *SET_FAST)
    assert code == 0, err
    summary = _summary(tmp_path)
    assert summary["intrusions"] == 0 and summary["all_arrived"]
    assert "min margin" in out and "west - east" in out and "expect: PASS" in out
    assert summary["seed"] == 1 and summary["law"] == "roelofsen2015"
    assert summary["scenario"]["law"]["K_per_s"] == 0.6  # parameters travel with the result
    assert summary["overrides"] == list(FAST)
    assert sorted(p.name for p in (tmp_path / "paper_head_on").iterdir()) == ["recording.rrd", "summary.json", "timeseries.parquet"]
    assert [p.name for p in tmp_path.iterdir()] == ["paper_head_on"]  # no staging folder left behind


def test_failed_expectation_exits_1(tmp_path):
    code, out, _ = cli("run", HEAD_ON, "--out", tmp_path, *SET_FAST, "--set", "law.kind=navigation_only")
    assert code == 1 and "expect: FAIL" in out
    assert _summary(tmp_path)["expect"]["passed"] is False


def test_same_scenario_and_seed_give_the_same_summary_bit_for_bit(tmp_path):
    for out in ("a", "b"):
        assert cli("run", SCENARIOS / "paper_five_crossing.toml", "--out", tmp_path / out, "--no-record", *SET_FAST)[0] == 0
    a = (tmp_path / "a" / "paper_five_crossing" / "summary.json").read_bytes()
    b = (tmp_path / "b" / "paper_five_crossing" / "summary.json").read_bytes()
    assert a == b


def test_a_summary_reruns_to_the_same_numbers(tmp_path):
    assert cli("run", HEAD_ON, "--out", tmp_path / "a", "--no-record", *SET_FAST)[0] == 0
    first = tmp_path / "a" / "paper_head_on" / "summary.json"
    assert cli("run", first, "--out", tmp_path / "b", "--no-record")[0] == 0
    a, b = json.loads(first.read_text()), _summary(tmp_path / "b")
    for key in ("source", "overrides"):
        a.pop(key), b.pop(key)
    assert a == b


@pytest.mark.parametrize("path", MALFORMED, ids=[p.stem for p in MALFORMED])
def test_malformed_scenarios_exit_2_naming_file_and_key(path, tmp_path):
    expected_key = re.search(r"# expect-key: (.+)", path.read_text()).group(1).strip()
    for command in (["check"], ["run", "--out", tmp_path / "never"]):
        code, out, err = cli(*command, path)
        assert code == 2, out
        assert str(path) in err
        assert expected_key in err, err
    assert not (tmp_path / "never").exists()  # bad input writes nothing


def test_there_are_many_malformed_cases():
    assert len(MALFORMED) >= 30


@pytest.mark.parametrize(
    "override, message",
    [
        ("law.K_per_s=-1", "law.K_per_s (set by --set): got -1"),
        ("agents[7].heading_deg=0", "agents[7] does not exist"),
        ("nonsense", "expected KEY=VALUE"),
        ("law.gain=2", "law.gain (set by --set): unknown key"),
        ("sensing.alpha_s_deg=fov", 'sensing.alpha_s_deg (set by --set): got "fov"'),
        # paths that once were dropped in silence, yet listed as applied
        ("agents[-1].heading_deg=10", "agents[-1].heading_deg=10"),
        ("law.K_per_s.x.y=1", "law.K_per_s is a value, not a table"),
        ("name.a.b=1", "name is a value, not a table"),
        ("agents[0].start_m.x.y=1", "agents[0].start_m is an array"),
        ("agents[0x1].id=x", "agents[0x1].id=x"),
    ],
)
def test_bad_overrides_exit_2_and_leave_earlier_results_intact(tmp_path, override, message):
    assert cli("run", HEAD_ON, "--out", tmp_path, *SET_FAST)[0] == 0
    run_dir = tmp_path / "paper_head_on"
    before = {p.name: p.read_bytes() for p in run_dir.iterdir()}
    code, _, err = cli("run", HEAD_ON, "--out", tmp_path, "--set", override)
    assert code == 2
    assert message in err, err
    # bad input is caught before anything is opened: both files intact, no temporary left
    assert {p.name: p.read_bytes() for p in run_dir.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["paper_head_on"]


def test_missing_file_and_bad_arguments_exit_2():
    code, _, err = cli("check", "scenarios/does_not_exist.toml")
    assert code == 2 and "no such file" in err
    code, _, err = cli("run", HEAD_ON, "--mode", "warp")
    assert code == 2 and "invalid choice" in err
    for rate in ("0", "-20", "7"):
        code, _, err = cli("run", HEAD_ON, "--record-rate", rate, "--out", "/nonexistent-never-written")
        assert code == 2 and "--record-rate" in err and f"{rate} Hz" in err


def test_unwritable_output_exits_2_without_traceback(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code, _, err = cli("run", HEAD_ON, "--out", blocker, *SET_FAST)
    assert code == 2 and str(blocker) in err


@pytest.mark.parametrize("mode", ["unicycle", "6dof", "twin"])
def test_every_shipped_scenario_checks_in_every_mode(mode):
    for path in SCENARIOS.glob("*.toml"):
        code, out, err = cli("check", path, "--mode", mode)
        assert code == 0, err
        assert f"ok for {mode}" in out
        assert path.stem in path.read_text()  # shipped scenarios are named after their file


@pytest.mark.parametrize(
    "sets, key",
    [
        (["agent_defaults.v_min_mps=0.5"], "agents[0].v_min_mps"),  # below the Aerosonde's speed band once scaled
        (["sixdof.autopilot_rate_hz=50"], "sixdof.autopilot_rate_hz"),
        (["agent_defaults.bank_limit_deg=30"], "agents[0].bank_limit_deg"),
    ],
)
def test_check_refuses_for_a_mode_what_run_refuses(sets, key, tmp_path):
    args = [a for s in sets for a in ("--set", s)]
    assert cli("check", HEAD_ON, *args)[0] == 0  # the unicycle flies it
    for command in (["check"], ["run", "--out", tmp_path]):
        code, _, err = cli(*command, HEAD_ON, "--mode", "6dof", *args)
        assert code == 2 and key in err, err
    assert not any(tmp_path.iterdir())


def test_control_characters_are_printed_escaped(tmp_path):
    code, out, _ = cli("run", HEAD_ON, "--out", tmp_path, *SET_FAST, "--set", 'description="\\u001b[31mred\\u0007"')
    assert code == 0
    assert "\x1b" not in out and "\x07" not in out
    assert "\\x1b[31mred\\x07" in out


def test_version_and_bare_command():
    code, out, _ = cli("--version")
    assert code == 0 and out.startswith("harness ")
    code, out, _ = cli()
    assert code == 0 and "usage: harness" in out and "run" in out and "sweep" in out


def test_documented_references_are_the_generated_ones():
    page = (ROOT / "docs" / "reference.md").read_text()
    assert scenario_reference() in page, "docs/reference.md's scenario reference is stale: paste `harness reference`"
    assert sweep_reference() in page, "docs/reference.md's sweep reference is stale: paste `harness reference sweep`"
    assert profile_reference() in page, "docs/reference.md's profile reference is stale: paste `harness reference profile`"


def test_a_second_signal_during_cleanup_does_not_cut_it_short(tmp_path):
    # two SIGINTs a few milliseconds apart: the recording is closed whole and the message is true
    import time

    run_dir = tmp_path / "circle_swap_8"
    # the numpy specification flies it in several seconds: the signals land in flight
    proc = harness_popen("run", SCENARIOS / "circle_swap_8.toml", "--mode", "6dof", "--out", tmp_path, env={"HARNESS_KERNELS": "numpy"})
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob(".circle_swap_8.*.staging/*.partial")) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    kept = run_dir / "recording.interrupted.rrd"
    assert ("closed and complete" in err) == kept.is_file()
    from conftest import verify_rrd

    assert kept.is_file() and verify_rrd(kept) == 0
    assert not list(tmp_path.rglob("*.partial")) and not list(tmp_path.glob(".*"))  # nothing half-written left


def test_a_signal_while_numba_compiles_interrupts_once_the_compiler_is_done():
    """Raised inside numba's compiler the interrupt could land in one of its ctypes callbacks,
    which would swallow it and fly the run to its end; so it is raised as the compiler finishes."""
    import signal
    import time

    from numba.core.compiler_lock import global_compiler_lock

    from harness.cli import Interrupted, interrupts

    inside = []
    with interrupts(), pytest.raises(Interrupted) as caught:
        with global_compiler_lock:  # as while a kernel compiles or loads from the cache
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.2)  # the handler runs in here: it must not raise here
            inside.append("not raised inside")
    assert inside and caught.value.status == 128 + signal.SIGINT

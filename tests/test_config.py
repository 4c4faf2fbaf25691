"""Reading settings files: every unreadable file is a named exit-2 message, sizes are bounded up front."""

import json
import time

import pytest

from conftest import SCENARIOS, cli

HEAD_ON = SCENARIOS / "paper_head_on.toml"


def _json_summary(tmp_path, name="summary.json"):
    code, _, _ = cli("run", HEAD_ON, "--out", tmp_path / "r", "--no-record", "--set", "simulation.tick_rate_hz=20")
    assert code == 0
    return (tmp_path / "r" / "paper_head_on" / "summary.json").read_text()


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("deep.toml", "a = " + "[" * 5000 + "]" * 5000 + "\n", "nested more than 32 levels deep"),
        ("deep.json", "[" * 100000 + "]" * 100000, "nested more than 32 levels deep"),
        ("list.json", "[1, 2, 3]", "a JSON object (a table of keys) at the top level, got list"),
        ("latin1.json", b'{"scenario": "caf\xe9"}', "not valid JSON: not UTF-8 text"),
        ("latin1.toml", b'name = "caf\xe9"\n', "not valid TOML: not UTF-8 text"),
        ("bad.JSON", "{not json", "not valid JSON"),
        ("folder.toml", None, "is a directory"),
    ],
)
def test_unreadable_files_are_named_exit_2_messages(tmp_path, name, content, message):
    path = tmp_path / name
    if content is None:
        path.mkdir()
    elif isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    code, _, err = cli("check", path)
    assert code == 2, err
    assert str(path) in err and message in err and "Traceback" not in err


def test_a_summary_is_read_as_json_whatever_the_case_of_its_suffix(tmp_path):
    path = tmp_path / "SUMMARY.JSON"
    path.write_text(_json_summary(tmp_path))
    code, out, err = cli("check", path)
    assert code == 0, err


def test_a_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + HEAD_ON.read_bytes())
    code, out, err = cli("check", path)
    assert code == 0, err


def test_a_hundred_thousand_agents_are_refused_with_the_estimate(tmp_path):
    agents = "".join(f'[[agents]]\nid = "a{k}"\nstart_m = [{3.0 * k}, 0.0]\nheading_deg = 0.0\nwaypoints_m = [[{3.0 * k}, 50.0]]\n' for k in range(100_000))
    path = tmp_path / "crowd.toml"
    path.write_text(f'name = "crowd"\n[simulation]\nduration_s = 10.0\n{agents}')
    started = time.monotonic()
    code, _, err = cli("check", path)
    assert code == 2 and "at most 20000 agents" in err and "1.2 GB for 100000 agents" in err
    assert time.monotonic() - started < 30.0  # refused from the count, before anything is built per agent


def test_profiles_load_through_the_same_path(tmp_path):
    from harness.config.profiles import load_profile_file
    from harness.config.schema import ConfigError

    path = tmp_path / "broken.toml"
    path.write_bytes(b"name = \"x\xff\"\n")
    with pytest.raises(ConfigError) as err:
        load_profile_file(path)
    assert str(path) in err.value.render() and "not UTF-8" in err.value.render()


def test_a_missing_profile_file_is_named_with_its_article(tmp_path):
    from harness.config.profiles import load_profile_file
    from harness.config.schema import ConfigError

    with pytest.raises(ConfigError) as err:
        load_profile_file(tmp_path / "ghost.toml")
    assert f"{tmp_path / 'ghost.toml'}: no such file (expected an aircraft profile file)" in err.value.render()
    code, _, err = cli("check", tmp_path / "ghost.toml")
    assert code == 2 and "(expected a scenario (.toml) or summary (.json) file)" in err


def test_an_unknown_agent_defaults_key_has_a_did_you_mean(tmp_path):
    path = tmp_path / "defaults.toml"
    path.write_text(HEAD_ON.read_text().replace("v_max_mps = 1.0\n", "vmax_mps = 1.0\n", 1))
    code, _, err = cli("check", path)
    assert code == 2, err
    assert f'{path}: agent_defaults.vmax_mps: unknown key (did you mean "v_max_mps"?); allowed keys: radius_m, v_min_mps' in err
    code, _, err = cli("check", HEAD_ON, "--set", "agent_defaults.aircraf=c172p")
    assert code == 2 and 'agent_defaults.aircraf (set by --set): unknown key (did you mean "aircraft"?)' in err, err


def test_bench_arguments_are_checked():
    for args in (["--sizes", "0"], ["--repeats", "0"], ["--duration", "-5"]):
        code, _, err = cli("bench", "6dof", *args)
        assert code == 2 and "Traceback" not in err, args


def test_bench_record_takes_its_sizes_and_bench_sweep_finds_its_scenario(tmp_path, monkeypatch):
    code, out, _ = cli("bench", "record", "--sizes", "2", "3", "--duration", "5", "--repeats", "1")
    assert code == 0 and "2 x aerosonde" in out and "3 x aerosonde" in out
    from harness.bench import bench_sweep

    base = bench_sweep.__defaults__[2]  # the shipped five-crossing, wherever the command is run from
    monkeypatch.chdir(tmp_path)
    assert base.is_absolute() and base.is_file()


def test_a_renamed_autopilot_property_is_a_setup_error(monkeypatch):
    # a gain written under a name the system file no longer has would read as 0 in flight
    from aircraft import jsbsim_autopilot

    real = jsbsim_autopilot.gain_property
    monkeypatch.setattr(jsbsim_autopilot, "gain_property", lambda field: real(field) + ("x" if field == "roll_kp" else ""))
    from conftest import prepared
    from harness.sim.loop import simulate

    run = simulate(prepared("paper_head_on", "6dof"), "6dof")
    assert run.failure is not None and run.failure.time_s == 0.0
    assert "harness/ap/gain/roll_kpx" in run.failure.cause and "lacks properties" in run.failure.cause


def test_every_property_the_autopilot_system_names_exists_once_loaded():
    from aircraft import jsbsim_autopilot

    from conftest import jsbsim_fleet

    profile, fleet = jsbsim_fleet("aerosonde")
    gains = {f: 0.0 for f in profile.autopilot_gains().__dataclass_fields__}
    trim = {f: 0.0 for f in fleet.trim.__dataclass_fields__}
    assert jsbsim_autopilot.missing_properties(fleet.fdms[0], gains, trim) == []
    assert "velocities/vt-fps" in jsbsim_autopilot._system_properties()  # JSBSim's own, read by the system, are checked too


def test_the_summary_codec_round_trips():
    from harness.results.summary import Summary

    from conftest import fly

    for s in (fly("paper_head_on"), fly("paper_head_on", "twin")):
        document = json.loads(json.dumps(s.to_json()))
        assert Summary.from_json(document) == s
        assert Summary.from_json(document).to_json() == document

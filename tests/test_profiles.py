"""Aircraft from anywhere (the search path) and profile overrides in scenarios, flown in JSBSim."""

import dataclasses
import json
import shutil
import typing
from pathlib import Path

import pytest

from harness.config.profiles import PROFILE_DIR, MODEL_DIR, Profile, load_profile
from harness.config.scenario import load_scenario
from harness.config.schema import ConfigError
from harness.config.search import ENV_VAR, PACKAGE_DIR, find_model, find_profile, search_path
from harness.sim.setup import prepare_run

from conftest import SCENARIOS, cli, harness_process

HEAD_ON = SCENARIOS / "paper_head_on.toml"
# 5 paper seconds are 10 s flown by Aerosondes (time scale 2 s): enough for trim, engage and a
# law step or two, so each flight here costs about a second.
SHORT = "simulation.duration_s=5"
ROLL_KP = load_profile("aerosonde").gains.roll_kp


def write_profile(directory: Path, name: str, model: str | None = None, **sections) -> Path:
    """A copy of the package's aerosonde profile named ``name`` in ``directory/profiles/``,
    with ``sections`` ({"gains": {"roll_kp": 0.5}}) replacing lines of its tables."""
    lines = (PROFILE_DIR / "aerosonde.toml").read_text().splitlines()
    table, out = None, []
    for line in lines:
        key = line.split("=")[0].strip()
        if line.startswith("["):
            table = line.split("]")[0].strip("[")
        elif key == "name" and table is None:
            line = f'name = "{name}"'
        elif key == "jsbsim_name" and model is not None:
            line = f'jsbsim_name = "{model}"'
        elif table in sections and key in sections[table]:
            line = f"{key} = {sections[table][key]!r}"
        out.append(line)
    path = directory / "profiles" / f"{name}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(out) + "\n")
    return path


def write_scenario(directory: Path, aircraft: str = "aerosonde", extra: str = "") -> Path:
    """The head-on scenario in ``directory``, its agents flying ``aircraft``, with ``extra`` TOML appended."""
    directory.mkdir(parents=True, exist_ok=True)
    text = HEAD_ON.read_text().replace("[agent_defaults]\n", f'[agent_defaults]\naircraft = "{aircraft}"\n')
    path = directory / "head_on.toml"
    path.write_text(text + extra)
    return path


def summary_of(out: Path, name: str = "paper_head_on") -> dict:
    return json.loads((out / name / "summary.json").read_text())


def flown_figures(summary: dict) -> dict:
    """Everything a run measured: the summary without what says how it was asked for."""
    return {k: v for k, v in summary.items() if k not in ("overrides", "scenario", "flown_scenario", "source")}


# -- the search path -------------------------------------------------------------


def test_search_path_order_is_scenario_folder_then_arguments_then_environment_then_package(tmp_path, monkeypatch):
    a, b, c, d = (tmp_path / n for n in "abcd")
    monkeypatch.setenv(ENV_VAR, f"{c}:{d}::")  # empty entries are skipped
    assert search_path(a, [b]) == (a, b, c, d, PACKAGE_DIR)
    assert search_path(None, [PACKAGE_DIR, a]) == (PACKAGE_DIR, a, c, d)  # each directory once, at its first place
    monkeypatch.delenv(ENV_VAR)
    assert search_path() == (PACKAGE_DIR,)


def test_a_profile_in_the_scenarios_own_folder_is_found_and_flown(tmp_path):
    # the profile sits beside the scenario; its model (source = "path") is the package's, found
    # after the profile's own directory holds none
    profile = write_profile(tmp_path, "mysonde", gains={"roll_kp": 0.5})
    scenario = write_scenario(tmp_path, "mysonde")
    code, out, err = cli("check", scenario, "--mode", "6dof")
    assert code == 0, err
    assert f"aircraft mysonde (2 agents): profile {profile}" in out
    assert f"model {MODEL_DIR / 'aircraft' / 'aerosonde' / 'aerosonde.xml'}" in out
    code, out, err = cli("run", scenario, "--mode", "6dof", "--set", SHORT, "--out", tmp_path / "runs", "--no-record")
    summary = summary_of(tmp_path / "runs")
    assert summary["status"] == "completed", err
    record = summary["aircraft"]["mysonde"]
    assert record["file"] == str(profile)
    assert record["profile"]["gains"]["roll_kp"] == 0.5
    assert summary["scenario"]["agents"][0]["aircraft"] == "mysonde"


def test_aircraft_path_and_environment_are_searched_in_the_documented_order(tmp_path, monkeypatch):
    first = write_profile(tmp_path / "first", "aerosonde", gains={"roll_kp": 0.5})
    second = write_profile(tmp_path / "second", "aerosonde", gains={"roll_kp": 0.6})
    scenario = write_scenario(tmp_path / "scenario")

    def flown(*aircraft_path):
        profile = prepare_run(load_scenario(scenario, (), aircraft_path), "6dof").profiles[0]
        return profile.source_file, profile.gains.roll_kp

    monkeypatch.delenv(ENV_VAR, raising=False)
    assert flown() == (PROFILE_DIR / "aerosonde.toml", ROLL_KP)
    assert flown(tmp_path / "first", tmp_path / "second") == (first, 0.5)  # the earlier --aircraft-path wins
    assert flown(tmp_path / "second", tmp_path / "first") == (second, 0.6)
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "second"))
    assert flown() == (second, 0.6)  # the environment before the package
    assert flown(tmp_path / "first") == (first, 0.5)  # --aircraft-path before the environment
    own = write_profile(tmp_path / "scenario", "aerosonde", gains={"roll_kp": 0.7})
    assert flown(tmp_path / "first") == (own, 0.7)  # the scenario's own folder before everything
    # and the command line says the same
    code, out, err = cli("check", scenario, "--aircraft-path", tmp_path / "first", "--mode", "6dof")
    assert code == 0 and f"profile {own}" in out, err


def test_a_model_on_the_path_is_found_in_the_profiles_own_directory_first(tmp_path):
    # a copy of the package's model folder in D/models/: the profile in D flies D's copy, and
    # (the same files) exactly as the package's model flies
    models = tmp_path / "mine" / "models"
    shutil.copytree(MODEL_DIR, models)
    profile = write_profile(tmp_path / "mine", "aerosonde")
    assert find_model("aerosonde", (tmp_path / "mine", PACKAGE_DIR)).aircraft_dir == models / "aircraft"
    scenario = write_scenario(tmp_path / "elsewhere")
    setup = prepare_run(load_scenario(scenario, (), [tmp_path / "mine"]), "6dof")
    assert setup.profiles[0].source_file == profile
    assert setup.profiles[0].jsbsim_model().aircraft_dir == models / "aircraft"
    assert setup.profiles[0].jsbsim_model().engine_dir == models / "engine"
    for where, extra in (("copy", ["--aircraft-path", tmp_path / "mine"]), ("package", [])):
        code, _, err = cli("run", scenario, "--mode", "6dof", "--set", SHORT, "--out", tmp_path / where, "--no-record", *extra)
        assert summary_of(tmp_path / where, "paper_head_on")["status"] == "completed", err
    copy, package = summary_of(tmp_path / "copy"), summary_of(tmp_path / "package")
    assert copy["aircraft"]["aerosonde"]["model_file"] == str(models / "aircraft" / "aerosonde" / "aerosonde.xml")
    assert flown_figures(copy)["agents"] == flown_figures(package)["agents"]  # bit for bit: the same files
    assert copy["min_separation_m"] == package["min_separation_m"]


def test_find_profile_names_what_it_searched(tmp_path):
    write_profile(tmp_path, "mysonde")
    assert find_profile("mysonde", (tmp_path, PACKAGE_DIR)) == tmp_path / "profiles" / "mysonde.toml"
    with pytest.raises(LookupError) as err:
        find_profile("mysond", (tmp_path, PACKAGE_DIR))
    text = err.value.expected()
    assert 'did you mean "mysonde"' in text and '"aerosonde", "c172p", "mysonde"' in text
    assert str(tmp_path) in text and str(PACKAGE_DIR) in text


# -- bad input --------------------------------------------------------------------


@pytest.mark.parametrize(
    "extra, sets, key, message",
    [
        ("", ["agents[1].aircraft=ghost"], "agents[1].aircraft (set by --set)", 'got "ghost"; expected an aircraft profile on the search path'),
        ("", ["agent_defaults.aircraft=aerosond"], "agent_defaults.aircraft", 'did you mean "aerosonde"'),
        ("[profiles.aerosonde.gains]\nrol_kp = 0.7\n", [], "profiles.aerosonde.gains.rol_kp", 'unknown key (did you mean "roll_kp"?)'),
        ("", ["agents[0].profile.gains.roll_kp=-1"], "agents[0].profile.gains.roll_kp (set by --set)", "got -1; expected a number >= 0 and <= 1e+06 (1/rad)"),
        ("", ["profiles.aerosonde.gains.roll_kp=true"], "profiles.aerosonde.gains.roll_kp", "got true; expected a number"),
        ("", ["profiles.aerosonde.envelope.cruise_mps=40"], "profiles.aerosonde.envelope.cruise_mps", "expected a number in [v_min_mps, v_max_mps] = [19, 32]"),
        ("", ['profiles.aerosonde.model.source="bundled"'], "profiles.aerosonde.model", "not overridable"),
        ("", ['agents[0].profile.name="c172p"'], "agents[0].profile.name", "not overridable"),
        ("", ["profiles.c172p.gains.roll_kp=1"], "profiles.c172p (set by --set)", "overrides an aircraft no agent flies (the agents fly"),
        ("", ["profiles.aerosnde.gains.roll_kp=0.7"], "profiles.aerosnde (set by --set)", 'overrides an aircraft no agent flies (did you mean "aerosonde"?)'),
        ("", ["agents[0].profile.gain.roll_kp=0.7"], "agents[0].profile.gain (set by --set)", 'unknown key (did you mean "gains"?)'),
        ("[profiles.aerosonde.envelope]\nbank_max_deg = 80.0\n", [], "profiles.aerosonde.envelope.bank_max_deg",
         "got 80.0; expected a number < limits.max_bank_deg (75) (deg)"),
        ("", ["profiles.aerosonde.limits.max_bank_deg=40"], "profiles.aerosonde.envelope.bank_max_deg", "got 40.0; expected a number < limits.max_bank_deg (40) (deg)"),
        ("", ["agents[1].profile.envelope.bank_max_deg=75"], "agents[1].profile.envelope.bank_max_deg (set by --set)", "expected a number < limits.max_bank_deg (75)"),
        ("", ["agents[0].profile=3"], "agents[0].profile", "a table of profile keys"),
    ],
)
def test_bad_aircraft_and_overrides_exit_2_naming_file_and_key_path(tmp_path, extra, sets, key, message):
    scenario = write_scenario(tmp_path / "s", extra=extra)
    for command in (["check"], ["check", "--mode", "6dof"], ["run", "--out", tmp_path / "never"]):
        code, out, err = cli(*command, scenario, *[a for s in sets for a in ("--set", s)])
        assert code == 2, out
        assert f"{scenario}: {key}" in err and message in err, err
        assert "Traceback" not in err
    assert not (tmp_path / "never").exists()


def test_a_commanded_bank_at_the_loss_of_control_bank_is_refused_in_a_profile_file(tmp_path):
    # at the limit, every turn flown at the commanded bank would count as a loss of control
    path = write_profile(tmp_path, "steepsonde", envelope={"bank_max_deg": 75.0})
    with pytest.raises(ConfigError) as err:
        load_profile("steepsonde", (tmp_path, PACKAGE_DIR))
    assert f"{path}: envelope.bank_max_deg: got 75.0; expected a number < limits.max_bank_deg (75) (deg)" in err.value.render()
    write_profile(tmp_path, "steadysonde", envelope={"bank_max_deg": 74.5})
    assert load_profile("steadysonde", (tmp_path, PACKAGE_DIR)).envelope.bank_max_deg == 74.5


def test_profile_overrides_in_a_unicycle_run_are_said_to_change_nothing_flown(tmp_path):
    # applied or refused, never ignored: valid overrides are accepted, and the commands say
    # that no aircraft flies them
    sets = ["--set", "profiles.aerosonde.gains.roll_kp=0.5", "--set", "agents[1].profile.gains.turn_ki=0.3"]
    note = ("note: the profile overrides (profiles.aerosonde.gains.roll_kp, agents[1].profile.gains.turn_ki) are valid, "
            "but affect only 6dof and twin runs: a unicycle run flies no aircraft")
    code, out, err = cli("check", HEAD_ON, *sets)
    assert code == 0 and "ok for unicycle" in out and note in err, err
    code, out, err = cli("run", HEAD_ON, *sets, "--set", "simulation.tick_rate_hz=20", "--out", tmp_path, "--no-record")
    assert code == 0 and note in err, err
    code, out, err = cli("check", HEAD_ON, *sets, "--mode", "6dof")
    assert code == 0 and "note:" not in err and "overridden for all: gains.roll_kp" in out
    code, _, err = cli("check", HEAD_ON)
    assert code == 0 and err == ""
    extra = "[profiles.aerosonde.gains]\nroll_kp = 0.7\n"  # from the file as from --set
    code, _, err = cli("check", write_scenario(tmp_path / "s", extra=extra))
    assert code == 0 and "note: the profile overrides (profiles.aerosonde.gains.roll_kp) are valid" in err


def test_an_unknown_aircraft_lists_the_profiles_and_the_directories_searched(tmp_path, monkeypatch):
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "env"))
    write_profile(tmp_path / "env", "envsonde")
    scenario = write_scenario(tmp_path / "s", "ghost")
    code, _, err = cli("check", scenario, "--aircraft-path", tmp_path)
    assert code == 2
    assert f"{scenario}: agent_defaults.aircraft: got \"ghost\"" in err
    assert '"aerosonde", "c172p", "envsonde"' in err
    assert f"in each of: {tmp_path / 's'}, {tmp_path}, {tmp_path / 'env'}, {PACKAGE_DIR}" in err


def test_a_missing_search_directory_or_model_is_bad_input(tmp_path):
    scenario = write_scenario(tmp_path / "s")
    code, _, err = cli("check", scenario, "--aircraft-path", tmp_path / "nope")
    assert code == 2 and f"--aircraft-path: {tmp_path / 'nope'}: not a directory" in err
    profile = write_profile(tmp_path / "s", "aerosonde", model="aerosond")
    code, _, err = cli("check", scenario)
    assert code == 2 and f"{profile}: model.jsbsim_name: got \"aerosond\"" in err and 'did you mean "aerosonde"' in err, err
    text = profile.read_text().replace('source = "path"', 'source = "bundled"').replace('"aerosond"', '"c172"')
    profile.write_text(text)
    code, _, err = cli("check", scenario)
    assert code == 2 and "bundled with JSBSim" in err and '"c172p"' in err, err


# -- overrides change what is flown -------------------------------------------------


def test_type_and_agent_overrides_reach_the_run_the_scaling_and_the_summary(tmp_path):
    extra = "[profiles.aerosonde.gains]\nroll_kp = 0.7\n[profiles.aerosonde.envelope]\ncruise_mps = 24.0\n"
    scenario = write_scenario(tmp_path, extra=extra)
    sets = ["agents[1].profile.gains.turn_ki=0.3", "agents[1].profile.gains.roll_kp=0.8"]
    setup = prepare_run(load_scenario(scenario, sets), "6dof")
    west, east = setup.profiles
    assert (west.gains.roll_kp, west.gains.turn_ki) == (0.7, load_profile("aerosonde").gains.turn_ki)
    assert (east.gains.roll_kp, east.gains.turn_ki) == (0.8, 0.3)  # the agent's own wins over its type's
    assert west.envelope.cruise_mps == east.envelope.cruise_mps == 24.0
    assert setup.scaling.speed_scale_mps == {"west": 24.0, "east": 24.0}  # scaling uses the overridden profile
    assert west.source_file == PROFILE_DIR / "aerosonde.toml"  # where it came from is kept
    assert float(setup.agents.v_max_mps[0]) == 24.0
    code, _, err = cli("run", scenario, "--mode", "6dof", "--set", SHORT, *[a for s in sets for a in ("--set", s)], "--out", tmp_path / "runs", "--no-record")
    summary = summary_of(tmp_path / "runs")
    assert summary["status"] == "completed", err
    recorded = summary["aircraft"]["aerosonde"]["profile"]
    assert recorded["gains"]["roll_kp"] == 0.7 and recorded["envelope"]["cruise_mps"] == 24.0
    assert summary["scenario"]["agents"][1]["profile"] == {"gains": {"turn_ki": 0.3, "roll_kp": 0.8}}
    assert summary["scenario"]["profiles"] == {"aerosonde": {"gains": {"roll_kp": 0.7}, "envelope": {"cruise_mps": 24.0}}}


def test_an_override_changes_the_flight_and_one_to_the_same_value_changes_nothing(tmp_path):
    def run(out, *sets):
        code, _, err = cli("run", HEAD_ON, "--mode", "6dof", "--set", SHORT, *[a for s in sets for a in ("--set", s)], "--out", tmp_path / out, "--no-record")
        summary = summary_of(tmp_path / out)
        assert summary["status"] == "completed", err
        return summary

    plain = run("plain")
    same = run("same", f"profiles.aerosonde.gains.roll_kp={ROLL_KP!r}")
    assert same["overrides"] == [SHORT, f"profiles.aerosonde.gains.roll_kp={ROLL_KP!r}"]
    assert flown_figures(same) == flown_figures(plain)  # bit for bit, the recorded profile included
    changed = run("changed", "profiles.aerosonde.gains.roll_kp=0.2")
    # a third of the bank gain: the aircraft bank differently while the law turns them
    assert [a["max_bank_rad"] for a in changed["agents"]] != [a["max_bank_rad"] for a in plain["agents"]]
    assert changed["aircraft"]["aerosonde"]["profile"]["gains"]["roll_kp"] == 0.2


def test_a_summary_flies_its_recorded_profiles_after_the_profile_file_is_gone(tmp_path):
    profile = write_profile(tmp_path / "s", "mysonde", gains={"roll_kp": 0.5})
    scenario = write_scenario(tmp_path / "s", "mysonde")
    cli("run", scenario, "--mode", "6dof", "--set", SHORT, "--out", tmp_path / "first", "--no-record")
    first = tmp_path / "first" / "paper_head_on" / "summary.json"
    profile.unlink()  # moved away: the search path no longer holds it
    code, out, err = cli("check", first, "--mode", "6dof")
    assert code == 0, err
    assert f"profile {profile} as the summary recorded it" in out
    code, _, err = cli("run", first, "--mode", "6dof", "--out", tmp_path / "again", "--no-record")
    again = summary_of(tmp_path / "again")
    assert again["status"] == "completed", err
    original = json.loads(first.read_text())
    assert flown_figures(again) == flown_figures(original)
    # the scenario file itself, without its summary, no longer finds the profile
    code, _, err = cli("check", scenario)
    assert code == 2 and 'agent_defaults.aircraft: got "mysonde"' in err


def test_a_unicycle_summary_of_an_aircraft_off_the_search_path_reruns_from_its_record(tmp_path):
    # a unicycle run flies no aircraft, but loading its scenario finds every one: the summary
    # records them, so a rerun needs neither --aircraft-path nor the profile file
    profile = write_profile(tmp_path / "acft", "myplane", gains={"roll_kp": 0.5})
    scenario = write_scenario(tmp_path / "scen", "myplane")
    code, _, err = cli("run", scenario, "--aircraft-path", tmp_path / "acft", "--out", tmp_path / "o", "--no-record")
    assert code == 0, err
    first = tmp_path / "o" / "paper_head_on" / "summary.json"
    original = json.loads(first.read_text())
    assert original["aircraft"]["myplane"]["file"] == str(profile)
    assert original["aircraft"]["myplane"]["profile"]["gains"]["roll_kp"] == 0.5
    code, _, err = cli("run", first, "--out", tmp_path / "again", "--no-record")
    assert code == 0, err
    assert flown_figures(summary_of(tmp_path / "again")) == flown_figures(original)  # bit for bit
    profile.unlink()
    code, out, err = cli("check", first, "--mode", "6dof")  # and in 6-DOF it flies the recorded profile
    assert code == 0 and f"profile {profile} as the summary recorded it" in out, err


def test_a_tampered_recorded_profile_is_checked_like_a_profile_file(tmp_path):
    cli("run", HEAD_ON, "--mode", "6dof", "--set", SHORT, "--out", tmp_path, "--no-record")
    path = tmp_path / "paper_head_on" / "summary.json"
    summary = json.loads(path.read_text())
    summary["aircraft"]["aerosonde"]["profile"]["gains"]["roll_kp"] = -1.0
    path.write_text(json.dumps(summary))
    code, _, err = cli("check", path)
    assert code == 2 and f"{path}: aircraft.aerosonde.profile.gains.roll_kp: got -1.0" in err, err


# -- harness gains with a profile from anywhere ---------------------------------------


def write_pa28(directory: Path) -> Path:
    """JSBSim's bundled PA-28 with the c172p's numbers: at 55 m/s and 1000 m its trim fails."""
    text = (PROFILE_DIR / "c172p.toml").read_text().replace('"c172p"', '"pa28"')
    path = directory / "profiles" / "pa28.toml"
    path.parent.mkdir(parents=True)
    path.write_text(text)
    return path


def test_gains_on_an_untrimmable_profile_exits_2_naming_aircraft_and_speed(tmp_path):
    path = write_pa28(tmp_path / "d")
    for aircraft in (["pa28", "--aircraft-path", tmp_path / "d"], [path]):
        # a process of its own: JSBSim's complaint is written from C++, past Python's streams
        r = harness_process("gains", *aircraft, "--out", tmp_path / "out", cwd=tmp_path)
        assert r.returncode == 2, r.stdout + r.stderr
        assert "Traceback" not in r.stderr and r.stdout == ""
        assert f"{path}: envelope.cruise_mps: aircraft pa28 does not trim at 55 m/s and 1000 m" in r.stderr
        # the complaint is in the message, and only there
        assert r.stderr.count("doesn't appear to be trimmable") == 1 and r.stderr.startswith(str(path)), r.stderr
    assert not (tmp_path / "out").exists()


def test_gains_names_what_the_search_path_holds_for_an_unknown_aircraft(tmp_path):
    write_pa28(tmp_path / "d")
    code, _, err = cli("gains", "pa29", "--aircraft-path", tmp_path / "d", "--out", tmp_path / "out")
    assert code == 2 and "'pa29'" in err and 'did you mean "pa28"' in err and str(tmp_path / "d") in err


# -- the profile schema --------------------------------------------------------------


def _leaf_keys(cls, prefix=""):
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.metadata["setting"].derived:
            continue
        if dataclasses.is_dataclass(hints[f.name]):
            yield from _leaf_keys(hints[f.name], f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}"


def test_the_profile_reference_lists_every_key_with_its_bounds():
    code, out, _ = cli("reference", "profile")
    assert code == 0
    rows = {line.split("`")[1]: line for line in out.splitlines() if line.startswith("| `")}
    assert set(rows) == set(_leaf_keys(Profile))
    assert "a number >= 0 and <= 1e+06 (1/rad)" in rows["gains.roll_kp"]
    assert '"bundled", "path"' in rows["model.source"]
    code, out, _ = cli("reference")
    assert "`profiles`" in out and "`agents[].profile`" in out


def test_every_shipped_profile_loads_with_its_model_found():
    for path in sorted(PROFILE_DIR.glob("*.toml")):
        profile = load_profile(path.stem)
        assert profile.source_file == path
        assert (profile.jsbsim_model().aircraft_path / profile.model.jsbsim_name / f"{profile.model.jsbsim_name}.xml").is_file()


def test_a_profile_is_refused_where_its_override_would_be(tmp_path):
    # the same validation for a file and for an override: a bad value in the file names the file and key
    path = write_profile(tmp_path, "badsonde", gains={"roll_kp": -1.0})
    with pytest.raises(ConfigError) as err:
        load_profile("badsonde", (tmp_path,))
    assert f"{path}: gains.roll_kp: got -1.0; expected a number >= 0" in err.value.render()


def test_a_sweep_reaches_profile_keys_with_the_aircraft_path(tmp_path):
    write_profile(tmp_path / "d", "mysonde")
    base = write_scenario(tmp_path / "s", "mysonde")
    sweep = tmp_path / "gains.toml"
    sweep.write_text(
        f'name = "gains"\nbase = "s/{base.name}"\nmode = "6dof"\nseeds = 1\nset = ["{SHORT}"]\n'
        '[grid]\n"profiles.mysonde.gains.roll_kp" = [0.3, 0.6]\n'
    )
    code, out, err = cli("sweep", sweep, "--workers", "1", "--out", tmp_path / "out", "--aircraft-path", tmp_path / "d")
    rows = [json.loads(p.read_text()) for p in sorted((tmp_path / "out" / "gains" / "runs").glob("*.json"))]
    assert [r["status"] for r in rows] == ["completed", "completed"], err
    assert [r["profiles.mysonde.gains.roll_kp"] for r in rows] == [0.3, 0.6]
    assert rows[0]["min_separation_m"] != rows[1]["min_separation_m"]  # the gain is flown
    assert f"--aircraft-path {tmp_path / 'd'}" in rows[0]["command"]
    # without the directory the base's aircraft is unknown: refused before any run
    code, _, err = cli("sweep", sweep, "--workers", "1", "--out", tmp_path / "out2")
    assert code == 2 and 'agent_defaults.aircraft: got "mysonde"' in err
    # a value out of bounds is refused naming the design point and the key
    sweep.write_text(sweep.read_text().replace("[0.3, 0.6]", "[0.3, -0.6]"))
    code, _, err = cli("sweep", sweep, "--workers", "1", "--out", tmp_path / "out3", "--aircraft-path", tmp_path / "d")
    assert code == 2 and "design point 1" in err and "profiles.mysonde.gains.roll_kp (set by --set): got -0.6" in err, err

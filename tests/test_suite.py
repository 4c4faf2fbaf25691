"""A user's own scenario suite: ``harness baseline update|check --scenarios DIR``, its JUnit XML,
and the pytest plugin (``pytest --harness-suite DIR``), flown for real on two short scenarios."""

import json
import os
import re
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from importlib.metadata import entry_points

import pytest

from harness.campaigns.baseline import Verdict, diff_table, judge
from harness.campaigns.junit import JunitCase, junit_xml
from harness.campaigns.suite import default_baselines, suite_cases
from harness.config.schema import ConfigError

from conftest import ROOT, SCENARIOS, SHORT_CROSSING, SHORT_HEAD_ON, cli, derived


HEAD_ON = SHORT_HEAD_ON
CROSSING = derived(SHORT_CROSSING, ("all_arrive_within_s = 90.0", 'all_arrive_within_s = 90.0\nmodes = ["unicycle"]'))  # unicycle only
ITEMS = ["suite/crossing.toml::unicycle", "suite/head_on.toml::unicycle", "suite/head_on.toml::6dof"]


def _suite(root):
    (root / "suite" / "profiles").mkdir(parents=True)
    (root / "suite" / "head_on.toml").write_text(HEAD_ON)
    (root / "suite" / "crossing.toml").write_text(CROSSING)
    # profiles live below a suite and are never scenarios (nor is anything else below it)
    (root / "suite" / "profiles" / "aerosonde_heavy.toml").write_text("not a scenario")
    return root / "suite"


def _files(root) -> dict:
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A suite whose baselines ``harness baseline update`` recorded; tests copy it before changing it."""
    root = tmp_path_factory.mktemp("recorded")
    suite = _suite(root)
    shipped = _files(ROOT / "tests" / "baselines")
    before = _files(root)
    code, out, err = cli("baseline", "update", "--scenarios", suite, "--workers", "1")
    assert code == 0, err
    assert _files(ROOT / "tests" / "baselines") == shipped  # the project's own baselines are not touched
    written = set(_files(root)) - set(before)
    assert written == {p.relative_to(root) for p in (suite / "baselines" / "crossing.json", suite / "baselines" / "head_on.json")}
    assert out.splitlines() == [f"wrote {suite / 'baselines' / 'crossing.json'}", f"wrote {suite / 'baselines' / 'head_on.json'}"]
    return root


@pytest.fixture
def suite_copy(recorded, tmp_path):
    shutil.copytree(recorded / "suite", tmp_path / "suite")
    return tmp_path / "suite"


def _baseline(suite, name):
    return json.loads((suite / "baselines" / f"{name}.json").read_text())


# -- the suite: which files, which modes, where the baselines are ------------

def test_a_suite_is_its_toml_files_each_in_its_declared_worlds(recorded):
    cases = suite_cases(recorded / "suite")
    assert [(c.scenario, c.mode) for c in cases] == [("crossing", "unicycle"), ("head_on", "unicycle"), ("head_on", "6dof")]
    assert [(c.scenario, c.mode) for c in suite_cases(recorded / "suite", ["6dof"])] == [("head_on", "6dof")]
    assert default_baselines(recorded / "suite") == recorded / "suite" / "baselines"
    assert default_baselines(SCENARIOS) == ROOT / "tests" / "baselines"
    assert set(_baseline(recorded / "suite", "head_on")) == {"unicycle", "6dof"}
    assert set(_baseline(recorded / "suite", "crossing")) == {"unicycle"}
    assert _baseline(recorded / "suite", "crossing")["unicycle"]["expect_passed"] is True  # arrives within its 90 s


def test_expect_modes_is_validated_with_the_file_and_key(tmp_path):
    (tmp_path / "x.toml").write_text(HEAD_ON.replace("[expect]", '[expect]\nmodes = ["unicycle", "twin", "unicycle"]'))
    with pytest.raises(ConfigError) as caught:
        suite_cases(tmp_path)
    assert caught.value.render().splitlines() == [
        f'{tmp_path / "x.toml"}: expect.modes[1]: got "twin"; expected one of "unicycle", "6dof"',
        f'{tmp_path / "x.toml"}: expect.modes[2]: got "unicycle"; expected a world not already listed',
    ]


def test_zero_scenarios_is_exit_2_naming_the_folder_and_writes_nothing(tmp_path):
    (tmp_path / "empty" / "profiles").mkdir(parents=True)
    (tmp_path / "empty" / "profiles" / "x.toml").write_text("")  # below the folder: not a scenario
    for action in ("update", "check"):
        code, out, err = cli("baseline", action, "--scenarios", tmp_path / "empty")
        assert code == 2 and out == ""
        assert err == f"{tmp_path / 'empty'}: no scenario files (*.toml) directly in this folder (subfolders are not searched)\n"
    code, _, err = cli("baseline", "check", "--scenarios", tmp_path / "nowhere")
    assert code == 2 and err == f"{tmp_path / 'nowhere'}: no such folder; expected a folder of scenario files (*.toml)\n"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["empty", "profiles", "x.toml"]


def test_no_scenario_in_the_asked_mode_is_exit_2(suite_copy):
    code, _, err = cli("baseline", "check", "--scenarios", suite_copy, "--scenario", "crossing", "--mode", "6dof")
    assert code == 2 and "none is checked in 6dof: each names its worlds in expect.modes" in err


# -- check ------------------------------------------------------------------

def test_check_on_the_recorded_suite_passes_and_writes_junit(suite_copy, tmp_path):
    junit = tmp_path / "reports" / "baseline.xml"
    code, out, err = cli("baseline", "check", "--scenarios", suite_copy, "--workers", "1", "--junit", junit)
    assert code == 0, out + err
    assert out.splitlines()[-1] == "baseline check: 3 of 3 hold"
    suite = ET.parse(junit).getroot().find("testsuite")
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("3", "0", "0")
    cases = [(c.get("classname"), c.get("name")) for c in suite.iter("testcase")]
    assert cases == [("suite.crossing", "unicycle"), ("suite.head_on", "unicycle"), ("suite.head_on", "6dof")]
    for case in suite.iter("testcase"):
        assert float(case.get("time")) > 0  # the run's wall time
        assert case.find("failure") is None and "ok" in case.find("system-out").text
    assert sorted(p.name for p in junit.parent.iterdir()) == ["baseline.xml"]  # no temporary left beside it


def test_a_changed_margin_fails_with_its_diff_row_on_stdout_and_in_junit(suite_copy, tmp_path):
    record = _baseline(suite_copy, "head_on")
    margin = record["unicycle"]["min_margin_m"]
    record["unicycle"]["min_margin_m"] = margin + 1.0  # the run now keeps 1 m less than recorded
    (suite_copy / "baselines" / "head_on.json").write_text(json.dumps(record))
    junit = tmp_path / "baseline.xml"
    code, out, _ = cli("baseline", "check", "--scenarios", suite_copy, "--mode", "unicycle", "--workers", "1", "--junit", junit)
    assert code == 1
    verdict = f"FAIL: margin dropped by {100 / (margin + 1.0):.1f} % (tolerance 1 %)"
    row = next(line for line in out.splitlines() if line.startswith("head_on"))
    assert verdict in row and f"{margin + 1.0:.3f}" in row and f"{margin:.3f}" in row and "-1.000" in row
    assert out.splitlines()[-1] == "baseline check: 1 of 2 hold; 1 FAIL"
    suite = ET.parse(junit).getroot().find("testsuite")
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("2", "1", "0")
    failed = [c for c in suite.iter("testcase") if c.find("failure") is not None]
    assert [(c.get("classname"), c.get("name")) for c in failed] == [("suite.head_on", "unicycle")]
    failure = failed[0].find("failure")
    assert failure.get("message") == f"head_on unicycle: {verdict[len('FAIL: '):]}"
    assert row.rstrip() in failure.text.splitlines()  # the same diff row as the console's
    assert f"fly it: harness run {suite_copy / 'head_on.toml'} --mode unicycle --no-record" in failure.text


def test_a_scenario_without_a_baseline_fails_saying_how_to_record_it(suite_copy, tmp_path):
    code, out, _ = cli("baseline", "check", "--scenarios", suite_copy, "--baselines", tmp_path / "none", "--scenario", "crossing", "--workers", "1")
    assert code == 1
    hint = f"harness baseline update --scenarios {suite_copy} --baselines {tmp_path / 'none'} --scenario crossing --mode unicycle"
    assert f"FAIL: no baseline: record it with {hint}" in out
    assert not (tmp_path / "none").exists()  # check writes no baseline


@pytest.mark.parametrize(
    "key, text, expected",
    [
        # JSON reads NaN and 1e400 (infinity) as numbers: neither is a margin the check can compare
        ("min_margin_m", "NaN", "unicycle.min_margin_m: got nan; expected a finite number, or null for a fleet of one"),
        ("min_margin_m", "-1e400", "unicycle.min_margin_m: got -inf; expected a finite number, or null for a fleet of one"),
        ("min_margin_m", "true", "unicycle.min_margin_m: got true; expected a finite number, or null for a fleet of one"),
        ("step", "5", "unicycle.step: got 5; expected null or a table with converged = true or false"),
        ("step", '{"converged": "yes"}', 'unicycle.step.converged: got "yes"; expected true or false'),
        ("step", "{}", "unicycle.step.converged: missing; expected true or false"),
    ],
)
def test_a_baseline_with_a_value_the_check_cannot_read_is_bad_input(suite_copy, key, text, expected):
    path = suite_copy / "baselines" / "head_on.json"
    record = _baseline(suite_copy, "head_on")
    record["unicycle"][key] = "PLACEHOLDER"
    path.write_text(json.dumps(record).replace('"PLACEHOLDER"', text))
    code, out, err = cli("baseline", "check", "--scenarios", suite_copy, "--workers", "1")
    assert code == 2 and out == "", err
    assert err == f"{path}: {expected} (re-record it with harness baseline update)\n"


def test_a_recorded_margin_of_zero_fails_a_drop_in_metres():
    base = {"status": "completed", "min_margin_m": 0.0, "intrusions": 1, "all_arrived": True, "expect_passed": True}
    verdict = judge("x", "unicycle", base, base | {"min_margin_m": -0.25})
    assert verdict.problem == "margin dropped by 0.250 m from the recorded 0 m (tolerance 1 % of it: none)"
    assert judge("x", "unicycle", base, base).ok and judge("x", "unicycle", base, base | {"min_margin_m": 0.5}).ok
    assert "FAIL: margin dropped by 0.250 m" in diff_table([verdict], {"x": {"unicycle": base}})


def test_control_characters_in_a_name_do_not_shift_its_row():
    verdicts = [Verdict(name, "unicycle", 1.0, 1.0, 0, 0, "") for name in ("plain", "red\x1b[31m", "tab\tbed")]
    lines = diff_table(verdicts, {}).splitlines()
    assert len({len(line) for line in lines}) == 1, lines  # every column where the header puts it
    assert lines[3].startswith("red\\x1b[31m ") and lines[4].startswith("tab\\tbed ")


@pytest.mark.parametrize("action", ["update", "check"])
def test_a_baselines_path_that_is_a_file_is_refused_before_anything_flies(suite_copy, action):
    started = time.monotonic()
    code, out, err = cli("baseline", action, "--scenarios", suite_copy, "--baselines", suite_copy / "head_on.toml", "--workers", "1")
    assert code == 2 and out == ""
    assert err == f"--baselines: {suite_copy / 'head_on.toml'}: {suite_copy / 'head_on.toml'} is a file; expected a folder\n"
    code, _, err = cli("baseline", action, "--scenarios", suite_copy, "--baselines", suite_copy / "head_on.toml" / "b", "--workers", "1")
    assert code == 2 and f"{suite_copy / 'head_on.toml'} is a file; expected a folder" in err
    assert time.monotonic() - started < 10.0  # checked, not flown (the suite flies for longer)


def test_a_junit_path_below_a_file_is_refused_before_anything_flies(suite_copy):
    junit = suite_copy / "head_on.toml" / "j.xml"
    started = time.monotonic()
    code, out, err = cli("baseline", "check", "--scenarios", suite_copy, "--junit", junit, "--workers", "1")
    assert code == 2 and out == ""
    assert err == f"--junit: {junit}: {suite_copy / 'head_on.toml'} is a file; expected a file in a folder\n"
    code, _, err = cli("baseline", "check", "--scenarios", suite_copy, "--junit", suite_copy, "--workers", "1")
    assert code == 2 and err == f"--junit: {suite_copy}: a folder; expected a file to write\n"
    assert time.monotonic() - started < 10.0  # checked, not flown


def test_a_damaged_baseline_is_bad_input_naming_the_file_and_key(suite_copy):
    path = suite_copy / "baselines" / "head_on.json"
    record = _baseline(suite_copy, "head_on")
    record["unicycle"]["intrusions"] = "0"
    path.write_text(json.dumps(record))
    code, out, err = cli("baseline", "check", "--scenarios", suite_copy)
    assert code == 2 and out == ""
    assert err == f'{path}: unicycle.intrusions: got "0"; expected an integer (re-record it with harness baseline update)\n'
    path.write_text("{")
    code, _, err = cli("baseline", "check", "--scenarios", suite_copy)
    assert code == 2 and err.startswith(f"{path}: not valid JSON")


# -- update -----------------------------------------------------------------

def test_update_in_one_mode_keeps_the_other_and_records_the_same_numbers(suite_copy):
    before = _baseline(suite_copy, "head_on")
    code, out, err = cli("baseline", "update", "--scenarios", suite_copy, "--scenario", "head_on", "--mode", "unicycle", "--workers", "1")
    assert code == 0, err
    assert out == f"wrote {suite_copy / 'baselines' / 'head_on.json'}\n"
    assert _baseline(suite_copy, "head_on") == before  # 6dof kept as recorded; unicycle re-flown bit for bit


def test_update_refuses_junit_and_overrides(suite_copy):
    code, _, err = cli("baseline", "update", "--scenarios", suite_copy, "--junit", "x.xml")
    assert code == 2 and "--junit" in err and "only with check" in err
    code, _, err = cli("baseline", "update", "--scenarios", suite_copy, "--set", "law.Ra_m=2")
    assert code == 2 and "no overrides for update" in err


# -- JUnit XML --------------------------------------------------------------

def test_junit_xml_escapes_what_xml_cannot_hold():
    nasty = "a\x00b\x1b[31mc\x0cd\x7fe & <f> \"g\""
    xml = junit_xml("suite", [
        JunitCase("suite.x", nasty, 1.5, "suite/x.toml", failure=nasty, detail=f"row 1\n{nasty}\nrow 3"),
        JunitCase("suite.y", "6dof", 0.25, "suite/y.toml", failure="could not fly", error=True),
        JunitCase("suite.z", "unicycle", 2.0, "suite/z.toml", output="ok"),
    ])
    root = ET.fromstring(xml.encode("utf-8"))
    suite = root.find("testsuite")
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors"), suite.get("time")) == ("3", "1", "1", "3.750")
    escaped = 'a\\x00b\\x1b[31mc\\x0cd\\x7fe & <f> "g"'
    x, y, _ = suite.iter("testcase")
    assert x.get("name") == escaped and x.find("failure").get("message") == escaped
    assert x.find("failure").text.splitlines() == ["row 1", escaped, "row 3"]  # newlines kept in the text
    assert y.find("error").get("message") == "could not fly"


# -- the pytest plugin ------------------------------------------------------

def _pytest(cwd, *args):
    """pytest in a process of its own, started in ``cwd`` (no ini file: pytest's defaults)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}  # not this session's worker settings
    env["PYTHONPATH"] = str(ROOT)
    cmd = [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q", *map(str, args)]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def test_the_plugin_is_registered_by_its_entry_point():
    assert any(e.value == "harness.pytest_plugin" for e in entry_points(group="pytest11")), "reinstall: pip install -e ."


def test_the_plugin_costs_nothing_without_its_option(tmp_path):
    (tmp_path / "test_plain.py").write_text(
        "import sys\n"
        "def test_plain(request):\n"
        "    assert request.config.pluginmanager.get_plugin('harness') is not None  # loaded\n"
        "    assert request.config.pluginmanager.get_plugin('harness-suite') is None  # and inert\n"
        "    heavy = [m for m in sys.modules if m.split('.')[0] in ('numpy', 'jsbsim', 'aircraft') or m.startswith('harness.')]\n"
        "    assert heavy == [m for m in heavy if m == 'harness.pytest_plugin'], heavy\n"
    )
    r = _pytest(tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "1 passed" in r.stdout


def test_the_plugin_collects_one_item_per_scenario_and_mode(suite_copy):
    r = _pytest(suite_copy.parent, "--harness-suite", "suite", "--co")
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.splitlines()[:3] == ITEMS
    r = _pytest(suite_copy.parent, "--harness-suite", "suite", "--co", "-k", "head_on and not 6dof")
    assert r.stdout.splitlines()[:1] == ["suite/head_on.toml::unicycle"] and "1/3 tests collected (2 deselected)" in r.stdout
    r = _pytest(suite_copy.parent, "--harness-suite", "suite", "--co", "--harness-mode", "6dof")
    assert r.stdout.splitlines()[:2] == ["suite/head_on.toml::6dof", ""]


def test_the_plugin_passes_a_good_suite(suite_copy):
    r = _pytest(suite_copy.parent, "--harness-suite", "suite")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "3 passed" in r.stdout


def test_the_plugin_fails_a_changed_margin_with_the_diff_table_also_on_two_workers(suite_copy):
    record = _baseline(suite_copy, "head_on")
    record["6dof"]["min_margin_m"] *= 1.05  # the aircraft now keep 4.8 % less than recorded
    (suite_copy / "baselines" / "head_on.json").write_text(json.dumps(record))
    (suite_copy / "baselines" / "crossing.json").unlink()
    verdict = f"FAIL: margin dropped by {100 * 0.05 / 1.05:.1f} % (tolerance 1 %)"
    record_it = "FAIL: no baseline: record it with harness baseline update --scenarios suite --baselines suite/baselines --scenario crossing --mode unicycle"
    outcomes = []
    for workers in ([], ["-n", "2"]):
        r = _pytest(suite_copy.parent, "--harness-suite", "suite", *workers)
        assert r.returncode == 1, r.stdout + r.stderr
        assert verdict in r.stdout and record_it in r.stdout
        assert "scenario  mode  baseline margin m  margin m  change m" in r.stdout  # the diff table's header
        assert "fly it: harness run suite/head_on.toml --mode 6dof --no-record" in r.stdout
        outcomes.append(sorted(line.split(" - ")[0] for line in r.stdout.splitlines() if line.startswith("FAILED")))
        assert "2 failed, 1 passed" in r.stdout.splitlines()[-1]
        # each failure headed by its scenario and mode, not by the mode alone
        assert re.search(r"^_+ head_on::6dof _+$", r.stdout, re.MULTILINE) and re.search(r"^_+ crossing::unicycle _+$", r.stdout, re.MULTILINE), r.stdout
    assert outcomes == [["FAILED suite/crossing.toml::unicycle", "FAILED suite/head_on.toml::6dof"]] * 2


def test_the_plugin_refuses_an_empty_suite_naming_it(tmp_path):
    (tmp_path / "empty").mkdir()
    r = _pytest(tmp_path, "--harness-suite", "empty")
    assert r.returncode == 4  # pytest's usage error
    assert "ERROR: empty: no scenario files (*.toml) directly in this folder" in r.stderr


# -- aircraft kept outside the suite ------------------------------------------

# The head-on flown by "wing", a profile found only on --aircraft-path (the Aerosonde under another name).
WING_HEAD_ON = derived(HEAD_ON, ("[agent_defaults]", '[agent_defaults]\naircraft = "wing"'), ("[expect]", '[expect]\nmodes = ["unicycle"]'))


@pytest.fixture
def wing_suite(tmp_path):
    (tmp_path / "suite").mkdir()
    (tmp_path / "suite" / "head_on.toml").write_text(WING_HEAD_ON)
    (tmp_path / "airframes" / "profiles").mkdir(parents=True)
    profile = (ROOT / "aircraft" / "profiles" / "aerosonde.toml").read_text()
    (tmp_path / "airframes" / "profiles" / "wing.toml").write_text(derived(profile, ('\nname = "aerosonde"', '\nname = "wing"')))
    return tmp_path


def test_a_suite_whose_aircraft_are_on_the_aircraft_path_is_recorded_and_checked(wing_suite, monkeypatch):
    monkeypatch.chdir(wing_suite)
    code, _, err = cli("baseline", "update", "--scenarios", "suite", "--workers", "1")
    assert code == 2 and 'agent_defaults.aircraft: got "wing"' in err  # not found without it
    code, out, err = cli("baseline", "update", "--scenarios", "suite", "--workers", "1", "--aircraft-path", "airframes")
    assert code == 0, err
    assert out == "wrote suite/baselines/head_on.json\n"
    assert _baseline(wing_suite / "suite", "head_on")["unicycle"]["status"] == "completed"
    code, out, err = cli("baseline", "check", "--scenarios", "suite", "--workers", "1", "--aircraft-path", "airframes")
    assert code == 0, out + err
    assert out.splitlines()[-1] == "baseline check: 1 of 1 hold"
    # what a failure prints to fly it, or to record it, names the directory too
    code, out, _ = cli("baseline", "check", "--scenarios", "suite", "--workers", "1", "--aircraft-path", "airframes", "--set", "law.Ra_m=2", "--junit", "j.xml")
    assert code == 1 and "FAIL: margin dropped by" in out
    assert "fly it: harness run suite/head_on.toml --mode unicycle --no-record --aircraft-path airframes --set law.Ra_m=2" in (wing_suite / "j.xml").read_text()
    code, out, _ = cli("baseline", "check", "--scenarios", "suite", "--baselines", "none", "--workers", "1", "--aircraft-path", "airframes")
    assert code == 1
    assert "record it with harness baseline update --aircraft-path airframes --scenarios suite --baselines none --scenario head_on --mode unicycle" in out


def test_the_plugin_finds_a_suites_aircraft_on_its_aircraft_path(wing_suite):
    assert cli("baseline", "update", "--scenarios", wing_suite / "suite", "--workers", "1", "--aircraft-path", wing_suite / "airframes")[0] == 0
    r = _pytest(wing_suite, "--harness-suite", "suite", "--harness-aircraft-path", "airframes")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "1 passed" in r.stdout
    r = _pytest(wing_suite, "--harness-suite", "suite")
    assert r.returncode == 4 and 'suite/head_on.toml: agent_defaults.aircraft: got "wing"' in r.stderr  # a usage error without it
    r = _pytest(wing_suite, "--harness-suite", "suite", "--harness-aircraft-path", "nowhere")
    assert r.returncode == 4 and "--harness-aircraft-path: nowhere: not a directory" in r.stderr
    # a failure's commands name the directory, as given
    (wing_suite / "suite" / "baselines" / "head_on.json").unlink()
    r = _pytest(wing_suite, "--harness-suite", "suite", "--harness-aircraft-path", "airframes")
    assert r.returncode == 1
    assert "record it with harness baseline update --aircraft-path airframes --scenarios suite --baselines suite/baselines --scenario head_on --mode unicycle" in r.stdout

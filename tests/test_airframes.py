"""``harness aircraft new``: trim scans, proposed profiles, designed and checked gains, on real JSBSim models.

The scans here are coarse (10 m/s steps where the default is 5 m/s, over the range the
model can fly) to keep each command to a few seconds of trims; the design and its checks
are the full ones (about 10 s per model). A written profile is then used as it is: flown
by a scenario beside it and judged again by ``harness gains``.
"""

import contextlib
import io
import json
import re
import shutil
import tomllib

import pytest

from aircraft.jsbsim_fleet import JSBSimModel, SetupError
from aircraft.linear_model import DesignPoint, trimmed_fleet
from harness.airframes.command import aircraft_new
from harness.airframes.models import locate_model
from harness.airframes.propose import propose
from harness.airframes.trim_scan import scan_speeds, trim_at, trim_scan
from harness.config.profiles import MODEL_DIR, PROFILE_DIR, load_profile_file
from harness.config.schema import ConfigError
from harness.config.search import ENV_VAR, PACKAGE_DIR, model_file, search_path

from conftest import SCENARIOS, cli, harness_process

MODEL = "c172p"  # passes with the proposed defaults; c172x, J3Cub and f16 do not (docs/adding-an-aircraft.md)
NAME = "mycessna"  # the written profile's name: not the model's, so that the two cannot be confused
COARSE = "20:80:10"  # 20-80 m/s: both edges of the c172p's band at 1000 m (30-65 m/s) and beyond


def _files(root):
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*"))


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("new")
    code, stdout, stderr = cli("aircraft", "new", MODEL, "--name", NAME, "--out", out, "--speeds", COARSE)
    return out, code, stdout, stderr


def test_a_bundled_model_gets_a_profile_whose_gains_pass(written):
    out, code, stdout, stderr = written
    assert code == 0, stderr
    path = out / "profiles" / f"{NAME}.toml"
    assert f"profile written to {path}" in stdout
    assert f"{MODEL} (bundled: {model_file(JSBSimModel(MODEL))})" in stdout  # JSBSim's own c172p: nothing on the path is named so
    profile = load_profile_file(path)
    assert profile.name == NAME and profile.model.jsbsim_name == MODEL and profile.model.source == "bundled"
    e = profile.envelope
    assert 30.0 <= e.v_min_mps < e.cruise_mps < e.v_max_mps <= 65.0  # inside the trimmable band the scan found
    # the gains report as `harness gains` writes it, and the trim table beside it
    report = out / "gains" / NAME
    assert {"report.md", "bode.png", "steps.png", "linear_vs_jsbsim.png", "trim_scan.md"} <= {p.name for p in report.iterdir()}
    assert "Result: **PASS**" in (report / "report.md").read_text()
    # `harness gains` finds the written profile by name with OUT on the path and judges its gains again
    code, gains_out, gains_err = cli("gains", NAME, "--aircraft-path", out, "--out", out / "judged")
    assert code == 0, gains_out + gains_err
    assert "Result: **PASS**" in (out / "judged" / NAME / "report.md").read_text()


def test_the_written_profile_flies_a_scenario_beside_it(written):
    # the shipped head-on scenario (paper units, as every shipped scenario) with both agents
    # flying the written profile, cut to 5 paper seconds (about 16 s of flight at the c172p's
    # time scale, radius / cruise = 165 m / 50 m/s): enough to trim, engage and take law steps
    out = written[0]
    text = (SCENARIOS / "paper_head_on.toml").read_text().split("\n[expect]")[0]  # its arrival time is the full 150 s flight
    text = text.replace('name = "paper_head_on"', f'name = "{NAME}_head_on"').replace("duration_s = 150.0", "duration_s = 5.0")
    text = text.replace("[agent_defaults]\n", f'[agent_defaults]\naircraft = "{NAME}"\n') + '\n[sixdof]\nunits = "paper"\n'
    scenario = out / "scenario.toml"
    scenario.write_text(text)
    code, stdout, stderr = cli("run", scenario, "--mode", "6dof", "--no-record", "--out", out / "runs")
    assert code == 0, stdout + stderr
    summary = json.loads((out / "runs" / f"{NAME}_head_on" / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["scenario"]["simulation"]["duration_s"] == 5.0 and summary["scenario"]["sixdof"]["units"] == "paper"
    assert [a["aircraft"] for a in summary["scenario"]["agents"]] == [NAME, NAME]
    record = summary["aircraft"][NAME]
    assert record["file"] == str((out / "profiles" / f"{NAME}.toml").resolve())  # the scenario's folder is searched first
    assert record["model_file"] == str(model_file(JSBSimModel(MODEL)).resolve())
    file = tomllib.loads((out / "profiles" / f"{NAME}.toml").read_text())
    for section in ("model", "envelope", "defaults", "gains"):
        assert record["profile"][section] == file[section], section  # flown as written: no overrides


def test_a_model_on_the_aircraft_path_is_written_as_source_path(tmp_path):
    # a copy of the package's model folder (the Aerosonde) on --aircraft-path, scanned 10-40 m/s
    # in 2 m/s steps (its band at 1000 m starts at 18 m/s). Its proposed 45 m radius (15 x its
    # 2.9 m span) fails the law's time scale (turn-rate loop under 3x the law's bandwidth, need
    # 5x); the radius the command then suggests, 80 m, passes.
    tmp_path = tmp_path.resolve()  # as the search path holds it
    path_dir, out = tmp_path / "path", tmp_path / "out"
    shutil.copytree(MODEL_DIR, path_dir / "models")
    copied = path_dir / "models" / "aircraft" / "aerosonde" / "aerosonde.xml"
    code, stdout, stderr = cli(
        "aircraft", "new", "aerosonde", "--aircraft-path", path_dir, "--name", "mysonde", "--out", out,
        "--speeds", "10:40:2", "--set", "defaults.collision_radius_m=80",
    )
    assert code == 0, stdout + stderr
    assert f"aerosonde (path: {copied})" in stdout  # the copy, found before the package's own
    assert f"keep {path_dir} on --aircraft-path" in stdout  # runs need it on their path too
    written = out / "profiles" / "mysonde.toml"
    assert tomllib.loads(written.read_text())["model"] == {"jsbsim_name": "aerosonde", "source": "path"}
    profile = load_profile_file(written, search_path(None, [path_dir]))
    assert model_file(profile.jsbsim_model()) == copied
    assert _files(out / "profiles") == ["mysonde.toml"]


def test_the_model_search_is_the_aircraft_path_then_the_package_then_jsbsim(tmp_path, monkeypatch):
    tmp_path = tmp_path.resolve()  # as the search path holds it
    monkeypatch.delenv(ENV_VAR, raising=False)
    model, source, dirs = locate_model("aerosonde", (), "test")
    assert (source, model.aircraft_dir) == ("path", PACKAGE_DIR / "models" / "aircraft")  # the package's own model is on the path
    assert dirs == (PACKAGE_DIR,)  # no scenario, so no scenario folder (and not the working directory)
    model, source, _ = locate_model(MODEL, (), "test")
    assert (source, model) == ("bundled", JSBSimModel(MODEL))
    # a model of the same name on the path comes before the bundled one; --aircraft-path before the environment
    first, second = tmp_path / "first", tmp_path / "second"
    for d in (first, second):
        (d / "models" / "aircraft" / MODEL).mkdir(parents=True)
        shutil.copy(model_file(JSBSimModel(MODEL)), d / "models" / "aircraft" / MODEL)
    monkeypatch.setenv(ENV_VAR, str(second))
    assert locate_model(MODEL, (), "test")[:2] == (JSBSimModel(MODEL, second / "models" / "aircraft", second / "models" / "engine"), "path")
    assert locate_model(MODEL, (first,), "test")[0].aircraft_dir == first / "models" / "aircraft"
    with pytest.raises(ConfigError) as caught:
        locate_model("c172", (first,), "test")
    said = str(caught.value)
    assert f"{first}" in said and f"{second}" in said and str(PACKAGE_DIR) in said  # every directory searched
    assert 'did you mean "c172p"?' in said and "bundled with JSBSim" in said


def test_the_profile_keeps_the_shipped_layout_and_says_where_each_number_came_from(written):
    out, code, _, _ = written
    text = (out / "profiles" / f"{NAME}.toml").read_text()
    tables = re.findall(r"^\[(\w+)\]", text, flags=re.M)
    assert tables == ["model", "envelope", "defaults", "limits", "gains", "design"]  # c172p.toml's order
    shipped = tomllib.loads((PROFILE_DIR / "c172p.toml").read_text())
    written_table = tomllib.loads(text)
    for section in tables:
        assert list(written_table[section]) == list(shipped[section]), section  # same keys, same order
    for section in ("envelope", "defaults", "limits", "design"):
        body = text.split(f"\n[{section}]")[1].split("\n[")[0]
        values = [line for line in body.splitlines() if "=" in line]
        assert values and all("  # " in line for line in values), section
    assert "lowest trimmable" in text and "wingspan" in text


def test_the_trim_table_covers_the_band(written):
    out, _, stdout, _ = written
    table = (out / "gains" / NAME / "trim_scan.md").read_text()
    rows = [line.split(" | ") for line in table.splitlines() if re.match(r"\| \d", line)]
    assert [float(r[0].strip("| ")) for r in rows] == list(scan_speeds(20, 80, 10))
    trims = {float(r[0].strip("| ")): r[1] for r in rows}
    assert trims[20.0] == "fails" and trims[80.0] == "fails"  # below and above the band: both edges found
    assert all(trims[v] == "trims" for v in (30.0, 40.0, 50.0, 60.0))
    assert "trimmable band: 30-60 m/s" in stdout
    failed = [r for r in rows if r[1] == "fails"]
    assert all("trimmable" in r[-1] for r in failed)  # JSBSim's own complaint, in the table


def test_a_trim_complaint_lands_in_the_result_not_on_the_console(capfd):
    result, _ = trim_at(JSBSimModel(MODEL), 150.0, 1000.0)
    printed = capfd.readouterr()
    assert not result.trimmed and "doesn't appear to be trimmable" in result.complaint
    assert "trimmable" not in printed.out and "trimmable" not in printed.err


def test_a_trim_complaint_reaches_the_error_when_sys_stderr_is_not_fd_2():
    # a notebook's or a redirect's sys.stderr: JSBSim's logger prints there, past file descriptor 2
    said = io.StringIO()
    with contextlib.redirect_stderr(said), contextlib.redirect_stdout(said):
        with pytest.raises(SetupError) as failed:
            trimmed_fleet(JSBSimModel(MODEL), DesignPoint(150.0, 1000.0), 1.0 / 120.0)
        result, _ = trim_at(JSBSimModel(MODEL), 150.0, 1000.0)
    assert "doesn't appear to be trimmable" in failed.value.complaint and "doesn't appear to be trimmable" in failed.value.cause
    assert not result.trimmed and result.complaint == failed.value.complaint
    assert said.getvalue() == ""


def test_the_proposal_derives_cruise_from_the_band_the_user_sets():
    scan = trim_scan(JSBSimModel(MODEL), 1000.0, scan_speeds(20, 80, 10))  # band 30-60 m/s: v_max 54 m/s proposed
    raised = propose(scan, NAME, "bundled", "test", {"v_min_mps": 42.0})
    env, why = raised.table["envelope"], raised.why
    assert (env["v_min_mps"], env["cruise_mps"], env["v_max_mps"]) == (42.0, 52.5, 54.0)  # 42 / 0.8 = 52.5, above the middle, 48
    assert why["envelope.cruise_mps"].startswith("v_min / 0.8") and why["envelope.v_min_mps"].startswith("set by --set (proposed 40.0: ")
    wide = propose(scan, NAME, "bundled", "test", {"v_min_mps": 36.0, "v_max_mps": 54.0})
    assert wide.table["envelope"]["cruise_mps"] == 45.0 and wide.why["envelope.cruise_mps"] == "middle of the band 36-54 m/s"


def test_a_band_the_paper_s_speeds_scale_out_of_exits_2(tmp_path):
    # v_min 48 in the coarse band 30-60 m/s: cruise would need 48 / 0.8 = 60 m/s, above v_max = 54
    code, _, stderr = cli("aircraft", "new", MODEL, "--out", tmp_path, "--speeds", COARSE, "--set", "envelope.v_min_mps=48")
    assert code == 2 and "Traceback" not in stderr
    assert "envelope.v_min_mps (set by --set): 0.8 x envelope.cruise_mps = 43.2 m/s lies below envelope.v_min_mps = 48 m/s" in stderr
    assert "the paper's Vmax = 1 becomes cruise" in stderr and "at least v_min_mps / 0.8 = 60 m/s (and at most envelope.v_max_mps = 54)" in stderr
    assert _files(tmp_path) == []


def test_an_altitude_within_ground_impact_exits_2(tmp_path):
    for args in (("--altitude", "5"), ("--set", "limits.min_agl_m=1500")):  # 1000 m: the default altitude
        code, _, stderr = cli("aircraft", "new", MODEL, "--out", tmp_path, "--speeds", COARSE, *args)
        assert code == 2 and "--altitude: got " in stderr and "above limits.min_agl_m = " in stderr and "ground impact" in stderr
    assert _files(tmp_path) == []


@pytest.mark.parametrize("sets, says", [
    (("design.roll_bandwith_rad_s=2",), 'did you mean "roll_bandwidth_rad_s"'),
    (("limits.max_load_factor=abc",), 'limits.max_load_factor (set by --set): got "abc"'),
    (("envelope.v_min_mps=60", "envelope.v_max_mps=50"), "envelope.v_min_mps (set by --set): got 60; expected a number <= envelope.v_max_mps = 50"),
    (("envelope.bank_max_deg=80",), "a number < limits.max_bank_deg (75)"),
    (("envelope.v_min_mps=48", "envelope.cruise_mps=50"), "0.8 x envelope.cruise_mps = 40 m/s lies below envelope.v_min_mps = 48 m/s"),
    (("envelope.v_min_mps",), "no '='"),
])
def test_bad_sets_are_refused_before_any_trim(tmp_path, capsys, sets, says):
    asked = []
    with pytest.raises(ConfigError) as bad:
        aircraft_new(MODEL, tmp_path, 1000.0, (), None, "5:400:5", list(sets), progress_of=asked.append)  # the default scan: 80 trims
    assert says in bad.value.render()
    assert asked == [] and capsys.readouterr().out == ""  # no scan started, no table printed
    assert _files(tmp_path) == []


def test_the_scan_reports_speed_against_result():
    scan = trim_scan(JSBSimModel(MODEL), 1000.0, (20.0, 40.0, 100.0))
    r20, r40, r100 = scan.results
    assert not r20.trimmed and not r100.trimmed and r40.trimmed
    assert 0 < r40.throttle < 1 and -5 < r40.alpha_deg < 15  # a c172p at 78 kt: cruise power, a few degrees of alpha
    assert scan.band == (40.0, 40.0)
    assert scan.wingspan_m == pytest.approx(35.8 * 0.3048)  # c172p.xml: <wingspan unit="FT"> 35.8


def test_an_unknown_model_exits_2_listing_where_it_looked(tmp_path):
    (tmp_path / "mine").mkdir()
    result = harness_process("aircraft", "new", "no_such_plane", "--out", tmp_path / "out", "--aircraft-path", tmp_path / "mine")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "MODEL is D/models/aircraft/MODEL/MODEL.xml" in result.stderr
    assert f"{(tmp_path / 'mine').resolve()}, " in result.stderr and str(PACKAGE_DIR) in result.stderr  # every directory searched
    assert "bundled with JSBSim" in result.stderr and '"c172x"' in result.stderr  # the bundled models, listed
    assert _files(tmp_path) == ["mine"]


# above its ceiling JSBSim's trim gives up without a word; the message says so
@pytest.mark.parametrize("how, said", [
    (("--speeds", "150:300:50"), r"150-300 m/s: Sorry, udot doesn't appear to be trimmable"),
    (("--altitude", "29000", "--speeds", "30:60:10"), r"30-60 m/s: the trim did not converge \(JSBSim gave no reason\)"),
])
def test_no_trimmable_speed_exits_2_naming_aircraft_speed_and_complaint(tmp_path, how, said):
    result = harness_process("aircraft", "new", MODEL, "--out", tmp_path, *how)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert f"{MODEL} does not trim level at any speed" in result.stderr
    assert re.search(said, result.stderr)
    assert "Sorry" not in result.stdout.split("JSBSim said")[0]  # only in the table, not loose on the console
    assert _files(tmp_path) == []


def test_a_design_point_that_does_not_trim_exits_2(tmp_path):
    code, _, stderr = cli("aircraft", "new", MODEL, "--out", tmp_path, "--speeds", COARSE, "--set", "envelope.v_max_mps=90")
    assert code == 2
    assert "envelope.v_max_mps (set by --set)" in stderr and "90 m/s" in stderr and "trimmable" in stderr
    assert _files(tmp_path) == []


@pytest.mark.parametrize("args, says", [
    (("--set", "design.roll_bandwith_rad_s=2"), 'did you mean "roll_bandwidth_rad_s"'),
    (("--set", "gains.roll_kp=1"), "the gains are designed"),
    (("--altitude", "-5"), "--altitude"),
    (("--speeds", "60:20:5"), "--speeds"),
    (("--name", "bad/name"), "--name"),
    (("--aircraft-path", "no_such_dir"), "no_such_dir: not a directory"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, args, says):
    code, _, stderr = cli("aircraft", "new", MODEL, "--out", tmp_path, "--speeds", COARSE, *args)
    assert code == 2 and says in stderr
    assert _files(tmp_path) == []


def test_gains_that_fail_their_checks_exit_1_with_a_retry_and_no_profile(tmp_path):
    # a roll bandwidth of 12 rad/s is far past what the c172p's bank loop holds with 45 deg of margin
    code, stdout, stderr = cli("aircraft", "new", MODEL, "--out", tmp_path, "--speeds", COARSE, "--set", "design.roll_bandwidth_rad_s=12")
    assert code == 1
    assert "no profile written" in stderr
    assert re.search(r"(roll|turn rate) loop margins fail at \d+ m/s", stderr)
    # the retry keeps the user's flags and --set and adds the suggested change
    assert f"try: harness aircraft new {MODEL} --out {tmp_path} --speeds {COARSE} --set=design.roll_bandwidth_rad_s=" in stderr
    assert not (tmp_path / "profiles").exists()
    assert "Result: **FAIL**" in (tmp_path / "gains" / MODEL / "report.md").read_text()  # the report says what failed


def test_an_existing_profile_is_not_replaced_without_force(written):
    out, _, _, _ = written
    path = out / "profiles" / f"{NAME}.toml"
    before = path.read_text()
    code, _, stderr = cli("aircraft", "new", MODEL, "--name", NAME, "--out", out, "--speeds", COARSE)
    assert code == 2 and "--force" in stderr
    assert path.read_text() == before

"""``harness aircraft new``: trim scans, proposed profiles, designed and checked gains, on real JSBSim models.

The scans here are coarse (10 m/s steps where the default is 5 m/s, over the range the
model can fly) to keep each command to a few seconds of trims; the design and its checks
are the full ones (about 10 s per model).
"""

import re
import tomllib
import warnings

import pytest

from aircraft.jsbsim_fleet import JSBSimModel
from harness.airframes.trim_scan import scan_speeds, trim_at, trim_scan
from harness.config.profiles import PROFILE_DIR, load_profile_file
from harness.gains.analysis import analyse

from conftest import cli, harness_process

MODEL = "c172p"  # passes with the proposed defaults; c172x, J3Cub and f16 do not (docs/adding-an-aircraft.md)
COARSE = "20:80:10"  # 20-80 m/s: both edges of the c172p's band at 1000 m (30-65 m/s) and beyond


def _files(root):
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*"))


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("new")
    code, stdout, stderr = cli("aircraft", "new", MODEL, "--out", out, "--speeds", COARSE)
    return out, code, stdout, stderr


def test_a_bundled_model_gets_a_profile_whose_gains_pass(written):
    out, code, stdout, stderr = written
    assert code == 0, stderr
    path = out / "profiles" / f"{MODEL}.toml"
    assert f"profile written to {path}" in stdout
    profile = load_profile_file(path)
    assert profile.model.jsbsim_name == MODEL and profile.model.source == "bundled"
    e = profile.envelope
    assert 30.0 <= e.v_min_mps < e.cruise_mps < e.v_max_mps <= 65.0  # inside the trimmable band the scan found
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's notes on discrete-time margins
        analysis = analyse(profile)
    assert analysis.passed, analysis.failures()
    # the gains report as `harness gains` writes it, and the trim table beside it
    report = out / "gains" / MODEL
    assert {"report.md", "bode.png", "steps.png", "linear_vs_jsbsim.png", "trim_scan.md"} <= {p.name for p in report.iterdir()}
    assert "Result: **PASS**" in (report / "report.md").read_text()


def test_the_profile_keeps_the_shipped_layout_and_says_where_each_number_came_from(written):
    out, code, _, _ = written
    text = (out / "profiles" / f"{MODEL}.toml").read_text()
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
    table = (out / "gains" / MODEL / "trim_scan.md").read_text()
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


def test_the_scan_reports_speed_against_result():
    scan = trim_scan(JSBSimModel(MODEL), 1000.0, (20.0, 40.0, 100.0))
    r20, r40, r100 = scan.results
    assert not r20.trimmed and not r100.trimmed and r40.trimmed
    assert 0 < r40.throttle < 1 and -5 < r40.alpha_deg < 15  # a c172p at 78 kt: cruise power, a few degrees of alpha
    assert scan.band == (40.0, 40.0)
    assert scan.wingspan_m == pytest.approx(35.8 * 0.3048)  # c172p.xml: <wingspan unit="FT"> 35.8


def test_an_unknown_model_exits_2_listing_where_it_looked(tmp_path):
    result = harness_process("aircraft", "new", "no_such_plane", "--out", tmp_path, "--aircraft-path", tmp_path / "mine")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert str(tmp_path / "mine" / "models" / "aircraft" / "no_such_plane" / "no_such_plane.xml") in result.stderr
    assert "bundled" in result.stderr and "c172x" in result.stderr  # the bundled models, listed
    assert _files(tmp_path) == []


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
    path = out / "profiles" / f"{MODEL}.toml"
    before = path.read_text()
    code, _, stderr = cli("aircraft", "new", MODEL, "--out", out, "--speeds", COARSE)
    assert code == 2 and "--force" in stderr
    assert path.read_text() == before

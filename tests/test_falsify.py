"""harness falsify: the optimizer on a planted minimum, the search on the turn-rate-limited
counterexample, resume and workers, the files it writes read back, bad input."""

import csv
import json
import math
import shutil
import signal
import time
import tomllib

import numpy as np
import pytest

from conftest import CROSSING, FAST, REGRESSION, ROOT, cli, harness_popen, verify_rrd
from harness.campaigns.executors import LocalExecutor, run_one
from harness.config.schema import ConfigError
from harness.search.falsify import load_falsification, run_falsification
from harness.search.optimizer import _told, search
from harness.search.report import history_csv
from harness.search.scenario_file import render_toml
from harness.search.space import parse_over

# --- the optimizer, on cheap synthetic objectives (nothing flown) ---------------------

PLANTED = np.array([0.85, 0.12, 0.7])  # the well's centre, in fractions of the box: far from its centre
WELL_RADIUS = 0.02  # fraction of the box: a uniform sample lands within it with probability ~3e-5
BOX = ["x=-10.0:10.0", "y=0.0:1.0", "z=100.0:200.0"]


def _fractions(point) -> np.ndarray:
    v = dict(point)
    return np.array([(v["x"] + 10) / 20, v["y"], (v["z"] - 100) / 100])


def planted(points):
    """A broad bowl (distance to the well) with a narrow well at PLANTED: minimum -1 there."""
    out = []
    for p in points:
        r = float(np.linalg.norm(_fractions(p) - PLANTED))
        out.append(r - math.exp(-((r / WELL_RADIUS) ** 2)))
    return out


def test_cmaes_finds_a_planted_minimum_random_sampling_does_not():
    space = parse_over(BOX)
    for seed in range(4):
        cma = search(planted, space, 300, "cmaes", seed)
        rnd = search(planted, space, 300, "random", seed)
        assert len(cma.evaluations) == len(rnd.evaluations) == 300
        # inside the well (its value is below -0.5 only within 0.8 radii of the centre)
        assert cma.best.objective < -0.5, (seed, cma.best)
        assert float(np.linalg.norm(_fractions(cma.best.point) - PLANTED)) < WELL_RADIUS
        # random sampling at the same budget does not land in the well
        assert float(np.linalg.norm(_fractions(rnd.best.point) - PLANTED)) > WELL_RADIUS, (seed, rnd.best)
        assert rnd.best.objective > -0.5 > cma.best.objective


def test_searches_are_seeded_prefix_consistent_and_ignore_numpys_global_generator():
    space = parse_over(BOX)
    for method in ("cmaes", "random"):
        np.random.seed(1)
        full = search(planted, space, 60, method, 3)
        np.random.seed(2)  # pycma's integer handling draws from the global generator: it is given its own state
        cut = search(planted, space, 27, method, 3)  # a budget inside a generation
        assert cut.evaluations == full.evaluations[:27]
        assert search(planted, space, 60, method, 4).evaluations != full.evaluations


def test_integer_keys_take_integers_within_their_bounds():
    space = parse_over(["n=-3:5", "x=0.0:1.0"])
    assert [d.integer for d in space.dims] == [True, False]

    def objective(points):
        return [abs(dict(p)["n"] - 4) + (dict(p)["x"] - 0.3) ** 2 for p in points]

    for method in ("cmaes", "random"):
        res = search(objective, space, 120, method, 0)
        values = [dict(e.point)["n"] for e in res.evaluations]
        assert all(isinstance(v, int) and -3 <= v <= 5 for v in values)
        assert dict(res.best.point)["n"] == 4
    rnd = search(objective, space, 120, "random", 0)
    assert {dict(e.point)["n"] for e in rnd.evaluations} == set(range(-3, 6))  # 120 draws over 9 values: each drawn


def test_a_single_key_is_searched_too():
    space = parse_over(["x=-1.0:3.0"])
    for method in ("cmaes", "random"):
        res = search(lambda points: [(dict(p)["x"] - 2.2) ** 2 for p in points], space, 60, method, 0)
        assert all(len(e.point) == 1 for e in res.evaluations)
        assert abs(dict(res.best.point)["x"] - 2.2) < 0.05  # 60 runs on a 4-wide line: either method lands this close
    cma, rnd = (search(lambda points: [(dict(p)["x"] - 2.2) ** 2 for p in points], space, 60, m, 0) for m in ("cmaes", "random"))
    assert cma.best.objective < rnd.best.objective  # CMA-ES converges on a parabola; uniform draws only sample it


def test_a_point_without_a_value_is_never_the_best_and_the_search_goes_on():
    space = parse_over(BOX)

    def holed(points):  # NaN (a run in error) in a block around the box's centre, where the search starts
        return [math.nan if 0.35 < _fractions(p)[0] < 0.65 and _fractions(p)[1] > 0.4 else v for p, v in zip(points, planted(points))]

    res = search(holed, space, 300, "cmaes", 0)
    assert any(math.isnan(e.objective) for e in res.evaluations)
    assert not math.isnan(res.best.objective) and res.best.objective < -0.5


def test_no_pair_within_reach_is_ranked_after_every_margin_and_before_no_value():
    # what CMA-ES is told: finite values as they are, +inf above them, NaN above +inf (as before where there is no +inf)
    assert _told([0.5, math.inf, math.nan, -1.0]) == [0.5, 1.5, 2.5, -1.0]
    assert _told([0.5, math.nan, -1.0]) == [0.5, 1.5, -1.0]
    assert _told([math.inf, math.nan]) == [1.0, 2.0]
    space = parse_over(BOX)

    def far(points):  # +inf (no pair came near) over most of the box, NaN in a band, the planted well inside the finite part
        out = []
        for p, v in zip(points, planted(points)):
            x = _fractions(p)[0]
            out.append(math.nan if 0.3 < x < 0.4 else v if x > 0.6 else math.inf)
        return out

    res = search(far, space, 300, "cmaes", 0)
    values = [e.objective for e in res.evaluations]
    assert math.inf in values and any(math.isnan(v) for v in values)
    assert math.isfinite(res.best.objective) and res.best.objective < -0.5  # found the well past the +inf plateau
    everywhere = search(lambda points: [math.inf] * len(points), space, 12, "cmaes", 0)
    assert everywhere.best.objective == math.inf and everywhere.best.index == 0  # a value: the best of a flat +inf search


@pytest.mark.parametrize("over, expected", [
    (["angle"], "KEY=LOW:HIGH"),
    (["law.K_per_s=1:x"], "two finite numbers"),
    (["law.K_per_s=2.0:1.0"], "LOW < HIGH"),
    (["law.K_per_s=1.0:1.0"], "LOW < HIGH"),
    (["law..K=1:2"], "scenario key path"),
    (["law.K_per_s=0.1:1.0", "law.K_per_s=0.2:1.0"], "each key once"),
    ([], "at least one"),
])
def test_parse_over_names_what_is_wrong(over, expected):
    with pytest.raises(ConfigError) as exc:
        parse_over(over)
    assert "--over" in exc.value.render() and expected in exc.value.render()


def test_scenario_tables_are_written_back_as_toml_that_reads_the_same():
    files = [*ROOT.glob("scenarios/*.toml"), *ROOT.glob("scenarios/encounters/*.toml"), *ROOT.glob("tests/regressions/*.toml")]
    assert len(files) > 10
    for path in files:
        table = tomllib.loads(path.read_text())
        assert tomllib.loads(render_toml(table, ["a header", "with a command: harness run 'x y'"])) == table, path
    # what the shipped files do not hold: strings TOML wants escaped or JSON's ASCII form would break (a character beyond
    # the Basic Multilingual Plane, DEL, quotes, a backslash, a tab), inline tables in arrays, floats at their extremes
    odd = {
        "name": "q\"b\\s\tt\x7fdel \U0001F6E9 \u00e9", "weird key.x": [1, 2.5, {"in line": "\x7f", "n": [True, -0.0]}],
        "t": {"f": 5e-324, "g": 1.7976931348623157e308, "h": 0.1 + 0.2, "i": math.inf, "j": -math.inf},
        "agents": [{"id": "a\U0001F6E9"}, {"id": "b", "waypoints_m": [[1.0, 2.0]]}],
    }
    text = render_toml(odd)
    assert tomllib.loads(text) == odd
    back = tomllib.loads(render_toml({"x": math.nan}))["x"]
    assert math.isnan(back)


# --- the search, flown ------------------------------------------------------------------

# A box around the turn-rate-limited counterexample (15 deg/s, a0 heading 242.757 deg); its
# centre (52.5 deg/s) keeps a margin, so the search has to find the slow-turning corner.
TURN_LIMITED_BOX = ("--over", "agent_defaults.turn_rate_limit_dps=15.0:90.0", "--over", "agents[0].heading_deg=230.0:255.0")


@pytest.fixture(scope="module")
def turn_limited(tmp_path_factory):
    out = tmp_path_factory.mktemp("falsify")
    code, stdout, stderr = cli(
        "falsify", REGRESSION, *TURN_LIMITED_BOX, "--set", FAST[0], "--budget", 48, "--population", 6,
        "--workers", 1, "--seed", 0, "--out", out, "--keep", out / "keep",
    )
    return code, stdout, stderr, out / "falsify" / REGRESSION.stem


def test_the_search_finds_the_turn_limited_intrusion(turn_limited):
    code, stdout, stderr, folder = turn_limited
    assert code == 1, stderr  # a violation found: the requirement does not hold
    assert "found a violation: margin -" in stdout
    doc = json.loads((folder / "falsify.json").read_text())
    assert doc["violation_found"] and doc["best"]["objective"] < 0 and doc["best"]["intrusions"] >= 1
    assert doc["evaluations"] == 48 and doc["runs_flown"] + doc["runs_reused"] >= 1
    assert doc["best"]["values"]["agent_defaults.turn_rate_limit_dps"] < 20  # the slow-turning end of the box


def test_outputs_read_back_and_the_worst_case_flies_alone(turn_limited, tmp_path):
    code, stdout, stderr, folder = turn_limited
    with open(folder / "history.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 48 and [int(r["evaluation"]) for r in rows] == list(range(1, 49))
    assert {"generation", "agent_defaults.turn_rate_limit_dps", "agents[0].heading_deg", "objective", "best_so_far", "status", "intrusions", "command"} <= set(rows[0])
    best_so_far = [float(r["best_so_far"]) for r in rows]
    assert best_so_far == sorted(best_so_far, reverse=True)  # never rises
    doc = json.loads((folder / "falsify.json").read_text())
    assert best_so_far[-1] == doc["best"]["objective"]
    assert (folder / "convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "found a violation" in (folder / "report.md").read_text()
    # the standalone scenario: copied elsewhere, it needs nothing of the base and flies the same run, bit for bit
    alone = tmp_path / "alone.toml"
    shutil.copy(folder / "worst" / "scenario.toml", alone)
    text = alone.read_text()
    assert "Reproduce: harness run" in text and str(REGRESSION.name) not in text.split("# Search:")[0].split("Reproduce:")[1]
    row = run_one(str(alone), "unicycle", ())
    assert row["status"] == "completed" and row["min_margin_m"] == doc["best"]["objective"]
    summary = json.loads((folder / "worst" / "summary.json").read_text())
    assert summary["min_margin_m"] == doc["best"]["objective"]
    assert (folder / "worst" / "timeseries.parquet").is_file()
    assert verify_rrd(folder / "worst" / "recording.rrd") == 0


def test_keep_writes_a_regression_case_that_fails_while_the_law_intrudes(turn_limited):
    from harness.campaigns.baseline import check_case
    from harness.campaigns.suite import Case

    code, stdout, stderr, folder = turn_limited
    kept = folder.parent.parent / "keep" / f"{REGRESSION.stem}.toml"
    table = tomllib.loads(kept.read_text())
    assert table["expect"] == {"modes": ["unicycle"], "max_intrusions": 0}
    assert "margin -" in kept.read_text().splitlines()[0]  # the margin found, in its header comment
    row = run_one(str(kept), "unicycle", ())
    assert row["intrusions"] >= 1 and row["expect_passed"] is False
    verdict, _ = check_case(Case(kept, "unicycle"), kept.parent, kept.parent / "baselines")
    assert not verdict.ok


def _crossing(out, budget, seed=1, method="cmaes"):
    over = ("encounter.angle_deg=20.0:160.0", "encounter.miss_m=0.0:3.0", "law.K_per_s=0.3:1.2")
    return load_falsification(CROSSING, over, "margin", budget, method, seed, 6, "unicycle", FAST, (), out, "crossing")


def test_resumed_and_two_worker_searches_give_the_same_history(tmp_path):
    whole = run_falsification(_crossing(tmp_path / "two", 18), LocalExecutor(2))
    first = run_falsification(_crossing(tmp_path / "cut", 9), LocalExecutor(1))  # cut inside a generation
    assert first.flown == 9
    resumed = run_falsification(_crossing(tmp_path / "cut", 18), LocalExecutor(1))
    assert (resumed.flown, resumed.reused) == (9, 9)  # only the runs the cut search had not flown
    assert resumed.result.evaluations == whole.result.evaluations
    assert history_csv(resumed) == history_csv(whole)
    # an interrupt loses the runs not yet stored: the same search flies exactly those again
    stored = sorted((tmp_path / "cut" / "falsify" / "crossing" / "runs").glob("*.json"))
    for path in stored[:3]:
        path.unlink()
    again = run_falsification(_crossing(tmp_path / "cut", 18), LocalExecutor(1))
    assert again.flown == 3 and history_csv(again) == history_csv(whole)


@pytest.mark.parametrize("args, names", [
    (["--over", "encounter.angle_deg"], ["--over", "KEY=LOW:HIGH"]),
    (["--over", "encounter.angle_deg=90.0:30.0"], ["--over encounter.angle_deg", "LOW < HIGH"]),
    # not a key of the file: caught loading the box, named with its --over
    (["--over", "encounter.nope=1:2"], ["--over encounter.nope=1:2: unknown key", "angle_deg"]),
    # a range the setting refuses: the --over, its range (real: the setting is) and the corner
    (["--over", "encounter.angle_deg=20:200"], ["--over encounter.angle_deg=20.0:200.0: at the corner encounter.angle_deg=200.0 (HIGH): got 200.0"]),
    (["--over", "encounter.angle_deg=0.0:90.0", "--over", "encounter.miss_m=0.5:1.0"],  # a corner whose starts touch
     ["--over encounter.angle_deg=0.0:90.0: at the corner encounter.angle_deg=0.0 (LOW), encounter.miss_m=0.5 (LOW)", "do not touch"]),
    (["--over", "seed=1.5:4"], ["--over seed=1.5:4.0: seed is an integer setting: integer bounds"]),
    (["--over", "encounter.angle_deg=30.0:90.0", "--objective", "nmca"], ["--objective", "nmca", "did you mean \"nmac\""]),
    (["--over", "encounter.angle_deg=30.0:90.0", "--budget", "0"], ["--budget"]),
    (["--over", "encounter.angle_deg=30.0:90.0", "--population", "1"], ["--population"]),
    (["--over", "encounter.angle_deg=30.0:90.0", "--set", "law.K_per_s=-1"], ["law.K_per_s (set by --set): got -1"]),
])
def test_bad_input_is_exit_2_and_writes_nothing(tmp_path, args, names):
    code, stdout, stderr = cli("falsify", CROSSING, *args, "--out", tmp_path / "out", "--workers", 1)
    assert code == 2 and "Traceback" not in stderr, stderr
    for name in names:
        assert name in stderr, (name, stderr)
    if "--over" in " ".join(names) and "--set" not in args:
        assert "set by --set" not in stderr  # a key of the box is the --over's, not a --set's
    assert not (tmp_path / "out").exists()


def test_a_large_fleet_with_no_pair_near_is_no_pair_within_reach_not_an_error(tmp_path):
    # 65 agents (over the dense monitor's 64) spread over a 2-5 km arena for 2 s: no pair comes within the NMAC
    # cylinder's reach, so every completed run's nmac_min_margin_m is empty (None)
    airspace = ROOT / "scenarios" / "encounters" / "random_airspace.toml"
    code, stdout, stderr = cli("falsify", airspace, "--over", "encounter.arena_m=2000.0:5000.0", "--objective", "nmac",
                               "--set", "encounter.n_agents=65", "--set", "simulation.duration_s=2.0", "--set", FAST[0],
                               "--budget", 4, "--population", 4, "--workers", 1, "--out", tmp_path)
    assert code == 0, stderr
    assert "no run observed a pair within reach of the nmac volume" in stdout and "in error" not in stdout
    folder = tmp_path / "falsify" / "random_airspace"
    with open(folder / "history.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["status"], r["objective"]) for r in rows] == [("completed", "inf")] * 4
    doc = json.loads((folder / "falsify.json").read_text())
    assert doc["errors"] == 0 and doc["no_pair_within_reach"] == [1, 2, 3, 4] and doc["violation_found"] is False
    assert doc["best"]["objective"] is None and doc["best"]["status"] == "completed"
    assert "## Runs with no pair within reach" in (folder / "report.md").read_text()


def test_no_violation_is_said_not_to_be_evidence_of_safety_and_kept_as_a_guard(tmp_path):
    # the crossing without a turn-rate limit over wide angles keeps its margin: the paper's guarantee
    code, stdout, stderr = cli("falsify", CROSSING, "--over", "encounter.angle_deg=60:180", "--set", FAST[0],
                               "--budget", 6, "--population", 6, "--workers", 1, "--out", tmp_path, "--keep", tmp_path / "keep")
    assert code == 0, stderr
    assert "no violation found in 6 runs (lowest margin +" in stdout and "not evidence of safety outside the points flown" in stdout
    doc = json.loads((tmp_path / "falsify" / "crossing" / "falsify.json").read_text())
    assert doc["violation_found"] is False and doc["best"]["objective"] > 0
    # the crossing is in paper units (collision radius 1): its margins are printed so, with metres at the Aerosonde's L = 50 m
    lowest = doc["best"]["objective"]
    assert f"lowest margin {lowest:+.3f} paper units (x L = 50 m: " in stdout and "L = 50 m, the collision radius of aerosonde" in stdout
    assert doc["unit"]["name"] == "paper units" and doc["unit"]["length_scale_m"] == 50.0
    assert doc["best"]["objective_m"] == lowest * 50.0
    assert f"{lowest:+.6g} paper units (x L = 50 m:" in (tmp_path / "falsify" / "crossing" / "report.md").read_text()
    assert doc["settings"]["over"][0]["integer"] is False  # written 60:180, a real setting: searched over the reals
    # --keep still keeps the closest case, saying no violation was found; its [expect] is the requirement, which it meets
    kept = tmp_path / "keep" / "crossing.toml"
    text = kept.read_text()
    assert f"kept {kept}: no violation was found" in stdout
    assert text.startswith(f"# Regression case: no violation was found; this is the closest the search came (margin: lowest margin {lowest:+.6g} paper units")
    assert "broke" not in text and "still violates" not in text
    assert tomllib.loads(text)["expect"] == {"modes": ["unicycle"], "max_intrusions": 0}
    row = run_one(str(kept), "unicycle", ())
    assert row["expect_passed"] is True and row["min_margin_m"] == lowest


def test_margins_are_in_the_runs_length_unit():
    from harness.campaigns.points import load_base
    from harness.search.units import length_unit

    paper = length_unit(load_base(CROSSING, "unicycle").prepare(()))
    assert (paper.name, paper.length_scale_m) == ("paper units", 50.0) and paper.axis() == "paper units (L = 50 m)"
    assert paper.text(7.617) == "+7.617 paper units (x L = 50 m: +381 m)"
    for mode, sets in (("unicycle", ('sixdof.units="physical"',)), ("6dof", ())):  # a physical scenario, and aircraft: metres
        unit = length_unit(load_base(CROSSING, mode, sets).prepare(()))
        assert unit.name == "m" and unit.text(0.52) == "+0.520 m" and unit.axis() == "m" and unit.note() is None


def test_a_key_is_real_or_integer_as_its_setting_is(tmp_path):
    f = load_falsification(CROSSING, ["encounter.angle_deg=30:90", "seed=1:9", "encounter.miss_m=0:2"], budget=6)
    assert [(d.key, d.integer, d.low) for d in f.space.dims] == [("encounter.angle_deg", False, 30.0), ("seed", True, 1), ("encounter.miss_m", False, 0.0)]
    assert isinstance(f.space.dims[0].low, float) and isinstance(f.space.dims[1].low, int) and f.notes == ()
    airspace = ROOT / "scenarios" / "encounters" / "random_airspace.toml"
    f = load_falsification(airspace, ["encounter.n_agents=3.0:6.0"], budget=6)  # an integer setting written as reals
    assert (f.space.dims[0].integer, f.space.dims[0].low, f.space.dims[0].high) == (True, 3, 6)
    # a base whose own angle (0: the starts touch) does not load: seed's type cannot be read off it alone, so its
    # bounds as written decide, and a note says so
    base = tmp_path / "touching.toml"
    base.write_text(CROSSING.read_text().replace("angle_deg = 90.0", "angle_deg = 0.0"))
    f = load_falsification(base, ["encounter.angle_deg=30.0:90.0", "seed=1:5"], budget=6)
    assert f.space.dims[1].integer and len(f.notes) == 1 and "--over seed=1:5" in f.notes[0] and "integers 1 to 5" in f.notes[0]


def test_an_interrupted_search_resumes_flying_only_the_rest(tmp_path):
    args = ("falsify", CROSSING, "--over", "encounter.angle_deg=20.0:160.0", "--over", "law.K_per_s=0.3:1.2", "--set", FAST[0],
            "--budget", 12, "--population", 6, "--workers", 1)
    # the numpy specification flies a run in a few tenths of a second, so the interrupt lands mid-search
    proc = harness_popen(*args, "--out", tmp_path, env={"HARNESS_KERNELS": "numpy"})
    runs = tmp_path / "falsify" / "crossing" / "runs"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and len(list(runs.glob("*.json"))) < 3:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "run the same command to resume" in err and "Traceback" not in err
    done = len(list(runs.glob("*.json")))
    assert 3 <= done < 12
    code, out, err = cli(*args, "--out", tmp_path)
    assert code in (0, 1), err
    assert f"runs: {12 - done} flown, {done} read back" in out
    assert cli(*args, "--out", tmp_path / "fresh")[0] == code
    history = (tmp_path / "falsify" / "crossing" / "history.csv").read_text()
    assert history == (tmp_path / "fresh" / "falsify" / "crossing" / "history.csv").read_text()


def test_the_benchmarks_target_is_relative_to_the_spread_of_the_margin():
    from harness.bench import falsify_target

    # 5 % of the way from the best known to the box's median: the same 0.25 below a typical point of +3.0 whether
    # the best is near the requirement's boundary or past it, where 0.05 |best| gave 0.005 and 0.1
    assert falsify_target(-2.0, 3.0) == pytest.approx(-1.75, abs=1e-12)  # tolerance: rounding of 0.05 * 5.0 only
    assert falsify_target(0.1, 3.0) == pytest.approx(0.245, abs=1e-12)
    assert falsify_target(0.0, 3.0) > 0.0  # a best on the boundary still has a target above it


def test_bench_falsify_prints_both_methods_and_their_ratio():
    from harness.bench import bench_falsify

    lines = []
    ratios = bench_falsify(runs=12, repeats=1, cases=("turn_limited_seed6",), out=lines.append)
    text = "\n".join(lines)
    for column in ("best margin: median (range), paper units", "ERT to within 5 %", "ERT to a violation", "CPU s", "wall s"):
        assert column in text
    assert "\n    cmaes " in text and "\n    random " in text and "best known" in text and "m_ref, the median of the random evaluations" in text
    assert "(x L = 50 m: " in text  # the target in metres beside it
    # the ratio's line: a ratio, a bound, or (at this tiny budget) that CMA-ES did not reach the target
    assert "turn_limited_seed6" in ratios and any(line.strip().startswith("runs to within 5 %") for line in lines)


def test_runs_that_diverge_are_listed_with_the_margin_they_reached(tmp_path):
    # a law that commands NaN for one agent once they sense each other: every run ends in a failure
    # (status "failed"); the search keeps the margin each reached and says they diverged
    base = tmp_path / "head_on.toml"
    base.write_text((ROOT / "scenarios" / "paper_head_on.toml").read_text().replace("Ra_m = 4.0\n", ""))
    code, out, err = cli("falsify", base, "--over", "agents[1].heading_deg=260.0:280.0", "--budget", 6, "--workers", 1, "--out", tmp_path, "--set", "law.kind=test_laws:nan_for_the_second_agent")
    assert "Traceback" not in err, err
    assert "6 run(s) diverged" in out, out
    doc = json.loads((tmp_path / "falsify" / "head_on" / "falsify.json").read_text())
    assert len(doc["diverged"]) == 6
    history = list(csv.DictReader(open(tmp_path / "falsify" / "head_on" / "history.csv")))
    assert all(r["status"] == "failed" and float(r["objective"]) > 0 for r in history)  # the margin before the failure: they never met

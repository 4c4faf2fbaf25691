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
from harness.search.optimizer import search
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
    (["--over", "encounter.angel_deg=30.0:90.0"], ["--over", "angel_deg"]),  # not a key of the file: caught loading the box
    (["--over", "encounter.angle_deg=0.0:90.0"], ["--over", "encounter.angle_deg=0", "do not touch"]),  # a corner that does not load
    (["--over", "encounter.angle_deg=30.0:90.0", "--objective", "nmca"], ["--objective", "nmca", "did you mean \"nmac\""]),
    (["--over", "encounter.angle_deg=30.0:90.0", "--budget", "0"], ["--budget"]),
    (["--over", "encounter.angle_deg=30.0:90.0", "--population", "1"], ["--population"]),
    (["--over", "encounter.angle_deg=30.0:90.0", "--set", "law.K_per_s=-1"], ["law.K_per_s", "set by --set"]),
])
def test_bad_input_is_exit_2_and_writes_nothing(tmp_path, args, names):
    code, stdout, stderr = cli("falsify", CROSSING, *args, "--out", tmp_path / "out", "--workers", 1)
    assert code == 2 and "Traceback" not in stderr, stderr
    for name in names:
        assert name in stderr, (name, stderr)
    assert not (tmp_path / "out").exists()


def test_no_violation_is_said_not_to_be_evidence_of_safety(tmp_path):
    # the crossing without a turn-rate limit over wide angles keeps its margin: the paper's guarantee
    code, stdout, stderr = cli("falsify", CROSSING, "--over", "encounter.angle_deg=60.0:180.0", "--set", FAST[0],
                               "--budget", 6, "--population", 6, "--workers", 1, "--out", tmp_path)
    assert code == 0, stderr
    assert "no violation found in 6 runs (lowest margin +" in stdout and "not evidence of safety outside the points flown" in stdout
    doc = json.loads((tmp_path / "falsify" / "crossing" / "falsify.json").read_text())
    assert doc["violation_found"] is False and doc["best"]["objective"] > 0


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


def test_bench_falsify_prints_both_methods_and_their_ratio():
    from harness.bench import bench_falsify

    lines = []
    ratios = bench_falsify(runs=12, repeats=1, cases=("turn_limited_seed6",), out=lines.append)
    text = "\n".join(lines)
    for column in ("best margin: median (range), m", "ERT to within 5 %", "ERT to a violation", "CPU s", "wall s"):
        assert column in text
    assert "\n    cmaes " in text and "\n    random " in text and "best known" in text
    # the ratio's line: a ratio, a bound, or (at this tiny budget) that CMA-ES did not reach the target
    assert "turn_limited_seed6" in ratios and any(line.strip().startswith("runs to within 5 %") for line in lines)

"""harness estimate: rare-event probabilities over a file's declared distribution, on the
head-on cases whose intrusion probability is analytic (avoidance off, Gaussian lateral
offset: the agents pass at |miss| and intrude when |miss| < 2).

The interval tests use the interval itself as the tolerance: a 95 % interval misses the
true value for about one seed in 20, so each seed below was run once and kept (a changed
estimator that breaks coverage shows as misses across seeds, not in one).
"""

import csv
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from controllers.lawkit import law
from harness.cli import main

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "scenarios" / "estimates"
RADII_SUM_M = 2.0  # two unicycles of radius 1


def analytic(mu: float, sd: float) -> float:
    """P(|miss| < D) for miss ~ N(mu, sd)."""
    return float(norm.cdf((RADII_SUM_M - mu) / sd) - norm.cdf((-RADII_SUM_M - mu) / sd))


P_1E2, P_1E4 = analytic(4.3, 1.0), analytic(5.7, 1.0)


def estimate(capsys, *args) -> tuple[int, str, str]:
    code = main(["estimate", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def result(out_dir: Path, name: str) -> dict:
    return json.loads((out_dir / "estimate" / name / "estimate.json").read_text())


def write_case(folder: Path, name: str, design: str, extra: str = "") -> Path:
    shutil.copy(CASES / "head_on_parallel.toml", folder / "head_on_parallel.toml")
    path = folder / f"{name}.toml"
    path.write_text(f'name = "{name}"\nbase = "head_on_parallel.toml"\nseed = 1\n{extra}\n{design}\n')
    return path


def test_the_analytic_values():
    # the shipped files' comments and docs/estimate.md quote these
    assert f"{P_1E2:.4g}" == "0.01072" and f"{P_1E4:.4g}" == "0.0001078"


def test_the_limit_state_is_the_offset_minus_the_radii(tmp_path, capsys):
    """The straight-line claim: avoidance off, each flies straight and they pass at |miss| (both
    meet at x = 0 at 10 s, a tick, so the sampled closest approach is the true one)."""
    code, _, _ = estimate(capsys, CASES / "head_on_1e-2.toml", "--budget", 60, "--batch", 60, "--workers", 1, "--out", tmp_path)
    assert code == 0
    rows = list(csv.DictReader((tmp_path / "estimate" / "head_on_1e-2" / "samples.csv").open()))
    assert len(rows) == 60
    for r in rows:
        miss = float(r["encounter.miss_m"])
        # 1e-12 m: float rounding of positions over 1800 ticks, far below any margin of interest
        assert abs(float(r["min_margin_m"]) - (abs(miss) - RADII_SUM_M)) < 1e-12
        assert r["event"] == str(int(abs(miss) < RADII_SUM_M)) and r["command"].startswith("harness run ")


@pytest.mark.parametrize("method, budget", [("monte_carlo", 700), ("importance", 300), ("subset", 400)])
def test_each_method_covers_the_1e2_probability(tmp_path, capsys, method, budget):
    code, out, _ = estimate(capsys, CASES / "head_on_1e-2.toml", "--method", method, "--budget", budget, "--workers", 1, "--out", tmp_path)
    assert code == 0, out
    e = result(tmp_path, "head_on_1e-2")
    assert e["low"] <= P_1E2 <= e["high"], e  # the 95 % interval is the tolerance
    assert e["runs"] <= budget and e["method"] == method
    # isclose's default 1e-9: the same formula, evaluated from the rounded JSON values
    assert math.isclose(e["mc_equivalent_runs"], (1 - e["probability"]) / (e["probability"] * e["cov"] ** 2))
    assert "95 % interval" in out and "P(intrusion)" in out
    for name in ("samples.csv", "estimate.json", "report.md", "estimate.png"):
        assert (tmp_path / "estimate" / "head_on_1e-2" / name).stat().st_size > 0


# subset sampling's intervals cover less than 95 % here (15 of 20 seeds at 1000 runs per level,
# docs/estimate.md): this seed's is a check that it lands, not of its coverage
@pytest.mark.parametrize("method, budget, stage", [("importance", 600, 100), ("subset", 1500, 300)])
def test_importance_and_subset_reach_1e4_with_far_fewer_runs(tmp_path, capsys, method, budget, stage):
    code, out, _ = estimate(capsys, CASES / "head_on_1e-4.toml", "--method", method, "--budget", budget, "--stage-size", stage,
                            "--workers", 1, "--out", tmp_path)
    assert code == 0, out
    e = result(tmp_path, "head_on_1e-4")
    assert e["low"] <= P_1E4 <= e["high"], e
    # plain MC for CoV 0.3 at this p: (1 - p) / (p 0.09), about 103,000 runs; these flew at most 1500
    n_mc_03 = (1 - P_1E4) / (P_1E4 * 0.09)
    assert e["runs"] * 10 <= n_mc_03 and e["mc_ratio"] >= 10, e


def test_monte_carlo_without_an_event_gives_only_a_bound(tmp_path, capsys):
    code, out, _ = estimate(capsys, CASES / "head_on_1e-4.toml", "--budget", 100, "--workers", 1, "--out", tmp_path)
    e = result(tmp_path, "head_on_1e-4")
    assert code == 0 and e["events"] == 0 and e["probability"] is None and e["cov"] is None
    assert math.isclose(e["upper_bound"], 1 - 0.05 ** (1 / 100), rel_tol=1e-9)  # Clopper-Pearson at k = 0
    assert "not an estimate, a bound" in out


SMALL = '[distribution]\nsamples = 200\n"encounter.miss_m" = ["normal", 2.5, 1.0]'  # P = 0.31: a few runs see events


def test_resume_and_one_or_two_workers_give_the_same_samples(tmp_path, capsys):
    case = write_case(tmp_path, "small", SMALL)
    args = [case, "--method", "importance", "--budget", 100, "--batch", 50, "--stage-size", 50]
    assert estimate(capsys, *args, "--workers", 1, "--out", tmp_path / "one")[0] == 0
    one = (tmp_path / "one" / "estimate" / "small" / "samples.csv").read_text()
    # an interrupted estimate keeps its finished runs: remove some, as if the rest had not flown
    runs = sorted((tmp_path / "one" / "estimate" / "small" / "runs").glob("*.json"))
    for path in runs[::2]:
        path.unlink()
    assert estimate(capsys, *args, "--workers", 1, "--out", tmp_path / "one")[0] == 0
    assert (tmp_path / "one" / "estimate" / "small" / "samples.csv").read_text() == one
    assert estimate(capsys, *args, "--workers", 2, "--out", tmp_path / "two")[0] == 0
    assert (tmp_path / "two" / "estimate" / "small" / "samples.csv").read_text() == one


def test_a_distribution_sweep_flies_through_harness_sweep(tmp_path, capsys):
    case = write_case(tmp_path, "dsweep", SMALL.replace("200", "12"))
    assert main(["sweep", str(case), "--workers", "1", "--out", str(tmp_path)]) in (0, 1)  # 1: some runs intrude
    capsys.readouterr()
    rows = list(csv.DictReader((tmp_path / "dsweep" / "results.csv").open()))
    values = [float(r["encounter.miss_m"]) for r in rows]
    assert len(rows) == 12 and len(set(values)) == 12
    assert all(r["seed"] == "1" for r in rows)
    main(["sweep", str(case), "--workers", "1", "--out", str(tmp_path / "again")])
    capsys.readouterr()
    again = [float(r["encounter.miss_m"]) for r in csv.DictReader((tmp_path / "again" / "dsweep" / "results.csv").open())]
    assert again == values  # seeded: the same draws


def test_risk_ratio_of_navigation_only_against_itself(tmp_path, capsys):
    case = write_case(tmp_path, "small", SMALL)
    code, out, _ = estimate(capsys, case, "--budget", 100, "--risk-ratio", "--workers", 1, "--out", tmp_path)
    assert code == 0, out
    rr = result(tmp_path, "small")["risk_ratio"]["risk_ratio"]
    assert rr["method"] == "paired" and rr["ratio"] == 1.0  # the same law on the same encounters: exactly 1
    code, out, _ = estimate(capsys, case, "--method", "subset", "--budget", 200, "--stage-size", 100, "--risk-ratio", "--workers", 1,
                            "--out", tmp_path, "--name", "small_subset")
    assert code == 0, out
    rr = result(tmp_path, "small_subset")["risk_ratio"]["risk_ratio"]
    assert rr["method"] == "independent" and rr["low"] <= 1.0 <= rr["high"], rr  # independent seeds: 1 within the 95 % interval


@pytest.mark.parametrize("design, extra, key", [
    ('[distribution]\nsamples = 5\n"encounter.miss_m" = ["gauss", 0.0, 1.0]', "", 'distribution."encounter.miss_m"'),
    ('[distribution]\nsamples = 5\n"encounter.miss_m" = ["normal", 0.0, 0.0]', "", "sd > 0"),
    ('[distribution]\nsamples = 5\n"encounter.miss_m" = ["uniform", 2.0, 1.0]', "", "low < high"),
    ('[distribution]\nsamples = 5\n"encounter.miss_m" = ["normal", 0.0, 1.0]', "seeds = 3", "seeds"),
    ("", "", "[distribution]"),
    ('[grid]\n"encounter.miss_m" = [0.0, 1.0]', "", "[distribution]"),
])
def test_bad_files_exit_2_naming_the_key(tmp_path, capsys, design, extra, key):
    case = write_case(tmp_path, "bad", design, extra)
    code, out, err = estimate(capsys, case, "--out", tmp_path / "out")
    assert code == 2 and key in err and "Traceback" not in err, err
    assert not (tmp_path / "out").exists()  # nothing flown, nothing written


def test_a_misspelt_distribution_gets_a_hint(tmp_path, capsys):
    case = write_case(tmp_path, "bad", '[distribution]\nsamples = 5\n"encounter.miss_m" = ["normall", 0.0, 1.0]')
    code, _, err = estimate(capsys, case)
    assert code == 2 and 'did you mean "normal"' in err


def test_an_unknown_event_exits_2(tmp_path, capsys):
    code, _, err = estimate(capsys, CASES / "head_on_1e-2.toml", "--event", "nmca", "--out", tmp_path)
    assert code == 2 and "--event" in err and 'did you mean "nmac"' in err
    assert not (tmp_path / "estimate").exists()


def test_an_interrupted_estimate_ends_as_a_campaign_does_and_resumes_to_the_same_samples(tmp_path, capsys):
    """SIGINT to the whole process group (as a terminal's Ctrl-C sends it) while the algorithm waits on a
    batch flying on two workers: exit 130, the resume message, no traceback and no abort of the algorithm's
    process (OpenTURNS' own SIGINT handler never sees it); resumed, the same files."""
    case = write_case(tmp_path, "small", SMALL)
    args = (case, "--method", "importance", "--budget", 40, "--batch", 10, "--stage-size", 10)
    # the numpy specification flies a run in about a tenth of a second, so the interrupt lands mid-estimate
    # the installed console script, as a user runs it: its main module is what the algorithm's process imports again
    script = Path(sys.executable).with_name("harness")
    proc = subprocess.Popen([str(script), "estimate", *map(str, args), "--workers", "2", "--out", str(tmp_path)], cwd=ROOT,
                            env=dict(os.environ, HARNESS_KERNELS="numpy"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    runs = tmp_path / "estimate" / "small" / "runs"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and len(list(runs.glob("*.json"))) < 8:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted;" in err and "run the same command to resume" in err and "Traceback" not in err, err
    assert "terminate called" not in err and "InterruptionException" not in err, err
    assert 8 <= len(list(runs.glob("*.json"))) < 40
    assert estimate(capsys, *args, "--workers", 1, "--out", tmp_path)[0] == 0
    assert estimate(capsys, *args, "--workers", 1, "--out", tmp_path / "fresh")[0] == 0
    for name in ("samples.csv", "estimate.json"):
        assert (tmp_path / "estimate" / "small" / name).read_text() == (tmp_path / "fresh" / "estimate" / "small" / name).read_text()


def test_every_run_in_the_event_gives_an_exact_interval_and_no_cov(tmp_path, capsys):
    case = write_case(tmp_path, "all", '[distribution]\nsamples = 5\n"encounter.miss_m" = ["normal", 0.0, 0.1]')  # |miss| < 2: all intrude
    code, out, _ = estimate(capsys, case, "--budget", 5, "--workers", 1, "--out", tmp_path)
    e = result(tmp_path, "all")
    assert code == 0 and e["events"] == 5 and e["probability"] == 1.0
    assert e["cov"] is None and e["mc_equivalent_runs"] is None and e["mc_ratio"] is None  # OpenTURNS says -1: undefined
    # two-sided Clopper-Pearson at k = n: [(a / 2)^(1/n), 1]
    assert math.isclose(e["low"], 0.025 ** (1 / 5), rel_tol=1e-9) and e["high"] == 1.0
    assert "CoV undefined" in out and "-1" not in out and "0 runs" not in out


def test_monte_carlo_intervals_are_clopper_pearson_and_importance_ones_stay_below_1(tmp_path, capsys):
    from scipy.stats import beta

    case = write_case(tmp_path, "half", '[distribution]\nsamples = 5\n"encounter.miss_m" = ["normal", 2.0, 1.0]')  # P = 0.48
    assert estimate(capsys, case, "--budget", 5, "--workers", 1, "--out", tmp_path)[0] == 0
    e = result(tmp_path, "half")
    k, n = e["events"], e["runs"]
    assert 0 < k < n and e["interval"].startswith("two-sided Clopper-Pearson")
    # the beta quantiles themselves, to their float rounding
    assert math.isclose(e["low"], beta.ppf(0.025, k, n - k + 1), rel_tol=1e-12) and math.isclose(e["high"], beta.ppf(0.975, k + 1, n - k), rel_tol=1e-12)
    code, out, _ = estimate(capsys, case, "--method", "importance", "--budget", 20, "--batch", 5, "--stage-size", 5, "--workers", 1,
                            "--out", tmp_path, "--name", "half_is")
    e = result(tmp_path, "half_is")
    assert code == 0 and 0 < e["low"] <= e["probability"] <= e["high"] <= 1.0, e
    from harness.reliability.result import figures

    # 3 events in 5 at CoV sqrt(0.4 / 3): the log-normal interval's upper end is 1.295, clipped
    f = figures(0.6, math.sqrt(0.4 / 3), 3, 5, "subset")
    assert f["high"] == 1.0 and f["interval"].endswith("clipped at 1") and f["low"] < 0.6


@law()
def fails_when_close(inputs, params):
    """Straight at full speed; a non-finite turn rate (a failed run) once a neighbour is sensed
    within 1 m of surface distance: centres 3 m apart, before two unit-radius agents can touch."""
    u = np.zeros(inputs.n)
    p = inputs.perception
    u[p.i[p.distance_m < 1.0]] = np.nan
    return u, inputs.v_max_mps, np.zeros(inputs.n)


def test_diverged_runs_are_counted_and_said_to_make_the_estimate_low(tmp_path, capsys):
    case = write_case(tmp_path, "fails", SMALL.replace("200", "20"), 'set = ["law.kind=\\"test_estimate:fails_when_close\\""]')
    code, out, err = estimate(capsys, case, "--budget", 20, "--batch", 10, "--workers", 1, "--out", tmp_path)
    assert code == 0, err
    rows = list(csv.DictReader((tmp_path / "estimate" / "fails" / "samples.csv").open()))
    failed = [r for r in rows if r["status"] == "failed"]
    e = result(tmp_path, "fails")
    assert failed and e["diverged"] == len(failed)
    # a failed run counts with the margin it reached: positive here (it stopped 1 m short of touching)
    assert all(0.0 < float(r["min_margin_m"]) < 1.0 for r in failed)
    assert all(abs(float(r["encounter.miss_m"])) < 3.0 for r in failed)  # exactly the runs that came within 3 m
    text = f"{len(failed)} runs diverged (status failed): their limit state is the margin they reached before they ended, so the estimate may be low"
    assert text in out and text in (tmp_path / "estimate" / "fails" / "report.md").read_text()
    assert f"({len(failed)} failed)" in err  # the progress line counts them


def test_a_run_in_error_stops_the_estimate_naming_its_command(tmp_path, capsys):
    case = write_case(tmp_path, "small", SMALL.replace("200", "20"))
    args = [case, "--budget", 20, "--batch", 10, "--workers", 1, "--out", tmp_path]
    assert estimate(capsys, *args)[0] == 0
    stored = sorted((tmp_path / "estimate" / "small" / "runs").glob("*.json"))[3]
    doc = json.loads(stored.read_text())  # a run stored in error, as a broken harness would leave it
    stored.write_text(json.dumps({k: doc[k] for k in ("values", "command", "key")} | {"status": "error", "error": "RuntimeError: broken"}))
    code, _, err = estimate(capsys, *args)
    assert code == 1 and "Traceback" not in err
    assert "a run is in error: RuntimeError: broken" in err and doc["command"] in err


def test_a_volume_no_pair_came_near_is_no_event(tmp_path, capsys):
    """A fleet of 65 (more than the dense monitor's 64) observes the pairs its neighbour finder gives;
    none within a 1 mm volume's reach: its margin is None, read as g = +inf, not as a missing column."""
    base = tmp_path / "big_base.toml"
    base.write_text((ROOT / "scenarios" / "encounters" / "random_airspace.toml").read_text()
                    .replace("n_agents = 6", "n_agents = 65").replace("arena_m = 60.0", "arena_m = 2000.0")
                    .replace("duration_s = 150.0", "duration_s = 0.5") + "\n[custom_volumes.tiny]\nhorizontal_m = 0.001\nvertical_m = 0.001\n")
    case = tmp_path / "big.toml"
    case.write_text('name = "big"\nbase = "big_base.toml"\nseed = 1\n[distribution]\nsamples = 2\n"law.K_per_s" = ["uniform", 0.5, 1.0]\n')
    code, out, err = estimate(capsys, case, "--event", "tiny", "--budget", 2, "--workers", 1, "--out", tmp_path)
    assert code == 0, err
    rows = list(csv.DictReader((tmp_path / "estimate" / "big" / "samples.csv").open()))
    assert [r["tiny_min_margin_m"] for r in rows] == ["inf", "inf"] and result(tmp_path, "big")["events"] == 0


def test_a_distribution_sweep_flies_the_points_monte_carlo_draws(tmp_path, capsys):
    shutil.copy(CASES / "crossing_turn_limited.toml", tmp_path / "crossing_turn_limited.toml")
    design = ('[distribution]\nsamples = 130\n"encounter.angle_deg" = ["truncated_normal", 165.0, 10.0, 90.0, 180.0]\n'
              '"encounter.miss_m" = ["normal", 0.0, 1.0]\n')
    case = tmp_path / "two.toml"
    case.write_text(f'name = "two"\nbase = "crossing_turn_limited.toml"\nseed = 3\nset = ["simulation.duration_s=0.1"]\n{design}')
    from harness.campaigns.sweep import load_sweep

    columns = load_sweep(case).columns
    assert estimate(capsys, case, "--budget", 130, "--workers", 1, "--out", tmp_path)[0] == 0
    rows = list(csv.DictReader((tmp_path / "estimate" / "two" / "samples.csv").open()))
    assert len(rows) == 100  # whole batches of the default 100
    drawn = [(float(r["encounter.angle_deg"]), float(r["encounter.miss_m"])) for r in rows]
    assert drawn == list(zip(*columns))[:100]  # the same floats, in the same order


def test_the_risk_ratio_line_has_the_digits_its_covs_support():
    from harness.reliability.report import risk_ratio_line

    rr = {"ratio": 1.1702, "low": 0.35101, "high": 3.9012, "p_law": 0.011, "p_reference": 0.0094, "method": "independent", "n": 2000, "note": "n"}
    line = risk_ratio_line({"risk_ratio": rr, "cov_law": 0.37, "cov_reference": 0.49})
    assert "1.2, 95 % interval [0.35, 3.9]; P(law) 0.011, P(reference) 0.0094" in line  # two digits at a CoV of 0.49

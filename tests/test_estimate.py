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
import shutil
from pathlib import Path

import pytest
from scipy.stats import norm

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

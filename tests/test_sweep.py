"""Campaigns: encounters, sensor imperfections, sweeps on 1/2 workers and Dask, resume, bounds, baselines."""

import csv
import math
import os
import shlex
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from scipy.stats import binom

from conftest import ROOT, SCENARIOS
from controllers.sensing import Perception, SensorErrors, degrade
from harness.baseline import MODES as BASELINE_MODES
from harness.baseline import compare, fly_all, read_baselines, shipped_scenarios
from harness.campaign_stats import upper_bound
from harness.cli import main
from harness.run import run_scenario
from harness.scenario import fleet_of, load_scenario, scenario_from_table
from harness.schema import ConfigError
from harness.simulation import simulate
from harness.sweep import LocalExecutor, load_campaign

CROSSING = SCENARIOS / "encounters" / "crossing.toml"


def _encounter(**encounter):
    return scenario_from_table({"name": "e", "seed": 3, "simulation": {"duration_s": 10.0}, "encounter": encounter})


# -- encounters -------------------------------------------------------------

@pytest.mark.parametrize("angle", [20.0, 45.0, 90.0, 135.0, 180.0])
def test_crossing_tracks_meet_at_the_angle_and_at_the_same_time(angle):
    f = fleet_of(_encounter(kind="crossing", angle_deg=angle, distance_m=40.0))
    between = abs((math.degrees(f.theta0_rad[1] - f.theta0_rad[0]) + 180.0) % 360.0 - 180.0)
    assert between == pytest.approx(angle, abs=1e-9)  # degrees through radians and back: rounding only (~1e-14)
    # both 40 m from the meeting point, which is each one's midway waypoint line
    assert np.linalg.norm(f.start_m, axis=1) == pytest.approx([40.0, 40.0])
    assert np.linalg.norm(f.waypoints_m[:, -1] + f.start_m, axis=1) == pytest.approx([0.0, 0.0], abs=1e-9)  # trigonometry rounding


def test_other_encounters_have_their_geometry():
    head_on = fleet_of(_encounter(kind="head_on", distance_m=30.0))
    assert np.linalg.norm(head_on.start_m[0] - head_on.start_m[1]) == pytest.approx(60.0)
    over = _encounter(kind="overtaking", speed_difference=0.25)
    assert over.agents[1].v_max_mps == pytest.approx(0.75 * over.agents[0].v_max_mps)
    assert over.agents[1].v_min_mps == pytest.approx(0.75 * over.agents[0].v_min_mps)
    circle = fleet_of(_encounter(kind="circle", n_agents=6, distance_m=20.0))
    assert np.linalg.norm(circle.start_m, axis=1) == pytest.approx([20.0] * 6)
    assert circle.waypoints_m[:, -1] == pytest.approx(-circle.start_m)
    assert len(_encounter(kind="random_airspace", n_agents=7).agents) == 7


def test_encounter_jitter_is_seeded():
    a = fleet_of(_encounter(kind="head_on", jitter_m=2.0, heading_jitter_deg=3.0)).start_m
    b = fleet_of(_encounter(kind="head_on", jitter_m=2.0, heading_jitter_deg=3.0)).start_m
    c = fleet_of(scenario_from_table({"name": "e", "seed": 4, "simulation": {"duration_s": 10.0}, "encounter": {"kind": "head_on", "jitter_m": 2.0}})).start_m
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_encounter_problems_name_their_key():
    with pytest.raises(ConfigError) as err:
        load_scenario(CROSSING, ["encounter.angle_deg=0"])  # both start at the same point
    assert err.value.problems[0].key == "encounter.angle_deg"
    with pytest.raises(ConfigError) as err:
        load_scenario(CROSSING, ["encounter.kind=spiral"])
    assert err.value.problems[0].key == "encounter.kind"


# -- sensor imperfections ---------------------------------------------------

def _perception(n):
    i = np.repeat(np.arange(n), n - 1)
    j = np.array([t for s in range(n) for t in range(n) if t != s])
    return Perception(i, j, np.zeros(len(i)), np.full(len(i), 10.0))


def test_sensor_noise_is_a_function_of_the_pair_and_the_step_alone():
    errors = SensorErrors(range_noise_m=0.5, bearing_noise_rad=0.05, dropout_probability=0.2, seed=9)
    full = degrade(_perception(6), errors, step=17)
    # agent 2's view of agent 4, measured alone, reads the same as within the whole fleet
    alone = degrade(Perception(np.array([2]), np.array([4]), np.zeros(1), np.full(1, 10.0)), errors, step=17)
    k = np.nonzero((full.i == 2) & (full.j == 4))[0]
    assert len(k) == len(alone.i) == 1  # kept at this seed and step: the comparison below is not vacuous
    assert full.distance_m[k[0]] == alone.distance_m[0] and full.bearing_rad[k[0]] == alone.bearing_rad[0]
    # and the next step draws anew: the pairs kept at both steps read differently
    later = degrade(_perception(6), errors, step=18)
    now = {(a, b): d for a, b, d in zip(full.i, full.j, full.distance_m)}
    both = [(now[(a, b)], d) for a, b, d in zip(later.i, later.j, later.distance_m) if (a, b) in now]
    assert both and all(x != y for x, y in both)


def test_sensor_noise_and_dropout_have_their_statistics():
    n_steps, p, sigma = 400, 0.3, 0.5
    errors = SensorErrors(range_noise_m=sigma, dropout_probability=p, seed=1)
    kept, residual = 0, []
    for step in range(n_steps):
        out = degrade(_perception(8), errors, step)
        kept += len(out.i)
        residual.append(out.distance_m - 10.0)
    trials = n_steps * 56
    # binomial: 4 standard deviations, a false alarm once in 16 000 runs
    assert abs(1 - kept / trials - p) < 4 * math.sqrt(p * (1 - p) / trials)
    residual = np.concatenate(residual)
    assert abs(residual.mean()) < 4 * sigma / math.sqrt(len(residual))
    assert residual.std() == pytest.approx(sigma, rel=0.03)  # ~16 000 samples: the std's std is 0.6 %


def test_latency_delays_the_avoidance():
    def first_avoidance_s(latency):
        s = load_scenario(SCENARIOS / "paper_head_on.toml", [f"sensing.latency_s={latency}"])
        trace = simulate(s, "unicycle", trace=True).trace
        k = int(np.argmax(trace.w_max.max(axis=1) > 0))
        return trace.tick[k] * s.dt_s

    assert first_avoidance_s(1.0) - first_avoidance_s(0.0) == pytest.approx(1.0, abs=1e-9)  # whole ticks times dt: rounding only


# -- campaigns --------------------------------------------------------------

def _sweep_file(tmp_path, body=""):
    path = tmp_path / "small.toml"
    path.write_text(
        f'name = "small"\nbase = "{CROSSING}"\nmode = "unicycle"\nseeds = 2\n'
        'set = ["simulation.duration_s=60", "encounter.jitter_m=1.0", "sensing.bearing_noise_deg=2.0", "sensing.dropout_probability=0.1"]\n'
        '[grid]\n"encounter.angle_deg" = [60.0, 180.0]\n' + body
    )
    return path


def _csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def dask_address():
    from distributed import LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    yield cluster.scheduler_address
    cluster.close()


def test_a_sweep_gives_the_same_rows_on_1_and_2_workers_and_on_dask(tmp_path, dask_address):
    path = _sweep_file(tmp_path)
    outs = {}
    for label, args in (("one", ["--workers", "1"]), ("two", ["--workers", "2"]), ("dask", ["--scheduler", dask_address])):
        out = tmp_path / label
        assert main(["sweep", str(path), "--out", str(out), *args]) == 0
        outs[label] = (out / "small" / "results.csv").read_text()
    assert outs["one"] == outs["two"] == outs["dask"]
    rows = _csv(tmp_path / "one" / "small" / "results.csv")
    assert len(rows) == 4 and {r["encounter.angle_deg"] for r in rows} == {"60.0", "180.0"}
    assert [r["seed"] for r in rows] == ["1", "2", "1", "2"]  # common random numbers across points
    aggregate = _csv(tmp_path / "one" / "small" / "aggregate.csv")
    assert len(aggregate) == 2 and float(aggregate[0]["intrusion_rate_upper_95"]) == pytest.approx(1 - 0.05 ** 0.5)  # through the CSV's repr: rounding only
    assert (tmp_path / "one" / "small" / "margin_vs_encounter_angle_deg.png").read_bytes()[:4] == b"\x89PNG"


def test_a_row_reruns_alone_from_its_command(tmp_path):
    path = _sweep_file(tmp_path)
    assert main(["sweep", str(path), "--out", str(tmp_path), "--workers", "1"]) == 0
    row = _csv(tmp_path / "small" / "results.csv")[3]
    sets = [a for a in shlex.split(row["command"]) if "=" in a]
    summary = run_scenario(load_scenario(CROSSING, sets), "unicycle")
    assert repr(summary["min_margin_m"]) == row["min_margin_m"]  # bit for bit


def test_an_interrupted_sweep_resumes_without_redoing_runs(tmp_path):
    path = _sweep_file(tmp_path, '"law.Ra_m" = [2.0, 3.0, 4.0]\n')  # 12 runs
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "harness", "sweep", str(path), "--out", str(tmp_path), "--workers", "1"],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    runs = tmp_path / "small" / "runs"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and len(list(runs.glob("*.json"))) < 3:
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "resume" in err and "Traceback" not in err
    done = len(list(runs.glob("*.json")))
    assert 3 <= done < 12
    assert not list(runs.glob("*.partial"))  # every stored run is whole
    r = subprocess.run([sys.executable, "-m", "harness", "sweep", str(path), "--out", str(tmp_path), "--workers", "1"],
                       cwd=ROOT, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert f"({12 - done} run now, {done} from a previous pass)" in r.stdout
    assert main(["sweep", str(path), "--out", str(tmp_path / "fresh"), "--workers", "2"]) == 0
    assert (tmp_path / "small" / "results.csv").read_text() == (tmp_path / "fresh" / "small" / "results.csv").read_text()


def test_failed_runs_are_recorded_and_do_not_stop_the_campaign(tmp_path, capsys):
    path = tmp_path / "fails.toml"
    path.write_text(
        f'name = "fails"\nbase = "{SCENARIOS / "paper_head_on.toml"}"\nmode = "6dof"\n'
        'set = ["simulation.duration_s=5", "agent_defaults.aircraft=\\"c172p\\""]\n'
        '[grid]\n"sixdof.altitude_m" = [1000.0, 12000.0]\n'  # the c172p cannot trim at 12 km
    )
    assert main(["sweep", str(path), "--out", str(tmp_path), "--workers", "1"]) == 1
    rows = _csv(tmp_path / "fails" / "results.csv")
    assert [r["status"] for r in rows] == ["completed", "failed"]
    assert "trim failed" in rows[1]["error"]
    assert "run 1 failed" in capsys.readouterr().out


def test_bad_sweep_files_name_the_key(tmp_path, capsys):
    path = _sweep_file(tmp_path, '[random]\nsamples = 3\n"law.K_per_s" = [0.3, 1.0]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path)]) == 2
    assert "random" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(f'name = "bad"\nbase = "{CROSSING}"\nseedz = 3\n')
    assert main(["sweep", str(bad), "--out", str(tmp_path)]) == 2
    assert "seedz: unknown key" in capsys.readouterr().err
    # a design point the scenario rejects is found before any run: Ra must stay below Rs = 30
    bad.write_text(f'name = "bad"\nbase = "{CROSSING}"\n[grid]\n"law.Ra_m" = [2.0, 40.0]\n')
    assert main(["sweep", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "design point 1 (law.Ra_m=40.0)" in err and "law.Ra_m" in err and "Traceback" not in err
    assert not (tmp_path / "bad").exists()  # nothing written


def test_random_design_is_seeded(tmp_path):
    path = tmp_path / "r.toml"
    path.write_text(f'name = "r"\nbase = "{CROSSING}"\nseed = 5\n[random]\nsamples = 4\n"law.K_per_s" = [0.3, 1.0]\n"agent_defaults.aircraft" = ["aerosonde", "c172p"]\n')
    a, b = load_campaign(path), load_campaign(path)
    assert a.points == b.points and len(a.points) == 4
    assert all(0.3 <= k <= 1.0 for k, _ in a.points)


# -- statistics -------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 5, 30, 300, 3000])
def test_zero_event_bound_is_the_rule_of_three(n):
    assert upper_bound(0, n) == pytest.approx(1 - 0.05 ** (1 / n), rel=1e-9)  # the closed form at k = 0, to rounding
    if n >= 300:
        # 1 - 0.05^(1/n) = ln(20)/n - ln(20)^2/(2 n^2) + ...: 0.6 % below 3/n at n = 300, less beyond
        assert upper_bound(0, n) == pytest.approx(3 / n, rel=0.01)


@pytest.mark.parametrize("k, n", [(1, 10), (3, 50), (10, 1000), (49, 50)])
def test_upper_bound_is_exact_clopper_pearson(k, n):
    p = upper_bound(k, n)
    assert binom.cdf(k, n, p) == pytest.approx(0.05, abs=1e-9)  # seeing <= k at rate p happens 5 % of the time
    assert upper_bound(n, n) == 1.0


# -- baselines --------------------------------------------------------------

def test_every_shipped_scenario_holds_its_baseline():
    measured = fly_all(LocalExecutor(2))
    verdicts = compare(read_baselines(), measured)
    assert len(verdicts) == len(BASELINE_MODES) * len(shipped_scenarios())
    assert all(v.ok for v in verdicts), [v for v in verdicts if not v.ok]


def test_baseline_check_catches_a_halved_ra(capsys):
    assert main(["baseline", "check", "--mode", "unicycle", "--scenario", "paper_head_on", "--set", "law.Ra_m=2", "--workers", "1"]) == 1
    out = capsys.readouterr().out
    assert "FAIL: margin dropped by 8.9 %" in out
    assert main(["baseline", "check", "--mode", "unicycle", "--scenario", "paper_head_on", "--set", "law.kind=navigation_only", "--workers", "1"]) == 1
    assert "FAIL: intrusions 0 -> 1" in capsys.readouterr().out

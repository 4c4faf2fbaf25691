"""Campaigns: sweep files, runs on 1/2 workers and Dask, resume, interrupts, bounds, baselines."""

import csv
import json
import shlex
import signal
import socket
import socketserver
import subprocess
import sys
import threading
import time

import pytest
from scipy.stats import binom

from harness.campaigns.baseline import MODES as BASELINE_MODES
from harness.campaigns.baseline import compare, fly_all, read_baselines
from harness.campaigns.executors import LocalExecutor
from harness.campaigns.runner import run_campaign
from harness.campaigns.stats import upper_bound
from harness.campaigns.suite import scenario_files
from harness.campaigns.sweep import load_sweep
from harness.config.schema import ConfigError

from conftest import CROSSING, ROOT, SCENARIOS, cli, fly, harness_popen


def _sweep_file(tmp_path, body="", head=""):
    path = tmp_path / "small.toml"
    path.write_text(
        f'name = "small"\nbase = "{CROSSING}"\nmode = "unicycle"\nseeds = 2\n{head}'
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
        code, _, err = cli("sweep", path, "--out", out, *args)
        assert code == 0, err
        outs[label] = (out / "small" / "results.csv").read_text()
    assert outs["one"] == outs["two"] == outs["dask"]
    rows = _csv(tmp_path / "one" / "small" / "results.csv")
    assert len(rows) == 4 and {r["encounter.angle_deg"] for r in rows} == {"60.0", "180.0"}
    assert [r["seed"] for r in rows] == ["1", "2", "1", "2"]  # common random numbers across points
    assert {r["error"] for r in rows} == {"none"}  # never empty, which CSV readers would read as missing
    aggregate = _csv(tmp_path / "one" / "small" / "aggregate.csv")
    assert len(aggregate) == 2 and float(aggregate[0]["intrusion_rate_upper_95"]) == pytest.approx(1 - 0.05 ** 0.5)  # through the CSV's repr: rounding only
    assert (tmp_path / "one" / "small" / "margin_vs_encounter_angle_deg.png").read_bytes()[:4] == b"\x89PNG"


def test_a_row_reruns_alone_from_its_command(tmp_path, monkeypatch):
    # a campaign laid out as a user's: the sweep in sweeps/, its base beside it in encounters/
    (tmp_path / "encounters").mkdir()
    (tmp_path / "encounters" / "crossing.toml").write_text(CROSSING.read_text())
    (tmp_path / "sweeps").mkdir()
    _sweep_file(tmp_path / "sweeps").write_text(_sweep_file(tmp_path / "sweeps").read_text().replace(str(CROSSING), "../encounters/crossing.toml"))
    monkeypatch.chdir(tmp_path)
    assert cli("sweep", "sweeps/small.toml", "--out", "out", "--workers", "1")[0] == 0
    row = _csv(tmp_path / "out" / "small" / "results.csv")[3]
    argv = shlex.split(row["command"])
    assert argv[:3] == ["harness", "run", "encounters/crossing.toml"]  # relative, as reached from where the sweep was named
    code, _, err = cli(*argv[1:], "--out", tmp_path / "again", "--no-record")
    assert code == 0, err
    summary = json.loads((tmp_path / "again" / "crossing" / "summary.json").read_text())
    assert repr(summary["min_margin_m"]) == row["min_margin_m"]  # bit for bit


def test_an_interrupted_sweep_resumes_without_redoing_runs(tmp_path):
    path = _sweep_file(tmp_path, '"law.Ra_m" = [2.0, 3.0, 4.0]\n')  # 12 runs
    # flown by the numpy specification (HARNESS_KERNELS=numpy), a run takes about half a second,
    # so the interrupt lands mid-sweep (compiled, all twelve take under a second); the resumed
    # and the fresh sweeps below fly compiled: their results must be the same bit for bit
    proc = harness_popen("sweep", path, "--out", tmp_path, "--workers", "1", env={"HARNESS_KERNELS": "numpy"})
    runs = tmp_path / "small" / "runs"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and len(list(runs.glob("*.json"))) < 3:
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "resume" in err and "Traceback" not in err
    done = len(list(runs.glob("*.json")))
    assert 3 <= done < 12
    assert not list(runs.glob("*.partial"))  # every stored run is whole
    code, out, err = cli("sweep", path, "--out", tmp_path, "--workers", "1")
    assert code == 0, err
    assert f"({12 - done} run now, {done} from a previous pass)" in out
    assert cli("sweep", path, "--out", tmp_path / "fresh", "--workers", "2")[0] == 0
    assert (tmp_path / "small" / "results.csv").read_text() == (tmp_path / "fresh" / "small" / "results.csv").read_text()


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def _long_sweep(tmp_path):
    # 6-DOF runs of several seconds each: workers are busy when the signal comes
    path = tmp_path / "long.toml"
    path.write_text(f'name = "long"\nbase = "{SCENARIOS / "circle_swap_8.toml"}"\nmode = "6dof"\nseeds = 8\n')
    return path


def test_ctrl_c_stops_a_sweep_and_its_workers_within_seconds(tmp_path):
    proc = harness_popen("sweep", _long_sweep(tmp_path), "--out", tmp_path, "--workers", "2")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len([c for c in _children(proc.pid) if _alive(c)]) < 2:
        time.sleep(0.1)
    time.sleep(2.0)  # both workers well into a run
    workers = _children(proc.pid)
    started = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - started < 8.0, err  # a few seconds, not the rest of the runs
    assert proc.returncode == 130 and "Traceback" not in err
    time.sleep(0.5)
    assert not [w for w in workers if _alive(w)], "workers kept computing discarded runs"


def test_workers_exit_when_the_campaign_process_is_killed(tmp_path):
    proc = harness_popen("sweep", _long_sweep(tmp_path), "--out", tmp_path, "--workers", "2")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(workers := [c for c in _children(proc.pid) if _alive(c)]) < 2:
        time.sleep(0.1)
    time.sleep(1.0)
    workers = [c for c in _children(proc.pid) if _alive(c)]
    assert workers
    proc.kill()
    proc.wait()
    deadline = time.monotonic() + 20  # each worker notices within half a second of its current FDM step
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.2)
    assert not [w for w in workers if _alive(w)], "orphaned workers left running"


def test_failed_runs_are_recorded_and_do_not_stop_the_campaign(tmp_path):
    path = tmp_path / "fails.toml"
    path.write_text(
        f'name = "fails"\nbase = "{SCENARIOS / "paper_head_on.toml"}"\nmode = "6dof"\n'
        'set = ["simulation.duration_s=5", "agent_defaults.aircraft=\\"c172p\\""]\n'
        '[grid]\n"sixdof.altitude_m" = [1000.0, 12000.0]\n'  # the c172p cannot trim at 12 km
    )
    code, out, err = cli("sweep", path, "--out", tmp_path, "--workers", "1")
    assert code == 1
    rows = _csv(tmp_path / "fails" / "results.csv")
    assert [r["status"] for r in rows] == ["completed", "failed"]
    assert "trim failed" in rows[1]["error"]
    assert "run 1 failed" in out
    assert "(1 failed or in error)" in err  # the progress line counts it


def test_route_efficiency_counts_only_the_agents_that_arrived(tmp_path):
    path = tmp_path / "short.toml"  # cut short at 20 s: nobody arrives
    path.write_text(f'name = "short"\nbase = "{SCENARIOS / "paper_head_on.toml"}"\nseeds = 1\nset = ["simulation.duration_s=20"]\n')
    assert cli("sweep", path, "--out", tmp_path, "--workers", "1")[0] == 0
    (row,) = _csv(tmp_path / "short" / "results.csv")
    assert row["all_arrived"] == "False" and row["route_efficiency"] == ""
    whole = fly("paper_head_on")
    assert all(a.path_ratio >= 1.0 for a in whole.agents)  # and where they arrive it is 1 / path_ratio <= 1


def test_paper_units_are_shown_as_flown(tmp_path):
    path = tmp_path / "wind.toml"
    path.write_text(
        f'name = "wind"\nbase = "{SCENARIOS / "encounters" / "head_on.toml"}"\nmode = "6dof"\n'
        'set = ["simulation.duration_s=10"]\n[grid]\n"environment.wind_north_mps" = [0.0, 0.2]\n'
    )
    code, out, _ = cli("sweep", path, "--out", tmp_path, "--workers", "1")
    assert code == 0
    rows = _csv(tmp_path / "wind" / "results.csv")
    assert [float(r["environment.wind_north_mps (flown)"]) for r in rows] == [0.0, 5.0]  # 0.2 x the Aerosonde's 25 m/s
    assert "environment.wind_north_mps (flown)" in out


@pytest.mark.parametrize(
    "body, message",
    [
        ('[random]\nsamples = 3\n"law.K_per_s" = [0.3, 1.0]\n', "either [grid] or [random]"),
        ('"seed" = [1, 2]\n', "the sweep's own seed and seeds"),
        ('"law.Ra_m" = []\n', "at least 1 item"),
    ],
)
def test_bad_sweep_files_name_the_key(tmp_path, body, message):
    path = _sweep_file(tmp_path, body)
    code, _, err = cli("sweep", path, "--out", tmp_path / "out")
    assert code == 2 and message in err, err
    assert not (tmp_path / "out").exists()  # nothing written


def test_sweep_files_are_validated_like_scenarios(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(f'name = "bad"\nbase = "{CROSSING}"\nseedz = 3\n')
    code, _, err = cli("sweep", bad, "--out", tmp_path)
    assert code == 2 and 'seedz: unknown key (did you mean "seed"?)' in err
    # a design point the scenario rejects is found before any run: Ra must stay below Rs = 30
    bad.write_text(f'name = "bad"\nbase = "{CROSSING}"\n[grid]\n"law.Ra_m" = [2.0, 40.0]\n')
    code, _, err = cli("sweep", bad, "--out", tmp_path)
    assert code == 2 and "Traceback" not in err
    assert f"{bad}: design point 1 (law.Ra_m=40.0): " in err and "law.Ra_m" in err and "missing" not in err
    assert not (tmp_path / "bad").exists()
    bad.write_text(f'name = "bad"\nbase = "{CROSSING}"\nset = ["seed=5"]\n')
    code, _, err = cli("sweep", bad, "--out", tmp_path)
    assert code == 2 and "set[0]" in err


@pytest.mark.parametrize(
    "design, message",
    [
        ("seeds = 100000\n[random]\nsamples = 100000\n\"law.K_per_s\" = [0.3, 1.0]\n", "at most 1,000,000 runs"),
        ("[random]\nsamples = 3\n\"law.K_per_s\" = [0.3, inf]\n", "random"),
        ("[random]\nsamples = 3\n\"law.Kp\" = [0, 99999999999999999999]\n", "fits in 64 bits"),
    ],
)
def test_campaign_sizes_and_ranges_are_bounded_up_front(tmp_path, design, message):
    path = tmp_path / "big.toml"
    path.write_text(f'name = "big"\nbase = "{CROSSING}"\n' + design)
    with pytest.raises(ConfigError) as err:
        load_sweep(path)
    assert message in err.value.render()


def test_a_ten_key_grid_is_refused_before_it_is_built(tmp_path):
    keys = ["law.K_per_s", "law.Kp", "law.Rp_m", "law.Ra_m", "sensing.Rs_m", "sensing.alpha_s_deg",
            "sensing.range_noise_m", "sensing.bearing_noise_deg", "agent_defaults.v_min_mps", "encounter.distance_m"]
    grid = "".join(f'"{k}" = [{", ".join(str(1.0 + v) for v in range(10))}]\n' for k in keys)
    path = tmp_path / "grid.toml"
    path.write_text(f'name = "grid"\nbase = "{CROSSING}"\n[grid]\n{grid}')
    started = time.monotonic()
    code, _, err = cli("sweep", path, "--out", tmp_path)
    assert code == 2 and "1e+10 runs" in err and time.monotonic() - started < 5.0


def test_random_design_is_seeded(tmp_path):
    path = tmp_path / "r.toml"
    path.write_text(f'name = "r"\nbase = "{CROSSING}"\nseed = 5\n[random]\nsamples = 4\n"law.K_per_s" = [0.3, 1.0]\n"agent_defaults.aircraft" = ["aerosonde", "c172p"]\n')
    a, b = load_sweep(path), load_sweep(path)
    points = [a.point(p) for p in range(a.n_points)]
    assert points == [b.point(p) for p in range(b.n_points)] and len(points) == 4
    assert all(0.3 <= k <= 1.0 for k, _ in points)


def test_stored_runs_of_the_wrong_shape_are_redone(tmp_path):
    path = _sweep_file(tmp_path)
    assert cli("sweep", path, "--out", tmp_path, "--workers", "1")[0] == 0
    runs = sorted((tmp_path / "small" / "runs").glob("*.json"))
    runs[0].write_text("[]")
    runs[1].write_text(json.dumps({"key": json.loads(runs[2].read_text())["key"]}))  # no status
    runs[2].write_text("{not json")
    code, out, err = cli("sweep", path, "--out", tmp_path, "--workers", "1")
    assert code == 0, err and "Traceback" not in err
    assert "(3 run now, 1 from a previous pass)" in out


def test_a_changed_profile_flies_its_runs_again(tmp_path):
    # the base's own profiles/aerosonde.toml, which its 6-DOF runs fly
    (tmp_path / "profiles").mkdir()
    profile = tmp_path / "profiles" / "aerosonde.toml"
    designed = (ROOT / "aircraft" / "profiles" / "aerosonde.toml").read_text()
    profile.write_text(designed)
    (tmp_path / "base.toml").write_text((SCENARIOS / "encounters" / "head_on.toml").read_text())
    sweeps = {}
    for mode in ("6dof", "unicycle"):
        sweeps[mode] = tmp_path / f"{mode}.toml"
        sweeps[mode].write_text(f'name = "m{mode}"\nbase = "base.toml"\nmode = "{mode}"\nseeds = 1\nset = ["simulation.duration_s=5"]\n')

    def ran(mode):
        campaign = load_sweep(sweeps[mode])
        rows, now = run_campaign(campaign, tmp_path / "out" / mode, LocalExecutor(1), with_linear=False)
        return now, rows[0]

    assert ran("6dof")[0] == 1 and ran("unicycle")[0] == 1
    assert ran("6dof")[0] == 0  # unchanged: read back
    assert "turn_ki = 0.4461\n" in designed
    profile.write_text(designed.replace("turn_ki = 0.4461\n", "turn_ki = 0.3\n"))
    now, row = ran("6dof")
    assert now == 1 and row["status"] == "completed"  # flown again with the gain as the file says now
    assert ran("6dof")[0] == 0
    profile.write_text(profile.read_text().replace('description = "', 'description = "edited: '))
    assert ran("6dof")[0] == 0  # a flight does not read the description
    assert ran("unicycle")[0] == 0  # nor a unicycle run any profile: its keys are as before


def test_swept_values_are_printed_with_every_digit(tmp_path):
    path = tmp_path / "k.toml"
    path.write_text(f'name = "k"\nbase = "{CROSSING}"\nseeds = 1\nset = ["simulation.duration_s=20"]\n[grid]\n"law.K_per_s" = [0.3, 0.6155, 0.616]\n')
    code, out, err = cli("sweep", path, "--out", tmp_path, "--workers", "1")
    assert code == 0, err
    report = (tmp_path / "k" / "report.md").read_text()
    for text in (out, report):
        firsts = [line.split()[0] for line in text.splitlines() if line.startswith("0.")]
        assert firsts == ["0.3", "0.6155", "0.616"], text  # 0.6155 and 0.616 are two design points, not 0.616 twice


UNGUARDED = """\
import harness

harness.sweep({sweep!r}, workers=2, out={out!r}, progress=False)  # no `if __name__ == "__main__":`
"""


def test_a_pool_broken_by_an_unguarded_script_names_the_guard(tmp_path):
    path = _sweep_file(tmp_path)
    script = tmp_path / "unguarded.py"
    script.write_text(UNGUARDED.format(sweep=str(path), out=str(tmp_path / "out")))
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 1
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("harness.campaigns.executors.CampaignAborted: a worker process died"), r.stderr
    assert f'{script} has no `if __name__ == "__main__":` guard' in last
    # the same script guarded runs
    body = UNGUARDED.format(sweep=str(path), out=str(tmp_path / "out")).replace("harness.sweep(", 'if __name__ == "__main__":\n    harness.sweep(')
    script.write_text(body)
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr


# -- cluster addresses --------------------------------------------------------

class _Silent(socketserver.BaseRequestHandler):
    def handle(self):
        time.sleep(60)  # accepts, never answers


class _Http(socketserver.BaseRequestHandler):
    def handle(self):
        self.request.recv(1024)
        self.request.sendall(b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\n\r\nok" * 64)


@pytest.fixture
def server():
    servers = []

    def start(handler):
        s = socketserver.ThreadingTCPServer(("127.0.0.1", 0), handler)
        s.daemon_threads = True
        threading.Thread(target=s.serve_forever, daemon=True).start()
        servers.append(s)
        return f"tcp://127.0.0.1:{s.server_address[1]}"

    yield start
    for s in servers:
        s.shutdown()
        s.server_close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("address", ["", "foo", "ucx://127.0.0.1:8786", "tcp://127.0.0.1:99999", "PORT"])
def test_bad_scheduler_addresses_are_bad_input(tmp_path, address):
    address = address.replace("PORT", f"tcp://127.0.0.1:{_free_port()}")
    started = time.monotonic()
    code, _, err = cli("sweep", _sweep_file(tmp_path), "--out", tmp_path, "--scheduler", address)
    assert code == 2 and "--scheduler" in err and "Traceback" not in err
    assert time.monotonic() - started < 10.0


@pytest.mark.parametrize("handler", [_Silent, _Http], ids=["silent", "http"])
def test_something_that_is_not_a_scheduler_is_bad_input_within_bounded_time(tmp_path, server, handler):
    address = server(handler)
    started = time.monotonic()
    code, _, err = cli("sweep", _sweep_file(tmp_path), "--out", tmp_path, "--scheduler", address)
    assert code == 2 and "did not answer as one" in err
    assert time.monotonic() - started < 20.0  # the handshake's deadline, 10 s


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

@pytest.fixture(scope="module")
def measured():
    return fly_all(LocalExecutor(2))


def test_every_shipped_scenario_holds_its_baseline(measured):
    verdicts = compare(read_baselines(), measured)
    assert len(verdicts) == len(BASELINE_MODES) * len(scenario_files(SCENARIOS))
    assert all(v.ok for v in verdicts), [v for v in verdicts if not v.ok]


def test_every_shipped_scenario_passes_its_own_criteria_in_every_mode(measured):
    # twin mode judges its aircraft, which fly as in 6dof
    failing = [(name, mode) for name, modes in measured.items() for mode, m in modes.items() if not m["expect_passed"]]
    assert not failing


def test_the_baselines_record_whether_each_scenario_is_converged():
    for name, modes in read_baselines().items():
        for mode, m in modes.items():
            assert isinstance(m["step"]["converged"], bool), (name, mode)


def test_baseline_check_catches_a_halved_ra():
    code, out, _ = cli("baseline", "check", "--mode", "unicycle", "--scenario", "paper_head_on", "--set", "law.Ra_m=2", "--workers", "1")
    assert code == 1 and "FAIL: margin dropped by 8.9 %" in out
    code, out, _ = cli("baseline", "check", "--mode", "unicycle", "--scenario", "paper_head_on", "--set", "law.kind=navigation_only", "--workers", "1")
    assert code == 1 and "FAIL: intrusions 0 -> 1" in out


def test_baseline_check_refuses_a_typo_before_flying():
    started = time.monotonic()
    code, _, err = cli("baseline", "check", "--set", "law.Raa=2", "--workers", "1")
    assert code == 2 and 'law.Raa (set by --set): unknown key (did you mean "Ra_m"?)' in err
    assert time.monotonic() - started < 10.0  # validated, not flown



def test_a_sweep_tabulates_the_separation_volumes_its_runs_check(tmp_path):
    # head on at the paper's speeds, volumes scaled to the Aerosonde (NMAC 3.05 radii, well clear 12.2):
    # the law keeps clear of NMAC and cannot of well clear, which is wider than its avoidance range
    sweep = tmp_path / "vol.toml"
    sweep.write_text(f'name = "vol"\nbase = "{ROOT / "scenarios" / "encounters" / "head_on.toml"}"\nseeds = 2\n'
                     'set = [\'volumes=["nmac", "well_clear_suas"]\']\n[grid]\n"encounter.miss_m" = [0.0, 3.0]\n')
    assert cli("sweep", sweep, "--workers", 1, "--out", tmp_path)[0] == 0
    results = list(csv.DictReader(open(tmp_path / "vol" / "results.csv")))
    header = list(results[0])
    assert header.index("well_clear_suas_pairs_entered") < header.index("error")
    points = list(csv.DictReader(open(tmp_path / "vol" / "aggregate.csv")))
    for p in points:
        rows = [r for r in results if r["point"] == p["point"]]
        for v in ("nmac", "well_clear_suas"):
            entered = sum(int(r[f"{v}_pairs_entered"]) > 0 for r in rows)
            assert int(p[f"{v}_runs_entered"]) == entered
            assert float(p[f"{v}_margin_min_m"]) == min(float(r[f"{v}_min_margin_m"]) for r in rows)
        assert p["nmac_runs_entered"] == "0" and p["well_clear_suas_runs_entered"] == "2"

"""The Python API: typed results, what it writes (and does not), cheap imports, the example script."""

import dataclasses
import json
import os
import subprocess
import sys

import pandas as pd
import pytest
from conftest import ROOT, fly, scenario_path, verify_rrd

from harness import ConfigError, RunResult, SweepResult, analyse_gains, load_scenario, read_run, run, sweep


def test_run_without_out_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = run(scenario_path("paper_head_on"), progress=False)
    assert list(tmp_path.iterdir()) == []
    assert isinstance(result, RunResult) and isinstance(result.timeseries, pd.DataFrame)
    assert (result.run_dir, result.summary_path, result.recording_path, result.timeseries_path) == (None,) * 4
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.summary = None
    # the same figures as the loop's own summary
    assert result.summary.min_margin_m == fly("paper_head_on").min_margin_m
    assert result.passed


def test_run_with_out_writes_the_run_folder(tmp_path):
    result = run(scenario_path("paper_head_on"), out=tmp_path, progress=False)
    assert result.run_dir == tmp_path / "paper_head_on"
    assert sorted(p.name for p in result.run_dir.iterdir()) == ["recording.rrd", "summary.json", "timeseries.parquet"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper_head_on"]  # no staging folder left
    assert verify_rrd(result.recording_path) == 0
    assert json.loads(result.summary_path.read_text())["min_margin_m"] == result.summary.min_margin_m
    again = read_run(result.run_dir)
    assert again.summary == result.summary
    pd.testing.assert_frame_equal(again.timeseries, result.timeseries, check_exact=True)


def test_run_accepts_a_loaded_scenario_and_overrides():
    scenario = load_scenario(scenario_path("paper_head_on"))
    a = run(scenario, set=("law.Ra_m=8",), progress=False)
    b = run(scenario_path("paper_head_on"), set=("law.Ra_m=8",), progress=False)
    assert a.summary.min_margin_m == b.summary.min_margin_m != fly("paper_head_on").min_margin_m
    pd.testing.assert_frame_equal(a.timeseries, b.timeseries, check_exact=True)


def test_bad_input_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError) as bad:
        run(scenario_path("paper_head_on"), set=("law.K_per_s=-1",), out=tmp_path, progress=False)
    assert "law.K_per_s" in bad.value.render()
    assert list(tmp_path.iterdir()) == []  # refused before anything was written
    with pytest.raises(ConfigError, match="no such file"):
        run(tmp_path / "missing.toml", progress=False)
    with pytest.raises(ConfigError, match="aircraft"):
        analyse_gains("no_such_aircraft")
    with pytest.raises(ConfigError, match="set.roll_kp"):
        analyse_gains("aerosonde", set={"roll_kp": -1.0})


def test_sweep_returns_its_tables(tmp_path):
    result = sweep(ROOT / "docs" / "examples" / "small_sweep.toml", workers=1, out=tmp_path, progress=False)
    assert isinstance(result, SweepResult) and result.out_dir == tmp_path / "head_on_ra"
    assert len(result.results) == 8 and result.all_completed  # 4 values of Ra x 2 seeds
    assert sorted(result.results["law.Ra_m"].unique()) == [1.0, 2.0, 4.0, 8.0]
    assert result.report_path.is_file() and all(p.is_file() for p in result.plots)
    # a wider Ra starts avoiding earlier: the worst margin grows with it
    worst = result.results.groupby("law.Ra_m").min_margin_m.min()
    assert worst.is_monotonic_increasing
    again = sweep(ROOT / "docs" / "examples" / "small_sweep.toml", workers=1, out=tmp_path, progress=False)
    assert again.ran == 0  # resumed: every run kept
    pd.testing.assert_frame_equal(again.results, result.results)


def test_import_harness_loads_no_heavy_module():
    code = (
        "import sys, harness; "
        "heavy = [m for m in ('jsbsim', 'rerun', 'pandas', 'pyarrow', 'matplotlib', 'numba') if m in sys.modules]; "
        "from harness import run; "
        "print(heavy, run.__module__)"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert out.split() == ["[]", "harness.api"]


def test_the_example_script_runs(tmp_path):
    script = ROOT / "docs" / "examples" / "read_results.py"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr
    for name in ("margin_vs_ra.png", "bank_and_turn_rate.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "largest |bank|" in done.stdout


@pytest.fixture(scope="module")
def own_aircraft(tmp_path_factory):
    """A search directory holding a profile the package lacks: the c172p's, named myplane."""
    home = tmp_path_factory.mktemp("hangar")
    (home / "profiles").mkdir()
    text = (ROOT / "aircraft" / "profiles" / "c172p.toml").read_text()
    (home / "profiles" / "myplane.toml").write_text(text.replace('name = "c172p"', 'name = "myplane"', 1))
    return home


def test_run_and_sweep_find_aircraft_on_aircraft_path(tmp_path, own_aircraft):
    flying = ("agent_defaults.aircraft=myplane",)
    with pytest.raises(ConfigError, match="myplane"):
        run(scenario_path("paper_head_on"), set=flying, progress=False)
    with pytest.raises(ConfigError, match="aircraft_path"):
        run(scenario_path("paper_head_on"), set=flying, aircraft_path=tmp_path / "missing", progress=False)
    result = run(scenario_path("paper_head_on"), set=flying, aircraft_path=own_aircraft, progress=False)
    assert list(result.summary.aircraft) == ["myplane"] and result.summary.completed
    scenario = load_scenario(scenario_path("paper_head_on"), flying, (own_aircraft,))
    again = run(scenario, set=("law.Ra_m=4.0",), aircraft_path=[own_aircraft], progress=False)  # searched again with `set`
    assert again.summary.min_margin_m == result.summary.min_margin_m  # Ra_m = 4 is the file's own value
    file = tmp_path / "own.toml"
    file.write_text(
        f'name = "own"\nbase = "{scenario_path("paper_head_on").as_posix()}"\nmode = "unicycle"\nseed = 1\nseeds = 1\n'
        'set = ["agent_defaults.aircraft=myplane"]\n\n[grid]\n"law.Ra_m" = [4.0]\n'
    )
    with pytest.raises(ConfigError, match="myplane"):
        sweep(file, workers=1, out=tmp_path / "runs", progress=False)
    campaign = sweep(file, workers=1, out=tmp_path / "runs", aircraft_path=own_aircraft, progress=False)
    assert campaign.all_completed and campaign.results.min_margin_m.tolist() == [result.summary.min_margin_m]


def test_analyse_gains_takes_a_name_on_aircraft_path_or_a_profile_file(own_aircraft):
    with pytest.raises(ConfigError, match="myplane"):
        analyse_gains("myplane", progress=False)
    by_name = analyse_gains("myplane", aircraft_path=own_aircraft, progress=False)
    by_file = analyse_gains(own_aircraft / "profiles" / "myplane.toml", progress=False)
    assert by_name.profile.name == by_file.profile.name == "myplane"
    margins = [[lp.margins for lp in p.loops] for p in by_name.points]
    assert margins == [[lp.margins for lp in p.loops] for p in by_file.points]  # one file, the same analysis, bit for bit
    assert by_name.passed  # the c172p's gains, under another name


def test_falsify_finds_the_planted_intrusion_and_returns_its_history(tmp_path):
    from harness import falsify

    # head on, avoidance off: the margin is |miss| - 2, lowest (-2) at miss 0, inside the box
    result = falsify(ROOT / "scenarios" / "estimates" / "head_on_parallel.toml", {"encounter.miss_m": (-3.0, 5.0)},
                     budget=24, workers=1, out=tmp_path, progress=False, keep=tmp_path / "kept")
    assert result.violation and result.lowest < 0
    assert len(result.history) == 24 and result.ran == 24
    assert result.history.objective.min() == result.lowest
    assert (result.worst_dir / "recording.rrd").is_file() and result.kept.is_file()
    again = falsify(ROOT / "scenarios" / "estimates" / "head_on_parallel.toml", {"encounter.miss_m": (-3.0, 5.0)},
                    budget=24, workers=1, out=tmp_path, progress=False)
    assert again.ran == 0 and again.lowest == result.lowest  # resumed: every run read back, same search


def test_estimate_returns_its_figures_and_samples(tmp_path):
    from harness import estimate

    result = estimate(ROOT / "scenarios" / "estimates" / "head_on_1e-2.toml", method="monte_carlo", budget=200, workers=1,
                      out=tmp_path, progress=False)
    e = result.estimate
    assert e.runs == 200 == len(result.samples) and result.ran == 200
    assert e.events == int((result.samples.min_margin_m < 0).sum()) == int(result.samples.event.sum())
    assert result.plot_path.is_file() and result.report_path.is_file()


def test_falsify_and_estimate_bad_input_is_a_config_error(tmp_path):
    from harness import estimate, falsify

    with pytest.raises(ConfigError, match="--over"):
        falsify(ROOT / "scenarios" / "estimates" / "head_on_parallel.toml", ["encounter.miss_m=5:1"], out=tmp_path, progress=False)
    with pytest.raises(ConfigError, match="--method"):
        estimate(ROOT / "scenarios" / "estimates" / "head_on_1e-2.toml", method="bogus", out=tmp_path, progress=False)
    assert not any(tmp_path.iterdir())

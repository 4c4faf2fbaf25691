"""Named separation volumes: NMAC, small-UAS well clear and the scenario's own, checked beside the collision radius.

The geometry is built by hand: two agents fly head on along parallel tracks
a known lateral offset and altitude difference apart, avoidance off
(``navigation_only``), so each volume's entry, time inside and penetrations
follow from the distances alone. Then: the aircraft defaults on a short
6-DOF run, the paper-units scaling, the [expect] key, bad input, and the
three paths of the loop (and the two pair searches) giving the same figures.
"""

import json
import math
import types

import numpy as np
import pytest

from harness.campaigns.rows import headline_row
from harness.config.scenario import load_scenario
from harness.config.volumes import STANDARD_VOLUMES
from harness.flight import fly
from harness.results.records import to_json
from harness.results.timeseries import MemorySink
from harness.sim.loop import simulate
from harness.sim.setup import prepare_run
from harness.sim.volumes import VolumeMonitor

from conftest import SCENARIOS, cli
from test_compiled_loop import assert_paths_agree, assert_sixdof_paths_agree

LAW_HZ = 20  # the scenarios' sensing.rate_hz: volumes are observed at law steps
STEP_S = 1.0 / LAW_HZ
# Positions come from integrating the unicycle tick by tick (120 Hz for 60 s): their rounding
# is some 1e-12 m, so distances the geometry fixes hold to this.
GEOMETRY_M = 1e-9


def parallel_tracks(tmp_path, offset_m=100.0, dz_m=20.0, speed_mps=20.0, gap_m=1000.0, extra="", duration_s=60.0, defaults=""):
    """Two agents head on, ``offset_m`` apart laterally and ``dz_m`` vertically, ``gap_m`` apart
    along track at the start, at ``speed_mps`` each (the band closed: the speed is exact), in
    metres (``sixdof.units = "physical"``); ``extra``: top-level keys, ``defaults``: more of [agent_defaults]."""
    text = f"""
name = "parallel"
seed = 1
{extra}
[simulation]
duration_s = {duration_s}
[sixdof]
units = "physical"
[law]
kind = "navigation_only"
[agent_defaults]
v_min_mps = {speed_mps}
v_max_mps = {speed_mps}
{defaults}
[custom_volumes.box]
horizontal_m = 150.0
vertical_m = 30.0
[custom_volumes.thin]
horizontal_m = 150.0
vertical_m = 15.0
[[agents]]
id = "north"
start_m = [0.0, 0.0]
heading_deg = 0.0
waypoints_m = [[0.0, 5000.0]]
[[agents]]
id = "south"
start_m = [{offset_m}, {gap_m}]
heading_deg = 180.0
waypoints_m = [[{offset_m}, -5000.0]]
altitude_m = {dz_m}
"""
    path = tmp_path / "parallel.toml"
    path.write_text(text)
    return path


def by_hand(horizontal_m, vertical_m, offset_m=100.0, dz_m=20.0, closing_mps=40.0, gap_m=1000.0):
    """A volume's figures for the parallel tracks, from the geometry: the pair is inside while its
    along-track gap is below ``sqrt(H^2 - offset^2)`` (and ``dz < V`` throughout). The monitor tests
    each interval between law steps at its closest approach: closing, that is the step's end, so
    the entry is the first step inside; opening, the interval's start, so the step after the last
    one inside still sees the pair inside, and the next ends the episode."""
    half_m = math.sqrt(horizontal_m**2 - offset_m**2)
    steps = np.arange(0, 60 * LAW_HZ + 1)
    gap = np.abs(gap_m - closing_mps * steps * STEP_S)
    inside = np.flatnonzero(gap < half_m)
    first, last = inside[0], inside[-1]
    return {
        "first_entry_s": first * STEP_S,
        "duration_s": (last + 2 - first) * STEP_S,
        "worst_horizontal_penetration_m": horizontal_m - offset_m,  # at the closest approach, which falls on a law step (25 s)
        "worst_vertical_penetration_m": vertical_m - dz_m,
        "min_margin_m": offset_m - horizontal_m,  # horizontal: the pair overlaps vertically
    }


def test_each_volume_on_parallel_tracks_matches_the_geometry(tmp_path):
    path = parallel_tracks(tmp_path, extra='volumes = ["nmac", "well_clear_suas", "box", "thin"]')
    summary = fly(prepare_run(load_scenario(path), "unicycle", str(path)))
    assert summary.intrusions == 0  # 100 m apart, 1 m radii: only the volumes are entered
    for name, size in (("nmac", STANDARD_VOLUMES["nmac"]), ("well_clear_suas", STANDARD_VOLUMES["well_clear_suas"]), ("box", (150.0, 30.0))):
        h, v = (size.horizontal_m, size.vertical_m) if hasattr(size, "horizontal_m") else size
        record = summary.volume(name)
        assert (record.horizontal_m, record.vertical_m, record.scale) == (h, v, None)  # physical units: metres as defined
        assert record.pairs_entered == 1 and record.min_margin_m == record.pairs[0].min_margin_m
        entry = record.pairs[0]
        assert entry.pair == ("north", "south") and entry.episodes == 1 and not entry.inside_at_end
        want = by_hand(h, v)
        # times are ticks of law steps, exact
        assert (entry.first_entry_s, entry.duration_s) == (pytest.approx(want["first_entry_s"], abs=1e-12), pytest.approx(want["duration_s"], abs=1e-12))
        for key in ("worst_horizontal_penetration_m", "worst_vertical_penetration_m", "min_margin_m"):
            assert getattr(entry, key) == pytest.approx(want[key], abs=GEOMETRY_M), (name, key)
    # the box, by hand: inside while the gap is below sqrt(150^2 - 100^2) = 111.8 m: from 22.25 s (gap 110 m) to the
    # step at 27.85 s, whose interval starts at a gap of 112 m
    box = summary.volume("box").pairs[0]
    assert box.first_entry_s == 22.25 and box.duration_s == pytest.approx(5.6, abs=1e-12)  # 1e-12: a difference of tick times / rate
    # 20 m apart vertically, the thin volume (15 m) is never entered: its margin is the vertical one, 20 - 15
    thin = summary.volume("thin")
    assert thin.pairs_entered == 0 and thin.pairs == () and thin.min_margin_m == 5.0


def test_a_volume_at_paper_units_is_checked_after_scaling_to_the_aircraft(tmp_path):
    name = "paper_head_on"
    scenario = load_scenario(SCENARIOS / f"{name}.toml", ['volumes=["nmac", "well_clear_suas"]'])
    summary = fly(prepare_run(scenario, "unicycle"))
    nmac = summary.volume("nmac")
    L = 50.0  # the Aerosonde's collision radius (aircraft/profiles/aerosonde.toml), the length scale of its 6-DOF twin
    assert nmac.scale.length_scale_m == L and "aerosonde" in nmac.scale.source
    assert nmac.horizontal_m == 152.4 / L and nmac.vertical_m == 30.48 / L
    # one altitude: the margin is the horizontal one, the same closest approach as the collision margin's
    assert nmac.min_margin_m == summary.min_separation_m - 152.4 / L
    # the paper's head-on passes some 10 radii apart: outside NMAC (3 radii), inside small-UAS well clear (12.2 radii)
    well_clear = summary.volume("well_clear_suas")
    assert summary.min_separation_m < 609.6 / L and nmac.pairs_entered == 0 and well_clear.pairs_entered == 1
    # the same closest approach, at one altitude (the unicycles' exact 0)
    assert well_clear.pairs[0].worst_horizontal_penetration_m == 609.6 / L - summary.min_separation_m
    assert well_clear.pairs[0].worst_vertical_penetration_m == 76.2 / L
    # an explicit scale is the one applied, and named
    scaled = fly(prepare_run(load_scenario(SCENARIOS / f"{name}.toml", ['volumes=["nmac"]', "sixdof.length_scale_m=10"]), "unicycle"))
    assert scaled.volume("nmac").horizontal_m == 15.24 and scaled.volume("nmac").scale.source == "sixdof.length_scale_m"
    # what the console says
    code, out, _ = cli("run", SCENARIOS / f"{name}.toml", "--set", 'volumes=["nmac"]', "--out", tmp_path, "--no-record")
    assert "volumes in paper units, metres / L: L = 50 m, the collision radius of aerosonde" in out
    line = next(x for x in out.splitlines() if x.startswith("volume nmac"))
    assert "(152.4 m x 30.48 m = 3.048 x 0.6096): min margin" in line and "paper units, no pair entered" in line
    written = json.loads((tmp_path / name / "summary.json").read_text())
    assert written["volumes"][0]["scale"]["length_scale_m"] == L


def test_a_unicycle_run_checks_no_volume_unless_told(tmp_path):
    summary = fly(prepare_run(load_scenario(SCENARIOS / "paper_head_on.toml"), "unicycle"))
    assert summary.volumes is None and "volumes" not in summary.to_json()
    assert not any(k.endswith("_pairs_entered") for k in headline_row(summary))


def test_aircraft_check_nmac_and_well_clear_by_default(tmp_path):
    """Two Aerosondes head on, 120 m apart laterally and 15 m vertically (inside NMAC's 152.4 m /
    30.48 m), for 30 s of flight: entry and exit against their own time series."""
    path = parallel_tracks(tmp_path, offset_m=120.0, dz_m=15.0, speed_mps=25.0, duration_s=30.0, defaults="radius_m = 50.0\nhalf_height_m = 10.0")
    sink_dir = tmp_path / "out"
    code, _, err = cli("run", path, "--mode", "6dof", "--out", sink_dir, "--no-record")
    assert code in (0, 1), err  # no [expect]: 0; the run itself must complete
    summary = json.loads((sink_dir / "parallel" / "summary.json").read_text())
    names = [v["name"] for v in summary["volumes"]]
    assert names == ["nmac", "well_clear_suas"]
    for v in summary["volumes"]:
        standard = STANDARD_VOLUMES[v["name"]]
        assert (v["horizontal_m"], v["vertical_m"], v.get("scale")) == (standard.horizontal_m, standard.vertical_m, None)
        # the pair's vertical distance stays below V (15 m +- the altitude holds' few metres): the margin is horizontal,
        # from the same closest approaches as the collision margin's
        assert v["min_margin_m"] == summary["min_separation_m"] - standard.horizontal_m
        assert v["pairs_entered"] == 1
    import pandas as pd

    frame = pd.read_parquet(sink_dir / "parallel" / "timeseries.parquet")
    a, b = (frame[frame.agent == k].reset_index(drop=True) for k in ("north", "south"))
    horizontal = np.hypot(a.east_m - b.east_m, a.north_m - b.north_m).to_numpy()
    vertical = np.abs(a.altitude_m - b.altitude_m).to_numpy()
    time_s = a.time_s.to_numpy()
    nmac = summary["volumes"][0]["pairs"][0]
    inside = np.flatnonzero((horizontal < 152.4) & (vertical < 30.48))
    # closing, a step's interval is closest at its end: the entry is the first step inside; opening, at its start
    assert nmac["first_entry_s"] == time_s[inside[0]]
    assert nmac["duration_s"] == pytest.approx(time_s[inside[-1]] + 2 * STEP_S - time_s[inside[0]], abs=1e-9)  # times: ticks / 120
    assert nmac["worst_vertical_penetration_m"] == pytest.approx(30.48 - vertical[inside].min(), abs=2.0)  # between steps |dz| moves by < 2 m
    row = headline_row(load_summary(sink_dir / "parallel" / "summary.json"))
    assert row["nmac_pairs_entered"] == 1 and row["well_clear_suas_min_margin_m"] == summary["volumes"][1]["min_margin_m"]


def load_summary(path):
    from harness.results.summary import Summary

    return Summary.from_json(json.loads(path.read_text()))


def test_clear_volumes_passes_and_fails_on_what_was_entered(tmp_path):
    path = parallel_tracks(tmp_path, extra='volumes = ["nmac", "thin"]')
    text = path.read_text() + '\n[expect]\nclear_volumes = ["thin"]\n'
    path.write_text(text)
    code, out, err = cli("run", path, "--out", tmp_path / "a", "--no-record")
    assert code == 0, out + err
    assert "pairs inside thin: 0" in out
    path.write_text(text.replace('clear_volumes = ["thin"]', 'clear_volumes = ["thin", "nmac"]'))
    code, out, _ = cli("run", path, "--out", tmp_path / "b", "--no-record")
    assert code == 1 and "FAIL pairs inside nmac: 1 (required 0)" in out


@pytest.mark.parametrize("extra, key, says", [
    ('volumes = ["nmca"]', "volumes[0]", 'did you mean "nmac"?'),
    ('volumes = ["nmac", "nmac"]', "volumes[1]", "a volume not already listed"),
    ('volumes = ["boks"]', "volumes[0]", 'or one of [custom_volumes] (box, thin) (did you mean "box"?)'),
    ("[custom_volumes.nmac]\nhorizontal_m = 10.0\nvertical_m = 5.0", "custom_volumes.nmac", "a name other than the standard volumes'"),
    ('[custom_volumes."bad-name"]\nhorizontal_m = 10.0\nvertical_m = 5.0', 'custom_volumes.bad-name', "letters, digits and _"),
    ("[custom_volumes.flat]\nhorizontal_m = 10.0\nvertical_m = 0.0", "custom_volumes.flat.vertical_m", "a number > 0"),
    ("[custom_volumes.half]\nhorizontal_m = 10.0", "custom_volumes.half.vertical_m", "missing"),
    ('[expect]\nclear_volumes = ["nmac"]', "expect.clear_volumes[0]", "a volume this unicycle run checks (none): add it to `volumes`"),
])
def test_bad_volumes_are_exit_2_before_anything_is_written(tmp_path, extra, key, says):
    path = parallel_tracks(tmp_path)
    text = path.read_text()
    # a table after the agents would swallow their keys: top-level keys before, tables at the end
    text = (extra + "\n" + text) if extra.startswith("volumes") else (text + "\n" + extra + "\n")
    path.write_text(text)
    code, out, err = cli("run", path, "--out", tmp_path / "out", "--no-record")
    assert code == 2 and "Traceback" not in err, err
    assert key in err and says in err, err
    assert not (tmp_path / "out").exists()


def test_volumes_set_on_the_command_line(tmp_path):
    path = parallel_tracks(tmp_path)
    code, out, err = cli("run", path, "--set", 'volumes=["box"]', "--out", tmp_path, "--no-record")
    assert code == 0, err
    assert [v["name"] for v in json.loads((tmp_path / "parallel" / "summary.json").read_text())["volumes"]] == ["box"]
    code, _, err = cli("check", path, "--mode", "6dof", "--set", 'volumes=["nmac", "wel_clear"]')
    assert code == 2 and 'volumes[1] (set by --set): got "wel_clear"' in err and "well_clear_suas" in err
    # none at all: the aircraft defaults turned off
    setup = prepare_run(load_scenario(path, ["volumes=[]"]), "6dof")
    assert setup.volumes == ()


# -- the same figures on every path -----------------------------------------------------------

def test_the_three_paths_agree_on_the_volumes(tmp_path, monkeypatch):
    """The numpy loop, the generic loop with compiled stages and the compiled loop feed the
    volumes the same rows: the same summaries (volumes included), bit for bit, in both worlds."""
    path = parallel_tracks(tmp_path, extra='volumes = ["nmac", "box", "thin"]')
    setup = prepare_run(load_scenario(path), "unicycle", str(path))
    spec = assert_paths_agree(setup, monkeypatch)
    assert [v["pairs_entered"] for v in spec[1]["volumes"]] == [1, 1, 0]
    # an encounter with arrivals mid-run, agents at several altitudes, intrusions: in paper units, scaled
    crossing = SCENARIOS / "paper_five_crossing.toml"
    overrides = ("law.kind=navigation_only", "agents[0].altitude_m=0.5", "agents[1].altitude_m=0.3", 'volumes=["nmac", "well_clear_suas"]')
    spec = assert_paths_agree(prepare_run(load_scenario(crossing, overrides), "unicycle", str(crossing), overrides), monkeypatch)
    assert spec[1]["volumes"][0]["pairs_entered"] > 0
    sixdof = prepare_run(load_scenario(SCENARIOS / "paper_head_on.toml", ["simulation.duration_s=4"]), "6dof")
    assert [v["name"] for v in assert_sixdof_paths_agree(sixdof, monkeypatch)[1]["volumes"]] == ["nmac", "well_clear_suas"]


def test_the_cell_list_and_the_dense_sweep_give_the_same_volumes():
    """A large fleet's monitor (pairs from the cell list, slots as they appear) against the dense
    one on the same rows: 20 agents of a random airspace, navigation only (entries, exits, arrivals)."""
    overrides = ("seed=4", "encounter.n_agents=20", "law.kind=navigation_only", 'volumes=["nmac", "well_clear_suas"]', "simulation.duration_s=80")
    setup = prepare_run(load_scenario(SCENARIOS / "encounters" / "random_airspace.toml", overrides), "unicycle")
    sink = MemorySink(setup)
    run = simulate(setup, "unicycle", series=sink)
    frame = sink.frame()
    n = setup.agents.n
    steps = len(frame) // n

    def column(name):
        return frame[name].to_numpy().reshape(steps, n)

    block = types.SimpleNamespace(tick=column("tick")[:, 0], active=column("active"),
                                  values={k: column(k) for k in ("east_m", "north_m", "altitude_m")})
    monitors = {dense: VolumeMonitor(setup.agents.ids, setup.volumes, setup.rates.tick_hz, dense=dense) for dense in (True, False)}
    for monitor in monitors.values():
        monitor.block(block)
        monitor.finish(run.ended_tick)
    dense, sparse = (to_json(monitors[d].records()) for d in (True, False))
    assert dense == to_json(run.volumes.records())  # the rows read back from the series are the rows the run observed
    entered = [v["pairs"] for v in dense]
    # NMAC lies inside well clear: whoever entered it entered both
    assert entered[0] and {tuple(e["pair"]) for e in entered[0]} <= {tuple(e["pair"]) for e in entered[1]}
    # the cell list reports only pairs that came within reach: every pair that entered, and margins as small
    assert [v["pairs"] for v in sparse] == entered
    assert [v["min_margin_m"] for v in sparse] == [v["min_margin_m"] for v in dense]

"""`harness compare`: the same encounters flown by several laws, the metrics against navigation_only,
the state-based conflict detection behind DEP, resumption, and bad input."""

import csv
import json
import math
import shlex

import numpy as np
import pytest

from harness.campaigns.compare_stats import against_reference, law_table
from harness.results.conflicts import ConflictCounter, closest_approach, in_conflict

from conftest import ROOT, cli

EXTERNAL_LAW = ROOT / "tests" / "data" / "external_law"  # slowdown_law: always_slow (no Ra_m), closing_slow (stateful)
HEAD_ON = ROOT / "scenarios" / "paper_head_on.toml"
FAST = "simulation.tick_rate_hz=20"  # unicycle arcs are exact at any tick rate; six times fewer ticks


@pytest.fixture
def external_law(monkeypatch):
    """The test law package importable here and in spawned workers (they read PYTHONPATH)."""
    monkeypatch.syspath_prepend(str(EXTERNAL_LAW))
    monkeypatch.setenv("PYTHONPATH", str(EXTERNAL_LAW))


def _csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def _head_on(offset_m: float, name: str) -> str:
    """Two agents head on along north, the second offset east by ``offset_m``: flying straight (navigation
    only) they pass at exactly that distance at t = 50 s, a law step."""
    return f"""name = "{name}"
seed = 3
[simulation]
duration_s = 120.0
tick_rate_hz = 20
[agent_defaults]
radius_m = 1.0
v_min_mps = 0.8
v_max_mps = 1.0
[[agents]]
id = "south"
start_m = [0.0, -50.0]
heading_deg = 0.0
waypoints_m = [[0.0, 50.0]]
[[agents]]
id = "north"
start_m = [{offset_m!r}, 50.0]
heading_deg = 180.0
waypoints_m = [[{offset_m!r}, -50.0]]
"""


# --- conflict detection against hand-calculated geometry -------------------------------------


def test_closest_approach_within_the_lookahead_by_hand():
    # 40 m apart along x, 1.2 m offset, closing at 2 m/s: unbounded closest approach at t = 20 s, 1.2 m
    t, d = closest_approach(np.array([40.0, 1.2]), np.array([-2.0, 0.0]), 30.0)
    assert t == 20.0 and d == pytest.approx(1.2, abs=1e-12)  # 1e-12: the float rounding of dp + dv t
    # a 10 s look-ahead stops the extrapolation at 10 s: 20 m short, 1.2 m across
    t, d = closest_approach(np.array([40.0, 1.2]), np.array([-2.0, 0.0]), 10.0)
    assert t == 10.0 and d == pytest.approx(math.hypot(20.0, 1.2), abs=1e-12)  # as above: rounding of dp + dv t
    # diverging: the closest approach is now
    t, d = closest_approach(np.array([3.0, 4.0]), np.array([1.0, 0.0]), 10.0)
    assert t == 0.0 and d == 5.0
    # no relative motion: now, too
    t, d = closest_approach(np.array([3.0, 4.0]), np.array([0.0, 0.0]), 10.0)
    assert t == 0.0 and d == 5.0


def _head_on_steps(offset_m, duration_s=30.0, dt_s=0.05, gap_m=40.0, speed_mps=1.0):
    """Two agents closing head on at ``speed_mps`` each, starting ``gap_m`` apart along x."""
    t = np.arange(0.0, duration_s + dt_s / 2, dt_s)
    position = np.zeros((len(t), 2, 2))
    position[:, 0, 0] = -gap_m / 2 + speed_mps * t
    position[:, 1, 0] = gap_m / 2 - speed_mps * t
    position[:, 1, 1] = offset_m
    velocity = np.zeros_like(position)
    velocity[:, 0, 0], velocity[:, 1, 0] = speed_mps, -speed_mps
    return t, position, velocity


def test_a_head_on_conflict_starts_when_the_lookahead_reaches_it_and_is_one_episode():
    # r_i + r_j = 2 m, offset b = 1.2 m: the predicted miss is inside 2 m once the remaining gap
    # 40 - 2t is under 2T + sqrt(2^2 - 1.2^2) = 2T + 1.6 (T = 10 s): from t > 9.2 s; after the pass
    # the present distance is the closest, inside 2 m until the gap opens past 1.6 m: t < 20.8 s
    t, position, velocity = _head_on_steps(1.2)
    radius = np.array([1.0, 1.0])
    i, j = np.array([0]), np.array([1])
    conflict = in_conflict(position, velocity, radius, i, j, 10.0)[:, 0]
    steps = t[conflict]
    assert 9.2 < steps[0] <= 9.2 + 0.05 + 1e-9  # the first law step after 9.2 s (1e-9: the steps' float times)
    assert 20.8 - 0.05 - 1e-9 <= steps[-1] < 20.8
    assert np.all(np.diff(np.flatnonzero(conflict)) == 1)  # one unbroken stretch
    counter = ConflictCounter(radius, 10.0)
    counter.observe(position[:200], velocity[:200], np.ones((200, 2), dtype=bool))  # fed in two blocks: an episode spans them
    counter.observe(position[200:], velocity[200:], np.ones((len(t) - 200, 2), dtype=bool))
    assert counter.episodes == 1


def test_no_conflict_beyond_the_radii_or_for_agents_not_flying():
    t, position, velocity = _head_on_steps(2.5)  # passes 2.5 m apart: outside r_i + r_j = 2 m
    counter = ConflictCounter(np.array([1.0, 1.0]), 10.0)
    counter.observe(position, velocity, np.ones((len(t), 2), dtype=bool))
    assert counter.episodes == 0
    t, position, velocity = _head_on_steps(1.2)
    active = np.ones((len(t), 2), dtype=bool)
    active[t > 15.0, 1] = False  # the second agent arrives mid-conflict: the episode ends, no new one
    counter = ConflictCounter(np.array([1.0, 1.0]), 10.0)
    counter.observe(position, velocity, active)
    assert counter.episodes == 1


def test_large_fleets_count_conflicts_as_the_dense_test_does():
    # the same two-agent geometry twice (two episodes), far from 70 idle agents: beyond 64 agents only
    # pairs near enough are tested, and the count must not change
    t, position, velocity = _head_on_steps(1.2)
    n = 72
    pos = np.zeros((len(t), n, 2))
    vel = np.zeros_like(pos)
    pos[:, 2:, 0] = 1000.0 + 50.0 * np.arange(n - 2)  # idle, 50 m apart: never in conflict
    pos[:, 2:, 1] = 1000.0
    pos[:, :2], vel[:, :2] = position, velocity
    pos[:, 70:72] = position + np.array([0.0, 500.0])
    vel[:, 70:72] = velocity
    counter = ConflictCounter(np.ones(n), 10.0)
    assert not counter.dense
    counter.observe(pos, vel, np.ones((len(t), n), dtype=bool))
    assert counter.episodes == 2


# --- the metrics' arithmetic ------------------------------------------------------------------


def _row(law, encounter, intrusions, conflicts, status="completed", severity=None, margin=1.0):
    return {
        "law": law, "encounter": encounter, "status": status, "intrusions": intrusions, "conflicts": conflicts,
        "min_margin_m": margin, "los_severity_mean": severity, "los_severity_max": severity, "route_efficiency": 1.0,
        "all_arrived": True, "max_blocked_s": 0.0, "max_turn_rate_limited_s": 0.0,
    }


def test_ipr_and_dep_count_only_the_encounters_both_completed():
    reference = [_row("ref", 0, 2, 3), _row("ref", 1, 2, 1), _row("ref", 2, 5, 9, status="error")]
    law = [_row("a", 0, 1, 6), _row("a", 1, 0, 2), _row("a", 2, 0, 0)]
    got = against_reference(law, reference)
    # encounter 2 is out (the reference did not complete it): LoS 1 of 4, conflicts 8 of 4
    assert got["paired_encounters"] == 2
    assert got["ipr"] == 1.0 - 1 / 4
    assert got["dep"] == 8 / 4 - 1.0
    # a reference without LoS or conflicts leaves both undefined, never a division by zero
    none = against_reference([_row("a", 0, 0, 0)], [_row("ref", 0, 0, 0)])
    assert math.isnan(none["ipr"]) and math.isnan(none["dep"])


def test_severity_is_averaged_over_losses_of_separation_not_runs():
    rows = [_row("ref", 0, 3, 3, severity=0.2, margin=-0.4), _row("ref", 1, 1, 1, severity=0.6, margin=-1.2), _row("ref", 2, 0, 0)]
    (entry,) = law_table(rows, ["ref"], "ref")
    assert entry["los_severity_mean"] == pytest.approx((3 * 0.2 + 0.6) / 4, rel=1e-15)  # rel 1e-15: sums of three floats
    assert entry["los_severity_max"] == 0.6 and entry["los"] == 4 and entry["runs_with_intrusion"] == 2
    assert entry["ipr"] == 0.0 and entry["dep"] == 0.0  # the reference against itself


@pytest.fixture(scope="module")
def tiny_suite(tmp_path_factory):
    """Two head-on encounters, passed by navigation alone at 1.0 m and 0.5 m, compared once:
    (the comparison's folder, its printed table)."""
    tmp_path = tmp_path_factory.mktemp("tiny")
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "offset_10.toml").write_text(_head_on(1.0, "offset_10"))
    (suite / "offset_05.toml").write_text(_head_on(0.5, "offset_05"))
    code, out, err = cli("compare", suite, "--laws", "roelofsen2015", "--out", tmp_path / "out", "--workers", "1")
    assert code == 0, err
    return tmp_path / "out" / "compare" / "suite", out


def test_a_tiny_suite_gives_the_hand_calculated_severity_ipr_and_dep(tiny_suite):
    # navigation only passes the two encounters at 1.0 m and 0.5 m (straight lines): LoS severities
    # (2 - 1.0) / 2 = 0.5 and (2 - 0.5) / 2 = 0.75; one predicted conflict each
    folder, out = tiny_suite
    rows = {(r["law"], r["scenario"]): r for r in _csv(folder / "results.csv")}
    assert len(rows) == 4  # 2 encounters x (roelofsen2015 + the reference, flown unlisted)
    # 1e-9: the sampled pass at t = 50 s is exact up to the rounding of positions flown 1000 law steps
    assert float(rows[("navigation_only", "offset_10")]["los_severity_max"]) == pytest.approx(0.5, abs=1e-9)
    assert float(rows[("navigation_only", "offset_05")]["los_severity_max"]) == pytest.approx(0.75, abs=1e-9)
    assert rows[("navigation_only", "offset_10")]["conflicts"] == rows[("navigation_only", "offset_05")]["conflicts"] == "1"
    laws = {r["law"]: r for r in _csv(folder / "laws.csv")}
    ref, law = laws["navigation_only"], laws["roelofsen2015"]
    assert float(ref["los_severity_mean"]) == pytest.approx(0.625, abs=1e-9) and ref["los"] == "2"
    assert law["los"] == "0" and float(law["ipr"]) == 1.0  # 1 - 0 / 2: every loss prevented
    conflicts = sum(int(rows[("roelofsen2015", s)]["conflicts"]) for s in ("offset_10", "offset_05"))
    assert float(law["dep"]) == conflicts / 2 - 1.0
    assert "roelofsen2015" in out and "IPR" in out and "DEP" in out  # the per-law table, printed
    for name in ("report.md", "margin_distribution.png"):
        assert (folder / name).stat().st_size > 0


# --- the same rows on 1 and 2 workers, reruns, resume ----------------------------------------


def _sweep(tmp_path, seeds=2) -> str:
    path = tmp_path / "ra.toml"
    path.write_text(
        f'name = "ra"\nbase = "{HEAD_ON}"\nmode = "unicycle"\nseeds = {seeds}\n'
        f'set = ["{FAST}", "simulation.duration_s=110", "sensing.range_noise_m=0.2"]\n'
        '[grid]\n"law.Ra_m" = [2.0, 4.0]\n'
    )
    return path


def test_compare_gives_identical_rows_on_1_and_2_workers(tmp_path, external_law):
    path = _sweep(tmp_path)
    laws = "roelofsen2015,slowdown_law:always_slow"
    texts = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        code, _, err = cli("compare", path, "--laws", laws, "--law-set", "slowdown_law:always_slow.slow_by_mps=0.15",
                           "--out", out, "--workers", workers)
        assert code == 0, err
        texts[workers] = [(out / "compare" / "ra" / name).read_text() for name in ("results.csv", "laws.csv")]
    assert texts[1] == texts[2]
    rows = _csv(tmp_path / "w1" / "compare" / "ra" / "results.csv")
    assert len(rows) == 2 * 2 * 3  # 2 Ra values x 2 seeds x 3 laws
    assert {r["law"] for r in rows} == {"roelofsen2015", "slowdown_law:always_slow", "navigation_only"}
    # common random numbers: every law flies each encounter with the same seed
    for encounter in {r["encounter"] for r in rows}:
        assert len({r["seed"] for r in rows if r["encounter"] == encounter}) == 1
    slow = [r for r in rows if r["law"] == "slowdown_law:always_slow"]
    assert {r["dropped_keys"] for r in slow} == {"law.Ra_m"}  # it has no Ra: the swept key does not reach it
    assert (tmp_path / "w1" / "compare" / "ra" / "margin_vs_law_Ra_m.png").read_bytes()[:4] == b"\x89PNG"


def test_every_row_reruns_alone_from_its_command(tmp_path, external_law):
    path = _sweep(tmp_path, seeds=1)
    code, _, err = cli("compare", path, "--laws", "slowdown_law:always_slow", "--law-set", "slowdown_law:always_slow.slow_by_mps=0.15",
                       "--out", tmp_path / "out", "--workers", "1")
    assert code == 0, err
    for row in _csv(tmp_path / "out" / "compare" / "ra" / "results.csv"):
        argv = shlex.split(row["command"])
        code, _, err = cli(*argv[1:], "--out", tmp_path / "again", "--no-record")
        assert code in (0, 1), err  # 1: the run's own [expect] fails (navigation only intrudes), not bad input
        summary = json.loads((tmp_path / "again" / "paper_head_on" / "summary.json").read_text())
        assert summary["law"] == row["law"]
        assert repr(summary["min_margin_m"]) == row["min_margin_m"] and str(summary["intrusions"]) == row["intrusions"]  # bit for bit


def test_a_second_compare_reuses_the_stored_runs(tmp_path):
    args = ("compare", HEAD_ON, "--laws", "roelofsen2015", "--set", FAST, "--out", tmp_path, "--workers", "1")
    code, out, _ = cli(*args)
    assert code == 0 and "(2 run now, 0 from a previous pass)" in out
    first = (tmp_path / "compare" / "paper_head_on" / "results.csv").read_text()
    code, out, _ = cli(*args)
    assert code == 0 and "(0 run now, 2 from a previous pass)" in out
    assert (tmp_path / "compare" / "paper_head_on" / "results.csv").read_text() == first
    # another look-ahead changes what a row holds: every run flies again
    code, out, _ = cli(*args, "--lookahead-s", "5")
    assert code == 0 and "(2 run now, 0 from a previous pass)" in out


# --- bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize("args, names", [
    (["--laws", "nosuchlaw"], ["--laws", "nosuchlaw", "installed laws"]),
    (["--laws", ""], ["--laws", "comma-separated"]),
    (["--laws", "roelofsen2015", "--law-set", "roelofsen2015.nokey=1"], ["--law-set", "roelofsen2015.nokey", "Ra_m"]),
    (["--laws", "roelofsen2015", "--law-set", "mvp2.Ra_m=1"], ["--law-set", "mvp2", "roelofsen2015, navigation_only"]),
    (["--laws", "roelofsen2015", "--law-set", "Ra_m"], ["--law-set", "LAW.KEY=VALUE"]),
    (["--laws", "roelofsen2015", "--set", "law.kind=navigation_only"], ["--set", "law.kind", "--laws"]),
    (["--laws", "roelofsen2015", "--lookahead-s", "0"], ["--lookahead-s"]),
    (["--laws", "roelofsen2015", "--law-set", "roelofsen2015.Ra_m=40"], ["law roelofsen2015", "law.Ra_m"]),
])
def test_bad_input_is_exit_2_naming_the_key(tmp_path, args, names):
    code, _, err = cli("compare", HEAD_ON, *args, "--out", tmp_path)
    assert code == 2 and "Traceback" not in err, err
    for name in names:
        assert name in err, (name, err)
    assert not (tmp_path / "compare").exists()  # nothing written before the input is known good


def test_an_unknown_suite_is_exit_2_naming_it(tmp_path):
    code, _, err = cli("compare", tmp_path / "nowhere.toml", "--laws", "roelofsen2015", "--out", tmp_path)
    assert code == 2 and "nowhere.toml" in err and "no such file or folder" in err
    empty = tmp_path / "empty"
    empty.mkdir()
    code, _, err = cli("compare", empty, "--laws", "roelofsen2015", "--out", tmp_path)
    assert code == 2 and "no scenario files" in err


def test_the_python_api_reads_the_tables_compare_wrote(tmp_path):
    from harness.api import compare

    result = compare(HEAD_ON, ["roelofsen2015"], workers=1, out=tmp_path, set=[FAST], progress=False)
    assert result.out_dir == tmp_path / "compare" / "paper_head_on" and result.ran == 2
    assert list(result.laws.law) == ["roelofsen2015", "navigation_only"]
    by_law = result.laws.set_index("law")
    assert by_law.loc["roelofsen2015", "ipr"] == 1.0 and by_law.loc["navigation_only", "los"] == 1  # the head-on: nav only passes through
    assert len(result.results) == 2 and result.plots == (result.out_dir / "margin_distribution.png",)


# --- risk ratios against the reference ----------------------------------------------------------

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile


def test_risk_ratios_per_law_and_per_volume_pair_the_encounters_both_completed():
    def row(law, encounter, margin, nmac, status="completed"):
        r = _row(law, encounter, int(margin < 0), 0, status=status, margin=margin)
        return r | {"nmac_min_margin_m": nmac, "nmac_pairs_entered": int(nmac < 0)}

    reference = [row("ref", 0, -1.0, -5.0), row("ref", 1, -1.0, 5.0), row("ref", 2, -1.0, -5.0), row("ref", 3, 1.0, 5.0, status="error")]
    law = [row("a", 0, -0.5, -5.0), row("a", 1, 2.0, 5.0), row("a", 2, 2.0, 5.0), row("a", 3, -1.0, -5.0)]
    entries = {e["law"]: e for e in law_table(reference + law, ["a", "ref"], "ref")}
    a, ref = entries["a"], entries["ref"]
    # encounter 3 is out (the reference did not complete it): LoS 1 of 3; NMAC 1 of 2, both on encounter 0
    assert a["risk_ratio"] == 1 / 3 and a["nmac_risk_ratio"] == 1 / 2
    assert a["risk_ratio_low"] < 1 / 3 < a["risk_ratio_high"] and a["nmac_risk_ratio_low"] < 1 / 2 < a["nmac_risk_ratio_high"]
    # the reference against itself: exactly 1, inside the score interval k / (k + z^2) .. 1 + z^2 / k (docs/risk.md)
    assert ref["risk_ratio"] == 1.0 and ref["nmac_risk_ratio"] == 1.0
    assert ref["risk_ratio_low"] == pytest.approx(3 / (3 + Z95**2), rel=1e-9)  # 1e-9: the root finder's tolerance
    # a volume the rows carry without its pairs_entered column is not a volume
    plain = law_table([r | {"other_min_margin_m": -1.0} for r in reference], ["ref"], "ref")[0]
    assert "other_risk_ratio" not in plain and "nmac_risk_ratio" in plain


def test_compare_reports_each_laws_risk_ratio_with_its_interval(tiny_suite):
    # navigation only loses separation on both encounters (passes at 1.0 and 0.5 m), the paper's law on
    # neither: ratio 0, its upper bound z^2 / 2 (every encounter a reference-only event, docs/risk.md)
    folder, out = tiny_suite
    laws = {r["law"]: r for r in _csv(folder / "laws.csv")}
    law, ref = laws["roelofsen2015"], laws["navigation_only"]
    assert float(law["risk_ratio"]) == 0.0 and float(law["risk_ratio_low"]) == 0.0
    assert float(law["risk_ratio_high"]) == pytest.approx(Z95**2 / 2, rel=1e-9)  # 1e-9: the root finder's tolerance
    assert float(ref["risk_ratio"]) == 1.0
    assert float(ref["risk_ratio_low"]) == pytest.approx(2 / (2 + Z95**2), rel=1e-9)  # 1e-9: the root finder's tolerance
    assert float(ref["risk_ratio_high"]) == pytest.approx(1 + Z95**2 / 2, rel=1e-9)  # likewise
    report = (folder / "report.md").read_text()
    for text in (out, report):
        assert "risk ratio (95%)" in text and "0 [0, 1.92]" in text and "1 [0.342, 2.92]" in text
        assert "the high limit is an upper bound" in text


def test_the_python_api_carries_the_risk_ratios(tmp_path):
    from harness.api import compare

    result = compare(HEAD_ON, ["roelofsen2015"], workers=1, out=tmp_path, set=[FAST], progress=False)
    by_law = result.laws.set_index("law")
    # one encounter, a loss of separation for the reference only: 0 below the bound z^2 / 1
    assert by_law.loc["roelofsen2015", "risk_ratio"] == 0.0
    assert by_law.loc["roelofsen2015", "risk_ratio_high"] == pytest.approx(Z95**2, rel=1e-9)  # 1e-9: the root finder's tolerance

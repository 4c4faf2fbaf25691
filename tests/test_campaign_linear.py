"""Linear figures in campaigns: each distinct gain set analysed once, its figures beside the separation figures."""

import csv
import dataclasses
import json
import math
import warnings

import pytest

from harness.campaigns import linear
from harness.campaigns.executors import LocalExecutor
from harness.campaigns.report import write_outputs
from harness.campaigns.runner import run_campaign
from harness.campaigns.sweep import load_sweep
from harness.config.profiles import load_profile
from harness.gains.analysis import analyse

from conftest import CROSSING, SCENARIOS, cli

HEAD_ON = SCENARIOS / "encounters" / "head_on.toml"
# two distinct gain sets: the Aerosonde's designed roll gain, and twice it
ROLL_KP = (0.6155, 1.231)
KEY = "profiles.aerosonde.gains.roll_kp"


def _csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def _sweep(tmp_path, mode="6dof", base=HEAD_ON, grid=f'"{KEY}" = [{ROLL_KP[0]}, {ROLL_KP[1]}]'):
    path = tmp_path / f"gains_{mode}.toml"
    # 10 paper time units, 20 s for the Aerosondes: short for CI; the figures tested here do not need the encounter
    path.write_text(f'name = "gains_{mode}"\nbase = "{base}"\nmode = "{mode}"\nseeds = 2\nset = ["simulation.duration_s=10"]\n[grid]\n{grid}\n')
    return path


@pytest.fixture(scope="module")
def campaign_dirs(tmp_path_factory):
    """The same campaign on 1 worker (in this process, its linear progress recorded) and on 2 (through the CLI)."""
    tmp = tmp_path_factory.mktemp("linear")
    path = _sweep(tmp)
    campaign = load_sweep(path)
    one = tmp / "one" / campaign.name
    calls = []
    rows, _ = run_campaign(campaign, one, LocalExecutor(1), linear_progress=lambda *c: calls.append(c))
    write_outputs(campaign, rows, one)
    code, _, err = cli("sweep", path, "--out", tmp / "two", "--workers", "2")
    assert code == 0, err
    return {"campaign": campaign, "one": one, "two": tmp / "two" / campaign.name, "calls": calls}


def test_each_distinct_gain_set_is_analysed_once_and_stored(campaign_dirs):
    one = campaign_dirs["one"]
    # (done, total, failed) after each analysis: none stored yet, then exactly two analyses for two gain sets
    assert campaign_dirs["calls"] == [(0, 2, 0), (1, 2, 0), (2, 2, 0)]
    stored = sorted(p.stem for p in (one / linear.LINEAR_DIR).glob("*.json"))
    assert len(stored) == 2
    rows = _csv(one / "results.csv")
    assert len(rows) == 4  # 2 design points x 2 seeds
    assert sorted({r["linear_gain_sets"] for r in rows}) == stored
    for r in rows:
        assert r["linear_error"] == "none"
        for column in linear.COLUMNS:
            assert r[column] != "", column
    # replicates share their design point's gain set
    assert rows[0]["linear_gain_sets"] == rows[1]["linear_gain_sets"] != rows[2]["linear_gain_sets"] == rows[3]["linear_gain_sets"]
    aggregate = _csv(one / "aggregate.csv")
    assert [a["linear_phase_margin_deg"] for a in aggregate] == [rows[0]["linear_phase_margin_deg"], rows[2]["linear_phase_margin_deg"]]


def test_the_figures_are_those_of_the_analysis_itself(campaign_dirs):
    rows = {float(r[KEY]): r for r in _csv(campaign_dirs["one"] / "results.csv")}
    for roll_kp in ROLL_KP:
        designed = load_profile("aerosonde")
        profile = dataclasses.replace(designed, gains=dataclasses.replace(designed.gains, roll_kp=roll_kp))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            analysis = analyse(profile)
        loops = [lp for p in analysis.points for lp in p.loops]
        row = rows[roll_kp]
        # through the CSV's repr: the same float, bit for bit
        assert float(row["linear_phase_margin_deg"]) == min(lp.margins.phase_margin_deg for lp in loops)
        assert float(row["linear_gain_margin_db"]) == min(min(lp.margins.gain_margin_db, -lp.margins.lower_gain_margin_db) for lp in loops)
        bandwidth = min(p.law.turn_bandwidth_rad_s for p in analysis.points)
        assert float(row["linear_turn_bandwidth_rad_s"]) == bandwidth
        # the law's K as the aircraft fly it: 0.6 x cruise speed / collision radius (the paper's units scaled)
        K = 0.6 * profile.envelope.cruise_mps / profile.defaults.collision_radius_m
        assert float(row["law_bandwidth_rad_s"]) == pytest.approx(K, rel=1e-12)  # the scaling multiplies in another order: rounding only
        assert float(row["turn_bandwidth_over_law"]) == bandwidth / float(row["law_bandwidth_rad_s"])
        assert float(row["linear_step_error_pct"]) == max(100.0 * s.error for p in analysis.points for s in p.steps)
        assert row["gains_checks_passed"] == str(analysis.passed)
        worst = min(((lp.margins.phase_margin_deg, lp.loop, p.point.speed_mps) for p in analysis.points for lp in p.loops))
        assert row["linear_phase_margin_at"] == f"{worst[1]} at {worst[2]:g} m/s"


def test_results_are_identical_on_1_and_2_workers(campaign_dirs):
    one, two = campaign_dirs["one"], campaign_dirs["two"]
    for name in ("results.csv", "aggregate.csv"):
        assert (one / name).read_text() == (two / name).read_text(), name
    for path in (one / linear.LINEAR_DIR).glob("*.json"):
        assert path.read_text() == (two / linear.LINEAR_DIR / path.name).read_text()


def test_the_plot_and_report_are_written(campaign_dirs):
    one = campaign_dirs["one"]
    assert (one / linear.PLOT).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (one / "report.md").read_text()
    assert f"![{linear.PLOT}]({linear.PLOT})" in report and "## Linear figures of the inner-loop gains" in report


def test_the_tables_show_the_swept_values_with_every_digit(campaign_dirs):
    report = (campaign_dirs["one"] / "report.md").read_text()
    firsts = [line.split()[0] for line in report.splitlines() if line[:1].isdigit()]  # the separation table's rows
    linear_rows = [line.split(" | ")[0] for line in report.splitlines() if line.startswith("| ") and line[2:3].isdigit()]
    assert firsts == ["0.6155", "1.231"] and linear_rows == ["| 0.6155", "| 1.231"]  # not 0.616 and 1.23


def test_the_plot_marks_the_ratio_it_plots_truthfully(campaign_dirs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from harness.campaigns.stats import aggregate

    campaign = campaign_dirs["campaign"]
    rows = run_campaign(campaign, campaign_dirs["one"], LocalExecutor(1))[0]  # read back: nothing flies
    points = linear.with_columns(aggregate(rows, campaign.keys), rows)
    fig = linear.figure(campaign, points, rows, plt)
    try:
        phase, ratio = ([t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes[:2])
        assert "harness gains' floor (45 deg)" in phase
        # the x axis is over the run's own K, not the max(K, 2 Vmax / Ra) of harness gains' rule: the line says so
        assert "5 x K as flown (harness gains: 5 x max(K, 2 Vmax/Ra))" in ratio
        assert not [t for t in ratio if "rule" in t]
    finally:
        plt.close(fig)


def test_profiles_differing_only_in_name_are_two_gain_sets():
    designed = load_profile("aerosonde")
    renamed = dataclasses.replace(designed, name="aerosonde_b")
    assert linear.gain_set_key(designed) != linear.gain_set_key(renamed)  # each stored file carries its own profile's name
    assert linear.gain_set_key(designed) == linear.gain_set_key(dataclasses.replace(designed, description="other"))


def test_a_repeated_campaign_reads_what_is_stored_and_redoes_what_is_not_whole(campaign_dirs, tmp_path):
    campaign = campaign_dirs["campaign"]
    out = tmp_path / campaign.name
    (out / linear.LINEAR_DIR).mkdir(parents=True)
    stored = {p.name: p.read_text() for p in (campaign_dirs["one"] / linear.LINEAR_DIR).glob("*.json")}
    for name, text in stored.items():
        (out / linear.LINEAR_DIR / name).write_text(text)
    calls = []
    again = linear.linear_figures(campaign, out, LocalExecutor(1), lambda *c: calls.append(c))
    assert again.computed == 0 and calls == [(2, 2, 0)]
    # a stored file cut short (or of another shape) is analysed again, and gives the same figures
    designed = next(name for name, text in stored.items() if json.loads(text)["gains"]["roll_kp"] == ROLL_KP[0])
    (out / linear.LINEAR_DIR / designed).write_text(stored[designed][:100])
    redone = linear.linear_figures(campaign, out, LocalExecutor(1))
    assert redone.computed == 1
    assert (out / linear.LINEAR_DIR / designed).read_text() == stored[designed]
    assert redone.columns == again.columns


def test_unicycle_campaigns_have_no_linear_columns(tmp_path):
    path = _sweep(tmp_path, "unicycle", CROSSING, '"encounter.angle_deg" = [60.0, 120.0]')
    code, _, err = cli("sweep", path, "--out", tmp_path, "--workers", "1")
    assert code == 0, err
    out = tmp_path / "gains_unicycle"
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert not set(linear.COLUMNS) & set(header)
    assert not set(linear.COLUMNS) & set((out / "aggregate.csv").read_text().splitlines()[0].split(","))
    assert not (out / linear.LINEAR_DIR).exists() and not (out / linear.PLOT).exists()


def test_the_worst_figure_of_several_is_undefined_when_one_is():
    # a closed turn-rate loop without a -3 dB point has no bandwidth: the fleet's slowest loop is then unknown, not the next one
    assert math.isnan(linear._worst([(2.0, "a"), (math.nan, "b"), (1.0, "c")])[0])
    assert linear._worst([(2.0, "a"), (1.0, "c")]) == (1.0, "c")
    assert linear._worst([(2.0, "a"), (math.inf, "c")], lowest=False) == (math.inf, "c")

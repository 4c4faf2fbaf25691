"""The gyroscopic reference law: hand-calculated commands, its kernel against it bit for bit,
the paper's Fig. 3 (a-d) behaviour for both laws, the shipped encounters, the figure command."""

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controllers import gyroscopic as gyro
from controllers.lawkit import LawInputs
from controllers.sensing import Perception, SensorParams
from harness.config.schema import ConfigError
from harness.sim.kernels import kernel_params

from conftest import ROOT, fly

SENSOR = SensorParams(Rs_m=30.0, alpha_s_rad=5 * np.pi / 8)
PARAMS = gyro.Gyroscopic()  # Ra 4, Rd 30, G pi, dead ahead 30 deg, constant speed


def inputs(bearings_deg, distances_m, heading_error_rad=0.0, v_min=0.8, v_max=1.0, K=0.6):
    """Agent 0 senses one obstacle per bearing/distance (agent 1 senses nothing)."""
    count = len(bearings_deg)
    perception = Perception(np.zeros(count, dtype=np.int64), np.ones(count, dtype=np.int64),
                            np.radians(np.asarray(bearings_deg, dtype=float)), np.asarray(distances_m, dtype=float))
    theta = np.array([0.3, -1.0])
    return LawInputs(theta, theta + heading_error_rad, perception, np.full(2, v_min), np.full(2, v_max), K, SENSOR, 0.0, 0.05,
                     radius_m=np.ones(2), speed_mps=np.full(2, v_max), altitude_m=np.zeros(2))


def command(*args, params=PARAMS, **kwargs):
    u, v, w = gyro.gyroscopic(inputs(*args, **kwargs), params)
    return u[0], v[0], w[0]


# -- hand calculations ------------------------------------------------------------

def test_one_obstacle_on_the_left_turns_right_by_hand():
    # Bearing 60 deg (left), surface distance 6 m, Rd 30, Ra 4, G pi, Vmax 1, heading error 0.1 rad:
    #   cos 60 = 1/2, d / cos = 12 m, a = (30 - 12) / (30 - 4) = 9/13,
    #   w = a^2 (3 - 2a) = (81/169)(21/13) = 1701/2197 = 0.774237...
    #   g = w G v / d = (1701/2197) pi / 6 = 0.405390 rad/s, to the right (u < 0),
    #   u = 0.6 (1 - w) 0.1 - g = 0.6 (496/2197) 0.1 - 0.405390 = 0.013546 - 0.405390 = -0.391844 rad/s; v = Vmax = 1.
    u, v, w = command([60.0], [6.0], heading_error_rad=0.1)
    w_hand = 1701 / 2197
    assert w == pytest.approx(w_hand, rel=1e-12)  # rounding of cos(60 deg) and beta's polynomial only
    assert u == pytest.approx(0.6 * (496 / 2197) * 0.1 - w_hand * math.pi / 6, rel=1e-12)
    assert u == pytest.approx(-0.391844, abs=1e-6)  # the figure worked out above, to its 6 decimals
    assert v == 1.0  # constant speed: Vmax exactly


def test_speed_reduction_slows_by_the_weight_and_turns_at_the_slower_speed():
    # as above with speed_reduction: v = 1 - (1 - 0.8) w = 1 - 0.2 (1701/2197) = 0.845153 m/s,
    # and the turn rate is w G v / d at that speed: u = 0.6 (1 - w) 0.1 - w pi v / 6.
    params = gyro.Gyroscopic(speed_reduction=True)
    u, v, w = command([60.0], [6.0], heading_error_rad=0.1, params=params)
    w_hand = 1701 / 2197
    v_hand = 1.0 - 0.2 * w_hand
    # rel 1e-12: a few roundings of the same arithmetic in another order; abs 1e-6: the six digits quoted
    assert v == pytest.approx(v_hand, rel=1e-12) and v == pytest.approx(0.845153, abs=1e-6)
    assert u == pytest.approx(0.6 * (1 - w_hand) * 0.1 - w_hand * math.pi * v_hand / 6, rel=1e-12)


def test_inside_Ra_dead_ahead_navigation_is_off_and_the_turn_is_G_v_over_d():
    # dead ahead at 3 m < Ra: w = 1, the heading error is ignored, u = -pi * 1 / 3 (right, the dead-ahead rule)
    u, v, w = command([0.0], [3.0], heading_error_rad=1.0)
    assert w == 1.0
    assert u == -math.pi / 3.0
    # at contact and beyond the distance floor keeps the command finite: -pi / 1 mm
    u, _, w = command([10.0], [-0.5])
    assert w == 1.0 and u == -math.pi / gyro.DISTANCE_FLOOR_M


@pytest.mark.parametrize("bearing_deg", [90.0, 100.0, 112.5, -95.0])
def test_an_obstacle_abeam_or_behind_is_ignored(bearing_deg):
    # cos(bearing) <= 0: not ahead, whatever the distance; the command is navigation alone at Vmax
    u, v, w = command([bearing_deg], [0.5], heading_error_rad=0.2, params=gyro.Gyroscopic(speed_reduction=True))
    assert w == 0.0 and v == 1.0
    assert u == pytest.approx(0.6 * 0.2, rel=1e-14)  # K wrap(theta_t - theta): the subtraction's rounding only


def test_the_shell_shrinks_off_the_nose():
    # at 20 m the shell reaches an obstacle ahead (d / cos = 20 < 30) but not one at 60 deg (40 > 30)
    assert command([0.0], [20.0])[2] > 0.0
    assert command([60.0], [20.0])[2] == 0.0
    assert command([60.0], [14.9])[2] > 0.0  # 14.9 / cos 60 = 29.8 < 30


@pytest.mark.parametrize("bearing_deg,distance_m", [(45.0, 8.0), (75.0, 3.0), (35.0, 15.0)])
def test_left_right_symmetry(bearing_deg, distance_m):
    # outside the dead-ahead cone the mirror image turns the other way, by exactly as much (cos is even)
    left = command([bearing_deg], [distance_m])
    right = command([-bearing_deg], [distance_m])
    assert left[0] < 0.0 < right[0]
    assert right[0] == -left[0] and right[1:] == left[1:]
    # with a heading error as well, mirrored: equal and opposite up to the wrap's rounding
    left = command([bearing_deg], [distance_m], heading_error_rad=0.15)
    right = command([-bearing_deg], [distance_m], heading_error_rad=-0.15)
    assert right[0] == pytest.approx(-left[0], rel=1e-12, abs=1e-15)  # theta_t - theta rounds differently for +-0.15


def test_the_dead_ahead_rule():
    # exactly ahead, on the left, or up to 30 deg on the right: right turn; beyond 30 deg right: left turn
    assert command([0.0], [8.0])[0] < 0.0
    assert command([-0.0], [8.0])[0] < 0.0
    assert command([-29.0], [8.0])[0] < 0.0
    assert command([-31.0], [8.0])[0] > 0.0
    assert command([-5.0], [8.0], params=gyro.Gyroscopic(dead_ahead_deg=0.0))[0] > 0.0  # no cone: away from the right


def test_opposite_obstacles_add_their_turn_rates_instead_of_cancelling():
    # mirror obstacles at +-60 deg, 6 m: the net force is exactly zero, so the tie rule turns right,
    # at the sum of both turn rates, 2 (1701/2197) pi / 6
    u, v, w = command([60.0, -60.0], [6.0, 6.0])
    assert u == pytest.approx(-2 * (1701 / 2197) * math.pi / 6, rel=1e-12)  # 1e-12: the hand value's other order of roundings
    # a nearer one on the right wins the side: left turn, at the sum
    u2, _, _ = command([60.0, -60.0], [6.0, 5.0])
    assert u2 > 0.0


def test_parameters_are_checked():
    checked = list(gyro.Gyroscopic(Ra_m=31.0).cross_checks())
    assert checked and checked[0][0] == "Ra_m"
    assert [c[0] for c in gyro.Gyroscopic(Ra_m=29.0, Rd_m=40.0).checks(SensorParams(Rs_m=25.0))] == ["Ra_m"]


def test_a_scenario_naming_bad_law_keys_is_refused_with_the_key(tmp_path):
    from harness.config.scenario import load_scenario

    with pytest.raises(ConfigError) as caught:
        load_scenario(ROOT / "scenarios" / "paper_tail_chase_gyroscopic.toml", ["law.Rd_m=3"])  # Ra 4 >= Rd 3
    assert "law.Ra_m" in caught.value.render()


# -- the kernel against the numpy law ----------------------------------------------

def same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("seed", range(6))
def test_kernel_is_the_numpy_law_bit_for_bit(seed):
    from controllers.gyroscopic_kernel import DEG, DISTANCE_FLOOR_M, gyroscopic as kernel

    rng = np.random.default_rng(seed)
    n, count = 12, 80
    i = rng.integers(0, n, count)
    j = (i + rng.integers(1, n, count)) % n
    order = np.argsort(i, kind="stable") if seed % 2 else np.arange(count)
    bearing = rng.uniform(-np.pi, np.pi, count)
    bearing[:6] = [0.0, -0.0, np.pi / 2, -np.pi / 2, math.radians(-30.0), 5 * np.pi / 8]  # the rules' edges
    distance = rng.uniform(-1.0, 40.0, count)
    distance[6:9] = [0.0, 1e-5, 30.0]  # contact, the floor, the shell's edge
    bearing[9:11], distance[9:11] = [0.4, -0.4], [7.0, 7.0]  # a mirror pair: the tie
    bearing[11:13], distance[11:13] = [4.0, -5.0], [5.0, 5.0]  # beyond pi (not wrapped): behind, and ahead again
    i, j, bearing, distance = i[order].astype(np.int64), j[order].astype(np.int64), bearing[order], distance[order]
    if seed == 5:
        distance[3] = np.nan  # NaN propagates alike
    perception = Perception(i, j, bearing, distance)
    theta, theta_t = rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi, np.pi, n)
    v_min = rng.uniform(0.5, 0.9, n)
    v_max = v_min + rng.uniform(0, 0.5, n)
    K = rng.uniform(0.1, 2.0, n)
    params = gyro.Gyroscopic(
        Ra_m=rng.uniform(0, 5, n), Rd_m=rng.uniform(6, 40, n), gyro_gain=rng.uniform(0.5, 5, n),
        dead_ahead_deg=rng.uniform(0, 45, n), speed_reduction=rng.random(n) < 0.5,
    )
    u, v, w = gyro.gyroscopic(LawInputs(theta, theta_t, perception, v_min, v_max, K, SENSOR, 1.5, 0.05,
                                          radius_m=np.ones(n), speed_mps=v_max.copy(), altitude_m=np.zeros(n)), params)
    per = lambda x: np.array(np.broadcast_to(np.asarray(x, dtype=float), (n,)))  # noqa: E731
    out = np.empty(n), np.empty(n), np.empty(n)
    kernel(theta, theta_t, i, j, bearing, distance, np.zeros(count), np.zeros(count), count, v_min, v_max, K, per(SENSOR.Rs_m), per(SENSOR.alpha_s_rad),
           kernel_params(params, n), 1.5, 0.05, np.ones(n), v_max.copy(), np.zeros((0, 0)), *out)
    for got, expected in zip(out, (u, v, w)):
        assert same_bits(got, np.asarray(expected, dtype=float))
    assert DISTANCE_FLOOR_M == gyro.DISTANCE_FLOOR_M and DEG == gyro.DEG


def test_the_libm_cos_is_the_c_library():
    rng = np.random.default_rng(3)
    x = rng.uniform(-4, 4, 20000)
    assert same_bits(gyro.cos(x), np.array([math.cos(a) for a in x]))


# -- Fig. 3 (a-d): the deadlock and its escape, both laws -------------------------------

FIG3 = {  # scenario: (law, constant speed)
    "paper_tail_chase_constant_speed": ("roelofsen2015", True),
    "paper_tail_chase_gyroscopic_constant_speed": ("gyroscopic", True),
    "paper_tail_chase": ("roelofsen2015", False),
    "paper_tail_chase_gyroscopic": ("gyroscopic", False),
}


@pytest.mark.parametrize("name", list(FIG3))
def test_fig3_panels(name):
    from harness.api import run
    from harness.figures import PANELS, measure

    law, constant = FIG3[name]
    result = run(ROOT / "scenarios" / f"{name}.toml", out=None, record=False, progress=False)
    s = result.summary
    assert s.scenario["law"]["kind"] == law and s.expect.passed and s.intrusions == 0
    spec = next(p for p in PANELS if p.scenario == name)
    panel = measure(result, spec, "unicycle")
    rear, front = s.agent("rear"), s.agent("front")
    assert front.max_avoidance_weight == 0.0  # the front agent never reacts (Sec. V, Assumption 4)
    if constant:
        # deadlock: the paper's analysis says the state is stable at equal speeds, so once formed (within
        # the first 40 s: the approach to it) it holds to the end; 240 s is the run less those 60 s.
        assert panel.blocked_s >= 240.0
        assert panel.escape_s is None and not rear.arrived
    else:
        # escape: slower than the front one, the rear agent falls back; measured 54.25 s (roelofsen2015)
        # and 47.10 s (gyroscopic); 60 s bounds both with a law step's rounding to spare
        assert panel.escape_s is not None and panel.escape_s <= 60.0
        assert panel.blocked_s <= 60.0 and rear.arrived


def test_escape_time_from_a_series_by_hand():
    from harness.figures import escape_time

    t = np.arange(6.0)
    target = np.zeros(6)
    heading = np.array([20.0, 4.0, 10.0, 4.9, -3.0, 359.0])  # off, on, off, then on to the end (359 deg is 1 deg off)
    assert escape_time(t, heading, target, np.ones(6, bool), 5.0) == 3.0
    assert escape_time(t, heading[::-1], target, np.ones(6, bool), 5.0) is None  # off at the last step
    assert escape_time(t, heading, target, np.array([1, 1, 1, 1, 0, 0], bool), 5.0) == 3.0  # after arrival: not flying


# -- the shipped encounters, flown by the gyroscopic law ---------------------------------

def test_gyroscopic_head_on_is_resolved():
    # both see each other dead ahead and turn right (the dead-ahead rule); measured margin 3.987 m
    s = fly("paper_head_on", "unicycle", "law.kind=gyroscopic")
    assert s.intrusions == 0 and s.all_arrived
    assert s.min_margin_m > 3.0  # measured 3.987 m; Ra is 4 m, so it keeps most of its avoidance-only range


def test_gyroscopic_circle_of_eight():
    # eight agents through one point: resolved, with a thinner margin than the paper's law (10.33 m)
    s = fly("circle_swap_8", "unicycle", "law.kind=gyroscopic")
    assert s.intrusions == 0 and s.all_arrived
    assert 0.0 < s.min_margin_m < fly("circle_swap_8").min_margin_m  # measured 2.494 m against 10.327 m


# -- the figure command --------------------------------------------------------------

def test_figure_command_writes_the_four_panels(tmp_path):
    done = subprocess.run([sys.executable, "-m", "harness", "figure", "paper-fig3", "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 0, done.stderr
    png = tmp_path / "figures" / "paper_fig3.png"
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file()) == ["figures/paper_fig3.png"]
    import matplotlib.image

    image = matplotlib.image.imread(png)
    assert image.shape[0] > 800 and image.shape[1] > 1200  # 13 x 8.5 in at 110 dpi
    assert image[..., :3].std() > 0.05  # not blank: tracks and text on white
    for line in ("roelofsen2015   constant speed", "gyroscopic  speed reduction"):
        assert line in done.stdout
    assert "wrote" in done.stdout


def test_figure_command_refuses_a_world_it_cannot_draw():
    done = subprocess.run([sys.executable, "-m", "harness", "figure", "paper-fig3", "--mode", "twin"], capture_output=True, text=True)
    assert done.returncode == 2 and "invalid choice" in done.stderr and "Traceback" not in done.stderr


def test_figure_needs_the_shipped_scenarios(tmp_path):
    from harness.figures import paper_fig3

    with pytest.raises(ConfigError) as caught:
        paper_fig3(out=tmp_path, scenario_dir=tmp_path)
    assert "paper_tail_chase_gyroscopic.toml" in caught.value.render()
    assert not any(tmp_path.iterdir())  # nothing written

"""The reference laws (MVP, the ORCA-type law) and the intruder tracks they share.

Hand-calculated cases for each (worked in the comments), the compiled kernels against
the numpy laws bit for bit on random inputs, and each law flown on the paper's head-on
and the circle swap (unicycle) and on the head-on in 6-DOF.
"""

import math
import tomllib

import numpy as np
import pytest

from controllers import mvp as mvp_module
from controllers import orca as orca_module
from controllers import reference_kernels, tracking
from controllers.lawkit import LawInputs, declaration_of
from controllers.sensing import Perception, SensorParams
from harness.api import run
from harness.config.scenario import scenario_from_table
from harness.sim.kernels import kernel_params

from conftest import FAST, SCENARIOS

SENSOR = SensorParams(Rs_m=30.0, alpha_s_rad=5 * np.pi / 8)
PERIOD_S = 0.05
# The perceptions below are made from exact positions, through atan2, hypot and back through cos and sin:
# a few ulps of 20 m, amplified by the 1 / 0.05 s of a finite difference, stay far below 1e-9.
ROUND_TRIP = 1e-9


def same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def perceive(q, theta, pairs, radius=1.0, noise=None):
    """The perception of directed pairs from true centres ``q`` (N, 2) and headings, as the sensing stage gives it."""
    i = np.array([p[0] for p in pairs], dtype=np.int64)
    j = np.array([p[1] for p in pairs], dtype=np.int64)
    d = q[j] - q[i]
    bearing = np.array([math.atan2(y, x) for x, y in d]) - theta[i]
    bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
    distance = np.hypot(d[:, 0], d[:, 1]) - 2.0 * radius
    return Perception(i, j, bearing, distance)


def inputs(theta, perception, time_s, speed=1.0, theta_t=None, v_min=0.8, v_max=1.0, radius=1.0):
    n = len(theta)
    theta = np.asarray(theta, dtype=float)
    return LawInputs(
        theta_rad=theta, theta_t_rad=theta.copy() if theta_t is None else np.asarray(theta_t, dtype=float), perception=perception,
        v_min_mps=np.full(n, v_min), v_max_mps=np.full(n, v_max), K_per_s=0.6, sensor=SENSOR, time_s=time_s, period_s=PERIOD_S,
        radius_m=np.full(n, radius), speed_mps=np.full(n, speed), altitude_m=np.zeros(n),
    )


def fly_steps(law, params, positions, theta, pairs, speed=1.0, state=None, start_s=0.0):
    """The law called at successive law steps on the given true positions (one (N, 2) array per step)."""
    state = declaration_of(law).initial_state(len(theta), params) if state is None else state
    out = None
    for k, q in enumerate(positions):
        out = law(inputs(theta, perceive(np.asarray(q, dtype=float), np.asarray(theta, dtype=float), pairs), start_s + k * PERIOD_S, speed),
                  params, state)
        state = out[3]
    return out


# -- the tracks ---------------------------------------------------------------------------------------------


def track(table, perception, theta, time_s, speed=1.0, timeout_s=1.0, alpha=0.5):
    n = len(theta)
    slots = table.shape[1] // len(tracking.FIELDS)
    return tracking.update_tracks(table, perception, np.asarray(theta, dtype=float), np.full(n, speed), np.ones(n), time_s, alpha, timeout_s, slots)


def test_a_constant_velocity_intruder_is_estimated_exactly_from_its_second_measurement():
    # agent 0 flies east at 1 m/s from the origin; agent 1 flies north-west at (-0.6, 0.8) m/s from (20, -5)
    own, other = np.array([1.0, 0.0]), np.array([-0.6, 0.8])
    theta = np.array([0.0, math.atan2(0.8, -0.6)])
    table = tracking.initial_tracks(2, 8)
    for k in range(6):
        t = k * PERIOD_S
        q = np.array([own * t, np.array([20.0, -5.0]) + other * t])
        before = table.copy()
        table, tracked = track(table, perceive(q, theta, [(0, 1)]), theta, t)
        assert not same_bits(before, table)  # the measurement is in the new table ...
        if k == 0:
            assert not tracked.valid[0] and tracked.wx_mps[0] == 0.0  # a new track has no velocity yet
        else:  # ... and from the second measurement on, the intruder's velocity, not the relative one
            assert tracked.valid[0]
            np.testing.assert_allclose([tracked.wx_mps[0], tracked.wy_mps[0]], other, atol=ROUND_TRIP)
            np.testing.assert_allclose([tracked.px_m[0], tracked.py_m[0]], q[1] - q[0], atol=ROUND_TRIP)


def test_the_law_does_not_change_the_table_it_is_given():
    theta = np.array([0.0, np.pi])
    table = tracking.initial_tracks(2, 4)
    kept = table.copy()
    track(table, perceive(np.array([[0.0, 0.0], [10.0, 0.0]]), theta, [(0, 1), (1, 0)]), theta, 0.0)
    assert same_bits(table, kept)


def test_a_dropout_gap_is_bridged_by_the_measurement_times():
    # measured at 0 s and 0.15 s only: the finite difference spans 0.15 s, and the estimate is still exact
    theta = np.array([0.0, np.pi])
    table = tracking.initial_tracks(2, 8)
    for t in (0.0, 0.15):
        q = np.array([[1.0 * t, 0.0], [25.0 - 1.0 * t, 3.0]])
        table, tracked = track(table, perceive(q, theta, [(0, 1)]), theta, t)
    np.testing.assert_allclose([tracked.wx_mps[0], tracked.wy_mps[0]], [-1.0, 0.0], atol=ROUND_TRIP)


def test_a_track_not_updated_for_longer_than_the_timeout_is_dropped():
    theta = np.array([0.0, np.pi])
    q = np.array([[0.0, 0.0], [20.0, 0.0]])
    table, _ = track(tracking.initial_tracks(2, 2), perceive(q, theta, [(0, 1)]), theta, 0.0, timeout_s=0.2)
    width = len(tracking.FIELDS)
    nothing = Perception(*(np.zeros(0, dtype=np.int64),) * 2, np.zeros(0), np.zeros(0))
    kept, _ = track(table, nothing, theta, 0.2, timeout_s=0.2)  # 0.2 s since: not longer than the timeout
    assert kept[0, tracking.J] == 1.0
    dropped, _ = track(kept, nothing, theta, 0.25, timeout_s=0.2)
    assert dropped[0, tracking.J] == tracking.EMPTY and not dropped[0, 1:width].any()
    _, tracked = track(dropped, perceive(q, theta, [(0, 1)]), theta, 0.3, timeout_s=0.2)
    assert not tracked.valid[0]  # seen again: a new track, without a velocity


def test_intruders_beyond_the_slots_are_not_tracked_until_one_frees():
    theta = np.zeros(4)
    q = np.array([[0.0, 0.0], [10.0, 0.0], [12.0, 3.0], [14.0, -3.0]])
    pairs = [(0, 2), (0, 3), (0, 1)]  # the perception's order decides: 2 and 3 take the two slots
    table, tracked = track(tracking.initial_tracks(4, 2), perceive(q, theta, pairs), theta, 0.0, timeout_s=0.2)
    assert tracked.slot.tolist() == [0, 1, -1] and not tracked.valid.any()
    np.testing.assert_allclose([tracked.px_m[2], tracked.py_m[2]], q[1] - q[0], atol=ROUND_TRIP)  # its position, untracked
    table, tracked = track(table, perceive(q, theta, pairs), theta, PERIOD_S, timeout_s=0.2)
    assert tracked.valid.tolist() == [True, True, False]
    table, _ = track(table, perceive(q, theta, [(0, 1)]), theta, 0.3, timeout_s=0.2)  # 2 and 3 time out: 1 takes slot 0
    assert table[0, tracking.J] == 1.0 and table[0, len(tracking.FIELDS) + tracking.J] == tracking.EMPTY


# -- MVP --------------------------------------------------------------------------------------------------------


MVP = mvp_module.Mvp()  # look-ahead 20 s, margin 1 m (R = 1 + 1 + 1 = 3 m), factor 1.05, K_res 1/s, head-on 0.01 m


def head_on_steps(offset_north_m, gap_m=20.0):
    """Agent 0 east at 1 m/s, agent 1 west at 1 m/s, ``offset_north_m`` north of 0's line: two law steps,
    the second with 1 at ``(gap, offset)`` from 0 (so the track's velocity holds from then on)."""
    return [np.array([[0.0, 0.0], [gap_m + 2.0 * PERIOD_S, offset_north_m]]), np.array([[PERIOD_S, 0.0], [gap_m + PERIOD_S, offset_north_m]])]


def test_mvp_head_on_with_a_lateral_offset_by_hand():
    theta = np.array([0.0, np.pi])
    u, v, w, state = fly_steps(mvp_module.mvp, MVP, head_on_steps(1.0), theta, [(0, 1)])
    # d = (20, 1), w = v_1 - v_0 = (-2, 0): t_cpa = -(d . w) / |w|^2 = 40 / 4 = 10 s, miss c = d + w t_cpa = (0, 1), |c| = 1 < R = 3;
    # inside R from t_cpa - sqrt(9 - 1) / 2 = 8.59 s < 20 s: a conflict.
    # |d| = sqrt(401) > R' = 3.15 > |c|: R' / cos(asin(3.15 / |d|) - asin(1 / |d|)) = 3.1685, dv = (3.1685 - 1) c / (|c| 10 s) = (0, 0.21685)
    dist = math.sqrt(401.0)
    grazed = 3.15 / math.cos(math.asin(3.15 / dist) - math.asin(1.0 / dist))
    dv_north = (grazed - 1.0) / 10.0
    assert dv_north == pytest.approx(0.21685, abs=1e-5)  # 1e-5: the value is quoted to five decimals
    # agent 0 moves away from the miss: v = (1, -dv): heading atan2(-0.21685, 1) = -12.23 deg, |v| = 1.023 -> Vmax
    assert u[0] == pytest.approx(1.0 * math.atan2(-dv_north, 1.0), abs=ROUND_TRIP)
    assert math.degrees(u[0]) == pytest.approx(-12.23, abs=0.01)  # the hand figure's two decimals
    assert v[0] == 1.0 and w[0] == 1.0
    # the intruder (not sensing 0 here) navigates: its route heading is its heading
    assert u[1] == 0.0 and v[1] == 1.0 and w[1] == 0.0


def test_mvp_sees_no_conflict_beyond_the_look_ahead_or_when_diverging():
    theta = np.array([0.0, np.pi])
    late = mvp_module.Mvp(lookahead_s=8.0)  # the pair enters R at 8.59 s
    u, v, w, _ = fly_steps(mvp_module.mvp, late, head_on_steps(1.0), theta, [(0, 1)])
    assert (u[0], v[0], w[0]) == (0.0, 1.0, 0.0)
    # 1 behind 0 and flying away from it (west): t_cpa = -10 s, leaving R at -8.59 s: past, no conflict
    behind = [np.array([[0.0, 0.0], [-20.0 + 2.0 * PERIOD_S, 1.0]]), np.array([[PERIOD_S, 0.0], [-20.0 + PERIOD_S, 1.0]])]
    u, v, w, _ = fly_steps(mvp_module.mvp, MVP, behind, theta, [(0, 1)])
    assert (u[0], v[0], w[0]) == (0.0, 1.0, 0.0)


def test_mvp_exact_head_on_moves_both_to_their_left():
    theta = np.array([0.0, np.pi])
    u, v, w, _ = fly_steps(mvp_module.mvp, MVP, head_on_steps(0.0), theta, [(0, 1), (1, 0)])
    # |c| = 0 <= head_on_m: c is taken 0.01 m to the right of the line of sight, so each moves to its left (u > 0, CCW)
    assert u[0] > 0.0 and u[1] > 0.0 and u[0] == pytest.approx(u[1], rel=1e-9) and (w == 1.0).all()


def test_mvp_holds_its_velocity_until_past_the_closest_point_then_navigates():
    theta = np.array([0.0, np.pi])
    theta_t = np.array([0.5, np.pi])  # the route wants a turn left: visible when navigation is back
    resolving = mvp_module.RESOLVING  # slot 0's flag

    def resolved_then(steps):
        """Two law steps on ``steps``, the pair marked as being resolved after the first (its track then has a velocity)."""
        out = mvp_module.mvp(inputs(theta, perceive(steps[0], theta, [(0, 1)]), 0.0, theta_t=theta_t), MVP, mvp_module.mvp_state(2, MVP))
        state = out[3].copy()
        state[0, resolving] = 1.0
        return mvp_module.mvp(inputs(theta, perceive(steps[1], theta, [(0, 1)]), PERIOD_S, theta_t=theta_t), MVP, state)

    # d = (10, 4), w = (-2, 0): t_cpa = 5 s, |c| = 4 > R: no conflict, but the pair was being resolved and is before its CPA
    u, v, w, state = resolved_then([np.array([[0.0, 0.0], [10.0 + 2.0 * PERIOD_S, 4.0]]), np.array([[PERIOD_S, 0.0], [10.0 + PERIOD_S, 4.0]])])
    # holding: the resolution velocity is its own, so no turn (to the last bits of atan2 of its own velocity) at its own speed
    assert w[0] == 1.0 and abs(u[0]) < 1e-15 and v[0] == 1.0 and state[0, resolving] == 1.0
    # d = (-10, 4), w = (-2, 0): past the CPA (d . w = 20 > 0), outside R, opposite tracks (not bouncing): navigation again
    u, v, w, state = resolved_then([np.array([[0.0, 0.0], [-10.0 + 2.0 * PERIOD_S, 4.0]]), np.array([[PERIOD_S, 0.0], [-10.0 + PERIOD_S, 4.0]])])
    # approx's default 1e-6 relative: the heading error is a difference of two atan2s, one rounding each
    assert w[0] == 0.0 and u[0] == pytest.approx(0.6 * 0.5) and v[0] == 1.0 and state[0, resolving] == 0.0


def test_without_intruders_both_laws_navigate():
    theta, theta_t = np.array([0.1, -2.0, 3.0]), np.array([0.5, 2.5, -3.0])
    nothing = Perception(*(np.zeros(0, dtype=np.int64),) * 2, np.zeros(0), np.zeros(0))
    expected = 0.6 * ((theta_t - theta + np.pi) % (2 * np.pi) - np.pi)
    for law, params in ((mvp_module.mvp, MVP), (orca_module.orca, orca_module.Orca())):
        u, v, w, _ = law(inputs(theta, nothing, 0.0, theta_t=theta_t), params, declaration_of(law).initial_state(3, params))
        assert same_bits(u, expected) and (v == 1.0).all() and (w == 0.0).all()


# -- ORCA -------------------------------------------------------------------------------------------------------


def test_orca_half_plane_of_a_head_on_intruder_by_hand():
    # own at the origin, east at 1 m/s; the intruder at (10, 0), west at 1 m/s; R = 3 m, tau = 10 s
    # v_rel = (2, 0), w = v_rel - p / tau = (1, 0): w . p = 10 > 0, so a leg; det(p, w) = 0 (not > 0): the right leg,
    # direction -(p_x leg, -p_x R) / |p|^2 with leg = sqrt(100 - 9): (-sqrt(91) / 10, 0.3).
    # n_u = (v_rel . dir) dir - v_rel = (-0.2 sqrt(91)) dir - (2, 0) = (1.82 - 2, -0.06 sqrt(91)) = (-0.18, -0.5724);
    # the point: v_own + n_u / 2 = (0.91, -0.03 sqrt(91)).
    one = np.array([1.0])
    dx, dy, px, py = orca_module.half_planes(10.0 * one, 0.0 * one, 2.0 * one, 0.0 * one, 3.0 * one, 10.0, PERIOD_S, one, 0.0 * one, 0.5)
    # 1e-15: a few roundings of unit-scale products and a square root
    np.testing.assert_allclose([dx[0], dy[0], px[0], py[0]], [-math.sqrt(91) / 10, 0.3, 0.91, -0.03 * math.sqrt(91)], atol=1e-15)
    # the velocity pointing away from the obstacle's normal is permitted: det(dir, point - v) <= 0 for v = point + (-0.3, -0.954)
    v = np.array([px[0] - 0.3, py[0] - 0.954])
    assert dx[0] * (py[0] - v[1]) - dy[0] * (px[0] - v[0]) < 0.0


def test_orca_far_head_on_slows_down_on_its_heading_by_hand():
    # at 22 m: w = (2, 0) - (2.2, 0) = (-0.2, 0), w . p = -4.4 < 0 and 4.4^2 > 9 * 0.2^2: the cut-off circle.
    # n_u = (R / tau - |w|) w / |w| = (0.3 - 0.2)(-1, 0): half of it, so v_x <= 0.95: straight on at 0.95 m/s
    theta = np.array([0.0, np.pi])
    steps = head_on_steps(0.0, gap_m=22.0)
    u, v, w, _ = fly_steps(orca_module.orca, orca_module.Orca(), steps, theta, [(0, 1)])
    assert u[0] == 0.0 and v[0] == pytest.approx(0.95, abs=ROUND_TRIP) and w[0] == 1.0


def test_orca_near_head_on_turns_right_to_the_nearest_permitted_ray_by_hand():
    # at 10 m (the half-plane above): v = s (cos phi, sin phi) is permitted when det(dir, point - v) = 0 - s B <= 0,
    # B = -0.9539 sin(phi) - 0.3 cos(phi): B >= 0 needs tan(phi) <= -0.3145, phi <= -17.46 deg. Rays every 5 deg
    # (reach 60 deg, 25 rays): -20 deg is the nearest; on it every speed of the band is permitted, and the one
    # nearest the preferred (1, 0) is its projection cos(20 deg) = 0.9397 m/s. u = K_turn * (-20 deg).
    theta = np.array([0.0, np.pi])
    params = orca_module.Orca(heading_reach_deg=60.0, headings=25, K_turn_per_s=1.0)
    u, v, w, _ = fly_steps(orca_module.orca, params, head_on_steps(0.0, gap_m=10.0), theta, [(0, 1)])
    assert u[0] == pytest.approx(math.radians(-20.0), abs=1e-12)  # the ray's offset, reach * (2 k / 24 - 1)
    assert v[0] == pytest.approx(math.cos(math.radians(20.0)), abs=1e-6)  # 1e-6: the track's rounding moves the half-plane by ulps
    assert w[0] == 1.0


# -- the kernels ------------------------------------------------------------------------------------------------


LAWS = {
    "mvp": (mvp_module.mvp, reference_kernels.mvp, mvp_module.Mvp(track_slots=4, track_timeout_s=0.12)),
    "orca": (orca_module.orca, reference_kernels.orca, orca_module.Orca(track_slots=4, track_timeout_s=0.12, headings=7)),
}


def test_the_kernels_share_the_tables_layout():
    names = ("J", "T", "PX", "PY", "WX", "WY", "OX", "OY", "UPDATES")
    assert [getattr(reference_kernels, x) for x in names] == [getattr(tracking, x) for x in names]
    assert reference_kernels.FIELDS == len(tracking.FIELDS) and reference_kernels.EMPTY == tracking.EMPTY
    assert reference_kernels.RESOLVING == mvp_module.RESOLVING and reference_kernels.VREL_FLOOR == mvp_module.VREL_FLOOR
    assert reference_kernels.BOUNCING_RAD == mvp_module.BOUNCING_RAD and reference_kernels.DIST_FLOOR_M == mvp_module.DIST_FLOOR_M
    assert reference_kernels.W_FLOOR_MPS == orca_module.W_FLOOR_MPS
    for law, kernel, _ in LAWS.values():
        declared = declaration_of(law)
        assert declared.stateful and declared.kernel == f"controllers.reference_kernels:{kernel.__name__}"


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("name", sorted(LAWS))
def test_kernels_are_the_numpy_laws_bit_for_bit(name, seed):
    """Forty law steps of a random fleet with noisy, dropped-out perceptions in random order; every step's
    commands and table compared by their bytes (the kernel updates its table in place)."""
    law, kernel, params = LAWS[name]
    rng = np.random.default_rng(seed)
    n = 12
    q = rng.uniform(-15, 15, (n, 2))
    theta, speed = rng.uniform(-np.pi, np.pi, n), rng.uniform(0.8, 1.0, n)
    radius = rng.uniform(0.5, 1.5, n)
    kp = kernel_params(params, n)
    table = declaration_of(law).initial_state(n, params)
    compiled = table.copy()
    engaged = overflow = 0
    measured_theta, measured_speed = theta.copy(), speed.copy()  # the agents' heading and speed a latency ago
    for step in range(40):
        i, j = np.nonzero(~np.eye(n, dtype=bool))
        seen = rng.random(i.size) < (0.5 if step % 10 < 7 else 0.0)  # dropouts, and gaps longer than the timeout
        order = rng.permutation(int(seen.sum()))
        i, j = i[seen][order].astype(np.int64), j[seen][order].astype(np.int64)
        d = q[j] - q[i]
        bearing = (np.arctan2(d[:, 1], d[:, 0]) - theta[i] + rng.normal(0, 0.01, i.size) + np.pi) % (2 * np.pi) - np.pi
        distance = np.hypot(d[:, 0], d[:, 1]) - radius[i] - radius[j] + rng.normal(0, 0.05, i.size)
        theta_t = rng.uniform(-np.pi, np.pi, n)
        v_min, v_max, K = np.full(n, 0.8), np.full(n, 1.0), np.full(n, 0.6)
        time_s = step * PERIOD_S
        # odd seeds: measured a law step ago (a latency), so the heading and speed at the measurement are not today's
        own_heading, own_speed = (measured_theta[i], measured_speed[i]) if seed % 2 else (theta[i], speed[i])
        perception = Perception(i, j, bearing, distance, own_heading_rad=own_heading, own_speed_mps=own_speed)
        law_inputs = LawInputs(theta, theta_t, perception, v_min, v_max, K, SENSOR, time_s, PERIOD_S,
                               radius_m=radius, speed_mps=speed, altitude_m=np.zeros(n))
        u, v, w, table = law(law_inputs, params, table)
        out = np.empty(n), np.empty(n), np.empty(n)
        kernel(theta, theta_t, i, j, bearing, distance, np.ascontiguousarray(own_heading), np.ascontiguousarray(own_speed), i.size, v_min, v_max, K, np.full(n, 30.0), np.full(n, 5 * np.pi / 8), kp, time_s,
               PERIOD_S, radius, speed, compiled, *out)
        assert same_bits(compiled, table), f"step {step}: the tables differ"
        for got, expected in zip(out, (u, v, w)):
            assert same_bits(got, expected), f"step {step}"
        engaged += int(w.sum())
        overflow += int(np.bincount(i, minlength=n).max() > 4)
        q = q + PERIOD_S * speed[:, None] * np.stack((np.cos(theta), np.sin(theta)), axis=1)
        measured_theta, measured_speed = theta, speed
        theta = theta + PERIOD_S * rng.normal(0, 0.5, n)
        speed = np.clip(speed + PERIOD_S * rng.normal(0, 0.2, n), 0.8, 1.0)
    assert engaged > 0 and overflow > 0  # the resolution and a full table were exercised


# -- flown ------------------------------------------------------------------------------------------------------


def with_law(name: str, law: str) -> dict:
    """A shipped scenario's table flown by ``law``: its kind changed and roelofsen2015's Ra_m taken out."""
    raw = tomllib.loads((SCENARIOS / f"{name}.toml").read_text())
    raw["law"]["kind"] = law
    del raw["law"]["Ra_m"]
    return raw


@pytest.mark.parametrize("scenario", ["paper_head_on", "circle_swap_8"])
@pytest.mark.parametrize("law", ["mvp", "orca"])
def test_each_law_resolves_the_head_on_and_the_circle_in_unicycle(scenario, law):
    s = scenario_from_table(with_law(scenario, law), f"{scenario}.toml with law {law}", overrides=FAST)
    summary = run(s, "unicycle", record=False, progress=False).summary
    assert summary.law == law and summary.completed
    assert summary.intrusions == 0 and summary.min_margin_m > 0.0
    assert summary.all_arrived


@pytest.mark.parametrize("law", ["mvp", "orca"])
def test_each_law_flies_the_head_on_in_6dof(law):
    s = scenario_from_table(with_law("paper_head_on", law), f"paper_head_on.toml with law {law}", overrides=("simulation.duration_s=120",))
    summary = run(s, "6dof", record=False, progress=False).summary
    assert summary.completed and summary.law == law
    assert summary.intrusions == 0


def test_the_tracks_lag_and_noise_are_those_the_module_states():
    alpha = tracking.Tracking().track_alpha
    beta = alpha * alpha / (2 - alpha)
    # lag: an intruder accelerating at a along the line of sight; the estimate trails by (alpha - beta/2) / beta periods
    theta, a = np.zeros(2), 0.1
    table = tracking.initial_tracks(2, 1)
    for k in range(2000):
        t = k * PERIOD_S
        seen = Perception(np.array([0]), np.array([1]), np.array([0.0]), np.array([18.0 + 0.5 * a * t * t]))
        table, tracked = tracking.update_tracks(table, seen, theta, np.zeros(2), np.ones(2), t, alpha, 1.0, 1)
    assert (alpha - beta / 2) / beta == pytest.approx(8.5)  # the figure the module states for its default
    assert (a * t - tracked.wx_mps[0]) / (a * PERIOD_S) == pytest.approx(8.5, abs=1e-6)  # 1e-6: the transient has decayed by then
    # noise: a 2 cm range error gives the velocity 0.037 s / T in steady state
    rng, sigma = np.random.default_rng(0), 0.02
    table, estimates = tracking.initial_tracks(2, 1), []
    for k in range(20000):
        seen = Perception(np.array([0]), np.array([1]), np.array([0.0]), np.array([18.0 + rng.normal(0, sigma)]))
        table, tracked = tracking.update_tracks(table, seen, theta, np.zeros(2), np.ones(2), k * PERIOD_S, alpha, 1.0, 1)
        estimates.append(tracked.wx_mps[0])
    predicted = sigma / PERIOD_S * math.sqrt(2 * beta**2 / (alpha * (4 - 2 * alpha - beta)))
    assert predicted / (sigma / PERIOD_S) == pytest.approx(0.037, abs=5e-4)  # the figure the module states
    # 10 %: 20000 samples whose correlation time is tens of steps estimate a standard deviation to a few per cent
    assert np.std(estimates[500:]) == pytest.approx(predicted, rel=0.10)


def test_a_turning_agent_behind_latency_tracks_an_intruder_with_its_heading_at_measurement():
    """Own agent turning at 0.5 rad/s, intruder straight at 1 m/s, measurements delivered two law steps late:
    differenced in the frame (and against the motion) the agent had when it measured, the estimate is the
    intruder's velocity; taken in today's frame it is rotated by the turn over the latency (u L T = 0.05 rad of a
    1 m/s velocity in this steady turn; at a turn's onset or end the error is a transient many times that)."""
    period, lag, turn = 0.05, 2, 0.5
    steps = 120
    t = np.arange(steps) * period
    own_theta = turn * t
    own = np.stack([np.sin(own_theta) / turn, (1.0 - np.cos(own_theta)) / turn], axis=1)  # exact arc at 1 m/s
    intruder = np.stack([10.0 - 1.0 * t, 5.0 + 0.0 * t], axis=1)  # flying west
    radius = np.array([1.0, 1.0])
    table = tracking.initial_tracks(2, slots=4)
    estimates = {}
    for k in range(lag, steps):
        m = k - lag  # the measurement delivered now was taken then
        d = intruder[m] - own[m]
        bearing = (math.atan2(d[1], d[0]) - own_theta[m] + math.pi) % (2 * math.pi) - math.pi
        perception = Perception(np.array([0]), np.array([1]), np.array([bearing]), np.array([math.hypot(*d) - 2.0]),
                                own_heading_rad=np.array([own_theta[m]]), own_speed_mps=np.array([1.0]))
        for name, p in (("at measurement", perception), ("today", Perception(*(getattr(perception, f) for f in ("i", "j", "bearing_rad", "distance_m"))))):
            state = estimates.get(name, (table, None))[0]
            state, tracked = tracking.update_tracks(state, p, np.array([own_theta[k], 0.0]), np.array([1.0, 1.0]), radius, k * period,
                                                    0.2, 1.0, 4)
            estimates[name] = (state, tracked)
    _, tracked = estimates["at measurement"]
    # the mean of the end velocities against the arc's chord: an error of order v (u T)^2 / 12, 5e-5 m/s at u = 0.5 rad/s, T = 0.05 s
    assert abs(tracked.wx_mps[0] + 1.0) < 1e-3 and abs(tracked.wy_mps[0]) < 1e-3
    _, stale = estimates["today"]
    assert math.hypot(stale.wx_mps[0] + 1.0, stale.wy_mps[0]) > 0.04  # the defect this guards against: about 0.05 m/s


@pytest.mark.parametrize("law", ["mvp", "orca"])
def test_each_law_resolves_the_circle_behind_sensor_latency(law):
    """0.3 s of latency (six law steps) on the eight-agent circle: no loss of separation (measured: margins 0.90 m
    for MVP, 0.28 m for ORCA; with the bearing turned into a world direction by today's heading they intruded)."""
    s = scenario_from_table(with_law("circle_swap_8", law), f"circle_swap_8.toml with law {law}", overrides=("sensing.latency_s=0.3",))
    summary = run(s, "unicycle", record=False, progress=False).summary
    assert summary.completed and summary.intrusions == 0 and summary.min_margin_m > 0.0

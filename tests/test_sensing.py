"""Sensing: range on the surface distance, field of view on the bearing, edges exactly."""

import math

import numpy as np
import pytest

from controllers.params import ParameterError
from controllers.sensing import SensorParams, relative_geometry, sense

RS, ALPHA = 30.0, 5 * math.pi / 8


def _pair(other_xy, heading=0.0, radius=(1.0, 1.0), sensor=SensorParams(Rs_m=RS, alpha_s_rad=ALPHA)):
    q = np.array([[0.0, 0.0], other_xy], dtype=float)
    theta = np.array([heading, 0.0])
    return sense(q, theta, np.array(radius), np.array([0]), np.array([1]), sensor)


def test_surface_distance_subtracts_both_radii():
    q = np.array([[0.0, 0.0], [10.0, 0.0]])
    bearing, d = relative_geometry(q, np.zeros(2), np.array([1.0, 2.5]), np.array([0]), np.array([1]))
    assert d[0] == pytest.approx(10.0 - 1.0 - 2.5)
    assert bearing[0] == 0.0


def test_bearing_is_in_the_agents_frame():
    # heading north, other agent due east: it is 90 deg to the right (negative)
    q = np.array([[0.0, 0.0], [5.0, 0.0]])
    bearing, _ = relative_geometry(q, np.array([math.pi / 2, 0.0]), 1.0, np.array([0]), np.array([1]))
    assert bearing[0] == pytest.approx(-math.pi / 2, abs=1e-15)


def test_range_edge_is_exclusive():
    # d = Rs exactly (centre distance Rs + 2r) is not sensed, one ulp inside is
    at_edge = RS + 2.0
    assert len(_pair((at_edge, 0.0)).i) == 0
    assert len(_pair((np.nextafter(at_edge, 0.0), 0.0)).i) == 1


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_field_of_view_edge_is_inclusive(sign):
    # Put the other agent near the +-alpha_s ray, then set alpha_s to exactly
    # the bearing as computed: sensed; one ulp narrower: not sensed.
    heading = -sign * ALPHA
    q = np.array([[0.0, 0.0], [10.0, 0.0]])
    bearing, _ = relative_geometry(q, np.array([heading, 0.0]), 1.0, np.array([0]), np.array([1]))
    edge = abs(float(bearing[0]))
    assert edge == pytest.approx(ALPHA, abs=1e-12)
    assert len(_pair((10.0, 0.0), heading=heading, sensor=SensorParams(Rs_m=RS, alpha_s_rad=edge)).i) == 1
    narrower = SensorParams(Rs_m=RS, alpha_s_rad=np.nextafter(edge, 0.0))
    assert len(_pair((10.0, 0.0), heading=heading, sensor=narrower).i) == 0


def test_behind_is_never_sensed():
    assert len(_pair((-10.0, 0.0)).i) == 0


@pytest.mark.parametrize("alpha", [math.pi / 2 - 1e-9, math.pi, 4.0, 9 * math.pi / 8])
def test_field_of_view_outside_the_papers_range_is_rejected(alpha):
    with pytest.raises(ParameterError) as err:
        SensorParams(alpha_s_rad=alpha)
    assert err.value.name == "alpha_s_rad"


def test_per_agent_sensor_parameters_broadcast():
    sensor = SensorParams(Rs_m=np.array([5.0, 50.0]), alpha_s_rad=ALPHA)
    q = np.array([[0.0, 0.0], [20.0, 0.0]])
    theta = np.array([0.0, math.pi])  # facing each other
    p = sense(q, theta, 1.0, np.array([0, 1]), np.array([1, 0]), sensor)
    assert p.i.tolist() == [1]  # only the long-range agent senses the other

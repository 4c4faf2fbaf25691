"""Eq. 3-4: the barrier beta, against hand-computed values and its smoothness claims."""

import numpy as np
import pytest

from controllers.barrier import beta, beta_derivative


@pytest.mark.parametrize(
    "a, expected",
    [
        (-1.0, 0.0),
        (0.0, 0.0),
        (0.25, 3 * 0.25**2 - 2 * 0.25**3),  # 0.15625
        (0.5, 0.5),  # f is symmetric about (1/2, 1/2)
        (0.75, 0.84375),
        (1.0, 1.0),
        (7.0, 1.0),
    ],
)
def test_beta_values(a, expected):
    assert beta(a) == pytest.approx(expected, abs=1e-15)


def test_beta_is_monotone_and_bounded():
    a = np.linspace(-0.5, 1.5, 2001)
    b = beta(a)
    assert np.all(np.diff(b) >= 0.0)
    assert b.min() == 0.0 and b.max() == 1.0


def test_beta_is_c1_at_its_joints():
    # Value and slope continuous at 0 and 1: one-sided differences over h
    # agree to O(h) (the second derivative jumps by 6 there).
    h = 1e-6
    for joint in (0.0, 1.0):
        left = (beta(joint) - beta(joint - h)) / h
        right = (beta(joint + h) - beta(joint)) / h
        assert abs(beta(joint + h) - beta(joint - h)) < 1e-11
        assert abs(left - right) < 10 * h


def test_beta_derivative_matches_finite_differences():
    a = np.linspace(-0.2, 1.2, 141)
    h = 1e-6
    numeric = (beta(a + h) - beta(a - h)) / (2 * h)
    # Central differences of a cubic are exact up to rounding (~eps / h = 2e-10)
    # except where the stencil straddles a joint, where the second derivative
    # jumps by 6: there the error is at most 6h / 2.
    np.testing.assert_allclose(beta_derivative(a), numeric, atol=3 * h + 1e-9)

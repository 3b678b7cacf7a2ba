"""Clamped cubic B-splines (splines.py, Eq. (11)): a motion carried to another number of control points."""

from __future__ import annotations

import numpy as np

from exo_motion_predictor.body.splines import basis, fit, refit


def test_refit_keeps_a_spline_with_as_many_control_points():
    P = np.random.default_rng(3).normal(size=(4, 7))
    np.testing.assert_allclose(refit(P, 7), P, atol=1e-10)


def test_refit_carries_a_cubic_exactly_to_any_number_of_control_points():
    """Every clamped cubic spline space holds the cubic polynomials, so the least squares give them back exactly,
    however many control points the two splines have."""
    s = np.linspace(0.0, 1.0, 50)
    cubic = np.vstack([1 - 2 * s + 3 * s ** 3, 0.5 * s ** 2 - s ** 3])
    for n_from, n_to in ((4, 10), (6, 10), (10, 7)):
        P = fit(cubic, s, n_from, 1.0)
        Q = refit(P, n_to)
        assert Q.shape == (2, n_to)
        np.testing.assert_allclose(Q @ basis(n_to, 1.0, s).N.T, cubic, atol=1e-10)


def test_refit_to_more_control_points_stays_near_the_motion():
    """A smooth motion of 6 control points on 10: within 1 % of its range at every instant."""
    P = np.vstack([np.linspace(0.0, 1.2, 6) ** 2, np.sin(np.linspace(0.0, 3.0, 6))])
    s = np.linspace(0.0, 1.0, 101)
    before, after = P @ basis(6, 1.0, s).N.T, refit(P, 10) @ basis(10, 1.0, s).N.T
    assert np.max(np.abs(after - before)) < 0.01 * np.ptp(before)

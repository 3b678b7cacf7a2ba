"""Clamped cubic B-splines for the joint-angle profiles (chapter section 4.1, Eq. (11)).

q_i(t, p) = Σ_j N_j(t) p_ij with a clamped (open uniform) knot vector, so q_i(0) = p_i0 and
q_i(T) = p_i,m. The profiles are linear in the control points: on a time grid, q = P Nᵀ, q̇ = P Ṅᵀ,
q̈ = P N̈ᵀ with basis matrices N, Ṅ, N̈ computed once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline

DEGREE = 3


def clamped_knots(n_control: int, duration: float, degree: int = DEGREE) -> np.ndarray:
    """Open uniform knot vector on [0, duration] for n_control control points."""
    if n_control < degree + 1:
        raise ValueError(f"n_control must be at least {degree + 1} for degree {degree}, got {n_control}")
    if not duration > 0:
        raise ValueError(f"duration must be > 0 s, got {duration}")
    inner = np.linspace(0.0, duration, n_control - degree + 1)
    return np.concatenate([[0.0] * degree, inner, [duration] * degree])


@dataclass(frozen=True)
class SplineBasis:
    """Basis values N (n_times × n_control) and their first and second time derivatives on a grid."""

    times: np.ndarray
    knots: np.ndarray
    N: np.ndarray
    dN: np.ndarray
    ddN: np.ndarray

    @property
    def n_control(self) -> int:
        return self.N.shape[1]

    def evaluate(self, control: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, q̇, q̈ (n_dof × n_times) for control points (n_dof × n_control)."""
        return control @ self.N.T, control @ self.dN.T, control @ self.ddN.T


def basis(n_control: int, duration: float, times: np.ndarray) -> SplineBasis:
    """Eq. (11)'s N_j(t) and derivatives for a clamped cubic B-spline at the given times (s)."""
    knots = clamped_knots(n_control, duration)
    times = np.asarray(times, float)
    # all basis functions at once: the spline whose coefficients are the identity (column j: N_j)
    spl = BSpline(knots, np.eye(n_control), DEGREE, extrapolate=False)
    mats = [np.nan_to_num((spl.derivative(nu) if nu else spl)(times)) for nu in (0, 1, 2)]
    # BSpline leaves the right end point open; the clamped spline's value there is the last control point
    at_end = np.isclose(times, knots[-1])
    if at_end.any():
        for nu, m in enumerate(mats):
            m[at_end] = _end_row(knots, n_control, nu)
    return SplineBasis(times, knots, *mats)


def _end_row(knots: np.ndarray, n_control: int, nu: int) -> np.ndarray:
    spl = BSpline(knots, np.eye(n_control), DEGREE)
    return (spl.derivative(nu) if nu else spl)(knots[-1] - 1e-12 * knots[-1])


def fit(values: np.ndarray, times: np.ndarray, n_control: int, duration: float) -> np.ndarray:
    """Least-squares control points (n_dof × n_control) reproducing values (n_dof × n_times) at times."""
    b = basis(n_control, duration, times)
    sol, *_ = np.linalg.lstsq(b.N, np.asarray(values, float).T, rcond=None)
    return sol.T


def refit(control_points: np.ndarray, n_control: int, samples: int = 200) -> np.ndarray:
    """The control points (n_dof × n_control) of the spline nearest to that of `control_points` (n_dof × any
    number), least squares over `samples` evenly spaced instants of the same duration: a motion carried to another
    number of control points."""
    control_points = np.asarray(control_points, float)
    s = np.linspace(0.0, 1.0, samples)
    return fit(control_points @ basis(control_points.shape[1], 1.0, s).N.T, s, n_control, 1.0)

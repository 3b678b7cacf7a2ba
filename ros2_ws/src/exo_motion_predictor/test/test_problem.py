"""The NLP's change of variables P = E z (problem.LiftProblem._reduction): every z gives control points that keep
the feet's linear relations and the static ends exactly, and z is recovered from its control points."""

from __future__ import annotations

import numpy as np

from exo_motion_predictor.body_model import subject_model
from exo_motion_predictor.problem import LiftProblem, ProblemOptions


def test_every_z_keeps_the_linear_relations_exactly():
    problem = LiftProblem(subject_model(), ProblemOptions(n_control=6, n_times=3, threads=1))
    idx = problem.idx
    z = np.random.default_rng(5).normal(size=problem.nz)
    P = problem.control_points(z)
    assert P.shape == (55, 6) and problem.nz == 55 * 6 - 157 - 12  # 157 relations, toe flexion fixed at zero
    for i in problem.static_dofs():
        np.testing.assert_array_equal(P[i], P[i, 0])
    for side in ("right_", "left_"):
        np.testing.assert_array_equal(P[idx[side + "toe_flexion"]], 0.0)
        hip = P[idx[side + "hip_flexion"]]
        pitch = P[idx["global_pitch"]]
        np.testing.assert_allclose(hip - hip[0], pitch - pitch[0], atol=1e-15)
    free = [i for i in range(55) if i not in problem.static_dofs()]
    np.testing.assert_array_equal(P[free, 0], P[free, 1])  # q̇(0) = 0
    np.testing.assert_array_equal(P[free, -2], P[free, -1])  # q̇(T) = 0
    np.testing.assert_allclose(problem.free_variables(P), z, atol=1e-12)
    # the hip control points that move with the pelvis have their joint limits as constraint rows
    assert len(problem.C_names) == 8 and all("hip_flexion" in name for name in problem.C_names)

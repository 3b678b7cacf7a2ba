"""The NumPy derivative oracle (oracle.py) against the same formulas as CasADi graphs (problem.LiftProblem's
``jac_g`` and ``hess``), and its gradient against finite differences of the objective; the path projection's
oracle against CasADi's derivatives of that NLP."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from exo_motion_predictor.body.body_model import subject_model
from exo_motion_predictor.lift.oracle import Oracle, PathOracle
from exo_motion_predictor.lift.problem import N_PRM, LiftProblem, ProblemOptions
from exo_motion_predictor.lift.solve import task_parameters
from exo_motion_predictor.lift.tasks import Assist, LiftTask


@pytest.fixture(scope="module", params=[("effort", False), ("normalized", False), ("effort", True)],
                ids=["effort", "normalized", "effort-symmetric"])
def setup(request):
    objective, symmetric = request.param
    task = LiftTask(load_mass=12.0, assist=Assist(waist=15.0, knee=25.0), objective=objective)
    model = subject_model()
    problem = LiftProblem(model, ProblemOptions(n_control=4, n_times=3, threads=1), task.objective, symmetric)
    _, par = task_parameters(problem, task, model)
    rng = np.random.default_rng(3)
    lo, hi = np.maximum(problem.lbx, -1.0), np.minimum(problem.ubx, 1.0)
    # spread over the whole range, so that some joints lie in the joint-limit discomfort zone
    x = lo + (hi - lo) * rng.uniform(0.02, 0.98, lo.size)
    lam = rng.normal(size=problem.lbg.size)
    return problem, Oracle(problem).callbacks(), x, par, lam


def test_jacobian_and_hessian_equal_the_casadi_graphs(setup):
    problem, orc, x, par, lam = setup
    g, jac = orc["jac_g"](x, par)
    g_ref, jac_ref = problem.jac_g(x, par)
    np.testing.assert_allclose(np.asarray(g), np.asarray(g_ref), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(np.asarray(jac.full()), np.asarray(jac_ref.full()), rtol=1e-9, atol=1e-9)
    h = np.asarray(orc["hess_lag"](x, par, 0.7, lam).full())
    h_ref = np.asarray(problem.hess(x, par, 0.7, lam).full())
    assert np.abs(h_ref).max() > 1.0
    np.testing.assert_allclose(h, h_ref, rtol=1e-9, atol=1e-9 * np.abs(h_ref).max())


def test_gradient_equals_finite_differences_of_the_objective(setup):
    problem, orc, x, par, _ = setup
    f, grad = orc["grad_f"](x, par)
    assert float(f) == pytest.approx(float(problem.f_eval(x, par)), rel=1e-12)
    grad = np.asarray(grad).ravel()
    rng = np.random.default_rng(4)
    for _ in range(5):
        d = rng.normal(size=x.size)
        h = 1e-6
        fd = (float(problem.f_eval(x + h * d, par)) - float(problem.f_eval(x - h * d, par))) / (2 * h)
        assert grad @ d == pytest.approx(fd, rel=1e-5, abs=1e-8)


def test_callbacks_of_a_row_subset_equal_those_rows_of_the_graphs(setup):
    """The screened NLP's callbacks (no torque-limit rows): its rows of g and the Jacobian, and the Hessian with
    zero multipliers on the rows left out."""
    problem, _, x, par, lam = setup
    rows = np.setdiff1d(np.arange(problem.lbg.size), problem.torque_rows)
    orc = Oracle(problem).callbacks(rows)
    g, jac = orc["jac_g"](x, par)
    g_ref, jac_ref = problem.jac_g(x, par)
    np.testing.assert_allclose(np.asarray(g).ravel(), np.asarray(g_ref).ravel()[rows], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(np.asarray(jac.full()), np.asarray(jac_ref.full())[rows], rtol=1e-9, atol=1e-9)
    full = np.zeros(problem.lbg.size)
    full[rows] = lam[rows]
    h = np.asarray(orc["hess_lag"](x, par, 0.7, lam[rows]).full())
    h_ref = np.asarray(problem.hess(x, par, 0.7, full).full())
    np.testing.assert_allclose(h, h_ref, rtol=1e-9, atol=1e-9 * np.abs(h_ref).max())


def test_between_gauss_newton_refreshes_the_first_derivatives_stay_exact(setup):
    """gauss_newton_period 3: iterates 2 and 3 after a reset skip the torque rows' Jacobian, yet f, the gradient, g
    and the other rows' Jacobian equal the graphs (and a fresh oracle); only the Hessian's Gauss–Newton term keeps
    iterate 1's torque Jacobian. Iterate 4 is a full evaluation again; callbacks with the torque rows always are."""
    problem, _, x, par, lam = setup
    assert problem.options.gauss_newton_period == 3
    rows = np.setdiff1d(np.arange(problem.lbg.size), problem.torque_rows)
    full_lam = np.zeros(problem.lbg.size)
    full_lam[rows] = lam[rows]
    rng = np.random.default_rng(5)
    xs = [np.clip(x + rng.uniform(-0.05, 0.05, x.size), problem.lbx, problem.ubx) for _ in range(4)]
    lagging = Oracle(problem).callbacks(rows)
    with_torques = Oracle(problem).callbacks()
    for i, xi in enumerate(xs):
        fresh = Oracle(problem).callbacks(rows)
        f, grad = lagging["grad_f"](xi, par)
        f_ref, grad_ref = fresh["grad_f"](xi, par)
        assert float(f) == pytest.approx(float(problem.f_eval(xi, par)), rel=1e-12)
        np.testing.assert_allclose(np.asarray(grad), np.asarray(grad_ref), rtol=1e-9, atol=1e-12)
        g, jac = lagging["jac_g"](xi, par)
        g_ref, jac_ref = problem.jac_g(xi, par)
        np.testing.assert_allclose(np.asarray(g).ravel(), np.asarray(g_ref).ravel()[rows], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(np.asarray(jac.full()), np.asarray(jac_ref.full())[rows], rtol=1e-9, atol=1e-9)
        _, jac_all = with_torques["jac_g"](xi, par)  # the torque rows' by the analytic derivatives (FJ)
        scale = np.abs(jac_ref.full()).max()
        np.testing.assert_allclose(np.asarray(jac_all.full()), np.asarray(jac_ref.full()), rtol=1e-9, atol=1e-12 * scale)
        h = np.asarray(lagging["hess_lag"](xi, par, 0.7, lam[rows]).full())
        h_ref = np.asarray(problem.hess(xi, par, 0.7, full_lam).full())
        gap = np.abs(h - h_ref).max() / np.abs(h_ref).max()
        if i in (0, 3):
            assert gap < 1e-9, i
        else:
            assert gap > 1e-6, (i, gap)  # the lag is on


def test_path_oracle_equals_casadi_derivatives_of_the_path_projection(setup):
    """PathOracle (the initial guess's projection onto the kinematic rows) against CasADi's own derivatives of the
    same NLP written as an MX graph: objective, gradient, rows, Jacobian and Lagrangian Hessian."""
    problem, _, x, _, _ = setup
    n, nc, nt = problem.n, problem.nc, problem.nt
    task = LiftTask(load_mass=12.0)
    prm, _ = task_parameters(problem, task, subject_model())
    rng = np.random.default_rng(6)
    par = np.concatenate([problem.E @ x + rng.normal(scale=0.1, size=n * nc), prm.ravel(order="F")])
    z, pp = ca.MX.sym("z", problem.nz), ca.MX.sym("p", par.size)
    P = ca.mtimes(ca.DM(problem.E), z)
    kin = ca.vec(problem.F_kinematic.map(nt)(ca.mtimes(ca.reshape(P, n, nc), ca.DM(problem.basis.N.T)),
                                              ca.reshape(pp[n * nc:], N_PRM, nt)))
    f = ca.sumsqr(P - pp[:n * nc])
    lam = rng.normal(size=kin.numel())
    ref = ca.Function("ref", [z, pp], [f, ca.gradient(f, z), kin, ca.jacobian(kin, z),
                                       ca.hessian(0.7 * f + ca.dot(ca.DM(lam), kin), z)[0]])
    f_ref, grad_ref, g_ref, jac_ref, h_ref = (np.asarray(ca.DM(v).full()) for v in ref(x, par))
    orc = PathOracle(problem).callbacks()
    fv, grad = orc["grad_f"](x, par)
    g, jac = orc["jac_g"](x, par)
    h = np.asarray(orc["hess_full"](x, par, 0.7, lam).full())
    assert float(fv) == pytest.approx(f_ref.item(), rel=1e-12)
    np.testing.assert_allclose(np.asarray(grad).ravel(), grad_ref.ravel(), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(np.asarray(g).ravel(), g_ref.ravel(), rtol=1e-10, atol=1e-12)
    assert np.abs(jac_ref).max() > 0.1 and np.abs(h_ref - 1.4 * problem.E.T @ problem.E).max() > 0.1
    np.testing.assert_allclose(np.asarray(jac.full()), jac_ref, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(h, h_ref, rtol=1e-9, atol=1e-9 * np.abs(h_ref).max())

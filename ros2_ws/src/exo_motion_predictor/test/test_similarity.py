"""similarity.py: a subject's per-point functions made of the reference subject's, scaled, against the subject's own
graphs (built from its own body model) at random states, loads, assists and boxes near the body: every output and
derivative of the oracles' functions, for a small and a large subject, with both sides free and in the symmetry
mode; and a solve through either that reaches the same optimum."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from exo_motion_predictor.body.body_model import subject_model
from exo_motion_predictor.lift.oracle import PATH_FUNCTIONS, POINT_FUNCTIONS, Oracle
from exo_motion_predictor.lift.problem import PRM, LiftProblem, ProblemOptions
from exo_motion_predictor.lift.similarity import reference_problem, subject_functions
from exo_motion_predictor.lift.solve import task_parameters
from exo_motion_predictor.lift.tasks import Assist, LiftTask

OPTIONS = ProblemOptions(n_control=4, n_times=3, threads=1, compiled="off")


def _inputs(p: LiftProblem, name: str, fn: ca.Function, rng: np.random.Generator) -> list[np.ndarray]:
    """Random inputs of `fn`: postures within the joint limits, rates, accelerations, parameters of a 5-25 kg load
    with assist and a box near the body, Hessian weights, effort weights."""
    lo, hi = p.model.limits()
    q = lo + (hi - lo) * rng.uniform(0.3, 0.7, p.n)
    y = np.linalg.lstsq(p.S, q, rcond=None)[0]
    prm = task_parameters(p, LiftTask(load_mass=15.0, assist=Assist(waist=20.0, knee=10.0)), p.model)[0][:, 1].copy()
    prm[PRM["load_mass"]] = rng.uniform(5.0, 25.0)
    prm[PRM["assist"]] = [*rng.uniform(0.0, 40.0, 4), *rng.uniform(0.0, 0.5, 2)]  # moments, stiffnesses, neutrals
    prm[PRM["box_half"]] = rng.uniform(0.15, 0.3, 3)  # a box that reaches the legs, the trunk and the forearms
    first = fn.nnz_in(0)
    if first == 3 * p.n:
        x = np.concatenate([q, rng.normal(size=p.n), rng.normal(scale=3.0, size=p.n)])
    elif first == 3 * p.ns:
        x = np.concatenate([y, rng.normal(size=p.ns), rng.normal(scale=3.0, size=p.ns)])
    else:
        x = q if first == p.n else y
    extra = [rng.normal(size=fn.nnz_in(i)) for i in range(2, fn.n_in())]
    if name == "F_lite":
        extra = [rng.uniform(0.5, 2.0, p.nb) for _ in range(2)]
    return [x, prm, *extra]


@pytest.mark.parametrize("stature, mass", [(1.60, 55.0), (1.90, 100.0)])
@pytest.mark.parametrize("symmetric", [True, False], ids=["symmetric", "full"])
def test_a_subjects_functions_from_the_reference_equal_its_own(stature, mass, symmetric):
    p = LiftProblem(subject_model(stature, mass), OPTIONS, "effort", symmetric)
    ref = reference_problem(p)
    assert ref is not None and ref.model is subject_model()
    names = [*POINT_FUNCTIONS, *PATH_FUNCTIONS]
    wrapped = subject_functions(p, names, [getattr(ref, name) for name in names])
    rng = np.random.default_rng(3)
    for name, fn in zip(names, wrapped):
        own = getattr(p, name)
        for _ in range(3):
            args = _inputs(p, name, own, rng)
            for k, (a, b) in enumerate(zip(own.call(args), fn.call(args))):
                a, b = np.asarray(ca.densify(a)), np.asarray(ca.densify(b))
                scale = np.abs(a).max()
                assert scale > 0, (name, k)
                np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * scale, err_msg=f"{name} output {k}")
                assert own.sparsity_out(k) == fn.sparsity_out(k), (name, k)


def test_the_reference_subjects_problem_has_no_reference():
    assert reference_problem(LiftProblem(subject_model(), OPTIONS, "effort", True)) is None


def test_an_oracle_of_another_subject_evaluates_the_reference_subjects_functions():
    """The oracle of a small subject's problem takes the reference subject's functions (the machine code the
    set-up builds), and its constraint values equal the subject's own NLP's."""
    p = LiftProblem(subject_model(1.60, 55.0), ProblemOptions(n_control=4, n_times=3, threads=1), "effort", True)
    oracle = Oracle(p)
    task = LiftTask(load_mass=15.0, stature=1.60, mass=55.0)
    _, par = task_parameters(p, task, p.model)
    lo, hi = p.bounds().lbx, p.bounds().ubx
    x = lo + (hi - lo) * np.random.default_rng(5).uniform(0.4, 0.6, lo.size)
    f, g = oracle.values(x, par)
    np.testing.assert_allclose(g, np.asarray(p.g_eval(x, par)).ravel(), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(f, float(p.f_eval(x, par)), rtol=1e-9)


def test_a_solve_through_the_reference_subjects_functions_reaches_the_subjects_own_optimum(monkeypatch):
    """The small subject's chapter lift solved through the reference subject's functions (the default) and through
    its own graphs: the same optimum (the scalings change the values by rounding only)."""
    import exo_motion_predictor.lift.oracle as oracle
    from exo_motion_predictor.lift.solve import SolverOptions, cached_solver, predict_lift

    task = LiftTask(load_mass=15.0, stature=1.60, mass=55.0)
    options = ProblemOptions(n_control=5, n_times=7, threads=1, compiled="off")
    solver = SolverOptions(starts=("standing",), max_time=300.0)
    scaled = predict_lift(task, options, solver)
    monkeypatch.setattr(oracle, "reference_problem", lambda problem: None)
    cached_solver.cache_clear()  # a solver (and oracle) built anew, of the subject's own graphs
    own = predict_lift(task, options, solver)
    cached_solver.cache_clear()
    assert scaled.success and own.success
    assert scaled.effort_objective == pytest.approx(own.effort_objective, rel=1e-6)
    np.testing.assert_allclose(scaled.control_points, own.control_points, rtol=0, atol=1e-4)

"""Lift prediction (issue 4): solved results re-checked independently on a 4× finer time grid, physical
sense of effort against load and assist, warm start, bad input and failed solves.

The solves use the default discretisation (6 control points per DOF, 11 time points): on coarser grids the
torques between grid points stray beyond the limits that hold on the grid. benchmarks/bench_lift.py times them.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from exo_motion_predictor.body_model import subject_model
from exo_motion_predictor.cli import main as cli_main
from exo_motion_predictor.problem import ProblemOptions, cached_problem
from exo_motion_predictor.results import Prediction, evaluate
from exo_motion_predictor.solve import SolverOptions, assist_function, predict_lift
from exo_motion_predictor.tasks import Assist, LiftTask

# solves take minutes on a busy 2-core machine; the module-scoped fixtures run inside the first test that uses them
pytestmark = pytest.mark.timeout(3000)

GRID = ProblemOptions()
SOLVER = SolverOptions(max_time=300.0)


@pytest.fixture(scope="module")
def solved() -> dict[str, Prediction]:
    """Cold solves of the cases the checks below use (warm-started along the way where stated)."""
    out = {}
    for name, load, waist, knee in (("15", 15.0, 0.0, 0.0), ("30", 30.0, 0.0, 0.0),
                                    ("15_assist", 15.0, 40.0, 40.0), ("30_assist", 30.0, 40.0, 40.0)):
        out[name] = predict_lift(LiftTask(load_mass=load, assist=Assist(waist=waist, knee=knee)), GRID, SOLVER)
    return out


def _converged(*preds: Prediction) -> None:
    """Checks of the optimum need converged solves."""
    for pred in preds:
        assert pred.success, f"the solve did not converge ({pred.status}, {pred.iterations} iterations)"


def _fine(pred: Prediction) -> tuple[LiftTask, np.ndarray, object]:
    task = LiftTask.from_dict(pred.task)
    model = subject_model(task.stature, task.mass)
    times = np.linspace(0.0, pred.duration, 4 * (len(pred.trajectory.time) - 1) + 1)
    traj = evaluate(model, pred.control_points, pred.duration, times, task.load_mass,
                    assist_function(model, task, times))
    return task, times, traj


@pytest.mark.parametrize("case", ["15", "30", "15_assist", "30_assist"])
def test_solution_rechecked_on_a_finer_grid(solved, case):
    pred = solved[case]
    _converged(pred)
    task, times, traj = _fine(pred)
    model = subject_model(task.stature, task.mass)
    targets = task.hand_targets(model)
    # hands on the load at the start and end (1 mm)
    assert np.linalg.norm(traj.right_grip[0] - targets["right_start"]) < 1e-3
    assert np.linalg.norm(traj.left_grip[0] - targets["left_start"]) < 1e-3
    assert np.linalg.norm(traj.right_grip[-1] - targets["right_end"]) < 1e-3
    assert np.linalg.norm(traj.left_grip[-1] - targets["left_end"]) < 1e-3
    # feet flat and fixed at every instant of the fine grid
    for foot, ref in ((traj.right_foot, model._frames0[model.segment_dof("right_hindfoot")]),
                      (traj.left_foot, model._frames0[model.segment_dof("left_hindfoot")])):
        assert np.max(np.abs(foot - ref[None])) < 1e-6
    # the ground pushes
    assert np.all(traj.grf_right[:, 2] > 0) and np.all(traj.grf_left[:, 2] > 0)
    # joint limits at every instant (convex hull of the control points)
    lo, hi = model.limits()
    assert np.all(traj.q >= lo - 1e-9) and np.all(traj.q <= hi + 1e-9)
    # torque limits on the fine grid (solver tolerance on the grid, a small margin between grid points)
    tl, tu = model.torque_limits()
    body = model.body_dofs
    assert np.all(traj.tau[:, body] >= tl[body] - 1.0) and np.all(traj.tau[:, body] <= tu[body] + 1.0)
    # the global DOF carry no residual: the ground reaction balances the body
    assert np.max(np.abs(traj.tau[:, :6])) < 1e-6


@pytest.mark.parametrize("case", ["15", "30", "15_assist", "30_assist"])
def test_zmp_inside_support_region_between_grid_points(solved, case):
    pred = solved[case]
    task, times, traj = _fine(pred)
    model = subject_model(task.stature, task.mass)
    lm = model.landmarks
    y_r = model._frames0[model.segment_dof("right_hindfoot")][1, 3]
    y_l = model._frames0[model.segment_dof("left_hindfoot")][1, 3]
    assert np.all(traj.zmp[:, 0] >= lm["HEEL"][0] - 1e-6) and np.all(traj.zmp[:, 0] <= lm["MTP"][0] + 1e-6)
    assert np.all(traj.zmp[:, 1] >= y_r - 1e-6) and np.all(traj.zmp[:, 1] <= y_l + 1e-6)


@pytest.mark.parametrize("case", ["15", "15_assist"])
def test_reported_torques_are_the_inverse_dynamics_of_the_reported_motion(solved, case):
    pred = solved[case]
    task = LiftTask.from_dict(pred.task)
    model = subject_model(task.stature, task.mass)
    t = pred.trajectory
    for k in range(len(t.time)):
        ref = model.standing_inverse_dynamics(t.q[k], t.qd[k], t.qdd[k], task.load_mass, t.assist[k])
        np.testing.assert_allclose(t.tau[k], ref.tau, rtol=1e-9, atol=1e-8)
        np.testing.assert_allclose(t.zmp[k], ref.zmp, atol=1e-10)


def test_heavier_load_costs_more_effort(solved):
    _converged(solved["30"], solved["15"])
    assert solved["30"].effort_objective > solved["15"].effort_objective * 1.1


@pytest.mark.parametrize("load", ["15", "30"])
def test_waist_and_knee_assist_lower_the_effort(solved, load):
    _converged(solved[load + "_assist"], solved[load])
    assert solved[load + "_assist"].effort_objective < solved[load].effort_objective


@pytest.mark.parametrize("case", ["15", "30", "15_assist", "30_assist"])
def test_peak_torques_stay_under_strength_limits(solved, case):
    pred = solved[case]
    _converged(pred)
    model = subject_model()
    tl, tu = model.torque_limits()
    body = model.body_dofs
    tau = pred.trajectory.tau[:, body]
    assert np.all(tau <= tu[body] + 1e-6) and np.all(tau >= tl[body] - 1e-6)


def test_torque_limits_a_heavy_load_reaches_are_kept():
    """45 kg: the solve without the torque-limit rows exceeds a limit, and the full NLP that follows keeps every
    limit with one of them reached (a non-zero multiplier)."""
    task = LiftTask(load_mass=45.0)
    pred = predict_lift(task, GRID, SOLVER)
    assert pred.success, pred.status
    problem = cached_problem(task.model(), GRID, task.objective)
    assert np.any(pred.lam_g[problem.torque_rows] != 0)
    model = subject_model()
    tl, tu = model.torque_limits()
    body = model.body_dofs
    tau = pred.trajectory.tau[:, body]
    assert np.all(tau <= tu[body] + 1e-4) and np.all(tau >= tl[body] - 1e-4)
    assert np.max(np.maximum(tau / tu[body], tau / tl[body])) > 0.99  # at the limit but for the barrier margin


def test_both_objective_values_reported(solved):
    pred = solved["15"]
    assert pred.effort_objective > 0 and pred.normalized_objective > 0
    assert pred.objective == "effort"


def test_warm_start_reaches_the_cold_optimum():
    """With the exact Hessian a warm start from the neighbouring task's solution converges (quadratically) to the
    optimum of a cold start. With the default quasi-static Hessian the two may stop in different local optima
    about 1 % apart (README, Solver performance), so this check uses the exact one."""
    exact = ProblemOptions(hessian="exact")
    neighbour = predict_lift(LiftTask(load_mass=15.0, assist=Assist(waist=40.0, knee=40.0)), exact, SOLVER)
    task = LiftTask(load_mass=15.0, assist=Assist(waist=30.0, knee=40.0))
    cold = predict_lift(task, exact, SOLVER)
    warm = predict_lift(task, exact, SOLVER, warm_start=neighbour)
    assert cold.success and warm.success
    assert abs(warm.effort_objective - cold.effort_objective) <= 1e-3 * cold.effort_objective
    assert warm.iterations < cold.iterations / 3


def test_results_round_trip_json_and_csv(solved, tmp_path):
    pred = solved["15"]
    pred.save_json(tmp_path / "p.json")
    back = Prediction.load_json(tmp_path / "p.json")
    np.testing.assert_array_equal(back.trajectory.tau, pred.trajectory.tau)
    assert back.status == pred.status and back.effort_objective == pred.effort_objective
    pred.save_csv(tmp_path / "p.csv")
    lines = (tmp_path / "p.csv").read_text().splitlines()
    assert len(lines) == len(pred.trajectory.time) + 1
    assert "tau:right_knee_flexion" in lines[0] and "zmp:x" in lines[0]
    json.loads((tmp_path / "p.json").read_text())


def test_failed_solve_returns_status_not_traceback():
    pred = predict_lift(LiftTask(), GRID, SolverOptions(max_iter=2))
    assert not pred.success
    assert "Maximum_Iterations" in pred.status
    assert isinstance(pred.most_violated, list)


@pytest.mark.parametrize("kwargs, field", [
    ({"load_mass": float("nan")}, "load_mass"),
    ({"load_mass": -1.0}, "load_mass"),
    ({"load_mass": 80.0}, "load_mass"),
    ({"duration": 0.0}, "duration"),
    ({"duration": -1.0}, "duration"),
    ({"load_start": (3.0, 0.0, 0.5)}, "load_start"),
    ({"load_end": (0.2, 0.0, 4.0)}, "load_end"),
    ({"assist": Assist(waist=500.0)}, "assist.waist"),
    ({"assist": Assist(knee=float("inf"))}, "assist.knee"),
    ({"assist": Assist(mode="magic")}, "assist.mode"),
    ({"objective": "speed"}, "objective"),
])
def test_bad_tasks_are_rejected_before_solving(kwargs, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        predict_lift(LiftTask(**kwargs), GRID, SOLVER)


def test_cli_rejects_an_invalid_task(capsys):
    assert cli_main(["lift", "--load", "-5"]) != 0
    assert "load_mass" in capsys.readouterr().err

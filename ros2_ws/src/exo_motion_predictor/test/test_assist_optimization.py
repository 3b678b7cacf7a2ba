"""The optimal assist (assist_optimization.py): the box-constrained quadratic step, the exact fixed-motion
model, and an optimum that beats the best grid case of a small study (conftest.py's shared sweep)."""
import dataclasses
import math

import numpy as np
import pytest

from exo_motion_predictor.studies.assist_optimization import (AssistBounds, best_grid_case, box_quadratic_step,
                                                      fixed_motion_model, optimize_assist)
from exo_motion_predictor.lift.results import fixed_motion_objective
from exo_motion_predictor.lift.tasks import LiftTask

pytestmark = pytest.mark.timeout(900)


def test_box_quadratic_step():
    b = np.diag([4.0, 4.0])
    lo, hi = np.zeros(2), np.full(2, 50.0)
    np.testing.assert_allclose(box_quadratic_step(np.array([-40.0, -80.0]), b, np.zeros(2), lo, hi), [10, 20])
    np.testing.assert_allclose(box_quadratic_step(np.array([-400.0, 40.0]), b, np.full(2, 10.0), lo, hi), [40, -10])
    d = box_quadratic_step(np.array([-400.0, -10.0]), np.array([[4.0, 1.0], [1.0, 4.0]]), np.zeros(2), lo, hi)
    assert d[0] == pytest.approx(50.0) and d[1] == pytest.approx(0.0)


@pytest.mark.slow
def test_fixed_motion_model_is_exact_and_optimum_beats_the_grid(small_study, study_options):
    po, so = study_options
    out, result = small_study
    best = best_grid_case(out, 15.0)
    task = LiftTask.from_dict(best.task)
    # the fixed-motion objective reproduces the prediction's own effort, and is quadratic in the assist
    assert fixed_motion_objective(best, task) == pytest.approx(best.effort_objective, rel=1e-9)
    a = np.array([task.assist.waist, task.assist.knee])
    f, g, h = fixed_motion_model(best, task, a)
    d = np.array([7.0, -3.0])
    moved = LiftTask.from_dict({**best.task, 'assist': {**best.task['assist'], 'waist': a[0] + 7, 'knee': a[1] - 3}})
    assert fixed_motion_objective(best, moved) == pytest.approx(f + g @ d + 0.5 * d @ h @ d, rel=1e-9)
    # within device limits beyond the grid (0-40 N·m against the grid's 0-20), the optimiser leaves the best grid
    # case and finds an assist with a lower effort, confirmed by a converged solve at that assist
    opt = optimize_assist(task, AssistBounds((0.0, 40.0), (0.0, 40.0)), best, po, so, max_evals=2)
    grid_best = result.table[(result.table['load'] == 15.0) & result.table['success']]['effort'].min()
    assert math.isclose(opt.start[2], best.effort_objective) and best.effort_objective == pytest.approx(grid_best)
    assert (opt.waist, opt.knee) != (task.assist.waist, task.assist.knee)
    assert 0.0 <= opt.waist <= 40.0 and 0.0 <= opt.knee <= 40.0
    assert opt.prediction.success and opt.objective == pytest.approx(opt.prediction.effort_objective)
    assert opt.objective < grid_best
    assert opt.prediction.task['assist']['waist'] == opt.waist and opt.prediction.task['assist']['knee'] == opt.knee
    # a start prediction of another task (here another box) is refused before any solve
    with pytest.raises(ValueError, match=r'another task \(box_size'):
        optimize_assist(dataclasses.replace(task, box_size=(0.3, 0.26, 0.2)), AssistBounds((0.0, 40.0), (0.0, 40.0)),
                        best, po, so, max_evals=1)

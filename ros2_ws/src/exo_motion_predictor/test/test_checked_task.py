"""A task checked once: check_task makes predict_lift's checks, predict_checked solves without repeating them, and
the public predict_lift still checks every task."""
import pytest

from exo_motion_predictor.lift import solve
from exo_motion_predictor.lift.checked_task import CheckedTask, check_task
from exo_motion_predictor.lift.tasks import LiftTask, TaskError


class Built(Exception):
    """Raised in place of building the problem: the solve got past its checks."""


def test_a_valid_task_is_checked_with_its_model():
    task = LiftTask(stature=1.6, mass=60.0)
    checked = check_task(task)
    assert isinstance(checked, CheckedTask) and checked.task is task
    assert checked.model.stature == pytest.approx(1.6)


@pytest.mark.parametrize("fields, field", [
    (dict(load_mass=-1.0), "load_mass"),                      # validate
    (dict(load_start=(0.35, 0.0, 0.5), load_end=(0.35, 0.0, 0.505)), "load_end"),  # check_path: it has to move
    (dict(load_start=(2.0, 0.0, 0.5)), "load_start"),         # check_reach
])
def test_check_task_names_the_field(fields, field):
    with pytest.raises(TaskError) as e:
        check_task(LiftTask(**fields))
    assert e.value.field == field, e.value


def test_predict_checked_does_not_check_again_and_predict_lift_does(monkeypatch):
    checked = check_task(LiftTask())
    calls = []
    for name in ("validate", "check_path", "check_reach"):
        monkeypatch.setattr(LiftTask, name, lambda self, *a, _n=name: calls.append(_n))
    monkeypatch.setattr(solve, "_built", lambda *a, **k: (_ for _ in ()).throw(Built()))
    with pytest.raises(Built):
        solve.predict_checked(checked)
    assert calls == []
    with pytest.raises(Built):
        solve.predict_lift(LiftTask())
    assert calls == ["validate", "check_path", "check_reach"]


def test_predict_lift_rejects_an_unreachable_task_before_building(monkeypatch):
    monkeypatch.setattr(solve, "_built", lambda *a, **k: (_ for _ in ()).throw(Built()))
    with pytest.raises(TaskError) as e:
        solve.predict_lift(LiftTask(load_start=(2.0, 0.0, 0.5)))
    assert e.value.field == "load_start"

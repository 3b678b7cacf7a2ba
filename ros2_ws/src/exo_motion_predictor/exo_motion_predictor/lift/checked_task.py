"""A lift task checked once: ``check_task`` runs every check ``solve.predict_lift`` makes of a task (its fields,
its load path, the hands' reach) and returns a ``CheckedTask``, which ``solve.predict_checked`` solves without
checking it again. The planner node checks each request's task this way, once, before it waits for the solver.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..body.body_model import HumanModel
from .tasks import LiftTask


@dataclass(frozen=True)
class CheckedTask:
    """A task that passed ``check_task`` (the task is frozen, so it stays checked) and its subject's model."""

    task: LiftTask
    model: HumanModel


def check_task(task: LiftTask) -> CheckedTask:
    """The task checked as predict_lift checks it (validate, check_path, check_reach); else TaskError naming the
    first invalid field."""
    task.validate()
    model = task.model()
    task.check_path(model)
    task.check_reach(model)
    return CheckedTask(task, model)

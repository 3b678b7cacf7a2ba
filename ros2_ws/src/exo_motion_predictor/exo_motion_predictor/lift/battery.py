"""A battery of named lift tasks: floor, knee, waist and shoulder heights, loads, offsets, a turned lift and
three subjects (data/battery.csv).

``battery()`` maps each name to a ``BatteryTask``; ``battery_task(name)`` gives its LiftTask. Rows whose x
positions are measured from the toe tips (``x_from`` = toe_tip) are placed on the row's own subject, so a floor
box sits in front of the toes of a small and of a large subject alike. Every task is validated on loading
(LiftTask.from_dict, check_path, check_reach). SI units, positions in the inertial frame of tasks.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Sequence

from ..body.body_model import _read_csv, subject_model
from .tasks import LiftTask, TaskError

X_FROM = ("origin", "toe_tip")
"""Where a row's x positions are measured from: the origin (between the ankles) or the subject's toe tips."""

_POSITION = ("start_x", "start_y", "start_z", "end_x", "end_y", "end_z")


@dataclass(frozen=True)
class BatteryTask:
    """A named lift of the battery."""

    name: str
    description: str
    task: LiftTask
    source: str


def _number(row: dict[str, str], key: str) -> float | None:
    text = (row.get(key) or "").strip()
    if not text:
        return None
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"battery.csv row {row['name']}: {key} must be a number or blank, got {text!r}") from None


def _task(row: dict[str, str]) -> LiftTask:
    name = row["name"]
    x_from = row["x_from"].strip() or "origin"
    if x_from not in X_FROM:
        raise ValueError(f"battery.csv row {name}: x_from must be one of {X_FROM}, got {x_from!r}")
    data: dict[str, Any] = {}
    for key in ("load_mass", "grip_width", "duration", "stature", "mass"):
        value = _number(row, key)
        if value is not None:
            data[key] = value
    box = [_number(row, k) for k in ("box_depth", "box_width", "box_height")]
    if any(v is not None for v in box):
        if None in box:
            raise ValueError(f"battery.csv row {name}: give all of box_depth, box_width, box_height or none")
        data["box_size"] = box
    position = [_number(row, k) for k in _POSITION]
    if any(v is not None for v in position):
        if None in position:
            raise ValueError(f"battery.csv row {name}: give all of {', '.join(_POSITION)} or none (the defaults)")
        x0 = 0.0
        if x_from == "toe_tip":
            x0 = float(subject_model(data.get("stature"), data.get("mass")).landmarks["TTIP"][0])
        data["load_start"] = [position[0] + x0, *position[1:3]]
        data["load_end"] = [position[3] + x0, *position[4:6]]
    try:
        task = LiftTask.from_dict(data)
        model = task.model()
        task.check_path(model)
        task.check_reach(model)
    except TaskError as exc:
        raise TaskError(exc.field, f"battery.csv row {name}: {exc.reason}") from None
    return task


@lru_cache(maxsize=1)
def _battery() -> tuple[BatteryTask, ...]:
    out: list[BatteryTask] = []
    for row in _read_csv("battery.csv"):
        if any(b.name == row["name"] for b in out):
            raise ValueError(f"battery.csv: duplicate task name {row['name']!r}")
        out.append(BatteryTask(row["name"], row["description"], _task(row), row["source"]))
    return tuple(out)


def battery() -> dict[str, BatteryTask]:
    """Every battery task by name, in the file's order (data/battery.csv, read once)."""
    return {b.name: b for b in _battery()}


def battery_task(name: str) -> LiftTask:
    """The LiftTask of battery task ``name``; ValueError naming it (and the known names) if there is none."""
    tasks = battery()
    if name not in tasks:
        raise ValueError(f"unknown battery task {name!r}; known: {', '.join(tasks)}")
    return tasks[name].task


__all__: Sequence[str] = ("BatteryTask", "X_FROM", "battery", "battery_task")

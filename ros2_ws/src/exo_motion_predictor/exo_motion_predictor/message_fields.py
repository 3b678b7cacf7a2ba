"""The exo_msgs messages of a core task and prediction as one description, from which both the rclpy messages
(ros/conversions.py) and the recorded ones (recording.py, the rosbags typestore) are built: one builder, so a
new field is added once.

``Msg`` is a message type name (e.g. ``geometry_msgs/msg/Point``) with its field values: Python scalars and
strings, lists of strings, float64 or bool NumPy arrays, nested ``Msg``, lists of ``Msg``, or a message already
built by the caller (passed through). ``build`` turns it into a message of either library, given that library's
constructor of a type name and its array type. Units: SI (m, s, N, N·m, rad), as the .msg files comment them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .body.body_model import ASSIST_DOF, ASSIST_JOINTS
from .lift.results import Prediction
from .lift.task_fields import task_wire
from .lift.tasks import OBJECTIVES, LiftTask


@dataclass(frozen=True)
class Msg:
    """A message of ROS type ``type`` with the given ``fields`` (the others take the type's defaults)."""

    type: str
    fields: dict[str, Any]


def build(msg: Any, make: Callable[[str, dict[str, Any]], Any], array: Callable[[np.ndarray], Any]) -> Any:
    """The message of `msg` built with `make(type, fields)`, NumPy arrays converted by `array`, recursively;
    anything that is not a Msg, a list or an array is passed through."""
    if isinstance(msg, Msg):
        return make(msg.type, {k: build(v, make, array) for k, v in msg.fields.items()})
    if isinstance(msg, list):
        return [build(v, make, array) for v in msg]
    if isinstance(msg, np.ndarray):
        return array(msg)
    return msg


def _f64(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).ravel().copy()


def point(p, kind: str = "Point") -> Msg:
    """geometry_msgs Point (or Vector3) of three coordinates [m, or N for a force]."""
    return Msg(f"geometry_msgs/msg/{kind}", {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])})


def _split_ns(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def time(ns: int) -> Msg:
    """builtin_interfaces Time of `ns` nanoseconds."""
    return Msg("builtin_interfaces/msg/Time", _split_ns(int(ns)))


def duration(seconds: float) -> Msg:
    """builtin_interfaces Duration of `seconds`, rounded to the nanosecond."""
    return Msg("builtin_interfaces/msg/Duration", _split_ns(int(round(float(seconds) * 1e9))))


def header(stamp: Any, frame_id: str) -> Msg:
    """std_msgs Header: `stamp` a Time (Msg, or one the caller built), `frame_id` the frame's name."""
    return Msg("std_msgs/msg/Header", {"stamp": stamp, "frame_id": frame_id})


def _same(v: Any) -> Any:
    return v


_MESSAGE_VALUE = {"point": point, "numbers": _f64, "strings": list}  # wire value -> message value, by kind


def task_message(task: LiftTask) -> Msg:
    """exo_msgs/LiftTask of a core task: every field (the .msg's defaults are not relied on; task_fields)."""
    return Msg("exo_msgs/msg/LiftTask", {w.name: _MESSAGE_VALUE.get(w.kind, _same)(v) for w, v in task_wire(task)})


def assist_profile(times, torques, angles=None, head: Msg | None = None) -> Msg:
    """trajectory_msgs/JointTrajectory of an assist profile (joints ASSIST_JOINTS): per knot its time [s], the
    assist moments [N·m] as efforts and, when given, the assist joints' flexion angles [rad] as positions (what
    the controller's phase mode follows)."""
    points = []
    for k, tk in enumerate(times):
        fields: dict[str, Any] = {"effort": _f64(torques[k]), "time_from_start": duration(tk)}
        if angles is not None:
            fields["positions"] = _f64(angles[k])
        points.append(Msg("trajectory_msgs/msg/JointTrajectoryPoint", fields))
    fields = {"joint_names": list(ASSIST_JOINTS), "points": points}
    if head is not None:
        fields["header"] = head
    return Msg("trajectory_msgs/msg/JointTrajectory", fields)


def prediction_assist_profile(pred: Prediction, head: Msg | None = None) -> Msg:
    """The assist profile of a prediction: its assist moments and, when it has the assist joints, their angles."""
    t = pred.trajectory
    index = [pred.dof_names.index(ASSIST_DOF[j]) if ASSIST_DOF[j] in pred.dof_names else None for j in ASSIST_JOINTS]
    angles = None if None in index else [q[index] for q in t.q]
    return assist_profile(t.time, t.assist, angles, head)


def prediction_message(pred: Prediction, head: Msg, task: Any = None) -> Msg:
    """exo_msgs/Prediction of a core prediction under the header `head`; `task`: the LiftTask message of the
    request it answers (built by the caller), by default the prediction's own task."""
    t = pred.trajectory
    points = [Msg("trajectory_msgs/msg/JointTrajectoryPoint",
                  {"positions": _f64(t.q[k]), "velocities": _f64(t.qd[k]), "accelerations": _f64(t.qdd[k]),
                   "effort": _f64(t.tau[k]), "time_from_start": duration(t.time[k])}) for k in range(len(t.time))]
    return Msg("exo_msgs/msg/Prediction", {
        "header": head, "task": task if task is not None else task_message(LiftTask.from_dict(pred.task)),
        "trajectory": Msg("trajectory_msgs/msg/JointTrajectory",
                          {"header": head, "joint_names": list(pred.dof_names), "points": points}),
        "assist_profile": prediction_assist_profile(pred, head),
        "grf_right": [point(v, "Vector3") for v in t.grf_right], "grf_left": [point(v, "Vector3") for v in t.grf_left],
        "zmp": [point((z[0], z[1], 0.0)) for z in t.zmp], "com": [point(v) for v in t.com],
        "right_grip": [point(v) for v in t.right_grip], "left_grip": [point(v) for v in t.left_grip],
        "objective": OBJECTIVES.index(pred.objective), "effort_objective": float(pred.effort_objective),
        "normalized_objective": float(pred.normalized_objective), "status": str(pred.status),
        "success": bool(pred.success), "iterations": int(pred.iterations), "solve_time": float(pred.solve_time),
        "build_time": float(pred.build_time), "max_constraint_violation": float(pred.max_violation),
        "most_violated_constraints": [str(n) for n, _ in pred.most_violated],
        "most_violated_amounts": _f64([v for _, v in pred.most_violated]),
        "n_variables": int(pred.n_variables), "n_constraints": int(pred.n_constraints), **pred.report_fields()})

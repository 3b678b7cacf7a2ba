"""Synthetic motions for the tests of the measures of a lift (test_strategy.py, test_battery.py): a Trajectory
of given postures with zero loads, postures by DOF name."""
from __future__ import annotations

import numpy as np

from exo_motion_predictor.body.body_model import HumanModel
from exo_motion_predictor.lift.results import Trajectory


def trajectory(q, assist=None, duration: float = 1.0) -> Trajectory:
    """A Trajectory with motion q (n × ndof), qd by finite differences, and zeros for the loads."""
    q = np.asarray(q, float)
    n = q.shape[0]
    time = np.linspace(0.0, duration, n)
    qd = np.gradient(q, time, axis=0)
    z3, pose = np.zeros((n, 3)), np.tile(np.eye(4), (n, 1, 1))
    assist = np.zeros((n, 4)) if assist is None else np.asarray(assist, float)
    return Trajectory(time, q, qd, np.zeros_like(q), np.zeros_like(q), assist, z3, z3, z3, z3, z3, z3, pose, pose)


def posture(model: HumanModel, **angles: float) -> np.ndarray:
    """The zero posture with the named DOF set (rad, m)."""
    q = np.zeros(model.ndof)
    for name, value in angles.items():
        q[model.dof_index(name)] = value
    return q


def both(joint: str, value: float) -> dict[str, float]:
    """{right_<joint>: value, left_<joint>: value}."""
    return {f"right_{joint}": value, f"left_{joint}": value}

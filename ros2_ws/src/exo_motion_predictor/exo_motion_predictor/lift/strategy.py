"""The lifting technique of a predicted motion: trunk lean, joint flexions, Stoop-Squat-Index, assist work.

``lift_strategy(model, traj)`` condenses a Trajectory (results.py) into a ``LiftStrategy``: postures at lift-off
(first instant) and at the end (last instant), the Stoop-Squat-Index (Schmid 2022) and the work the exoskeleton
does at the hips and knees. Pure NumPy on top of the model's own forward kinematics; SI units, angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from scipy.integrate import trapezoid

from ..body.body_model import ASSIST_JOINTS, HumanModel
from ..body.kinematics import point, recursion

if TYPE_CHECKING:  # results.py reports the strategy of its predictions
    from .results import Trajectory

SPINE_FLEXION = ("lumbar_flexion", "thoracolumbar_flexion", "thoracic_flexion", "upper_thoracic_flexion")
"""The sagittal spine DOF whose sum is the spine flexion."""

SSI_UPRIGHT = math.radians(5.0)
"""Below this trunk lean plus lower-limb flexion (rad) the posture is upright and the index is undefined (NaN)."""


def stoop_squat_index(trunk_inclination, knee_flexion, ankle_dorsiflexion) -> np.ndarray:
    """Stoop-Squat-Index, 0 (full squat) to 100 (full stoop), elementwise; angles in rad.

    Schmid 2022 (Archives of Physiotherapy 12:8, doi 10.1186/s40945-022-00135-4; preprint arXiv 2108.05795)
    defines the index as "the proportion between trunk forward lean and lower extremity joint flexion", from
    0 = full squat to 100 = full stoop. The paper's exact equation was not available here (only its abstract),
    so this is an operationalisation of that definition, not Schmid's formula:

        SSI = 100 · θ_T / (θ_T + θ_L),   θ_L = (θ_knee + θ_ankle) / 2,

    with θ_T the trunk forward lean from vertical, θ_knee the knee flexion and θ_ankle the ankle dorsiflexion,
    each clipped at 0. Hip flexion is left out: a stoop flexes the hips as much as a squat, so only the knees and
    ankles tell the techniques apart, and a stoop on straight legs then scores 100. The mean keeps θ_L on the
    scale of one joint angle. NaN where θ_T + θ_L < SSI_UPRIGHT (upright standing: neither technique).
    Schmid's normative bands (> 90 stoop, < 30 squat) come from his formula and are only indicative here.
    """
    trunk = np.clip(np.asarray(trunk_inclination, float), 0.0, None)
    lower = (np.clip(np.asarray(knee_flexion, float), 0.0, None)
             + np.clip(np.asarray(ankle_dorsiflexion, float), 0.0, None)) / 2
    total = trunk + lower
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total >= SSI_UPRIGHT, 100.0 * trunk / total, np.nan)


def _technique(ssi: float) -> str:
    if not math.isfinite(ssi):
        return "upright"
    if ssi > 90:
        return "stoop"
    if ssi < 30:
        return "squat"
    return "stoop-like" if ssi >= 50 else "squat-like"


@dataclass(frozen=True)
class LiftStrategy:
    """The technique of a lift. Start = lift-off (first instant), end = last instant; flexions are the mean of
    right and left."""

    trunk_inclination_start: float  # rad, mid-hip → cervicale (C7) line from vertical in x-z, + = forward
    trunk_inclination_end: float  # rad
    hip_flexion_start: float  # rad
    hip_flexion_end: float  # rad
    knee_flexion_start: float  # rad
    knee_flexion_end: float  # rad
    ankle_dorsiflexion_start: float  # rad
    ankle_dorsiflexion_end: float  # rad
    spine_flexion_start: float  # rad, sum of the four SPINE_FLEXION DOF
    spine_flexion_end: float  # rad
    stoop_squat_index_start: float  # 0 (squat) … 100 (stoop), NaN upright; see stoop_squat_index
    stoop_squat_index_end: float  # same
    stoop_squat_index_mean: float  # time mean over the instants where it is defined (NaN if none)
    hip_assist_work: float  # J, both hips: ∫ M ω_ext dt, + = the device helps extend
    knee_assist_work: float  # J, both knees
    assist_work: tuple[float, float, float, float]  # J per joint, ASSIST_JOINTS order
    knee_range: float  # rad, larger of the two knees' ranges of motion during the lift
    ankle_range: float  # rad, larger of the two ankles' ranges of motion

    def to_dict(self) -> dict[str, Any]:
        """Plain floats and lists (NaN as None), JSON-ready; ``assist_joints`` names the ``assist_work`` entries."""
        d: dict[str, Any] = {}
        for k, v in asdict(self).items():
            d[k] = [float(x) for x in v] if isinstance(v, tuple) else (float(v) if math.isfinite(v) else None)
        d["assist_joints"] = list(ASSIST_JOINTS)
        return d

    def summary(self) -> str:
        """One paragraph, angles in degrees."""
        def arrow(a: float, b: float) -> str:
            return f"{round(math.degrees(a))}° → {round(math.degrees(b))}°"  # int: no "-0°"

        def index(v: float) -> str:
            return "n/a" if not math.isfinite(v) else f"{v:.0f}"

        s = self.stoop_squat_index_start
        return (f"trunk {arrow(self.trunk_inclination_start, self.trunk_inclination_end)}, "
                f"hip {arrow(self.hip_flexion_start, self.hip_flexion_end)}, "
                f"knee {arrow(self.knee_flexion_start, self.knee_flexion_end)}, "
                f"ankle {arrow(self.ankle_dorsiflexion_start, self.ankle_dorsiflexion_end)}, "
                f"spine {arrow(self.spine_flexion_start, self.spine_flexion_end)}; "
                f"SSI {index(s)} at lift-off ({_technique(s)}: > 90 stoop, < 30 squat, Schmid 2022), "
                f"{index(self.stoop_squat_index_mean)} mean, {index(self.stoop_squat_index_end)} at the end; "
                f"knee range {math.degrees(self.knee_range):.0f}°, "
                f"ankle range {math.degrees(self.ankle_range):.0f}°; "
                f"assist work hip {self.hip_assist_work:.1f} J, knee {self.knee_assist_work:.1f} J.")


@lru_cache(maxsize=None)
def trunk_points_function(model: HumanModel) -> ca.Function:
    """CasADi Function q ↦ (mid-hip point, cervicale), world coordinates (m)."""
    q = ca.SX.sym("q", model.ndof)
    fr = recursion(model, q)
    mid = point(fr.A[model.segment_dof("pelvis")], model.local_point("pelvis", "MIDH"))
    cerv = point(fr.A[model.segment_dof("upper_thorax")], model.local_point("upper_thorax", "CERV"))
    return ca.Function("trunk_points", [q], [mid, cerv], ["q"], ["mid_hip", "cervicale"])


def trunk_line(model: HumanModel, q: np.ndarray) -> np.ndarray:
    """The mid-hip → cervicale vector (3 × n, world, m) per row of q (n × ndof)."""
    q = np.atleast_2d(np.asarray(q, float))
    mid, cerv = (np.asarray(v) for v in trunk_points_function(model).map(q.shape[0])(q.T))
    return cerv - mid


def trunk_inclination(model: HumanModel, q: np.ndarray) -> np.ndarray:
    """Forward lean (rad, + = forward) of the mid-hip → cervicale line from vertical in the x-z plane, per row
    of q (n × ndof)."""
    line = trunk_line(model, q)
    return np.arctan2(line[0], line[2])


def _time_mean(values: np.ndarray, time: np.ndarray) -> float:
    """Trapezoidal time mean over the finite samples (NaN if none)."""
    ok = np.isfinite(values)
    if not ok.any():
        return math.nan
    dt = np.diff(time)
    w = np.zeros_like(time)
    w[:-1] += dt / 2
    w[1:] += dt / 2
    return float(np.sum(w[ok] * values[ok]) / np.sum(w[ok]))


def lift_strategy(model: HumanModel, traj: Trajectory) -> LiftStrategy:
    """The lifting technique of ``traj`` (at least two instants, strictly increasing time)."""
    time = np.asarray(traj.time, float)
    n = time.shape[0]
    q, qd, assist = (np.asarray(a, float) for a in (traj.q, traj.qd, traj.assist))
    if n < 2 or not np.all(np.diff(time) > 0):
        raise ValueError("traj.time must hold at least two strictly increasing instants")
    for name, a, cols in (("q", q, model.ndof), ("qd", qd, model.ndof), ("assist", assist, len(ASSIST_JOINTS))):
        if a.shape != (n, cols):
            raise ValueError(f"traj.{name} must have shape ({n}, {cols}), got {a.shape}")

    def sides(joint: str) -> np.ndarray:  # (n, 2): right, left
        return q[:, [model.dof_index(f"right_{joint}"), model.dof_index(f"left_{joint}")]]

    hip, knee, ankle = sides("hip_flexion"), sides("knee_flexion"), sides("ankle_dorsiflexion")
    spine = q[:, [model.dof_index(d) for d in SPINE_FLEXION]].sum(axis=1)
    trunk = trunk_inclination(model, q)
    ssi = stoop_squat_index(trunk, knee.mean(axis=1), ankle.mean(axis=1))
    omega = -qd[:, [model.dof_index(f"{j}_flexion") for j in ASSIST_JOINTS]]  # extension velocity (rad/s)
    work = trapezoid(assist * omega, time, axis=0)
    hips = [i for i, j in enumerate(ASSIST_JOINTS) if j.endswith("hip")]
    knees = [i for i, j in enumerate(ASSIST_JOINTS) if j.endswith("knee")]

    def ends(values: np.ndarray) -> tuple[float, float]:
        return float(values[0]), float(values[-1])

    return LiftStrategy(
        *ends(trunk), *ends(hip.mean(axis=1)), *ends(knee.mean(axis=1)), *ends(ankle.mean(axis=1)), *ends(spine),
        *ends(ssi), _time_mean(ssi, time),
        hip_assist_work=float(work[hips].sum()), knee_assist_work=float(work[knees].sum()),
        assist_work=tuple(float(w) for w in work),
        knee_range=float(np.ptp(knee, axis=0).max()), ankle_range=float(np.ptp(ankle, axis=0).max()))

"""Passive joint moments: the moments that stretched muscles, tendons and ligaments exert without activation.

The legs follow Riener & Edrich 1999 (J Biomech 32:539; coefficients and their sign conventions in
data/passive_moments.csv): double exponentials of the joint's own angle and its neighbours', so a two-joint
muscle couples the joints it crosses. The hamstrings make hip flexion stiffer as the knee extends, the
gastrocnemius makes ankle dorsiflexion stiffer as the knee extends, and both pull the knee into flexion when
stretched. At hip flexion 90° the passive hip moment is −51 N·m with a straight knee and −7 N·m with the knee
at 60°.

The net joint torque of the inverse dynamics (Eq. (10)) is the sum of the active (muscular) torque and the
passive moment. The effort and the torque limits apply to the active part, τ_active = τ − τ_passive(q)
(``problem.LiftProblem``). The passive moments are internal: they act between two segments and do not change
the ground reaction. The arithmetic is generic, so the same function serves CasADi symbols and NumPy arrays.

Riener & Edrich's moments are taken as the reference subject's and scaled with the subject's strength scale (body
mass × stature, ``HumanModel.strength_scale``), as the torque limits are: a muscle's passive force is a fixed
function of its length times its maximum isometric force in Hill-type models (Zajac 1989, Crit Rev Biomed Eng
17:359), so passive and active moments scale together. The two-joint ranges' moment limits scale alike, so the
ranges in degrees are every subject's. With every length ∝ stature and every mass ∝ body mass, a subject is then
the reference subject scaled (lift/similarity.py).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from .body_model import HumanModel, _read_csv, _table

DEFAULTS = _table("task_defaults.csv")

_ANGLES = ("hip", "knee", "ankle")
_DOF = {"hip": "hip_flexion", "knee": "knee_flexion", "ankle": "ankle_dorsiflexion"}


@lru_cache(maxsize=1)
def coefficients() -> dict[str, dict[str, float]]:
    """The rows of data/passive_moments.csv by DOF (hip_flexion, knee_flexion, ankle_dorsiflexion); blank = 0."""
    rows = _read_csv("passive_moments.csv")
    return {r["dof"]: {k: float(v) if v else 0.0 for k, v in r.items() if k not in ("dof", "source")} for r in rows}


def _moment(c: dict[str, float], deg: dict[str, Any]) -> Any:
    """M (N·m) of one row of coefficients at the angles `deg` (degrees, by ``_ANGLES``)."""
    a = c["a0"] + sum(c[f"a_{j}"] * deg[j] for j in _ANGLES)
    b = c["b0"] + sum(c[f"b_{j}"] * deg[j] for j in _ANGLES)
    out = ca.exp(a) - ca.exp(b) + c["c"]
    if c["d0"] or c["d_knee"]:
        out = out + ca.exp(c["d0"] + c["d_knee"] * deg["knee"])
    return out


def passive_moments(model: HumanModel, q: ca.SX) -> ca.SX:
    """τ_passive (n_dof; N·m along each DOF, zero where the model has none) at posture q (CasADi SX): Riener &
    Edrich's moments times the subject's strength scale (module docstring)."""
    tau = [ca.SX(0)] * model.ndof
    rows = coefficients()
    scale = model.strength_scale()
    for side in ("right", "left"):
        deg = {j: q[model.dof_index(f"{side}_{_DOF[j]}")] * (180.0 / math.pi) for j in _ANGLES}
        for j in _ANGLES:
            dof = _DOF[j]
            moment = _moment(rows[dof], deg)
            tau[model.dof_index(f"{side}_{dof}")] = moment if scale == 1.0 else scale * moment
    return ca.vertcat(*tau)


@lru_cache(maxsize=16)
def passive_function(model: HumanModel) -> ca.Function:
    """q ↦ τ_passive (``passive_moments``) as a CasADi Function."""
    q = ca.SX.sym("q", model.ndof)
    return ca.Function("passive_moments", [q], [passive_moments(model, q)], ["q"], ["tau_passive"])


def passive_trajectory(model: HumanModel, q: np.ndarray) -> np.ndarray:
    """τ_passive per row of q (n × n_dof), N·m."""
    q = np.atleast_2d(np.asarray(q, float))
    return np.asarray(passive_function(model).map(q.shape[0])(q.T)).T


TWO_JOINT_RANGES = {"hip_flexion": "hamstring_moment_limit", "ankle_dorsiflexion": "gastrocnemius_moment_limit"}
"""The DOF whose range a two-joint muscle ends, and the passive moment (data/task_defaults.csv) at which it does."""


def hamstring_range(model: HumanModel, q: ca.SX) -> ca.SX:
    """The hip flexion left to each hip before its hamstrings' passive resistance reaches
    ``hamstring_moment_limit`` (data/task_defaults.csv), as the margin (N·m, right and left) of the passive hip
    moment over −limit: ≥ 0 within the range. The hip's flexion range so depends on the knee's, as the
    hamstrings make it: 80° with a straight knee (the straight-leg raise), 113° at 45° of knee flexion, the
    joint's own 125° from 61° on."""
    return _range_margin(passive_moments(model, q), model, "hip_flexion")


def gastrocnemius_range(model: HumanModel, q: ca.SX) -> ca.SX:
    """The ankle dorsiflexion left to each ankle before its calf muscles' passive resistance reaches
    ``gastrocnemius_moment_limit`` (data/task_defaults.csv), as the margin (N·m, right and left) of the passive
    ankle moment over −limit: ≥ 0 within the range. The gastrocnemius crosses the knee, so the range grows as the
    knee bends (ankle dorsiflexion is measured with the knee straight and bent because they differ, and squat depth
    goes with the bent-knee range: Kim et al. 2015, J Hum Kinet 45:59): 20° with a straight knee, 32° at 60° of
    knee flexion, 39° at 90°, the joint's own 40° from 96° on."""
    return _range_margin(passive_moments(model, q), model, "ankle_dorsiflexion")


def _range_limit(model: HumanModel, dof: str) -> float:
    """The passive moment (N·m) at which the two-joint range of `dof` ends, scaled as the moments are (the same
    angles for every subject)."""
    return DEFAULTS[TWO_JOINT_RANGES[dof]] * model.strength_scale()


def _range_margin(tau: Any, model: HumanModel, dof: str) -> Any:
    limit = _range_limit(model, dof)
    return ca.vertcat(*(tau[model.dof_index(f"{side}_{dof}")] + limit for side in ("right", "left")))


def at_two_joint_range(model: HumanModel, q: np.ndarray, within: float) -> dict[str, bool]:
    """Which of the DOF of ``TWO_JOINT_RANGES`` (by full name, both sides) come within `within` (rad) of the end of
    their two-joint range, or pass it, in any row of q (n × n_dof)."""
    q = np.atleast_2d(np.asarray(q, float))
    names = [f"{side}_{dof}" for dof in TWO_JOINT_RANGES for side in ("right", "left")]
    idx = [model.dof_index(n) for n in names]
    shifted = q.copy()
    shifted[:, idx] += within  # a hip's passive moment does not depend on the ankle, nor the ankle's on the hip
    tau = passive_trajectory(model, shifted)
    return {n: bool((tau[:, i] + _range_limit(model, n.split("_", 1)[1]) < 0).any()) for n, i in zip(names, idx)}

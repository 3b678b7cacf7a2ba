"""Recursive DH kinematics of the body model (chapter section 3.1, Eq. (1)-(6)).

All functions take CasADi SX (or numeric) vectors and build symbolic expressions, so the optimiser gets
exact derivatives by automatic differentiation; ``fk_function`` wraps them as a CasADi Function.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from .body_model import Dof, HumanModel

# dT/dq = Q·T for a revolute DH joint (Rz first in Eq. (3)); Δ·T for a prismatic one (Tz commutes with Rz).
_Q_REVOLUTE = ca.DM([[0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]])
_Q_PRISMATIC = ca.DM([[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0]])


def dh_transform(dof: Dof, q: ca.SX) -> ca.SX:
    """Eq. (3), preceded by the branch transform P_i: P · Rz(θ0 + q) · Tz(d) · Tx(a) · Rx(α)."""
    theta = dof.theta0 + (0 if dof.prismatic else q)
    d = dof.d + (q if dof.prismatic else 0)
    ct, st = ca.cos(theta), ca.sin(theta)
    ca_, sa = np.cos(dof.alpha), np.sin(dof.alpha)
    ca_, sa = (0.0 if abs(ca_) < 1e-15 else ca_), (0.0 if abs(sa) < 1e-15 else sa)
    t = ca.vertcat(
        ca.horzcat(ct, -ca_ * st, sa * st, dof.a * ct),
        ca.horzcat(st, ca_ * ct, -sa * ct, dof.a * st),
        ca.horzcat(0, sa, ca_, d),
        ca.horzcat(0, 0, 0, 1),
    )
    if not np.allclose(dof.pre, np.eye(4)):
        t = ca.mtimes(ca.DM(dof.pre), t)
    return t


@dataclass
class Frames:
    """Per DOF i: A_i (position matrix, Eq. (4)), B_i = Ȧ_i (Eq. (5)), C_i = Ä_i (Eq. (6)),
    A_q[i] = ∂A_i/∂q_i, pre[i] = A_{i-1}·P_i, the frame joint i turns about (its z-axis), and
    T[i] = P_i·T_i, the transform from the parent DOF's frame to frame i."""

    T: list[ca.SX]
    A: list[ca.SX]
    B: list[ca.SX]
    C: list[ca.SX]
    A_q: list[ca.SX]
    pre: list[ca.SX]


def recursion(model: HumanModel, q: ca.SX, qd: ca.SX | None = None, qdd: ca.SX | None = None) -> Frames:
    """The recursive position, velocity and acceleration matrices of Eq. (4)-(6).

    A_i = A_{i-1} T_i;  B_i = B_{i-1} T_i + A_{i-1} (∂T_i/∂q_i) q̇_i;
    C_i = C_{i-1} T_i + 2 B_{i-1} (∂T_i/∂q_i) q̇_i + A_{i-1} (∂²T_i/∂q_i²) q̇_i² + A_{i-1} (∂T_i/∂q_i) q̈_i,
    with A_{i-1} the parent DOF's frame (the inertial frame for the root) times P_i.
    """
    eye, zero = ca.SX.eye(4), ca.SX.zeros(4, 4)
    T, A, B, C, A_q, pre = [], [], [], [], [], []
    for dof in model.dofs:
        i = dof.index
        p = dof.parent
        a_prev = A[p] if p >= 0 else eye
        b_prev = B[p] if (p >= 0 and qd is not None) else zero
        c_prev = C[p] if (p >= 0 and qdd is not None) else zero
        t = dh_transform(dof, q[i])
        qm = _Q_PRISMATIC if dof.prismatic else _Q_REVOLUTE
        if not np.allclose(dof.pre, np.eye(4)):
            # ∂T/∂q = P·Q·P⁻¹·T: move the generator into the frame in front of P
            pinv = np.linalg.inv(dof.pre)
            qm = ca.DM(dof.pre @ np.array(qm) @ pinv)
        t_q = ca.mtimes(qm, t)
        t_qq = ca.mtimes(qm, t_q)
        T.append(t)
        A.append(ca.mtimes(a_prev, t))
        A_q.append(ca.mtimes(a_prev, t_q))
        pre.append(ca.mtimes(a_prev, ca.DM(dof.pre)))
        if qd is not None:
            B.append(ca.mtimes(b_prev, t) + ca.mtimes(a_prev, t_q) * qd[i])
        if qdd is not None:
            C.append(ca.mtimes(c_prev, t) + 2 * ca.mtimes(b_prev, t_q) * qd[i]
                     + ca.mtimes(a_prev, t_qq) * qd[i] ** 2 + ca.mtimes(a_prev, t_q) * qdd[i])
    return Frames(T, A, B, C, A_q, pre)


def point(frame: ca.SX, local: np.ndarray) -> ca.SX:
    """Eq. (1): ⁰r = ⁰T_i ⁱr for a point given in frame i (returns the 3-vector)."""
    loc = local if isinstance(local, (ca.SX, ca.MX)) else ca.DM(np.asarray(local, float))
    return ca.mtimes(frame, ca.vertcat(loc, 1))[:3]


def com_expr(model: HumanModel, frames: Frames) -> ca.SX:
    """Whole-body centre of mass (m) from the segment centres of mass."""
    total = sum(s.mass * point(frames.A[s.dof], s.com) for s in model.segments)
    return total / model.total_mass


def hand_points(model: HumanModel, frames: Frames, which: str = "A") -> tuple[ca.SX, ca.SX]:
    """Right and left grip points (third metacarpal heads) from the A (position) or C (acceleration) matrices."""
    mats = getattr(frames, which)
    out = []
    for side, landmark in (("right_", "GRIP"), ("left_", "L_GRIP")):
        seg = side + "hand"
        out.append(point(mats[model.segment_dof(seg)], model.local_point(seg, landmark)))
    return out[0], out[1]


def foot_frames(model: HumanModel, frames: Frames) -> tuple[ca.SX, ca.SX]:
    """Right and left hindfoot frames: 4x4 world poses of the DH frames that carry the hindfeet."""
    return frames.A[model.segment_dof("right_hindfoot")], frames.A[model.segment_dof("left_hindfoot")]


@lru_cache(maxsize=None)
def fk_function(model: HumanModel) -> ca.Function:
    """CasADi Function q ↦ (right grip, left grip, right foot pose, left foot pose, COM, segment COMs 3×n)."""
    q = ca.SX.sym("q", model.ndof)
    fr = recursion(model, q)
    rh, lh = hand_points(model, fr)
    rf, lf = foot_frames(model, fr)
    coms = ca.horzcat(*[point(fr.A[s.dof], s.com) for s in model.segments])
    return ca.Function("fk", [q], [rh, lh, rf, lf, com_expr(model, fr), coms],
                       ["q"], ["right_grip", "left_grip", "right_foot", "left_foot", "com", "segment_coms"])


@dataclass(frozen=True)
class Pose:
    """Forward kinematics at one posture (inertial frame, m): grips, hindfoot frames (4x4), COMs."""

    right_grip: np.ndarray
    left_grip: np.ndarray
    right_foot: np.ndarray
    left_foot: np.ndarray
    com: np.ndarray
    segment_coms: np.ndarray  # (n_segments, 3), order of model.segments


def forward_kinematics(model: HumanModel, q) -> Pose:
    """Numeric forward kinematics of posture q (55 values, rad / m)."""
    from .body_model import check_state

    q = check_state(model, "q", q)
    out = [np.asarray(v) for v in fk_function(model)(q)]
    return Pose(out[0].ravel(), out[1].ravel(), out[2], out[3], out[4].ravel(), out[5].T)

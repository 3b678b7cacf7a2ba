"""Exact first derivatives of the standing dynamics (``dynamics.standing_dynamics``, Newton–Euler form) by the
analytic RNEA derivatives of Carpentier & Mansard ("Analytical derivatives of rigid body dynamics algorithms",
RSS 2018), in world coordinates, instead of automatic differentiation of the torques' graph.

Notation of ``dynamics`` (spatial vectors about the inertial origin: motions [ω; v_O], forces [n_O; f]); × is
the motion cross product, ×* its dual on forces. In world coordinates a quantity fixed in a body that joint j
moves turns with j's screw: ∂s_i/∂q_j = s_j × s_i, ∂Y_k/∂q_j = s_j ×* Y_k − Y_k s_j × for j ⪯ i, k (j on the path
from the root). Per segment k (DOF k, spatial inertia Y_k about O; the hands' with the load's point masses at
the grips, which is what ``dynamics.load_forces`` applies): momentum h_k = Y_k v_k, body wrench
b_k = Y_k a_k + v_k ×* h_k, and Ψ_k = v_k ×* Y_k − Y_k v_k × + [· ×* h_k] (Ẏ_k plus the momentum's cross
matrix). Subtree sums (composites): Y^c_i, Ψ^c_i, B_i = Σ b_k, so the RNEA's f_i = B_i − X_i, with X_i the
external wrenches on the subtree that are not inertial: the exoskeleton's moment pairs (world-fixed
directions, magnitudes of q by the assist law) and the feet's shares of the ground reaction (functions of the
root's wrench R = Σ b and the feet's lateral positions). Per joint j, with α_j = v_p × s_j and
β_j = a_p × s_j + v_p × α_j (p = j's parent; the base's v = 0, a = [0; −g]):

    ∂v_k/∂q̇_j = s_j,  ∂a_k/∂q̇_j = 2α_j + s_j × v_k,  ∂v_k/∂q_j = s_j × v_k + α_j,
    ∂a_k/∂q_j = s_j × a_k + β_j + α_j × v_k                                (k in the subtree of j)

so ∂b_k/∂q_j = s_j ×* b_k + Y_k β_j + Ψ_k α_j, ∂b_k/∂q̇_j = Ψ_k s_j + 2 Y_k α_j, ∂b_k/∂q̈_j = Y_k s_j. With
F_i = Y^c_i s_i, P_i = Ψ^cᵀ_i s_i, Q_i = s_i ×* X_i and (∂X_i)_j the chain through the external wrenches'
arguments u = (R, y_R, y_L, assist), τ_i = s_i · f_i gives

    j ⪯ i:  ∂τ_i/∂q_j = F_i·β_j + P_i·α_j − s_j·Q_i,  ∂τ_i/∂q̇_j = P_i·s_j + 2 F_i·α_j,  ∂τ_i/∂q̈_j = F_i·s_j
    i ≺ j:  ∂τ_i/∂(q_j, q̇_j, q̈_j) = s_i·(G_j, Ġ_j, F_j)
            with G_j = s_j ×* B_j + Y^c_j β_j + Ψ^c_j α_j, Ġ_j = Ψ^c_j s_j + 2 Y^c_j α_j

less s_i·(∂X_i)_j in every case; (G_j, Ġ_j, F_j) are also the columns of ∂R/∂(q, q̇, q̈). A subtree's pairing
s_i·B_i is invariant under the common rotation, which is why only the non-inertial X_i appears in the
first case. The chain through u is CasADi's derivative of s_i·X_i(u), a small graph.

This is O(n·depth) 6-vector products instead of a tangent pass per coordinate, and it is taken directly in a
mode's free coordinates y (q = S y, ``problem.LiftProblem.posture_basis``). ``test/test_dynamics.py``
checks it against Pinocchio's computeRNEADerivatives (``hanging_jacobian``, the load as point masses) and
against CasADi's derivatives of Eq. (10) (standing, with load, exoskeleton and ground reaction), values and
every block, at 200 random states.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .body_model import HumanModel
from .dynamics import (Loads, Motion, assist_pairs, cross_motion, external_wrenches, foot_wrenches, spatial_motion,
                       split_between, subtree_sums)
from .kinematics import Frames, hand_points


def _cross_force(v: ca.SX, f: ca.SX) -> ca.SX:
    """v ×* f of a motion v = [ω; u] and a force f = [n; F]: [ω × n + u × F; ω × F]."""
    return ca.vertcat(ca.cross(v[:3], f[:3]) + ca.cross(v[3:], f[3:]), ca.cross(v[:3], f[3:]))


def _motion_cross_matrix(v: ca.SX) -> ca.SX:
    """The matrix of m ↦ v × m."""
    w, u = ca.skew(v[:3]), ca.skew(v[3:])
    return ca.blockcat([[w, ca.SX.zeros(3, 3)], [u, w]])


def _force_cross_matrix(h: ca.SX) -> ca.SX:
    """The matrix of s ↦ s ×* h (h = [n; F]): [[−[n]×, −[F]×], [−[F]×, 0]]."""
    n, f = ca.skew(h[:3]), ca.skew(h[3:])
    return -ca.blockcat([[n, f], [f, ca.SX.zeros(3, 3)]])


def _spatial_inertia(mass, c: ca.SX, inertia_c: ca.SX) -> ca.SX:
    """Spatial inertia about the inertial origin of a body of `mass` with centre of mass c (world) and rotational
    inertia `inertia_c` about c (world axes): [[I_c − m[c]×², m[c]×], [−m[c]×, m 1]]."""
    cx = ca.skew(c)
    return ca.blockcat([[inertia_c - mass * ca.mtimes(cx, cx), mass * cx], [-mass * cx, mass * ca.SX.eye(3)]])


class _Body:
    """The forward pass, the per-joint columns and the composites of the module docstring, w.r.t. y where
    (q, q̇, q̈) = (I₃ ⊗ basis) y."""

    def __init__(self, model: HumanModel, fr: Frames, qd: ca.SX, qdd: ca.SX, load_mass: ca.SX, basis: np.ndarray):
        n = model.ndof
        self.model = model
        self.ancestors = [set(model.ancestors(k)) for k in range(n)]  # DOF from the root to k
        self.columns = np.flatnonzero(np.abs(basis).sum(axis=1)).tolist()
        self.reduce = ca.sparsify(ca.DM(np.kron(np.eye(3), basis[self.columns])))  # (q, q̇, q̈) of the columns → y
        motion: Motion = spatial_motion(model, fr, qd, qdd)
        v, a, s = motion.v, motion.a, motion.s
        self.s = s
        grips = dict(zip((model.segment_dof("right_hand"), model.segment_dof("left_hand")), hand_points(model, fr)))
        Y = [ca.SX.zeros(6, 6) for _ in range(n)]  # composites Y^c, Ψ^c, B
        P = [ca.SX.zeros(6, 6) for _ in range(n)]
        B = [ca.SX.zeros(6) for _ in range(n)]
        for seg in model.segments:
            k = seg.dof
            r = fr.A[k][:3, :3]
            c = fr.A[k][:3, 3] + ca.mtimes(r, ca.DM(seg.com))
            y = _spatial_inertia(seg.mass, c, ca.mtimes([r, ca.DM(seg.inertia), r.T]))
            if k in grips:  # half the load at each grip (dynamics.load_forces)
                y = y + _spatial_inertia(0.5 * load_mass, grips[k], ca.SX.zeros(3, 3))
            h = ca.mtimes(y, v[k])
            cross = _motion_cross_matrix(v[k])
            Y[k] = Y[k] + y
            P[k] = P[k] - ca.mtimes(cross.T, y) - ca.mtimes(y, cross) + _force_cross_matrix(h)
            B[k] = B[k] + ca.mtimes(y, a[k]) + _cross_force(v[k], h)
        Y, P, B = (subtree_sums(model, v) for v in (Y, P, B))
        self.Y, self.P = Y, P
        self.wrench = sum(B[d.index] for d in model.dofs if d.parent < 0)
        zero_v, base_a = ca.SX.zeros(6), ca.vertcat(ca.SX.zeros(3), -ca.DM(model.gravity))
        self.alpha, self.beta, self.G, self.Gd, self.F = {}, {}, {}, {}, {}
        for j in self.columns:
            p = model.dofs[j].parent
            vp, ap = (v[p], a[p]) if p >= 0 else (zero_v, base_a)
            self.alpha[j] = al = cross_motion(vp, s[j])
            self.beta[j] = be = cross_motion(ap, s[j]) + cross_motion(vp, al)
            self.F[j] = ca.mtimes(Y[j], s[j])
            self.G[j] = _cross_force(s[j], B[j]) + ca.mtimes(Y[j], be) + ca.mtimes(P[j], al)
            self.Gd[j] = ca.mtimes(P[j], s[j]) + 2 * ca.mtimes(Y[j], al)

    def d_wrench(self) -> ca.SX:
        """∂R/∂y (6 × n_y): the columns (G_j, Ġ_j, F_j)."""
        cols = self.columns
        return ca.mtimes(ca.horzcat(*[self.G[j] for j in cols], *[self.Gd[j] for j in cols],
                                    *[self.F[j] for j in cols]), self.reduce)

    def d_tau(self, rows: list[int], external: list[ca.SX] | None = None) -> ca.SX:
        """∂τ/∂y of `rows` with the wrenches X_i (`external`, per row) held fixed in the world."""
        s = self.s
        out = []
        for r, i in enumerate(rows):
            anc = self.ancestors[i]
            Fi, Pi = ca.mtimes(self.Y[i], s[i]), ca.mtimes(self.P[i].T, s[i])
            Qi = ca.SX.zeros(6) if external is None else _cross_force(s[i], external[r])
            dq, dqd, dqdd = [], [], []
            for j in self.columns:
                if j in anc:
                    al, be = self.alpha[j], self.beta[j]
                    dq.append(ca.dot(Fi, be) + ca.dot(Pi, al) - ca.dot(s[j], Qi))
                    dqd.append(ca.dot(Pi, s[j]) + 2 * ca.dot(Fi, al))
                    dqdd.append(ca.dot(Fi, s[j]))
                elif i in self.ancestors[j]:
                    dq.append(ca.dot(s[i], self.G[j]))
                    dqd.append(ca.dot(s[i], self.Gd[j]))
                    dqdd.append(ca.dot(s[i], self.F[j]))
                else:
                    dq.append(ca.SX(1, 1))
                    dqd.append(ca.SX(1, 1))
                    dqdd.append(ca.SX(1, 1))
            out.append(ca.horzcat(*dq, *dqd, *dqdd))
        return ca.mtimes(ca.vertcat(*out), self.reduce)


def hanging_jacobian(model: HumanModel, fr: Frames, qd: ca.SX, qdd: ca.SX, load_mass: ca.SX,
                     basis: np.ndarray) -> ca.SX:
    """∂τ/∂y of all DOF of the body hanging from the global DOF with the load in its grips (what Pinocchio's
    computeRNEADerivatives gives with the load as point masses), where (q, q̇, q̈) = (I₃ ⊗ `basis`) y (the
    identity: w.r.t. (q, q̇, q̈)). `fr`: ``recursion(model, q)``."""
    return _Body(model, fr, qd, qdd, load_mass, basis).d_tau(list(range(model.ndof)))


@dataclass
class StandingJacobian:
    """∂τ/∂y of the rows `rows` (τ of ``dynamics.standing_dynamics``), the ground wrench R = [moment about the
    origin; force] and ∂R/∂y (``standing_jacobian``)."""

    d_tau: ca.SX
    ground_wrench: ca.SX
    d_ground_wrench: ca.SX


def standing_jacobian(model: HumanModel, fr: Frames, qd: ca.SX, qdd: ca.SX, load_mass: ca.SX, assist: ca.SX,
                      d_assist: ca.SX, rows: list[int], basis: np.ndarray) -> StandingJacobian:
    """The derivatives of the module docstring w.r.t. y, where (q, q̇, q̈) = (I₃ ⊗ `basis`) y (n × n_y; the
    identity for all of (q, q̇, q̈)), of the person standing on both feet with the load and the exoskeleton's
    assist. `fr`: ``recursion(model, q)``; `assist`: the four extension moments (N·m, ``dynamics.assist_pairs``)
    and `d_assist` their Jacobian w.r.t. q (4 × n)."""
    body = _Body(model, fr, qd, qdd, load_mass, basis)
    s, cols = body.s, body.columns
    # X_i as functions of u = (R, y_R, y_L, assist): the moment pairs and the feet's wrenches
    u = ca.SX.sym("u", 12)
    ext = subtree_sums(model, external_wrenches(model, Loads([], [], assist_pairs(model, u[8:12]))))
    wrenches = foot_wrenches(model, split_between(u[3:6], u[:3], u[6], u[7]))
    for k, w in wrenches:
        for i in body.ancestors[k]:
            ext[i] = ext[i] + w
    feet = [k for k, _ in wrenches]
    u_value = ca.vertcat(body.wrench, *(fr.A[k][1, 3] for k in feet), assist)
    torques = ca.vertcat(*[ca.dot(s[i], ext[i]) for i in rows])  # s_i · X_i(u), s_i held
    d_torques = ca.substitute(ca.jacobian(torques, u), u, u_value)
    external = [ca.substitute(ext[i], u, u_value) for i in rows]
    # ∂u/∂y: ∂R, the feet's ∂y = (s_j,ω × p + s_j,v)_y on their paths, the assist law's
    d_feet = [ca.horzcat(*[(ca.cross(s[j][:3], fr.A[k][:3, 3])[1] + s[j][4]) if j in body.ancestors[k]
                           else ca.SX(1, 1) for j in cols], ca.SX(1, 2 * len(cols))) for k in feet]
    d_wrench = body.d_wrench()
    du = ca.vertcat(d_wrench, ca.mtimes(ca.vertcat(*d_feet, ca.horzcat(d_assist[:, cols], ca.SX(4, 2 * len(cols)))),
                                        body.reduce))
    return StandingJacobian(body.d_tau(rows, external) - ca.mtimes(d_torques, du), body.wrench, d_wrench)

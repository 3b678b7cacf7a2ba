"""Inverse dynamics with external loads (chapter section 3.2, Eq. (7)-(10)): the chapter's recursive
Lagrangian form, and a recursive Newton–Euler form of the same torques, the fast path (``DYNAMICS``).

Recursive Lagrangian (the reference): joint torques follow Eq. (10):

    τ_i = tr(∂A_i/∂q_i · D_i) − gᵀ ∂A_i/∂q_i · e_i − Σ_k f_kᵀ ∂A_i/∂q_i · ⁱT_k ᵏr_f − G_i · A_{i-1} z₀

with the backward recursions D_i = J_i C_iᵀ + Σ_children ⁱT_c D_c and e_i = m_i ⁱr̄_i + Σ_children ⁱT_c e_c
(the sums over j ≥ i of Eq. (10) taken over the subtree of i). The external-force term is evaluated as
f·(∂A_i/∂q_i A_i⁻¹ ⁰r) = f·(z_{i-1} × (⁰r − o_{i-1})) for a revolute DOF (f·z_{i-1} for a prismatic one),
which is the same quantity written with the force's world point.

Recursive Newton–Euler (``newton_euler_torques``, the default): the same torques by Featherstone's recursive
Newton–Euler algorithm (RNEA; Rigid Body Dynamics Algorithms, Springer 2008, ch. 5) with spatial vectors in
world coordinates, which needs only
the position matrices A_i of Eq. (4) (not B_i, C_i of Eq. (5)-(6), nor the 4×4 products D_i of Eq. (10)). A
motion vector is [ω; v_O], a force [n_O; f], both about the inertial origin O. Joint i turns about (slides
along) the z-axis z_i of the frame in front of it, through its origin o_i: its screw is s_i = [z_i; o_i × z_i]
(prismatic: [0; z_i]). Forward pass from the root: v_i = v_p + s_i q̇_i, a_i = a_p + s_i q̈_i + q̇_i v_p × s_i,
with the base's acceleration [0; −g] standing for gravity. Per segment (mass m, centre of mass c, inertia
I_c about it): F = m a_c with a_c the classical acceleration of c, and n_O = c × F + I_c α + ω × I_c ω.
Eq. (10) is Lagrange's equation of the energies of Eq. (8)-(9), and these are Newton's and Euler's equations
of the same bodies, so both give the same generalised forces. Backward pass:
f_i = the segment's force − the external wrenches [p × f; f], [m; 0] on it + Σ_children f_c, and
τ_i = s_iᵀ f_i. The root's f is the ground wrench the hanging body asks of the six global DOF, so
``ground_wrench`` needs no pass of its own; the feet's split forces then only add to their ancestors. The
analytic first derivatives of these torques and of the ground wrench are in ``derivatives``.

Ground reaction ("global force transformation"): the wrench the ground must supply is the generalised
force of Eq. (10) along six world-fixed virtual axes through the inertial frame (translations along and
rotations about x, y, z). It is applied where the body meets the ground, split between the feet:

* ZMP: with F the ground force and M its moment about the inertial origin (world coordinates),
  x_zmp = −M_y/F_z, y_zmp = M_x/F_z on the ground plane z = 0; the free moment τ_free = M_z − (x_zmp F_y −
  y_zmp F_x) is what is left of M about the ZMP (its x and y components vanish there), about world z.
* Feet's lateral positions (documented choice): y_R, y_L are the world y of the origins of the right and left
  hindfoot DH frames (the frames of the ankle_inversion DOF that carry the hindfoot segments,
  ``fr.A[k][1, 3]``, ``kinematics.foot_frames``) in the current posture q. That origin lies on the toe-flexion
  axis; at the zero posture it is the MTP landmark (x_MTP, y_AJC, 0), on the ground under the balls of the foot
  and in line with the ankle joint centre. It is not the ankle joint centre: when the foot rolls or yaws its y
  differs from the current ankle joint centre's, and when the foot moves at all it differs from the zero-posture
  ankle lines (the standing foot targets that bound y_zmp in the task; the task's foot tolerances keep these
  differences sub-millimetre, but 0.25 mm at ~450 N per foot is already ~0.1 N·m).
* Split: w = (y_L − y_zmp)/(y_L − y_R). The right hindfoot segment (``FEET``; the toes take none) takes the
  force w·F (all three components) at its centre of pressure (x_zmp, y_R, 0) and the pure moment (0, 0, w·τ_free)
  about world z; the left foot (1 − w)·F at (x_zmp, y_L, 0) and (0, 0, (1 − w)·τ_free). Both centres of pressure
  are on the ground plane z = 0 at the ZMP's x, not at the hindfoot origins' current x, z. Since
  w·y_R + (1 − w)·y_L = y_zmp, the two wrenches sum to exactly F and M (about the origin: (x_zmp, y_zmp, 0) × F
  + τ_free·ẑ = M) for any posture with y_R ≠ y_L, so the residual at the six global DOF vanishes to rounding.
  w is not clamped: if y_zmp leaves [y_R, y_L], one foot's share is negative (it pulls). The task bounds
  y_zmp between the standing targets' y, which the current y_R, y_L follow within the foot position tolerance,
  so w stays within [0, 1] up to that tolerance over the foot spacing.

Exoskeleton assist (section 5.1): a moment G about an axis parallel to the inertial y-axis, applied to
the distal segment of a joint and its reaction to the proximal one (an exoskeleton acts between two
segments). Only the DOF between the two segments receive −G·z_{i-1}; the pair cancels elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import casadi as ca
import numpy as np

from .body_model import ASSIST_JOINTS, HumanModel, Segment, check_state
from .kinematics import Frames, hand_points, point, recursion

DYNAMICS = ("newton-euler", "lagrangian")
"""The two forms of the same torques: recursive Newton–Euler (fast path, default) and Eq. (10) (reference)."""


_ASSIST_SEGMENTS = {  # (proximal, distal, sign of the moment on the distal segment along world +y)
    "right_hip": ("pelvis", "right_thigh", 1.0),  # hip extension turns the thigh backward: +y
    "left_hip": ("pelvis", "left_thigh", 1.0),
    "right_knee": ("right_thigh", "right_shank", -1.0),  # knee extension turns the shank forward: -y
    "left_knee": ("left_thigh", "left_shank", -1.0),
}


def _axis_term(model: HumanModel, fr: Frames, i: int, p: ca.SX) -> ca.SX:
    """∂A_i/∂q_i A_i⁻¹ ⁰r: the velocity of world point p per unit q̇_i (revolute: z × (p − o))."""
    z = fr.pre[i][:3, 2]
    if model.dofs[i].prismatic:
        return z
    return ca.cross(z, p - fr.pre[i][:3, 3])


@dataclass
class Loads:
    """External loads on the body: point forces (segment DOF, world point, world force in N), moments on
    single segments (DOF, world moment in N·m) and moment pairs between segments (proximal DOF,
    distal DOF, world moment on the distal segment in N·m)."""

    forces: list[tuple[int, ca.SX, ca.SX]]
    moments: list[tuple[int, ca.SX]]
    pairs: list[tuple[int, int, ca.SX]]


def lagrangian_torques(model: HumanModel, fr: Frames, loads: Loads) -> ca.SX:
    """Eq. (10) for every DOF (N·m, or N for the prismatic global DOF)."""
    n = model.ndof
    g = ca.DM([*model.gravity, 0.0])
    children: list[list[int]] = [[] for _ in range(n)]
    for d in model.dofs:
        if d.parent >= 0:
            children[d.parent].append(d.index)
    by_dof = {s.dof: s for s in model.segments}
    D: list[ca.SX | None] = [None] * n
    e: list[ca.SX | None] = [None] * n
    for i in reversed(range(n)):
        seg = by_dof.get(i)
        di = ca.mtimes(ca.DM(seg.pseudo_inertia()), fr.C[i].T) if seg else ca.SX.zeros(4, 4)
        ei = ca.DM([*(seg.mass * seg.com), seg.mass]) if seg else ca.SX.zeros(4, 1)
        for c in children[i]:
            di = di + ca.mtimes(fr.T[c], D[c])
            ei = ei + ca.mtimes(fr.T[c], e[c])
        D[i], e[i] = di, ei
    tau = []
    for i in range(n):
        tau.append(ca.sum1(ca.sum2(fr.A_q[i] * D[i].T)) - ca.dot(g, ca.mtimes(fr.A_q[i], e[i])))
    tau = ca.vertcat(*tau)
    ext = [ca.SX(0)] * n
    for k, p, f in loads.forces:
        for i in model.ancestors(k):
            ext[i] = ext[i] + ca.dot(f, _axis_term(model, fr, i, p))
    for k, m in loads.moments:
        for i in model.ancestors(k):
            if not model.dofs[i].prismatic:
                ext[i] = ext[i] + ca.dot(m, fr.pre[i][:3, 2])
    for prox, dist, m in loads.pairs:
        for i in sorted(set(model.ancestors(dist)) - set(model.ancestors(prox))):
            ext[i] = ext[i] + ca.dot(m, fr.pre[i][:3, 2])
    return tau - ca.vertcat(*ext)


def check_method(method: str) -> None:
    """ValueError unless `method` is one of ``DYNAMICS``."""
    if method not in DYNAMICS:
        raise ValueError(f"dynamics must be one of {DYNAMICS}, got {method!r}")


def frames_for(model: HumanModel, q: ca.SX, qd: ca.SX, qdd: ca.SX, method: str) -> Frames:
    """The frames a method needs: positions only for Newton–Euler; with B, C (Eq. (5)-(6)) for Eq. (10)."""
    check_method(method)
    return recursion(model, q, qd, qdd) if method == "lagrangian" else recursion(model, q)


@dataclass
class Motion:
    """Spatial velocity [ω; v_O] and acceleration [α; a_O] (world coordinates, about the inertial origin, the
    base accelerating by −g) of every DOF's frame, and the joint screws s_i."""

    v: list[ca.SX]
    a: list[ca.SX]
    s: list[ca.SX]


def cross_motion(v: ca.SX, m: ca.SX) -> ca.SX:
    """Spatial cross product v × m of two motion vectors [ω; v]."""
    return ca.vertcat(ca.cross(v[:3], m[:3]), ca.cross(v[:3], m[3:]) + ca.cross(v[3:], m[:3]))


def spatial_motion(model: HumanModel, fr: Frames, qd: ca.SX, qdd: ca.SX) -> Motion:
    """The RNEA's forward pass (module docstring) over the DOF tree."""
    g = ca.DM(model.gravity)
    base_v, base_a = ca.SX.zeros(6), ca.vertcat(ca.SX.zeros(3), -g)
    v, a, s = [], [], []
    for dof in model.dofs:
        i, p = dof.index, dof.parent
        z, o = fr.pre[i][:3, 2], fr.pre[i][:3, 3]
        si = ca.vertcat(ca.SX.zeros(3), z) if dof.prismatic else ca.vertcat(z, ca.cross(o, z))
        vp, ap = (v[p], a[p]) if p >= 0 else (base_v, base_a)
        v.append(vp + si * qd[i])
        a.append(ap + si * qdd[i] + cross_motion(vp, si) * qd[i])
        s.append(si)
    return Motion(v, a, s)


def apparent_acceleration(motion: Motion, i: int, p: ca.SX) -> ca.SX:
    """a − g (m/s²) of world point p fixed in DOF i's frame: its classical acceleration a less gravity."""
    w, vo = motion.v[i][:3], motion.v[i][3:]
    return motion.a[i][3:] + ca.cross(motion.a[i][:3], p) + ca.cross(w, vo + ca.cross(w, p))


def _segment_wrench(fr: Frames, motion: Motion, seg: Segment) -> ca.SX:
    """[n_O; F] a segment needs for its motion and against gravity (module docstring)."""
    k = seg.dof
    r, pos = fr.A[k][:3, :3], fr.A[k][:3, 3]
    c = pos + ca.mtimes(r, ca.DM(seg.com))
    w, vo = motion.v[k][:3], motion.v[k][3:]
    al, ao = motion.a[k][:3], motion.a[k][3:]
    force = seg.mass * (ao + ca.cross(al, c) + ca.cross(w, vo + ca.cross(w, c)))
    inertia = ca.DM(seg.inertia)
    wb, ab = ca.mtimes(r.T, w), ca.mtimes(r.T, al)
    moment = ca.mtimes(r, ca.mtimes(inertia, ab) + ca.cross(wb, ca.mtimes(inertia, wb)))
    return ca.vertcat(moment + ca.cross(c, force), force)


def external_wrenches(model: HumanModel, loads: Loads) -> list[ca.SX]:
    """Per DOF, the sum of the external wrenches [p × f + m; f] on its segment (moment pairs: +m on the
    distal segment, −m on the proximal one)."""
    ext = [ca.SX.zeros(6) for _ in range(model.ndof)]
    for k, p, f in loads.forces:
        ext[k] = ext[k] + ca.vertcat(ca.cross(p, f), f)
    for k, m in loads.moments:
        ext[k] = ext[k] + ca.vertcat(m, ca.SX.zeros(3))
    for prox, dist, m in loads.pairs:
        ext[dist] = ext[dist] + ca.vertcat(m, ca.SX.zeros(3))
        ext[prox] = ext[prox] - ca.vertcat(m, ca.SX.zeros(3))
    return ext


def newton_euler_forces(model: HumanModel, fr: Frames, motion: Motion, loads: Loads) -> list[ca.SX]:
    """The RNEA's backward pass: per DOF, the world wrench [n_O; f] its joint transmits to the subtree."""
    by_dof = {s.dof: s for s in model.segments}
    ext = external_wrenches(model, loads)
    return subtree_sums(model, [(_segment_wrench(fr, motion, by_dof[i]) if i in by_dof else 0) - ext[i]
                                for i in range(model.ndof)])


def subtree_sums(model: HumanModel, values: list) -> list:
    """Per DOF, the sum of the per-DOF `values` over its subtree (children come after their parents in
    model.dofs, so one backward sweep sums them)."""
    out = list(values)
    for dof in reversed(model.dofs):
        if dof.parent >= 0:
            out[dof.parent] = out[dof.parent] + out[dof.index]
    return out


def newton_euler_torques(model: HumanModel, fr: Frames, qd: ca.SX, qdd: ca.SX, loads: Loads) -> ca.SX:
    """The torques of Eq. (10) (N·m, or N for the prismatic global DOF) by the RNEA (module docstring);
    `fr` needs only the positions (``recursion(model, q)``)."""
    motion = spatial_motion(model, fr, qd, qdd)
    f = newton_euler_forces(model, fr, motion, loads)
    return ca.vertcat(*[ca.dot(motion.s[i], f[i]) for i in range(model.ndof)])


def ground_wrench(model: HumanModel, fr: Frames, loads: Loads) -> tuple[ca.SX, ca.SX]:
    """Force (N) and moment about the inertial origin (N·m) the ground must apply: Eq. (10) along six
    world-fixed virtual axes (moment pairs are internal and cancel). The Newton–Euler path reads the same
    wrench off the root's force (``standing_dynamics``)."""
    w = ca.SX.zeros(4, 4)
    mc = ca.SX.zeros(3, 1)
    for s in model.segments:
        w = w + ca.mtimes([fr.A[s.dof], ca.DM(s.pseudo_inertia()), fr.C[s.dof].T])
        mc = mc + s.mass * point(fr.A[s.dof], s.com)
    g = ca.DM(model.gravity)
    force = w[3, :3].T - model.total_mass * g
    moment = ca.vertcat(w[1, 2] - w[2, 1], w[2, 0] - w[0, 2], w[0, 1] - w[1, 0]) - ca.cross(mc, g)
    for _, p, f in loads.forces:
        force = force - f
        moment = moment - ca.cross(p, f)
    for _, m in loads.moments:
        moment = moment - m
    return force, moment


@dataclass
class Contact:
    """Ground contact at one time (world coordinates): ZMP (x, y; m), right-foot share w, per-foot forces (N), CoPs
    (x_zmp, y of the foot's hindfoot frame origin, 0; m), free moment about world z (N·m), total ground force (N)."""

    zmp: ca.SX
    weight_right: ca.SX
    force_right: ca.SX
    force_left: ca.SX
    cop_right: ca.SX
    cop_left: ca.SX
    free_moment: ca.SX
    total_force: ca.SX


FEET = ("right_hindfoot", "left_hindfoot")
"""The segments that take the ground reaction, right and left."""


def split_contact(model: HumanModel, fr: Frames, force: ca.SX, moment: ca.SX) -> Contact:
    """ZMP and the documented split of the ground reaction between the feet (module docstring), by the world y of
    the hindfoot DH-frame origins in the posture of `fr`."""
    y_r, y_l = (fr.A[model.segment_dof(seg)][1, 3] for seg in FEET)
    return split_between(force, moment, y_r, y_l)


def split_between(force: ca.SX, moment: ca.SX, y_r: ca.SX, y_l: ca.SX) -> Contact:
    """``split_contact`` for the feet's lateral positions y_r, y_l (m, world; each foot's CoP is (x_zmp, y_foot, 0)),
    from the ground force and its moment about the inertial origin."""
    x = -moment[1] / force[2]
    y = moment[0] / force[2]
    free = moment[2] - (x * force[1] - y * force[0])
    w = (y_l - y) / (y_l - y_r)
    cop_r = ca.vertcat(x, y_r, 0)
    cop_l = ca.vertcat(x, y_l, 0)
    return Contact(ca.vertcat(x, y), w, w * force, (1 - w) * force, cop_r, cop_l, free, force)


def load_forces(model: HumanModel, fr: Frames, load_mass: ca.SX,
                motion: Motion | None = None) -> list[tuple[int, ca.SX, ca.SX]]:
    """The load held in both hands: a point mass shared equally by the grip points, so each hand takes
    (m/2)(g − a_grip) (its weight and its inertia when it accelerates); a_grip from the C matrices (Eq. (6)),
    or from the RNEA's spatial accelerations when `motion` is given."""
    grips = hand_points(model, fr, "A")
    segs = ("right_hand", "left_hand")
    if motion is not None:
        return [(model.segment_dof(seg), p, -0.5 * load_mass * apparent_acceleration(motion, model.segment_dof(seg), p))
                for seg, p in zip(segs, grips)]
    g = ca.DM(model.gravity)
    return [(model.segment_dof(seg), p, 0.5 * load_mass * (g - a))
            for seg, p, a in zip(segs, grips, hand_points(model, fr, "C"))]


def assist_pairs(model: HumanModel, assist: ca.SX) -> list[tuple[int, int, ca.SX]]:
    """Exoskeleton moment pairs for assist = (right hip, left hip, right knee, left knee) extension moments."""
    out = []
    for k, name in enumerate(ASSIST_JOINTS):
        prox, dist, sign = _ASSIST_SEGMENTS[name]
        out.append((model.segment_dof(prox), model.segment_dof(dist), ca.vertcat(0, sign * assist[k], 0)))
    return out


def standing_dynamics(model: HumanModel, fr: Frames, qd: ca.SX, qdd: ca.SX, load_mass: ca.SX, assist: ca.SX,
                      method: str = DYNAMICS[0]) -> tuple[ca.SX, Contact]:
    """Torques of a person standing on both feet holding the load, with exo assist: the ground reaction is
    applied at the feet, so the global DOF residual vanishes (returned τ includes it for checking). `fr`:
    ``frames_for(model, q, qd, qdd, method)``."""
    check_method(method)
    pairs = assist_pairs(model, assist)
    if method == "lagrangian":
        if not fr.C:
            raise ValueError("the Lagrangian form needs the frames of recursion(model, q, qd, qdd)")
        loads = Loads(load_forces(model, fr, load_mass), [], pairs)
        force, moment = ground_wrench(model, fr, loads)
    else:
        motion = spatial_motion(model, fr, qd, qdd)
        f = newton_euler_forces(model, fr, motion, Loads(load_forces(model, fr, load_mass, motion), [], pairs))
        root = sum(f[d.index] for d in model.dofs if d.parent < 0)
        force, moment = root[3:], root[:3]
    contact = split_contact(model, fr, force, moment)
    if method == "lagrangian":
        feet = [(model.segment_dof(seg), *load) for seg, load in zip(FEET, foot_loads(contact))]
        loads = Loads(loads.forces + [ft[:3] for ft in feet], [(k, m) for k, _, _, m in feet], pairs)
        return lagrangian_torques(model, fr, loads), contact
    for k, w in foot_wrenches(model, contact):  # on every DOF between the ground and the foot
        for i in model.ancestors(k):
            f[i] = f[i] - w
    return ca.vertcat(*[ca.dot(motion.s[i], f[i]) for i in range(model.ndof)]), contact


def foot_loads(contact: Contact) -> list[tuple[ca.SX, ca.SX, ca.SX]]:
    """Per foot of ``FEET``: centre of pressure (m), force (N) and its share of the free moment (N·m, about world z),
    all in world coordinates."""
    shares = (contact.weight_right, 1 - contact.weight_right)
    return [(cop, grf, ca.vertcat(0, 0, share * contact.free_moment))
            for cop, grf, share in ((contact.cop_right, contact.force_right, shares[0]),
                                    (contact.cop_left, contact.force_left, shares[1]))]


def foot_wrenches(model: HumanModel, contact: Contact) -> list[tuple[int, ca.SX]]:
    """Per foot of ``FEET``: its DOF and the ground's wrench on it, [p × f + m; f] about the origin."""
    return [(model.segment_dof(seg), ca.vertcat(ca.cross(cop, grf) + m, grf))
            for seg, (cop, grf, m) in zip(FEET, foot_loads(contact))]


def energy(model: HumanModel, fr: Frames) -> tuple[ca.SX, ca.SX]:
    """Kinetic energy Eq. (8), K = ½ Σ tr(B_i J_i B_iᵀ), and gravitational potential Eq. (9), J."""
    k = sum(0.5 * ca.trace(ca.mtimes([fr.B[s.dof], ca.DM(s.pseudo_inertia()), fr.B[s.dof].T])) for s in model.segments)
    v = -sum(s.mass * ca.dot(ca.DM(model.gravity), point(fr.A[s.dof], s.com)) for s in model.segments)
    return k, v


# ---------------------------------------------------------------- CasADi functions and numeric API
def _sym(model: HumanModel) -> tuple[ca.SX, ca.SX, ca.SX]:
    n = model.ndof
    return ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)


@lru_cache(maxsize=None)
def _free_function(model: HumanModel, force_dofs: tuple[int, ...], moment_dofs: tuple[int, ...],
                   method: str = DYNAMICS[0]) -> ca.Function:
    q, qd, qdd = _sym(model)
    fr = frames_for(model, q, qd, qdd, method)
    nf, nm = len(force_dofs), len(moment_dofs)
    pts, fs, ms = ca.SX.sym("points", 3, nf), ca.SX.sym("forces", 3, nf), ca.SX.sym("moments", 3, nm)
    loads = Loads([(k, point(fr.A[k], pts[:, j]), fs[:, j]) for j, k in enumerate(force_dofs)],
                  [(k, ms[:, j]) for j, k in enumerate(moment_dofs)], [])
    tau = lagrangian_torques(model, fr, loads) if method == "lagrangian" else newton_euler_torques(model, fr, qd, qdd, loads)
    return ca.Function("inverse_dynamics", [q, qd, qdd, pts, fs, ms], [tau],
                       ["q", "qd", "qdd", "points", "forces", "moments"], ["tau"])


@lru_cache(maxsize=None)
def standing_function(model: HumanModel, method: str = DYNAMICS[0]) -> ca.Function:
    """(q, q̇, q̈, load mass, assist[4]) ↦ (τ, ZMP, right-foot force, left-foot force, right share, free moment)."""
    q, qd, qdd = _sym(model)
    load, assist = ca.SX.sym("load_mass"), ca.SX.sym("assist", 4)
    tau, c = standing_dynamics(model, frames_for(model, q, qd, qdd, method), qd, qdd, load, assist, method)
    return ca.Function("standing_dynamics", [q, qd, qdd, load, assist],
                       [tau, c.zmp, c.force_right, c.force_left, c.weight_right, c.free_moment],
                       ["q", "qd", "qdd", "load_mass", "assist"],
                       ["tau", "zmp", "grf_right", "grf_left", "weight_right", "free_moment"])


@lru_cache(maxsize=None)
def energy_function(model: HumanModel) -> ca.Function:
    q, qd, _ = _sym(model)
    fr = recursion(model, q, qd)
    k, v = energy(model, fr)
    return ca.Function("energy", [q, qd], [k, v], ["q", "qd"], ["kinetic", "potential"])


@lru_cache(maxsize=None)
def mass_matrix_function(model: HumanModel) -> ca.Function:
    """M(q) = ∂τ/∂q̈ of Eq. (10) (τ is linear in q̈), and the bias h(q, q̇) = τ(q, q̇, 0)."""
    q, qd, qdd = _sym(model)
    tau = _free_function(model, (), ())(q, qd, qdd, ca.SX(3, 0), ca.SX(3, 0), ca.SX(3, 0))
    return ca.Function("mass_matrix", [q, qd], [ca.jacobian(tau, qdd), ca.substitute(tau, qdd, ca.SX.zeros(model.ndof))],
                       ["q", "qd"], ["M", "h"])


@dataclass(frozen=True)
class ExternalForce:
    """A force (N, inertial frame) at a point (m, in the DH frame of the segment) of a named segment."""

    segment: str
    point: Sequence[float]
    force: Sequence[float]


@dataclass(frozen=True)
class ExternalMoment:
    """A moment (N·m, inertial frame) applied to a named segment."""

    segment: str
    moment: Sequence[float]


def inverse_dynamics(model: HumanModel, q, qd, qdd, forces: Sequence[ExternalForce] = (),
                     moments: Sequence[ExternalMoment] = (), method: str = DYNAMICS[0]) -> np.ndarray:
    """Joint torques (N·m; N for prismatic DOF) of Eq. (10) with the body hanging from the virtual global
    DOF (no ground contact): the global DOF torques are then the reaction the ground would have to give.
    `method`: one of ``DYNAMICS``."""
    check_method(method)
    q, qd, qdd = (check_state(model, n, v) for n, v in (("q", q), ("qd", qd), ("qdd", qdd)))
    f_dofs = tuple(model.segment_dof(f.segment) for f in forces)
    m_dofs = tuple(model.segment_dof(m.segment) for m in moments)
    pts = np.array([check_state(model, "force point", f.point, 3) for f in forces]).reshape(-1, 3).T
    fs = np.array([check_state(model, "force", f.force, 3) for f in forces]).reshape(-1, 3).T
    ms = np.array([check_state(model, "moment", m.moment, 3) for m in moments]).reshape(-1, 3).T
    fn = _free_function(model, f_dofs, m_dofs, method)
    return np.asarray(fn(q, qd, qdd, pts, fs, ms)).ravel()


@dataclass(frozen=True)
class StandingResult:
    """Inverse dynamics of a person standing on both feet: torques (N·m), ZMP (m), per-foot ground reaction (N)."""

    tau: np.ndarray
    zmp: np.ndarray
    grf_right: np.ndarray
    grf_left: np.ndarray
    weight_right: float
    free_moment: float


def standing_inverse_dynamics(model: HumanModel, q, qd, qdd, load_mass: float = 0.0,
                              assist: Sequence[float] = (0.0, 0.0, 0.0, 0.0),
                              method: str = DYNAMICS[0]) -> StandingResult:
    """Eq. (10) with the load in the hands, exo assist (ASSIST_JOINTS order, N·m) and the ground reaction at the
    feet; `method`: one of ``DYNAMICS``."""
    check_method(method)
    q, qd, qdd = (check_state(model, n, v) for n, v in (("q", q), ("qd", qd), ("qdd", qdd)))
    if not (np.isfinite(load_mass) and load_mass >= 0):
        raise ValueError(f"load_mass must be finite and >= 0 kg, got {load_mass}")
    assist = check_state(model, "assist", assist, 4)
    out = standing_function(model, method)(q, qd, qdd, load_mass, assist)
    tau, zmp, fr, fl, w, free = (np.asarray(o).ravel() for o in out)
    return StandingResult(tau, zmp, fr, fl, float(w[0]), float(free[0]))

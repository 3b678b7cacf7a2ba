"""The optimal control problem of the chapter (section 4, Eq. (11)-(16)) as a CasADi NLP.

Control points P (n_dof × n_control) of the clamped cubic B-splines of Eq. (11), on a normalised time
s = t/T, so one NLP serves every lift duration T. Every DOF moves: the legs and the pelvis's six global DOF
included. The NLP's variables are the free values z of P = E z (``LiftProblem._reduction``): static start
and end (q̇ = 0: p_0 = p_1, p_{m-1} = p_m; with ``moving_start``, a lift continued from a state in motion,
z holds p_0 and the start's slope p_1 − p_0, which ``start_bounds`` fixes to the measured DOF's angle and rate
and keeps near the plan's for the others), toes flat with the foot (toe flexion 0) and, in the symmetry
mode, the mirror relations of ``HumanModel.mirror``: every left DOF equals its right partner and the
lateral DOF (pelvis sideways translation, yaw and roll, spine and neck lateral bending and rotation) are
zero, which halves the variables (96 against 212 by default).

The human model (``LiftProblem.human``, ``LiftTask.human_model``; without it the chapter's model): the body DOF's
rows are the active (muscular) torques τ = τ_net − τ_passive(q), the net torques of Eq. (10) less the passive
moments of stretched muscles and ligaments (passive.py); the hamstrings' rows below; the discomfort's
displacement term.

Objective (Eq. (12)): f = ∫₀ᵀ Σ_i w_i τ_i² dt over the 49 body DOF ("normalized" divides each τ_i by its
torque limit in the direction of τ_i) plus the discomfort c ∫ Σ_i [φ_i(q_i) + γ_i (q_i / range_i)²] dt (c =
``LiftTask.joint_limit_weight``; c = 0 is the chapter's plain objective) and a small velocity
regularisation (``ProblemOptions.regularization``); trapezoidal rule on the time grid. The discomfort is
that of Marler et al. 2005 (SAE 2005-01-2680) in two parts. Joint limits: φ_i = (1 − u)³ for u < 1 at either
end of the joint's range, u = distance to the limit / (zone × range), else 0: a C² penalty that acts only
within ``joint_limit_zone`` (10 %) of each limit and keeps joints off their limits unless the effort needs
them there. Displacement from the neutral posture q = 0, normalised by the range, with the weights γ_i of
data/neutral_posture.csv (the spine's DOF and the hips' adduction and rotation; the others 0), in the human
model only.

Constraints on the time grid t_k:
* Eq. (13) joint limits: bounds on z (the convex-hull property of B-splines then keeps q(t) within the
  limits at every instant, not only on the grid).
* Eq. (14) torque limits: τ_L ≤ τ(t_k) ≤ τ_U for the body DOF.
* Eq. (15) feet: both hindfoot frames at their standing pose (position within ``foot_position_tolerance``,
  orientation within ``foot_orientation_tolerance``; the tolerances let B-spline legs follow the moving
  pelvis, whose exact inverse kinematics no spline of this size can represent).
* Eq. (15) hands on a rigid box (``LiftTask.box_size``): the grips hold the handles in the middle of its side
  faces, so their midpoint is the box centre and their separation is (0, grip width, 0); the box moves as the
  chapter's load does, along the straight path from its start to its end (vertically by default), without
  turning: the grips' midpoint on the path and the separation exact at t = 0 and t = T and within
  ``grip_tolerance`` in between, the progress along the path 0 at t = 0, 1 at t = T and within [0, 1] in between.
* Box clearance: every capsule of the body surface (``HumanModel.capsules``: thighs, shanks, forearms, trunk)
  outside the box, one row per capsule: the soft minimum (``soft_minimum``) over its spheres
  (``Capsule.spheres``) of their signed distance to the box less their radius, ≥ 0. The soft minimum lies below
  the least sphere clearance (so every sphere stays outside) by at most ln(n)/CLEARANCE_SHARPNESS.
* Two-joint muscles (human model): each hip's flexion within the range its knee's flexion leaves
  (``passive.hamstring_range`` ≥ 0), each ankle's dorsiflexion likewise (``passive.gastrocnemius_range`` ≥ 0).
* Instructed technique (``LiftTask.technique`` "squat" or "stoop"; none for "free"), at lift-off only: a squat
  lowers the hips to the knees (thighs horizontal, mean of both sides), a stoop has a Stoop–Squat Index above 90
  (``_technique_row``).
* Eq. (16) ZMP inside the foot support region (heels to the balls of the feet, between the ankle lines, with
  a margin), a ground reaction that pushes (F_z ≥ 0) within a friction cone.
In the symmetry mode the rows the mirror relations satisfy identically (the left foot, the left spheres, the
left hamstrings, the grips' sideways offset and their separation along x and z) are left out.

Derivatives: exact first derivatives, one Jacobian per time point, mapped over the grid: in the recursive
Newton–Euler form (``ProblemOptions.dynamics``, the default) the torque and ground rows' by the analytic RNEA
derivatives (``derivatives``; the passive moments' by automatic differentiation), the rest by automatic
differentiation of the SX graph (all of it in Eq. (10)'s; the clearance rows' through their capsules' six
coordinates each, ``_jacobian``, ``_curvature``),
taken w.r.t. the point's free coordinates y (q = S y, ``posture_basis``: the mirror relations and the flat
toes hold inside the point functions, so each differentiates along only the directions this mode can move)
and chained to z through the spline basis. Hessian of the Lagrangian ("quasi-static", default): Gauss–Newton for
the effort (2 Jᵀ W J, the effort being a sum of squares) plus the exact curvature of every per-point
output at q̇ = q̈ = 0 (gravity, load, assist, contact, hands, feet, clearance; weighted by the objective
residuals and the multipliers) and of the joint-limit term, with the torque Jacobian of the Gauss–Newton
term evaluated every ``gauss_newton_period`` iterates; "exact" uses the full second derivatives of the
per-point outputs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property, lru_cache
from itertools import groupby
from typing import Any

import casadi as ca
import numpy as np

from ..body.body_model import ASSIST_DOF, ASSIST_JOINTS, Capsule, HumanModel
from ..body.derivatives import standing_jacobian
from ..body.dynamics import DYNAMICS, Contact, check_method, frames_for, split_between, standing_dynamics
from ..body.kinematics import Frames, foot_frames, hand_points, point, recursion
from ..body.passive import gastrocnemius_range, hamstring_range, passive_moments
from ..body.splines import SplineBasis, basis
from .compiled import COMPILED
from .tasks import DEFAULTS, TECHNIQUES, assist_law

HESSIANS = ("quasi-static", "exact")
OBJECTIVE_SCALE = 1e4  # N²·m²·s: keeps the scaled objective O(1)

# Per-time-point parameters: their rows in the parameter vector of one grid point.
PRM = {"load_mass": slice(0, 1), "assist": slice(1, 7), "path_start": slice(7, 10), "across_1": slice(10, 13),
       "across_2": slice(13, 16), "along": slice(16, 19), "grip_width": slice(19, 20), "box_half": slice(20, 23)}
N_PRM = 23
HAND_ROWS = ("grips_across_path_1", "grips_across_path_2", "grip_separation_x", "grip_separation_y",
             "grip_separation_z", "load_progress")
FOOT_ROWS = ("x", "y", "z", "roll", "pitch", "yaw")
_SMOOTH = 1e-4  # m: smoothing of the box distance's norm, sqrt(d² + ε²) − ε (reference subject; ∝ stature)
CLEARANCE_SHARPNESS = 2000.0
"""1/m: k of the capsules' soft minimum for the reference subject (∝ 1/stature, so that a subject's clearance rows
are the reference's scaled: lift/similarity.py); it stays within ln(n)/k of the least sphere clearance (0.35 mm
with two spheres equally near the box, 1.5 mm with a shank's 19 all equally near)."""
STOOP_INDEX = 90.0
"""An instructed stoop starts with a Stoop–Squat Index above this (Schmid 2022: above 90 in instructed stoops)."""


@dataclass(frozen=True)
class Bounds:
    """The bounds of one task's NLP: on the variables z and on the rows (``LiftProblem.bounds``,
    ``LiftProblem.start_bounds``)."""

    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray


@dataclass(frozen=True)
class IKProblem:
    """One of the initial guess's inverse-kinematics NLPs (``LiftProblem.ik_problems``): its name, the NLP
    {x, p, f, g} (SX) and the per-point rows it keeps."""

    name: str
    nlp: dict[str, ca.SX]
    rows: list[int]

    @property
    def derivative_names(self) -> tuple[str, str, str]:
        """The names of its grad_f, jac_g and hess_lag (``derivative``)."""
        return f"{self.name}_grad_f", f"{self.name}_jac_g", f"{self.name}_hess_l"

    def derivative(self, name: str) -> ca.Function:
        """The derivative `name` (of ``derivative_names``) as the solver's options take it (hess_lag: upper
        triangle); the three are built on first use."""
        return self._derivatives[name]

    @cached_property
    def _derivatives(self) -> dict[str, ca.Function]:
        """grad_f, jac_g and hess_lag by name."""
        x, p, f, g = (self.nlp[k] for k in "xpfg")
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.numel())
        grad_f, jac_g, hess_l = self.derivative_names
        return {grad_f: ca.Function(grad_f, [x, p], [f, ca.gradient(f, x).T]),
                jac_g: ca.Function(jac_g, [x, p], [g, ca.jacobian(g, x)]),
                hess_l: ca.Function(hess_l, [x, p, lam_f, lam_g],
                                    [ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])])}


@dataclass(frozen=True)
class ProblemOptions:
    """Discretisation and derivative options: control points per DOF, time-grid points, threads, Hessian, and
    the weight ε (N²·m²·s²) of a velocity regularisation ε ∫ Σ q̇_i² dt over the body DOF. The regularisation
    removes the flat directions of the effort (rotations about vertical axes, such as forearm pronation or neck
    rotation, cost almost no torque and would otherwise wander); at ε = 1 it is ~10⁻⁴ of the effort. The
    reported objective values exclude it. ``gauss_newton_period`` n: with the quasi-static Hessian, the torque
    Jacobian of its Gauss–Newton term is evaluated at every n-th iterate and kept in between (oracle.py; 1: at
    every iterate); the gradient and the constraint Jacobian are exact at every iterate. ``compiled``
    (``compiled.COMPILED``): the oracle evaluates the per-point functions as machine code (compiled.py: built
    once per symmetry mode, Hessian kind and form of the dynamics, then cached; the same values bit for bit; the
    reference subject's serve every subject, similarity.py) where the cache has them ("cached", default; the
    set-up builds them), after building what it lacks ("build"), or in CasADi's virtual machine ("off").
    ``dynamics``: the form of the torques (``dynamics.DYNAMICS``): recursive Newton–Euler (default, the smaller
    graph) or the chapter's Eq. (10) (the reference); the same values to rounding."""

    n_control: int = 6
    n_times: int = 11
    threads: int = 2
    hessian: str = "quasi-static"
    regularization: float = 1.0
    gauss_newton_period: int = 3
    compiled: str = COMPILED[0]
    dynamics: str = DYNAMICS[0]

    def validate(self) -> None:
        if not isinstance(self.n_control, int) or not 4 <= self.n_control <= 20:
            raise ValueError(f"n_control must be an integer within [4, 20], got {self.n_control!r}")
        if not isinstance(self.n_times, int) or not 3 <= self.n_times <= 201:
            raise ValueError(f"n_times must be an integer within [3, 201], got {self.n_times!r}")
        if not isinstance(self.threads, int) or self.threads < 1:
            raise ValueError(f"threads must be a positive integer, got {self.threads!r}")
        if not (isinstance(self.regularization, (int, float)) and 0 <= self.regularization < 1e6):
            raise ValueError(f"regularization must be within [0, 1e6), got {self.regularization!r}")
        if self.hessian not in HESSIANS:
            raise ValueError(f"hessian must be one of {HESSIANS}, got {self.hessian!r}")
        if not isinstance(self.gauss_newton_period, int) or not 1 <= self.gauss_newton_period <= 100:
            raise ValueError(f"gauss_newton_period must be an integer within [1, 100], got {self.gauss_newton_period!r}")
        if self.compiled not in COMPILED:
            raise ValueError(f"compiled must be one of {COMPILED}, got {self.compiled!r}")
        check_method(self.dynamics)


def _orientation_error(r: ca.SX, r0: np.ndarray) -> ca.SX:
    """vee(R0ᵀR − RᵀR0)/2: zero when the frame has its target orientation (≈ the rotation vector when small)."""
    e = ca.mtimes(ca.DM(r0).T, r)
    return 0.5 * ca.vertcat(e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1])


def box_distance(r: ca.SX, half: ca.SX, smooth: float = _SMOOTH) -> ca.SX:
    """Signed distance (m) from the point r (from the box's centre, world axes) to the axis-aligned box of half
    sizes `half`: positive outside, negative inside; C¹ outside the box (the norm smoothed by `smooth`, m)."""
    d = ca.fabs(r) - half
    outside = ca.sqrt(ca.sumsqr(ca.fmax(d, 0)) + smooth ** 2) - smooth
    return outside + ca.fmin(ca.fmax(d[0], ca.fmax(d[1], d[2])), 0)


def soft_minimum(values: list[ca.SX], sharpness: float) -> ca.SX:
    """m − ln Σ exp(−k (v_i − m)) / k with m = min v_i: a smooth lower bound of min v_i, within ln(n)/k of it (m
    cancels; it keeps the exponentials in range)."""
    v = ca.vertcat(*values)
    low = ca.mmin(v)
    return low - ca.log(ca.sum1(ca.exp(-sharpness * (v - low)))) / sharpness


def capsule_clearance(capsule: Capsule, w: ca.SX, half: ca.SX, scale: float = 1.0) -> ca.SX:
    """The capsule's clearance row (module docstring) of w = (a, b): its axis's start less the box centre and its
    axis (end less start), world axes; its sphere at fraction f of the axis is centred at a + f b from the box's.
    `scale`: the subject's length scale (``HumanModel.length_scale``), which the smoothing and the soft minimum's
    width scale with."""
    a, b = w[:3], w[3:]
    return soft_minimum([box_distance(a + f * b, half, _SMOOTH * scale) - r
                         for f, r in zip(capsule.fractions(), capsule.radii())], CLEARANCE_SHARPNESS / scale)


def symmetric_part(h: ca.SX) -> ca.SX:
    """The symmetric matrix of h's upper triangle: the lower triangle's entries are not computed."""
    return ca.tril2symm(ca.triu(h).T)


def reverse_jacobian(ex: ca.SX, x: ca.SX, p: ca.SX) -> ca.SX:
    """∂ex/∂x of ex(x, p) by reverse-mode AD: for F_lite's rows, fewer instructions than the forward mode
    CasADi's heuristic picks."""
    fn = ca.Function("rows", [x, p], [ex], {"ad_weight": 1.0, "ad_weight_sp": 1.0})
    return fn.factory("rows_jac", fn.name_in(), ["jac:o0:i0"])(x, p)


def neutral_discomfort(q: ca.SX, gamma: np.ndarray, span: np.ndarray) -> ca.SX:
    """Σ γ_i (q_i / range_i)² of the module docstring: the displacement from the neutral posture (q = 0)."""
    return ca.sum1(ca.DM(gamma) * (q / ca.DM(span)) ** 2)


def limit_discomfort(q: ca.SX, lo: np.ndarray, hi: np.ndarray, zone: float) -> ca.SX:
    """Σ φ_i(q_i) of the module docstring: (1 − u)³ within `zone` × range of either limit, else 0."""
    width = zone * (hi - lo)
    u_lo, u_hi = (q - ca.DM(lo)) / ca.DM(width), (ca.DM(hi) - q) / ca.DM(width)
    return ca.sum1(ca.fmax(1 - u_lo, 0) ** 3 + ca.fmax(1 - u_hi, 0) ** 3)


_POINT_FUNCTIONS: dict[tuple, dict[str, Any]] = {}
"""The per-point functions built so far, by (model, symmetry mode, Hessian kind, form of the dynamics, model kind,
technique): what they depend on (``LiftProblem.point_key``), not the grid."""


def _per_point(build: Callable[[LiftProblem], Any]) -> property:
    """A per-point function (or the symbols and outputs it is made of) that ``build`` makes on first use, shared by
    the problems of every grid of one subject and mode (``_POINT_FUNCTIONS``), as their machine code is."""
    name = build.__name__

    def get(self: LiftProblem) -> Any:
        fns = self._point_functions
        if name not in fns:
            fns[name] = build(self)
        return fns[name]

    return property(get, doc=build.__doc__)


class LiftProblem:
    """The NLP for one body model, discretisation, symmetry mode, model kind (``human``: the module docstring's
    human model, else the chapter's) and instructed technique; task data (load, box, path, assist,
    duration, weights) are parameters, so the problem is built once and re-solved for any task of the same
    subject (and, with ``symmetric``, any symmetric task). ``moving_start``: the lift starts in motion
    (``LiftTask.continuation``), so its first two control points are free (module docstring)."""

    def __init__(self, model: HumanModel, options: ProblemOptions = ProblemOptions(), objective: str = "effort",
                 symmetric: bool = False, human: bool = True, technique: str = TECHNIQUES[0],
                 moving_start: bool = False):
        options.validate()
        if technique not in TECHNIQUES:
            raise ValueError(f"technique must be one of {TECHNIQUES}, got {technique!r}")
        self.model, self.options, self.objective, self.symmetric = model, options, objective, symmetric
        self.human, self.technique, self.moving_start = human, technique, moving_start
        n, nc, nt = model.ndof, options.n_control, options.n_times
        self.n, self.nc, self.nt = n, nc, nt
        self.s = np.linspace(0.0, 1.0, nt)
        self.basis: SplineBasis = basis(nc, 1.0, self.s)
        h = np.diff(self.s)
        self.quadrature = np.concatenate([[h[0] / 2], (h[:-1] + h[1:]) / 2, [h[-1] / 2]])
        self.body = np.array(model.body_dofs)
        self.idx = {name: model.dof_index(name) for name in model.dof_names}
        self.mode = "thread" if options.threads > 1 else "serial"
        self.capsules = model.capsules()
        self.foot_targets = [model.frame_zero(model.segment_dof(s + "_hindfoot")) for s in ("right", "left")]
        self._point_functions = _POINT_FUNCTIONS.setdefault(
            (model, symmetric, options.hessian, options.dynamics, human, technique), {})
        self._rows()
        self._reduction()
        self._assemble()

    # ---------------------------------------------------------------- per-time-point outputs
    def _rows(self) -> None:
        """Names of the per-point output rows, and which of them this mode keeps (module docstring)."""
        m = self.model
        names = [f"torque:{m.dofs[i].name}" for i in self.body]
        names += ["vertical_ground_reaction", "zmp_x", "zmp_y", "friction_cone", *HAND_ROWS]
        names += [f"{side}_foot_{c}" for side in ("right", "left") for c in FOOT_ROWS]
        names += [f"clearance:{c.name}" for c in self.capsules]
        names += [f"{muscle}_range:{side}" for muscle in ("hamstring", "gastrocnemius")
                  for side in ("right", "left")] if self.human else []
        names += [f"technique:{self.technique}"] if self.technique != TECHNIQUES[0] else []
        dropped = ("grips_across_path_2", "grip_separation_x", "grip_separation_z", "left_foot_", "clearance:left_",
                   "hamstring_range:left", "gastrocnemius_range:left")
        self.keep = [i for i, nm in enumerate(names) if not (self.symmetric and nm.startswith(dropped))]
        self.point_names = [names[i] for i in self.keep]
        self.n_out = len(self.keep)
        self.nb = len(self.body)
        first = self.point_names.index("grips_across_path_1")
        self.kinematic_rows = np.arange(first, self.n_out)  # hands, feet, clearance, hamstrings, technique: of q only
        self.clearance_rows = [i for i, nm in enumerate(self.point_names) if nm.startswith("clearance:")]
        self.kept_capsules = [c for c in self.capsules if f"clearance:{c.name}" in self.point_names]
        # w = M X (capsule_clearance's (a, b) of every kept capsule) of X: their axes' ends and the box centre
        nc = len(self.kept_capsules)
        M = np.zeros((6 * nc, 6 * nc + 3))
        for k in range(nc):
            M[6 * k:6 * k + 6, 6 * k:6 * k + 6] = np.block([[np.eye(3), np.zeros((3, 3))], [-np.eye(3), np.eye(3)]])
            M[6 * k:6 * k + 3, 6 * nc:] = -np.eye(3)
        self.clearance_map = ca.sparsify(ca.DM(M))

    # Each per-point function is built on first use (``_per_point``: once per subject and mode, for the problems of
    # every grid) and named as its attribute (the name of its machine code, compiled.py): with the machine code in
    # the cache, the oracles and the inverse kinematics never build the derivatives' graphs (most of a problem's
    # build time and memory).
    @_per_point
    def F(self) -> ca.Function:
        """The kept per-point outputs (``_point_outputs``) of x = (q, q̇, q̈) and the per-point parameters."""
        n = self.n
        x, prm = ca.SX.sym("x", 3 * n), ca.SX.sym("prm", N_PRM)
        return ca.Function("F", [x, prm], [self._point_outputs(x[:n], x[n:2 * n], x[2 * n:], prm)])

    @_per_point
    def _static_outputs(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Symbols q and prm and the outputs at q̇ = q̈ = 0: those of F_static, F_kinematic, FKJ and FKH."""
        n = self.n
        q, prm = ca.SX.sym("q", n), ca.SX.sym("prm", N_PRM)
        return q, prm, self._point_outputs(q, ca.SX.zeros(n), ca.SX.zeros(n), prm)

    @_per_point
    def F_static(self) -> ca.Function:
        """F at q̇ = q̈ = 0, of q."""
        q, prm, static = self._static_outputs
        return ca.Function("F_static", [q, prm], [static])

    @_per_point
    def F_kinematic(self) -> ca.Function:
        """The kinematic rows of q (hands, feet, clearance...: functions of q only; the path projection's
        constraints, oracle.PathOracle)."""
        q, prm, static = self._static_outputs
        return ca.Function("F_kinematic", [q, prm], [static[self.kinematic_rows.tolist()]])

    @_per_point
    def FKJ(self) -> ca.Function:
        """The kinematic rows and their Jacobian w.r.t. q."""
        q, prm, static = self._static_outputs
        kin = self.kinematic_rows.tolist()
        return ca.Function("FKJ", [q, prm], [static[kin], self._jacobian(static, kin, q)])

    @_per_point
    def FKH(self) -> ca.Function:
        """The Hessian w.r.t. q of the kinematic rows weighted by sigma."""
        q, prm, _ = self._static_outputs
        zero = ca.SX.zeros(self.n)
        sigma = ca.SX.sym("sigma", self.kinematic_rows.size)
        return ca.Function("FKH", [q, prm, sigma],
                           [self._curvature(q, (q, zero, zero), prm, sigma, self.kinematic_rows.tolist())])

    @_per_point
    def _free_outputs(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Symbols y = (y_q, y_q̇, y_q̈) (the point's free coordinates, x = (I₃ ⊗ S) y: ``posture_basis``) and prm
        and the outputs of y: those FJ, F_lite and FH differentiate, along as many directions as the mode has
        free DOF (24 symmetric, 53 full) instead of 55."""
        y, prm = ca.SX.sym("y", 3 * self.ns), ca.SX.sym("prm", N_PRM)
        return y, prm, self._point_outputs(*self._free_states(y), prm)

    def _free_states(self, y: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(q, q̇, q̈) = (I₃ ⊗ S) y of a point's free coordinates y (``posture_basis``)."""
        ns, S = self.ns, ca.sparsify(ca.DM(self.S))
        return tuple(ca.mtimes(S, y[k * ns:(k + 1) * ns]) for k in range(3))

    @_per_point
    def FJ(self) -> ca.Function:
        """The outputs of y and their Jacobian w.r.t. y: the dynamic rows' by the analytic RNEA derivatives
        (``derivatives``) in the Newton–Euler form, by CasADi's of the graph in Eq. (10)'s (the reference)."""
        y, prm, out = self._free_outputs
        if self.options.dynamics == "lagrangian":
            return ca.Function("FJ", [y, prm], [out, self._jacobian(out, range(self.n_out), y)])
        kin = self.kinematic_rows.tolist()
        return ca.Function("FJ", [y, prm], [out, ca.vertcat(self._dynamic_jacobian(y, prm), self._jacobian(out, kin, y))])

    def _dynamic_jacobian(self, y: ca.SX, prm: ca.SX) -> ca.SX:
        """∂/∂y of the dynamic rows (torques and ``_ground_rows``: those before ``kinematic_rows``, kept in every mode)
        by ``derivatives.standing_jacobian``, less the passive moments' (functions of q only)."""
        m, n = self.model, self.n
        qy, qdy, qddy = self._free_states(y)
        q = ca.SX.sym("q", n)
        assist = self.assist_moments(q, prm)
        assist, d_assist = ca.substitute([assist, ca.jacobian(assist, q)], [q], [ca.densify(qy)])
        jac = standing_jacobian(m, recursion(m, qy), qdy, qddy, prm[PRM["load_mass"]], assist, d_assist,
                                self.body.tolist(), self.S)
        wrench, feet_y = ca.SX.sym("wrench", 6), ca.SX.sym("feet_y", 2)
        ground = self._ground_rows(split_between(wrench[3:], wrench[:3], feet_y[0], feet_y[1]))
        d_ground = ca.mtimes(ca.substitute(ca.jacobian(ground, wrench), wrench, jac.ground_wrench), jac.d_ground_wrench)
        d_tau = jac.d_tau
        if self.human:
            d_passive = ca.substitute(ca.jacobian(passive_moments(m, q)[self.body.tolist()], q), q, ca.densify(qy))
            d_tau = d_tau - ca.horzcat(ca.mtimes(d_passive, ca.DM(self.S)), ca.SX(self.nb, 2 * self.ns))
        return ca.vertcat(d_tau, d_ground)

    @_per_point
    def F_lite(self) -> ca.Function:
        """The outputs of y with the Jacobian of the rows but the torques, and the gradient of the point's effort
        Σ w τ² (w = w_pos where τ ≥ 0, else w_neg): a fraction of FJ's instructions (oracle.py)."""
        y, prm, out = self._free_outputs
        nb = self.nb
        w_pos, w_neg = ca.SX.sym("w_pos", nb), ca.SX.sym("w_neg", nb)
        tau = out[:nb]
        effort = ca.dot(ca.if_else(tau >= 0, w_pos, w_neg), tau ** 2)
        return ca.Function("F_lite", [y, prm, w_pos, w_neg],
                           [out, reverse_jacobian(out[nb:], y, prm), ca.gradient(effort, y)])

    @_per_point
    def FH(self) -> ca.Function:
        """The Hessian of the outputs weighted by sigma: w.r.t. y ("exact"), or of the static outputs w.r.t. y_q
        ("quasi-static", module docstring)."""
        sigma, rows = ca.SX.sym("sigma", self.n_out), range(self.n_out)
        if self.options.hessian == "exact":
            y, prm, _ = self._free_outputs
            return ca.Function("FH", [y, prm, sigma], [self._curvature(y, self._free_states(y), prm, sigma, rows)])
        n, yq, prm = self.n, ca.SX.sym("y_q", self.ns), ca.SX.sym("prm", N_PRM)
        states = (ca.mtimes(ca.sparsify(ca.DM(self.S)), yq), ca.SX.zeros(n), ca.SX.zeros(n))
        return ca.Function("FH", [yq, prm, sigma], [self._curvature(yq, states, prm, sigma, rows)])

    @_per_point
    def F_limit(self) -> ca.Function:
        """The discomfort Σ φ_i of q (module docstring: joint limits and displacement from neutral), its gradient and
        its Hessian's diagonal (both terms are separable: the diagonal is the Hessian)."""
        q = ca.SX.sym("q", self.n)
        lo, hi = self.model.limits()
        phi = limit_discomfort(q[self.body.tolist()], lo[self.body], hi[self.body], DEFAULTS["joint_limit_zone"])
        gamma = self.model.neutral_weights()[self.body] * self.human
        weighted = [int(i) for i in np.flatnonzero(gamma)]
        rows = [int(self.body[i]) for i in weighted]
        phi = phi + neutral_discomfort(q[rows], gamma[weighted], (hi - lo)[self.body][weighted])
        return ca.Function("F_limit", [q], [phi, ca.gradient(phi, q), ca.diag(ca.hessian(phi, q)[0])])

    @_per_point
    def ik_problems(self) -> list[IKProblem]:
        """The initial guess's three small NLPs (shared by the grids, as the per-point functions they are made of),
        each over the start and end postures q = S y of this mode (``posture_basis``) at once, with the per-point
        rows each keeps: the ZMP and the kinematic rows (hands on the box handles, feet planted, static ZMP in the
        support region, body clear of the box). The postures nearest
        the zero posture without the clearance rows (an easy feasible point, symmetric for a symmetric task), the
        same with them, then the postures of least static effort and joint-limit discomfort (near the optimal
        lift's end postures). Parameters: the start's and the end's per-point parameters, the body joints'
        effort weights, the joint-limit weight."""
        S = ca.DM(self.S)
        ny, nb = self.S.shape[1], self.nb
        ys, ye = ca.SX.sym("ys", ny), ca.SX.sym("ye", ny)
        qs, qe = ca.mtimes(S, ys), ca.mtimes(S, ye)
        prm_s, prm_e = ca.SX.sym("prm_s", N_PRM), ca.SX.sym("prm_e", N_PRM)
        w, c_limit = ca.SX.sym("w", nb), ca.SX.sym("c_limit")
        out_s, out_e = self.F_static(qs, prm_s), self.F_static(qe, prm_e)
        rows = [self.point_names.index("zmp_x"), self.point_names.index("zmp_y"), *self.kinematic_rows]
        x = ca.vertcat(ys, ye)
        p = ca.vertcat(prm_s, prm_e, w, c_limit)
        discomfort = self.F_limit(qs)[0] + self.F_limit(qe)[0]
        effort = (ca.sum1(w * out_s[:nb] ** 2) + ca.sum1(w * out_e[:nb] ** 2) + c_limit * discomfort) / OBJECTIVE_SCALE
        free = [r for r in rows if not self.point_names[r].startswith("clearance:")]
        return [IKProblem(name, {"x": x, "p": p, "f": f, "g": ca.vertcat(out_s[kept], out_e[kept])}, kept)
                for name, kept, f in (("ik_nearest_unobstructed", free, ca.sumsqr(ca.vertcat(qs, qe))),
                                      ("ik_nearest", rows, ca.sumsqr(ca.vertcat(qs, qe))),
                                      ("ik_least_effort", rows, effort + 1e-4 * ca.sumsqr(qe - qs)))]

    def point_key(self) -> str:
        """What the per-point functions depend on besides the code: subject, symmetry mode, Hessian kind, form
        of the dynamics, human or chapter model, instructed technique."""
        m = self.model
        return (f"stature={m.stature!r} mass={m.mass_parameter!r} symmetric={self.symmetric} "
                f"hessian={self.options.hessian} dynamics={self.options.dynamics} human={self.human}"
                + ("" if self.technique == TECHNIQUES[0] else f" technique={self.technique}"))

    def _point_outputs(self, q: ca.SX, qd: ca.SX, qdd: ca.SX, prm: ca.SX) -> ca.SX:
        """The kept rows of: body-DOF torques (Eq. (10), in the form ``options.dynamics``), vertical ground
        reaction, ZMP, friction-cone margin, hand rows, foot rows and box clearances (module docstring), in the order of ``point_names``."""
        return self._point_rows(q, qd, qdd, prm)[0]

    def _point_rows(self, q: ca.SX, qd: ca.SX, qdd: ca.SX, prm: ca.SX, w: ca.SX | None = None) -> tuple[ca.SX, ca.SX]:
        """``_point_outputs`` and X, the kept capsules' axis ends and the box centre (world, ``clearance_map``); the
        clearance rows are those of w = M X, or of the symbols `w` when given (``_curvature``)."""
        m = self.model
        method = self.options.dynamics
        fr = frames_for(m, q, qd, qdd, method)
        tau, contact = standing_dynamics(m, fr, qd, qdd, prm[PRM["load_mass"]], self.assist_moments(q, prm), method)
        if self.human:
            tau = tau - passive_moments(m, q)  # the active part (passive.py)
        rh, lh = hand_points(m, fr)
        centre = (rh + lh) / 2
        rel = centre - prm[PRM["path_start"]]
        hands = ca.vertcat(ca.dot(prm[PRM["across_1"]], rel), ca.dot(prm[PRM["across_2"]], rel),
                           lh - rh - ca.vertcat(0, prm[PRM["grip_width"]], 0), ca.dot(prm[PRM["along"]], rel))
        feet = [ca.vertcat(f[:3, 3] - t[:3, 3], _orientation_error(f[:3, :3], t[:3, :3]))
                for f, t in zip(foot_frames(m, fr), self.foot_targets)]
        X = ca.vertcat(*[ca.vertcat(point(fr.A[c.dof], c.start), point(fr.A[c.dof], c.end))
                         for c in self.kept_capsules], centre)
        w = ca.mtimes(self.clearance_map, X) if w is None else w
        kept = {c.name: capsule_clearance(c, w[6 * k:6 * k + 6], prm[PRM["box_half"]], m.length_scale())
                for k, c in enumerate(self.kept_capsules)}
        clearance = [kept.get(c.name, ca.SX.zeros(1)) for c in self.capsules]  # the others are not kept
        hamstrings = [hamstring_range(m, q), gastrocnemius_range(m, q)] if self.human else []
        technique = [self._technique_row(fr, q)] if self.technique != TECHNIQUES[0] else []
        out = ca.vertcat(tau[self.body], self._ground_rows(contact), hands, *feet, *clearance, *hamstrings,
                         *technique)
        return out[self.keep], X

    def _jacobian(self, out: ca.SX, rows: Sequence[int], x: ca.SX) -> ca.SX:
        """∂out[rows]/∂x, the clearance rows' blocks apart from the others' (CasADi then chooses forward or reverse
        mode for each: together they took three times the instructions)."""
        blocks = [list(b) for _, b in groupby(rows, key=lambda r: r in self.clearance_rows)]
        return ca.vertcat(*[ca.jacobian(out[b], x) for b in blocks])

    def _curvature(self, y: ca.SX, states: tuple[ca.SX, ca.SX, ca.SX], prm: ca.SX, sigma: ca.SX,
                   rows: Sequence[int]) -> ca.SX:
        """∇²_y Σ_k σ_k out[rows[k]] at the states (q, q̇, q̈) of y. The clearance rows Φ(w) are functions of the kept
        capsules' w = M X (capsule_clearance), so their part is chained through w: Jᵀ Mᵀ ∇²_w(σ·Φ) M J +
        ∇²_y(g·M X) with g = ∇_w(σ·Φ) held, J = ∂X/∂y: the spheres are differentiated along the six directions
        of their capsule's w instead of y's (the full problem's quasi-static Hessian in half the instructions of
        the direct one)."""
        nc = len(self.kept_capsules)
        ws, gs = ca.SX.sym("w", 6 * nc), ca.SX.sym("g", 6 * nc)
        out, X = self._point_rows(*states, prm, ws)
        rows = list(rows)
        clear = [k for k, r in enumerate(rows) if r in self.clearance_rows]
        other = [k for k, r in enumerate(rows) if r not in self.clearance_rows]
        hw, gw = ca.hessian(ca.dot(sigma[clear], out[[rows[k] for k in clear]]), ws)
        M = self.clearance_map
        w = ca.mtimes(M, X)
        h = symmetric_part(ca.hessian(ca.dot(sigma[other], out[[rows[k] for k in other]]) + ca.dot(gs, w), y)[0])
        jx = ca.jacobian(X, y)
        h = h + symmetric_part(ca.mtimes(jx.T, ca.mtimes(ca.mtimes([M.T, hw, M]), jx)))
        return ca.substitute(ca.substitute(h, gs, gw), ws, w)

    def _technique_row(self, fr: Frames, q: ca.SX) -> ca.SX:
        """The instructed technique's row (bounded ≥ 0 at lift-off only, ``point_bounds``). A squat, as in a squat to
        parallel (the thighs horizontal at the lowest position, e.g. Fuglsang et al. 2017, J Strength Cond Res
        31:3024): the knee joint centres' height above the hip joint centres' (m, mean of both sides); how upright
        the trunk stays is the model's choice (the Stoop–Squat Index's squat range, below 30 in Schmid 2022's
        scale, is not reached with the box in front of the feet). A stoop: the Stoop–Squat Index of
        ``strategy.stoop_squat_index`` (100 θ_T / (θ_T + θ_L), θ_T the mid-hip→C7 line's forward lean, θ_L the
        mean of knee flexion and ankle dorsiflexion) above STOOP_INDEX (10 θ_T − 90 θ_L ≥ 0, rad)."""
        m = self.model
        if self.technique == "squat":
            def height(segment: str, landmark: str) -> ca.SX:
                return point(fr.A[m.segment_dof(segment)], m.local_point(segment, landmark))[2]
            return sum(height(f"{side}_shank", f"{p}KJC") - height(f"{side}_thigh", f"{p}HJC")
                       for side, p in (("right", ""), ("left", "L_"))) / 2
        knee = (q[self.idx["right_knee_flexion"]] + q[self.idx["left_knee_flexion"]]) / 2
        mid = point(fr.A[m.segment_dof("pelvis")], m.local_point("pelvis", "MIDH"))
        cerv = point(fr.A[m.segment_dof("upper_thorax")], m.local_point("upper_thorax", "CERV"))
        lean = ca.atan2(cerv[0] - mid[0], cerv[2] - mid[2])
        ankle = (q[self.idx["right_ankle_dorsiflexion"]] + q[self.idx["left_ankle_dorsiflexion"]]) / 2
        legs = (ca.fmax(knee, 0) + ca.fmax(ankle, 0)) / 2  # clipped at 0 as the index is
        return (100 - STOOP_INDEX) * lean - STOOP_INDEX * legs

    def _ground_rows(self, contact: Contact) -> ca.SX:
        """Vertical ground reaction, ZMP and friction-cone margin (module docstring)."""
        f = contact.total_force
        mu = DEFAULTS["friction_coefficient"]
        weight = self.model.total_mass * -self.model.gravity[2]
        friction = ((mu * f[2]) ** 2 - f[0] ** 2 - f[1] ** 2) / weight
        return ca.vertcat(f[2], contact.zmp, friction)

    def assist_moments(self, q: ca.SX, prm: ca.SX) -> ca.SX:
        """Extension moments (N·m) at right/left hip and knee by ``tasks.assist_law`` (the assist rows of the
        per-point parameters: constant hip and knee moments, stiffnesses, neutral angles)."""
        a = prm[PRM["assist"]]
        flexion = [q[self.idx[ASSIST_DOF[j]]] for j in ASSIST_JOINTS]
        return ca.vertcat(*assist_law(flexion, a[0], a[1], a[2], a[3], a[4], a[5]))

    # ---------------------------------------------------------------- variables
    def posture_basis(self) -> np.ndarray:
        """S (n_dof × n_free): the postures this mode allows are q = S y. Toe flexion is 0 (the toes lie flat
        with the foot); in the symmetry mode each column moves a right DOF with its left partner, or one
        central DOF that the reflection keeps (``HumanModel.mirror``)."""
        partner, sign = self.model.mirror()
        toes = {self.idx["right_toe_flexion"], self.idx["left_toe_flexion"]}
        cols = []
        for i in range(self.n):
            if i in toes or (self.symmetric and (sign[i] < 0 or partner[i] < i)):
                continue
            c = np.zeros(self.n)
            c[i] = 1.0
            if self.symmetric:
                c[partner[i]] = 1.0
            cols.append(c)
        return np.column_stack(cols)

    def _reduction(self) -> None:
        """P = E z with E = C ⊗ S: C (n_control × (n_control − 2)) repeats the first and the last free value
        (static ends; with ``moving_start`` only the last, and the second column is the start's slope p_1 − p_0:
        n_control × (n_control − 1)), S is ``posture_basis``; z takes the joint limits of its DOF as bounds (the
        slope: ``start_bounds``)."""
        nc = self.nc
        S = self.posture_basis()
        first = 0 if self.moving_start else 1  # the first control point that has its own column
        C = np.zeros((nc, nc - 1 - first))
        C[0, 0] = 1.0
        C[first:nc - 1, :] = np.eye(nc - 1 - first)
        C[nc - 1, -1] = 1.0
        if self.moving_start:  # p_1 = p_0 + Δ: the second column is Δ, the start's slope
            C[1, 0] = 1.0
        self.S, self.E, self.ns, self.n_points_free = S, np.kron(C, S), S.shape[1], C.shape[1]
        # z of control points in the least-squares sense (free_variables): E's pseudo-inverse, which for columns of
        # disjoint runs of ones (all but the slope's) is Eᵀ divided by the column sums
        self._E_pinv = np.linalg.pinv(self.E) if self.moving_start else self.E.T / self.E.sum(axis=0)[:, None]
        self.nz = self.E.shape[1]
        b = self.basis
        # ∂y_k/∂z for the point coordinates y_k = (Z Cᵀ N_kᵀ, Z Cᵀ Ṅ_kᵀ, Z Cᵀ N̈_kᵀ), z = vec(Z): (nt, 3 ns, nz)
        self.basis_z = [b.N @ C, b.dN @ C, b.ddN @ C]
        eye = np.eye(self.ns)
        self.My = np.stack([np.vstack([np.kron(m[k][None, :], eye) for m in self.basis_z]) for k in range(self.nt)])
        lo, hi = self.model.limits()
        owner = np.argmax(S, axis=0)  # a DOF of each column (partners share their limits)
        self.lbx, self.ubx = np.tile(lo[owner], C.shape[1]), np.tile(hi[owner], C.shape[1])
        if self.moving_start:  # Δ: bounded by start_bounds
            ns = S.shape[1]
            self.lbx[ns:2 * ns], self.ubx[ns:2 * ns] = -np.inf, np.inf
        moves = self.E.any(axis=1)
        self.lbp, self.ubp = np.where(moves, np.tile(lo, nc), 0.0), np.where(moves, np.tile(hi, nc), 0.0)

    def bounds(self) -> Bounds:
        """The bounds of a lift that starts at rest: the joint limits on z, ``point_bounds`` on the rows."""
        return Bounds(self.lbx, self.ubx, self.lbg, self.ubg)

    def start_bounds(self, posture: np.ndarray, velocity: np.ndarray, measured: list[int], progress: float,
                     duration: float, tolerance: float, rate_tolerance: float,
                     end_posture: np.ndarray | None = None, held: Sequence[int] = (),
                     held_tolerance: float = 0.0) -> Bounds:
        """The bounds of a lift that starts in motion (``moving_start``; ``LiftTask.continuation``): z's first
        column is p_0 = q(0), its second Δ = p_1 − p_0 = q̇(0)·T/Ṅ_1(0) (the clamped spline's start slope,
        T = `duration`). The DOF of `measured` (indices) start at `posture` (rad) and `velocity` (rad/s),
        exactly; the other body DOF within `tolerance` (rad) and `rate_tolerance` (rad/s) of them; the global
        DOF anywhere in their range, at any rate. p_0 and p_1 stay within the joint limits (the convex hull
        keeps q(t) there); a start outside them is moved onto the limit, and its rate cut to what the limit
        leaves. The box has covered the fraction `progress` of its path (the load_progress row at t = 0). With
        `end_posture`, the measured DOF end at its angles (the last column), and the DOF of `held` (indices, not
        measured) keep every control point but p_1 within `held_tolerance` (rad) of the span from their start angle
        to their angle in `end_posture`. In the symmetry mode a column of a left/right pair takes the mean of the
        two."""
        if not self.moving_start:
            raise ValueError("start_bounds needs a problem with moving_start")
        ns, S = self.ns, self.S
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        lo, hi = lbx[:ns].copy(), ubx[:ns].copy()
        mean = S / S.sum(axis=0)
        q0 = np.clip(mean.T @ np.asarray(posture, float), lo, hi)
        slope = duration / self.basis.dN[0, 1]  # Δ per rad/s
        d = np.clip(mean.T @ np.asarray(velocity, float) * slope, lo - q0, hi - q0)
        meas = S[list(measured)].any(axis=0)
        near = S[self.body].any(axis=0) & ~meas
        tol = np.where(meas, 0.0, np.where(near, tolerance, np.inf))
        dtol = np.where(meas, 0.0, np.where(near, rate_tolerance * slope, np.inf))
        lbd, ubd = d - dtol, d + dtol
        # p_0 within its tolerance and the limits, and p_1 = p_0 + Δ within the limits for some Δ of its range
        lbx[:ns] = np.maximum.reduce([lo, q0 - tol, lo - ubd])
        ubx[:ns] = np.minimum.reduce([hi, q0 + tol, hi - lbd])
        lbx[:ns], ubx[:ns] = np.where(meas, q0, lbx[:ns]), np.where(meas, q0, ubx[:ns])
        lbx[ns:2 * ns], ubx[ns:2 * ns] = np.where(meas, d, lbd), np.where(meas, d, ubd)
        if end_posture is not None:
            q_end = np.clip(mean.T @ np.asarray(end_posture, float), lo, hi)
            lbx[-ns:], ubx[-ns:] = np.where(meas, q_end, lbx[-ns:]), np.where(meas, q_end, ubx[-ns:])
            keep = S[list(held)].any(axis=0) & ~meas
            span_lo = np.minimum(q0, q_end) - held_tolerance
            span_hi = np.maximum(q0, q_end) + held_tolerance
            for col in [0, *range(2, self.n_points_free)]:  # the positions p_0, p_2, ..., p_m (not the slope)
                cols = slice(col * ns, (col + 1) * ns)
                lbx[cols] = np.where(keep, np.maximum(lbx[cols], span_lo), lbx[cols])
                ubx[cols] = np.where(keep, np.minimum(ubx[cols], span_hi), ubx[cols])
        lbg, ubg = self.lbg.copy(), self.ubg.copy()
        lbg[self.point_names.index("load_progress")] = ubg[self.point_names.index("load_progress")] = progress
        return Bounds(lbx, ubx, lbg, ubg)

    def free_variables(self, control_points: np.ndarray) -> np.ndarray:
        """z nearest to control points (n_dof × n_control) in the least-squares sense: exact for control points
        of this mode, the symmetrised ones otherwise."""
        return self._E_pinv @ np.asarray(control_points, float).ravel(order="F")

    def control_points(self, z: np.ndarray) -> np.ndarray:
        """Control points (n_dof × n_control) of the NLP variables z."""
        return (self.E @ np.asarray(z).ravel()).reshape(self.n, self.nc, order="F")

    # ---------------------------------------------------------------- the NLP
    def _assemble(self) -> None:
        z = ca.MX.sym("z", self.nz)
        par = ca.MX.sym("par", self.npar)
        f, g = self.objective_and_rows(ca.mtimes(ca.sparsify(ca.DM(self.E)), z), par)
        self.nlp = {"x": z, "p": par, "f": f, "g": g}
        self.f_eval = ca.Function("f", [z, par], [f])
        self.g_eval = ca.Function("g", [z, par], [g])
        self._bounds_and_names()

    def _parameter_symbols(self, par: ca.MX) -> tuple[ca.MX, ca.MX, ca.MX, ca.MX, ca.MX]:
        """Of the NLP parameters `par`: the duration T, the per-point parameters (N_PRM × n_times), the body
        joints' weights, the joint-limit weight and the quadrature weights of the scaled objective."""
        rows = self.parameter_rows
        T = par[rows["duration"]]
        prms = ca.reshape(par[rows["points"]], N_PRM, self.nt)
        quad = ca.DM(self.quadrature).T * T / OBJECTIVE_SCALE
        return T, prms, par[rows["joint_weights"]][self.body], par[rows["joint_limit_weight"]], quad

    def objective_and_rows(self, P: ca.MX, par: ca.MX) -> tuple[ca.MX, ca.MX]:
        """The scaled objective (Eq. (12): weighted squared body torques, with the joint-limit and regularisation
        terms, by the trapezoidal rule on the grid) and the per-point rows of every grid point (``point_names``,
        point after point) of the control points P (n_dof·n_control, column after column) and parameters `par`.
        The NLP takes P = E z; the benchmarks' naive formulation takes P itself."""
        n, nc, nt, nb = self.n, self.nc, self.nt, self.nb
        b = self.basis
        T, prms, wb, c_limit, quad = self._parameter_symbols(par)
        Q = ca.reshape(P, n, nc)
        X = ca.vertcat(ca.mtimes(Q, ca.DM(b.N.T)), ca.mtimes(Q, ca.DM(b.dN.T)) / T, ca.mtimes(Q, ca.DM(b.ddN.T)) / T ** 2)
        OUT = self.F.map(nt, self.mode, self.options.threads)(X, prms)
        tau = OUT[:nb, :]
        qd_body = X[n:2 * n, :][self.body, :]
        PHI = self.F_limit.map(nt)(X[:n, :])[0]
        f = ca.sum2(quad * (ca.sum1(self._objective_weights(tau, wb) * tau ** 2)
                            + self.options.regularization * ca.sum1(qd_body ** 2) + c_limit * PHI))
        return f, ca.vec(OUT)

    @property
    def jac_g(self) -> ca.Function:
        """The constraint Jacobian as a CasADi graph (``nlp_jac_g``: the reference tests check oracle.py with)."""
        return self._reference_derivatives[0]

    @property
    def hess(self) -> ca.Function:
        """The Lagrangian Hessian (module docstring) as a CasADi graph (``nlp_hess_l``, upper triangle: the
        reference tests check oracle.py with)."""
        return self._reference_derivatives[1]

    @cached_property
    def _reference_derivatives(self) -> tuple[ca.Function, ca.Function]:
        """jac_g and hess, built on first use (the solvers use oracle.py; the graphs cost build time and memory)."""
        n, nc, nt, nb, no = self.n, self.nc, self.nt, self.nb, self.n_out
        b = self.basis
        z, par = self.nlp["x"], self.nlp["p"]
        T, PRMS, wb, c_limit, quad = self._parameter_symbols(par)
        E = ca.sparsify(ca.DM(self.E))
        PHI_H = self.F_limit.map(nt)(ca.mtimes(ca.reshape(ca.mtimes(E, z), n, nc), ca.DM(b.N.T)))[2]
        eps = self.options.regularization
        # exact constraint Jacobian: one mapped Jacobian per time point in the point coordinates y, chained through
        # ∂y_k/∂z (the spline basis)
        ns = self.ns
        Z = ca.reshape(z, ns, self.n_points_free)
        Nq, Nd, Ndd = (ca.DM(m.T) for m in self.basis_z)
        Y = ca.vertcat(ca.mtimes(Z, Nq), ca.mtimes(Z, Nd) / T, ca.mtimes(Z, Ndd) / T ** 2)
        OUT_J, J = self.FJ.map(nt, self.mode, self.options.threads)(Y, PRMS)
        eye = np.eye(n)
        bmats, blocks = [], []
        for k in range(nt):
            bq = ca.sparsify(ca.DM(np.kron(b.N[k][None, :], eye)))
            by = [ca.sparsify(ca.DM(self.My[k, j * ns:(j + 1) * ns])) for j in range(3)]
            bmats.append((bq, by))
            Jk = J[:, 3 * ns * k:3 * ns * (k + 1)]
            blocks.append(ca.mtimes(Jk[:, :ns], by[0]) + ca.mtimes(Jk[:, ns:2 * ns], by[1]) / T
                          + ca.mtimes(Jk[:, 2 * ns:], by[2]) / T ** 2)
        jac = ca.vertcat(*blocks)
        jac_g = ca.Function("nlp_jac_g", [z, par], [ca.vec(OUT_J), jac], ["x", "p"], ["g", "jac_g_x"])
        # Hessian of the Lagrangian (module docstring): the joint-limit and regularisation terms in the control
        # points P (then Eᵀ H_P E), the Gauss–Newton and per-point terms in z
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", self.lbg.shape[0])
        W = self._objective_weights(OUT_J[:nb, :], wb)
        sig = ca.reshape(lam_g, no, nt)
        sig = ca.vertcat(sig[:nb, :] + lam_f * 2 * W * OUT_J[:nb, :] * ca.repmat(quad, nb, 1), sig[nb:, :])
        exact = self.options.hessian == "exact"
        HS = self.FH.map(nt, self.mode, self.options.threads)(Y if exact else Y[:ns, :], PRMS, sig)
        H = ca.MX(n * nc, n * nc)
        Hz = ca.MX(self.nz, self.nz)
        for k in range(nt):
            Jw = blocks[k][:nb, :] * ca.repmat(ca.sqrt(W[:, k] * (2 * quad[k])), 1, self.nz)
            Hz = Hz + lam_f * ca.mtimes(Jw.T, Jw)
            bq, by = bmats[k]
            H = H + lam_f * c_limit * quad[k] * ca.mtimes([bq.T, ca.diag(PHI_H[:, k]), bq])
            if exact:
                bk = ca.vertcat(by[0], by[1] / T, by[2] / T ** 2)
                Hz = Hz + ca.mtimes([bk.T, HS[:, 3 * ns * k:3 * ns * (k + 1)], bk])
            else:
                Hz = Hz + ca.mtimes([by[0].T, HS[:, ns * k:ns * (k + 1)], by[0]])
        H = H + lam_f * (2 * eps / (OBJECTIVE_SCALE * T)) * ca.sparsify(ca.DM(self.regularization_matrix()))
        hess = ca.Function("nlp_hess_l", [z, par, lam_f, lam_g], [ca.triu(ca.mtimes([E.T, H, E]) + Hz)],
                           ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
        return jac_g, hess

    def regularization_matrix(self) -> np.ndarray:
        """R with Pᵀ R P = ∫₀¹ Σ_body ṗ_i(s)² ds (trapezoidal rule on the grid, normalised time)."""
        b = self.basis
        body_mask = np.zeros(self.n)
        body_mask[self.body] = 1.0
        return np.kron(sum(self.quadrature[k] * np.outer(b.dN[k], b.dN[k]) for k in range(self.nt)),
                       np.diag(body_mask))

    def support_region(self) -> tuple[float, float, float, float]:
        """ZMP bounds (x_lo, x_hi, y_right, y_left), m: heels to the balls of the feet less the margin, between
        the ankle lines."""
        m, margin = self.model, DEFAULTS["zmp_margin"]
        return (m.landmarks["HEEL"][0] + margin, m.landmarks["MTP"][0] - margin,
                float(self.foot_targets[0][1, 3]), float(self.foot_targets[1][1, 3]))

    def point_bounds(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the kept per-point rows at grid point k."""
        tl, tu = self.model.torque_limits()
        x_lo, x_hi, y_r, y_l = self.support_region()
        grip, pos, ang = (DEFAULTS[k_] for k_ in ("grip_tolerance", "foot_position_tolerance",
                                                  "foot_orientation_tolerance"))
        end = k in (0, self.nt - 1)
        progress = (0.0, 0.0) if k == 0 else (1.0, 1.0) if k == self.nt - 1 else (0.0, 1.0)
        grip = 0.0 if end else grip  # exactly on the box's start and end positions
        foot = np.array([pos, pos, pos, ang, ang, ang] * 2)
        ns = len(self.capsules)
        lb = np.concatenate([tl[self.body], [DEFAULTS["min_vertical_grf"], x_lo, y_r, 0.0], np.full(5, -grip),
                             [progress[0]], -foot, np.zeros(ns), np.zeros(4 * self.human),
                             np.full(int(self.technique != TECHNIQUES[0]), 0.0 if k == 0 else -np.inf)])
        ub = np.concatenate([tu[self.body], [np.inf, x_hi, y_l, np.inf], np.full(5, grip), [progress[1]], foot,
                             np.full(ns, np.inf), np.full(4 * self.human, np.inf),
                             np.full(int(self.technique != TECHNIQUES[0]), np.inf)])
        return lb[self.keep], ub[self.keep]

    def _bounds_and_names(self) -> None:
        nt, no, nb = self.nt, self.n_out, self.nb
        bounds = [self.point_bounds(k) for k in range(nt)]
        self.lbg = np.concatenate([b[0] for b in bounds])
        self.ubg = np.concatenate([b[1] for b in bounds])
        self.g_names = [f"{nm}@t/T={s:.2f}" for s in self.s for nm in self.point_names]
        self.torque_rows = (np.arange(nt)[:, None] * no + np.arange(nb)[None, :]).ravel()

    def _objective_weights(self, tau: ca.MX, wb: ca.MX) -> ca.MX:
        """w_i per body DOF and time (effort), or w_i/τ_limit(τ)² (normalized, limit in the direction of τ)."""
        wmat = ca.repmat(wb, 1, self.nt)
        if self.objective == "effort":
            return wmat
        tl, tu = self.model.torque_limits()
        lim = ca.if_else(tau >= 0, ca.repmat(ca.DM(tu[self.body]), 1, self.nt),
                         ca.repmat(ca.DM(-tl[self.body]), 1, self.nt))
        return wmat / lim ** 2

    # ---------------------------------------------------------------- parameters
    def point_parameters(self, load_mass: float, assist: np.ndarray, start: np.ndarray, end: np.ndarray,
                         grip_width: float, box_size: np.ndarray) -> np.ndarray:
        """Per-time-point parameters (N_PRM × n_times, rows PRM): load, assist rows (6 × n_times), load path,
        grip width, box half sizes."""
        d = np.asarray(end, float) - np.asarray(start, float)
        length = float(np.linalg.norm(d))
        u = d / length
        e1 = np.cross(u, [0.0, 1.0, 0.0] if abs(u[1]) < 0.9 else [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        prm = np.zeros((N_PRM, self.nt))
        for key, value in (("load_mass", load_mass), ("path_start", start), ("across_1", e1), ("across_2", e2),
                           ("along", u / length), ("grip_width", grip_width),
                           ("box_half", np.asarray(box_size, float) / 2)):
            prm[PRM[key]] = np.reshape(value, (-1, 1))
        prm[PRM["assist"]] = assist
        return prm

    @property
    def parameter_rows(self) -> dict[str, slice]:
        """Rows of the NLP parameter vector by name: the duration T (s), the per-point parameters (``PRM`` rows
        of every grid point, point after point), the joint weights w_i (every DOF) and the joint-limit weight c."""
        sizes = {"duration": 1, "points": N_PRM * self.nt, "joint_weights": self.n, "joint_limit_weight": 1}
        ends = np.cumsum(list(sizes.values()))
        return {name: slice(int(end - size), int(end)) for (name, size), end in zip(sizes.items(), ends)}

    @property
    def npar(self) -> int:
        """Length of the NLP parameter vector."""
        return self.parameter_rows["joint_limit_weight"].stop

    def parameters(self, duration: float, prm: np.ndarray, weights: np.ndarray, limit_weight: float) -> np.ndarray:
        """The NLP parameter vector (``parameter_rows``) of a duration (s), per-point parameters (N_PRM × n_times),
        joint weights and a joint-limit weight."""
        par = np.empty(self.npar)
        rows = self.parameter_rows
        par[rows["duration"]] = duration
        par[rows["points"]] = np.asarray(prm, float).ravel(order="F")
        par[rows["joint_weights"]] = weights
        par[rows["joint_limit_weight"]] = limit_weight
        return par


@lru_cache(maxsize=8)
def cached_problem(model: HumanModel, options: ProblemOptions, objective: str, symmetric: bool,
                   human: bool = True, technique: str = TECHNIQUES[0], moving_start: bool = False) -> LiftProblem:
    """Problems are built once per (model, options, objective, symmetry mode, model kind, technique, start at rest
    or in motion) and re-used for every task."""
    return LiftProblem(model, options, objective, symmetric, human, technique, moving_start)

"""The optimal control problem of the chapter (section 4, Eq. (11)-(16)) as a CasADi NLP.

Control points P (n_dof × n_control, 55 × 6 = 330 by default) of the clamped cubic B-splines of Eq. (11),
on a normalised time s = t/T, so one NLP serves every lift duration T. The linear relations below (feet
fixed, static ends) are kept exactly by a change of variables P = E z (LiftProblem._reduction): the NLP's
variables are the free values z (161 by default, instead of 330 control points tied by 157 equality rows).

Objective (Eq. (12)): f = ∫₀ᵀ Σ_i w_i τ_i² dt over the 49 body DOF (trapezoidal rule on the time grid);
"normalized" divides each τ_i by its torque limit in the direction of τ_i.

Constraints on the time grid t_k:
* Eq. (13) joint limits: bounds on the control points (the convex-hull property of B-splines then keeps
  q(t) within the limits at every instant, not only on the grid): bounds on z, and linear rows for the hip
  control points that move with the pelvis.
* Eq. (14) torque limits: τ_L ≤ τ(t_k) ≤ τ_U for the body DOF.
* Eq. (15) hands: at t = 0 and t = T both grips are exactly on the load at its start and end position; in
  between the load moves along the straight line from start to end (the chapter's load "is moving up
  vertically") and the grips keep their separation, both within a tube of hand_path_tolerance
  (data/task_defaults.csv). Exact equalities at every grid point would close a kinematic chain through
  both arms that B-spline profiles can follow only approximately (as for the feet below); the tube keeps
  the problem well posed.
* Eq. (15) feet flat and fixed: the hindfoot frames equal their target pose at t = 0, and the pelvis and
  legs keep a posture that holds them there at every instant: the leg joints and the pelvis translations,
  yaw and roll are constant; the pelvis may pitch about the hip axis, with hip flexion following it
  (Δhip flexion = Δpelvic pitch keeps the thighs still). These are linear relations between control
  points, exact at every instant; a B-spline of a leg joint cannot follow the (non-polynomial) inverse
  kinematics of a moving pelvis, so grid-point foot constraints would hold only at the grid points.
* Eq. (16) ZMP inside the foot support region (heels to the balls of the feet, between the ankle lines,
  with a margin), a ground reaction that pushes (F_z ≥ 0) within a friction cone.
* Static start and end: q̇ = 0 at both ends (p_0 = p_1 and p_{m-1} = p_m).

Derivatives: exact first derivatives by automatic differentiation of the SX dynamics, one Jacobian per
time point, mapped over the grid. Hessian of the Lagrangian ("quasi-static", default): Gauss–Newton for
the objective (2 Jᵀ W J, the objective being a sum of squares) plus the exact curvature of every
per-point output at q̇ = q̈ = 0 (gravity, load, assist, contact and the hand constraints, weighted by
the objective residuals and the multipliers) and of the foot constraints, with the torque Jacobian of
the Gauss–Newton term evaluated every ``gauss_newton_period`` iterates (the torque rows are 92 % of the
per-point Jacobian's cost); "exact" uses the full second derivatives of the per-point outputs (~200 ms per
iteration against 20–40 ms, converges quadratically and ends 1-3 % lower in effort: README, Solver
performance).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from .body_model import HumanModel
from .dynamics import standing_dynamics
from .kinematics import foot_frames, hand_points, recursion
from .splines import SplineBasis, basis
from .tasks import DEFAULTS

HESSIANS = ("quasi-static", "exact")
OBJECTIVE_SCALE = 1e4  # N²·m²·s: keeps the scaled objective O(1)
# per-time-point parameters: load mass, hip and knee constant moments, hip and knee stiffness and neutral
# angles, load path start s (3), two unit vectors across the path e1, e2 (3 + 3), path direction / length
# (3), grip width
N_PRM = 20
N_HAND = 6  # per-point hand rows: two across the path, three for the grip separation, progress along the path


@dataclass(frozen=True)
class ProblemOptions:
    """Discretisation and derivative options: control points per DOF, time-grid points, threads, Hessian, and
    the weight ε (N²·m²·s²) of a velocity regularisation ε ∫ Σ q̇_i² dt over the body DOF. The regularisation
    removes the flat directions of the effort (rotations about vertical axes, such as forearm pronation or neck
    rotation, cost almost no torque and would otherwise wander); at ε = 1 it is ~10⁻⁴ of the effort. The
    reported objective values exclude it. ``gauss_newton_period`` n: with the quasi-static Hessian, the torque
    Jacobian of its Gauss–Newton term is evaluated at every n-th iterate and kept in between (oracle.py; 1: at
    every iterate); the gradient and the constraint Jacobian are exact at every iterate."""

    n_control: int = 6
    n_times: int = 11
    threads: int = 2
    hessian: str = "quasi-static"
    regularization: float = 1.0
    gauss_newton_period: int = 3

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


def _orientation_error(r: ca.SX, r0: np.ndarray) -> ca.SX:
    """vee(R0ᵀR − RᵀR0)/2: zero when the frame has its target orientation."""
    e = ca.mtimes(ca.DM(r0).T, r)
    return 0.5 * ca.vertcat(e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1])


class LiftProblem:
    """The NLP for one body model and discretisation; task data (load, path, assist, duration, weights) are
    parameters, so the problem is built once and re-solved for any task of the same subject."""

    def __init__(self, model: HumanModel, options: ProblemOptions = ProblemOptions(), objective: str = "effort"):
        options.validate()
        self.model, self.options, self.objective = model, options, objective
        n, nc, nt = model.ndof, options.n_control, options.n_times
        self.n, self.nc, self.nt = n, nc, nt
        self.s = np.linspace(0.0, 1.0, nt)
        self.basis: SplineBasis = basis(nc, 1.0, self.s)
        h = np.diff(self.s)
        self.quadrature = np.concatenate([[h[0] / 2], (h[:-1] + h[1:]) / 2, [h[-1] / 2]])
        self.body = np.array(model.body_dofs)
        self.idx = {name: model.dof_index(name) for name in model.dof_names}
        self.mode = "thread" if options.threads > 1 else "serial"
        self._point_functions()
        self._feet_function()
        self._assemble()

    # ---------------------------------------------------------------- per-time-point outputs
    def _point_functions(self) -> None:
        n = self.n
        x = ca.SX.sym("x", 3 * n)
        prm = ca.SX.sym("prm", N_PRM)
        q = x[:n]
        out = self._point_outputs(q, x[n:2 * n], x[2 * n:], prm)
        self.n_out = out.shape[0]
        self.F = ca.Function("point", [x, prm], [out])
        self.FJ = ca.Function("point_jac", [x, prm], [out, ca.jacobian(out, x)])
        # the same outputs with the Jacobian of the rows but the torques, and the gradient of the point's effort
        # Σ w τ² (w = w_pos where τ ≥ 0, else w_neg): a sixth of FJ's instructions (oracle.py)
        nb = len(self.body)
        w_pos, w_neg = ca.SX.sym("w_pos", nb), ca.SX.sym("w_neg", nb)
        tau = out[:nb]
        effort = ca.dot(ca.if_else(tau >= 0, w_pos, w_neg), tau ** 2)
        self.F_lite = ca.Function("point_lite", [x, prm, w_pos, w_neg],
                                  [out, ca.jacobian(out[nb:], x), ca.gradient(effort, x)])
        sigma = ca.SX.sym("sigma", self.n_out)
        static = self._point_outputs(q, ca.SX.zeros(n), ca.SX.zeros(n), prm)
        self.F_static = ca.Function("point_static", [q, prm], [static])
        self.F_hands = ca.Function("point_hands", [q, prm], [self._hand_rows(recursion(self.model, q), prm)])
        if self.options.hessian == "exact":
            self.FH = ca.Function("point_hess", [x, prm, sigma], [ca.hessian(ca.dot(sigma, out), x)[0]])
        else:
            self.FH = ca.Function("point_static_hess", [q, prm, sigma], [ca.hessian(ca.dot(sigma, static), q)[0]])

    def _point_outputs(self, q: ca.SX, qd: ca.SX, qdd: ca.SX, prm: ca.SX) -> ca.SX:
        """Body-DOF torques (Eq. (10)), vertical ground reaction, ZMP, friction-cone margin and hand rows."""
        m = self.model
        fr = recursion(m, q, qd, qdd)
        tau, contact = standing_dynamics(m, fr, prm[0], self.assist_moments(q, prm))
        f = contact.total_force
        mu = DEFAULTS["friction_coefficient"]
        weight = m.total_mass * -m.gravity[2]
        friction = ((mu * f[2]) ** 2 - f[0] ** 2 - f[1] ** 2) / weight
        return ca.vertcat(tau[self.body], f[2], contact.zmp, friction, self._hand_rows(fr, prm))

    def _hand_rows(self, fr, prm: ca.SX) -> ca.SX:
        """Grips on the load path (two rows across it), grip separation (3) and progress along the path (0 → 1)."""
        rh, lh = hand_points(self.model, fr)
        rel = (rh + lh) / 2 - prm[7:10]
        return ca.vertcat(ca.dot(prm[10:13], rel), ca.dot(prm[13:16], rel),
                          lh - rh - ca.vertcat(0, prm[19], 0), ca.dot(prm[16:19], rel))

    def assist_moments(self, q: ca.SX, prm: ca.SX) -> ca.SX:
        """Extension moments (N·m) at right/left hip and knee: constant part + stiffness·(flexion − neutral)."""
        out = [prm[1] + prm[3] * (q[self.idx[s + "hip_flexion"]] - prm[5]) for s in ("right_", "left_")]
        out += [prm[2] + prm[4] * (q[self.idx[s + "knee_flexion"]] - prm[6]) for s in ("right_", "left_")]
        return ca.vertcat(*out)

    # ---------------------------------------------------------------- feet
    def _feet_function(self) -> None:
        m = self.model
        q = ca.SX.sym("q", self.n)
        rf, lf = foot_frames(m, recursion(m, q))
        self.foot_targets = [m._frames0[m.segment_dof(s + "_hindfoot")] for s in ("right", "left")]
        feet = ca.vertcat(*[ca.vertcat(f[:3, 3] - t[:3, 3], _orientation_error(f[:3, :3], t[:3, :3]))
                            for f, t in zip((rf, lf), self.foot_targets)])
        lam = ca.SX.sym("lam", 12)
        self.K_feet = ca.Function("feet", [q], [feet])
        self.JK_feet = ca.Function("feet_jac", [q], [ca.jacobian(feet, q)])
        self.HK_feet = ca.Function("feet_hess", [q, lam], [ca.hessian(ca.dot(lam, feet), q)[0]])

    # ---------------------------------------------------------------- linear relations
    def static_dofs(self) -> list[int]:
        """DOF held constant to keep the feet fixed (pelvis translations, yaw, roll; leg joints but hip flexion)."""
        out = [self.idx[k] for k in ("global_tx", "global_ty", "global_tz", "global_yaw", "global_roll")]
        for side in ("right_", "left_"):
            out += [self.idx[side + k] for k in ("hip_adduction", "hip_rotation", "knee_flexion",
                                                 "ankle_dorsiflexion", "ankle_inversion")]
        return out

    def _reduction(self) -> None:
        """P = E z: the control points as a linear map of the NLP variables z, which keeps the feet's linear
        relations and the static ends exact (module docstring): a held DOF has one value for all its control
        points, hip flexion moves with pelvic pitch, every other DOF has p_0 = p_1 and p_{m-1} = p_m, and toe
        flexion is zero. z takes the joint limits of its DOF as bounds; the hip control points that move with the
        pelvis get their limits as linear rows C z."""
        n, nc = self.n, self.nc
        static = set(self.static_dofs())
        toes = {self.idx["right_toe_flexion"], self.idx["left_toe_flexion"]}
        hips = [self.idx["right_hip_flexion"], self.idx["left_hip_flexion"]]
        pitch = self.idx["global_pitch"]
        col: dict[tuple[int, int], int] = {}
        owner: list[int] = []
        for i in range(n):
            if i in toes:
                continue
            groups = ([range(nc)] if i in static or i in hips
                      else [(0, 1), *[(j,) for j in range(2, nc - 2)], (nc - 2, nc - 1)])
            for js in groups:
                col.update({(i, j): len(owner) for j in js})
                owner.append(i)
        E = np.zeros((n * nc, len(owner)))
        for (i, j), c in col.items():
            E[i + n * j, c] = 1.0
        for h in hips:
            for j in range(1, nc):
                E[h + n * j, col[pitch, j]] += 1.0
                E[h + n * j, col[pitch, 0]] -= 1.0
        lo, hi = self.model.limits()
        self.E, self.nz = E, E.shape[1]
        single = np.count_nonzero(E, axis=1) == 1
        self._z_rows = np.array([np.flatnonzero(single & (E[:, c] == 1.0))[0] for c in range(self.nz)])
        self.lbx, self.ubx = lo[owner], hi[owner]
        self.lbp = np.where(E.any(axis=1), np.tile(lo, nc), 0.0)
        self.ubp = np.where(E.any(axis=1), np.tile(hi, nc), 0.0)
        rows = [h + n * j for j in range(nc) for h in hips if np.count_nonzero(E[h + n * j]) > 1]
        self.C, self.C_lo, self.C_hi = E[rows], self.lbp[rows], self.ubp[rows]
        self.C_names = [f"joint limit of {self.model.dofs[r % n].name} (moving with the pelvis), p{r // n}"
                        for r in rows]

    def free_variables(self, control_points: np.ndarray) -> np.ndarray:
        """z of control points (n_dof × n_control) that satisfy the relations of _reduction (each z is one of
        the control points it sets)."""
        return np.asarray(control_points, float).ravel(order="F")[self._z_rows]

    def control_points(self, z: np.ndarray) -> np.ndarray:
        """Control points (n_dof × n_control) of the NLP variables z."""
        return (self.E @ np.asarray(z).ravel()).reshape(self.n, self.nc, order="F")

    # ---------------------------------------------------------------- the NLP
    def _assemble(self) -> None:
        n, nc, nt = self.n, self.nc, self.nt
        b = self.basis
        self._reduction()
        z = ca.MX.sym("z", self.nz)
        E = ca.sparsify(ca.DM(self.E))
        Cz = ca.mtimes(ca.sparsify(ca.DM(self.C)), z)
        P = ca.mtimes(E, z)
        self.npar = 1 + N_PRM * nt + n
        par = ca.MX.sym("par", self.npar)
        T = par[0]
        PRM = ca.reshape(par[1:1 + N_PRM * nt], N_PRM, nt)
        wb = par[1 + N_PRM * nt:][self.body]
        Q = ca.reshape(P, n, nc)
        X = ca.vertcat(ca.mtimes(Q, ca.DM(b.N.T)), ca.mtimes(Q, ca.DM(b.dN.T)) / T, ca.mtimes(Q, ca.DM(b.ddN.T)) / T ** 2)
        nb, no = len(self.body), self.n_out
        OUT = self.F.map(nt, self.mode, self.options.threads)(X, PRM)
        quad = ca.DM(self.quadrature).T * T / OBJECTIVE_SCALE
        tau = OUT[:nb, :]
        qd_body = X[n:2 * n, :][self.body, :]
        eps = self.options.regularization
        f = ca.sum2(quad * (ca.sum1(self._objective_weights(tau, wb) * tau ** 2) + eps * ca.sum1(qd_body ** 2)))
        feet = self.K_feet(Q[:, 0])
        self.nlp = {"x": z, "p": par, "f": f, "g": ca.vertcat(ca.vec(OUT), feet, Cz)}
        self.f_eval = ca.Function("f", [z, par], [f])
        self.g_eval = ca.Function("g", [z, par], [self.nlp["g"]])
        self._bounds_and_names()
        # exact constraint Jacobian: one mapped Jacobian per time point, chained through the spline basis and E
        OUT_J, J = self.FJ.map(nt, self.mode, self.options.threads)(X, PRM)
        eye = np.eye(n)
        bmats, blocks = [], []
        for k in range(nt):
            bq, bd, bdd = (ca.sparsify(ca.DM(np.kron(mat[k][None, :], eye))) for mat in (b.N, b.dN, b.ddN))
            bmats.append((bq, bd, bdd))
            Jk = J[:, 3 * n * k:3 * n * (k + 1)]
            blocks.append(ca.mtimes(Jk[:, :n], bq) + ca.mtimes(Jk[:, n:2 * n], bd) / T
                          + ca.mtimes(Jk[:, 2 * n:], bdd) / T ** 2)
        first = ca.sparsify(ca.DM(np.kron(np.eye(nc)[[0]], eye)))
        jac = ca.vertcat(ca.mtimes(ca.vertcat(*blocks, ca.mtimes(self.JK_feet(Q[:, 0]), first)), E),
                         ca.sparsify(ca.DM(self.C)))
        g_j = ca.vertcat(ca.vec(OUT_J), feet, Cz)
        self.jac_g = ca.Function("nlp_jac_g", [z, par], [g_j, jac], ["x", "p"], ["g", "jac_g_x"])
        # Hessian of the Lagrangian (module docstring), in the control points P, then Eᵀ H E
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", self.lbg.shape[0])
        W = self._objective_weights(OUT_J[:nb, :], wb)
        sig = ca.reshape(lam_g[:no * nt], no, nt)
        sig = ca.vertcat(sig[:nb, :] + lam_f * 2 * W * OUT_J[:nb, :] * ca.repmat(quad, nb, 1), sig[nb:, :])
        exact = self.options.hessian == "exact"
        HS = self.FH.map(nt, self.mode, self.options.threads)(X if exact else X[:n, :], PRM, sig)
        H = ca.MX(n * nc, n * nc)
        for k in range(nt):
            Jw = blocks[k][:nb, :] * ca.repmat(ca.sqrt(W[:, k] * (2 * quad[k])), 1, n * nc)
            H = H + lam_f * ca.mtimes(Jw.T, Jw)
            bq, bd, bdd = bmats[k]
            if exact:
                bk = ca.vertcat(bq, bd / T, bdd / T ** 2)
                H = H + ca.mtimes([bk.T, HS[:, 3 * n * k:3 * n * (k + 1)], bk])
            else:
                H = H + ca.mtimes([bq.T, HS[:, n * k:n * (k + 1)], bq])
        H = H + ca.mtimes([first.T, self.HK_feet(Q[:, 0], lam_g[no * nt:no * nt + 12]), first])
        H = H + lam_f * (2 * eps / (OBJECTIVE_SCALE * T)) * ca.sparsify(ca.DM(self.regularization_matrix()))
        self.hess = ca.Function("nlp_hess_l", [z, par, lam_f, lam_g], [ca.triu(ca.mtimes([E.T, H, E]))],
                                ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])

    def regularization_matrix(self) -> np.ndarray:
        """R with Pᵀ R P = ∫₀¹ Σ_body ṗ_i(s)² ds (trapezoidal rule on the grid, normalised time)."""
        b = self.basis
        body_mask = np.zeros(self.n)
        body_mask[self.body] = 1.0
        return np.kron(sum(self.quadrature[k] * np.outer(b.dN[k], b.dN[k]) for k in range(self.nt)),
                       np.diag(body_mask))

    def _bounds_and_names(self) -> None:
        m, nt = self.model, self.nt
        tl, tu = m.torque_limits()
        margin = DEFAULTS["zmp_margin"]
        x_lo, x_hi = m.landmarks["HEEL"][0] + margin, m.landmarks["MTP"][0] - margin
        y_r, y_l = (self.foot_targets[0][1, 3], self.foot_targets[1][1, 3])
        self.support = (x_lo, x_hi, y_r, y_l)
        lbs, ubs = [], []
        tube = DEFAULTS["hand_path_tolerance"]
        for k in range(nt):
            end = k in (0, nt - 1)
            progress = (0.0, 0.0) if k == 0 else (1.0, 1.0) if k == nt - 1 else (0.0, 1.0)
            hand = np.zeros(N_HAND - 1) if end else np.full(N_HAND - 1, tube)
            lbs.append(np.concatenate([tl[self.body], [DEFAULTS["min_vertical_grf"], x_lo, y_r, 0.0], -hand,
                                       [progress[0]]]))
            ubs.append(np.concatenate([tu[self.body], [np.inf, x_hi, y_l, np.inf], hand, [progress[1]]]))
        self.lbg = np.concatenate([*lbs, np.zeros(12), self.C_lo])
        self.ubg = np.concatenate([*ubs, np.zeros(12), self.C_hi])
        pt_names = [f"torque {m.dofs[i].name}" for i in self.body] + [
            "vertical ground reaction", "zmp x", "zmp y", "friction cone", "grips off the load path (1)",
            "grips off the load path (2)", "grip separation x", "grip separation y", "grip separation z",
            "load progress along its path"]
        self.g_names = [f"{nm} @ t/T={s:.3f}" for s in self.s for nm in pt_names]
        self.g_names += [f"{ft} foot {c} @ start" for ft in ("right", "left") for c in
                         ("x", "y", "z", "roll", "pitch", "yaw")]
        self.g_names += self.C_names
        nb, no = len(self.body), self.n_out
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
                         grip_width: float) -> np.ndarray:
        """Per-time-point parameters (N_PRM × n_times): load, assist rows (6 × n_times), load path, grip width."""
        d = np.asarray(end, float) - np.asarray(start, float)
        length = float(np.linalg.norm(d))
        u = d / length
        e1 = np.cross(u, [0.0, 1.0, 0.0] if abs(u[1]) < 0.9 else [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        prm = np.zeros((N_PRM, self.nt))
        prm[0] = load_mass
        prm[1:7] = assist
        prm[7:10] = np.asarray(start, float)[:, None]
        prm[10:13] = e1[:, None]
        prm[13:16] = e2[:, None]
        prm[16:19] = (u / length)[:, None]
        prm[19] = grip_width
        return prm

    def parameters(self, duration: float, prm: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """NLP parameter vector: duration, per-time-point parameters, joint weights."""
        return np.concatenate([[duration], prm.ravel(order="F"), weights])


@lru_cache(maxsize=8)
def cached_problem(model: HumanModel, options: ProblemOptions, objective: str) -> LiftProblem:
    """Problems are built once per (model, options, objective) and re-used for every task."""
    return LiftProblem(model, options, objective)

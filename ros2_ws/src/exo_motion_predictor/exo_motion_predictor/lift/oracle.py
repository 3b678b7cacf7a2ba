"""Derivative oracle of the lift NLP: objective gradient, constraint Jacobian and Lagrangian Hessian.

One mapped evaluation of the per-time-point outputs and their Jacobian (problem.LiftProblem.FJ, w.r.t. the
point's free coordinates y) serves the gradient, the Jacobian and the Hessian at the same iterate (the
solver asks for them separately); the chain rule through the B-spline basis (∂y_k/∂z, ``LiftProblem.My``)
and the Gauss–Newton products run in NumPy (BLAS). The formulas are those of problem.py's module
docstring; problem.py also keeps them as a CasADi graph (``LiftProblem.hess``/``jac_g``), which tests use
to check this oracle. The callbacks may expose a subset of the constraint rows (the NLP without the
torque-limit rows, see solve.py); the Jacobian's sparsity is the structural one of the per-point Jacobian
chained through the spline basis.

The torque rows are most of the per-point Jacobian's instructions, and without the torque-limit rows only
the Gauss–Newton term of the quasi-static Hessian needs them. So that term's torque Jacobian is evaluated
at the first iterate and then every ``gauss_newton_period``-th (ProblemOptions) and kept in between; the
other iterates use LiftProblem.F_lite (the other rows' Jacobian and the objective gradient by reverse
mode, fewer instructions): the gradient, the constraints and their Jacobian stay exact at every iterate,
only the Hessian approximation lags (docs/design-log.md, for what that saves). Callbacks with the
torque rows, and the exact Hessian, evaluate the full Jacobian at every iterate. ``reset`` (at the start
of each solve) makes the next iterate a full evaluation, so a solve does not depend on earlier ones.

The solvers' objective and constraint values come from here too (``values``: the outputs F alone, mapped over
the grid), so a trial point of the line search costs one evaluation of F, not the NLP's graph twice.
The per-point functions are machine code where ``ProblemOptions.compiled`` allows and the cache has them
(compiled.py; their graphs are then not built), else they run in CasADi's virtual machine: the same values bit
for bit (the virtual machine is the tested reference).
"""

from __future__ import annotations

from functools import partial
from typing import Callable, Sequence

import casadi as ca
import numpy as np

from .compiled import compile_functions
from .problem import N_PRM, OBJECTIVE_SCALE, LiftProblem
from .similarity import reference_problem, subject_functions


POINT_FUNCTIONS = ("F", "FJ", "F_lite", "FH")
"""The LiftProblem functions Oracle evaluates: the outputs, with their Jacobian, the lighter Jacobian, the Hessian."""
PATH_FUNCTIONS = ("F_kinematic", "FKJ", "FKH")
"""Those PathOracle evaluates: the kinematic rows, their Jacobian and their Hessian w.r.t. q."""


class Oracle:
    """The last iterate's objective, constraints and their derivatives in the NLP variables z; ``callbacks``
    gives the CasADi functions the solvers call; ``machine_code`` names the functions of POINT_FUNCTIONS that
    run compiled."""

    def __init__(self, problem: LiftProblem) -> None:
        p = problem
        self.p = p
        fns, (self.fv, self.fj, self.fl, self.fh), self.machine_code = _mapped(p, POINT_FUNCTIONS)
        self.period = 1 if p.options.hessian == "exact" else p.options.gauss_newton_period
        self.nz, self.npar, self.ng, self.torque_rows = p.nz, p.npar, p.lbg.size, p.torque_rows
        self.par_rows = p.parameter_rows
        # the effort weight w_i is divided by these where τ_i ≥ 0 and where τ_i < 0 (the normalized objective's
        # squared torque limits)
        if p.objective == "effort":
            self.limits2 = (np.ones(len(p.body)), np.ones(len(p.body)))
        else:
            tl, tu = p.model.torque_limits()
            self.limits2 = (tu[p.body] ** 2, tl[p.body] ** 2)
        self.reset()
        self.chain = _SplineChain(p)
        self.reg0 = p.E.T @ p.regularization_matrix() @ p.E
        self.limit = _Buffered(p.F_limit.map(p.nt))
        sj = np.asarray(ca.DM(fns[1].sparsity_out(1), 1.0).full()) != 0  # FJ's, of its graph or its machine code
        self.pattern = np.vstack([(sj.astype(float) @ (p.My[k] != 0)) > 0 for k in range(p.nt)])

    def reset(self) -> None:
        """Forget the last iterate: the next evaluation is a full one."""
        self.key: bytes | None = None
        self.value_key: bytes | None = None
        self.evaluations = 0
        self.full = False
        self.gauss_newton: tuple[bytes, np.ndarray] | None = None

    def update(self, x: np.ndarray, par: np.ndarray, torque_rows: bool = False) -> None:
        """Evaluate at iterate x (once per iterate): fully (with the torque rows' Jacobian) at the first iterate
        after ``reset``, every ``period``-th one and whenever ``torque_rows`` are asked for; else with F_lite."""
        key = x.tobytes() + par.tobytes()
        if key == self.key and (self.full or not torque_rows):
            return
        if key != self.key:
            self.evaluations += 1
        full = torque_rows or (self.evaluations - 1) % self.period == 0
        p = self.p
        ns, nt, no, nb = p.ns, p.nt, p.n_out, p.nb
        T, prm, c_limit, quad, w_pos, w_neg = self._task(par)
        X = self._states(x, T)
        Z = np.asarray(x, float).reshape(ns, p.n_points_free, order="F")
        Y = np.vstack([Z @ m.T * f for m, f in zip(p.basis_z, (1.0, 1.0 / T, 1.0 / T ** 2))])
        scale = np.repeat([1.0, 1.0 / T, 1.0 / T ** 2], ns)
        if full:
            out, jac = self.fj(Y, prm)
            J = jac.reshape(no, 3 * ns, nt, order="F").transpose(2, 0, 1) * scale  # w.r.t. (y, ẏ·T, ÿ·T²)
            JZ = self.chain.jacobian(J)  # (nt, no, nz)
            self.J_tau = J[:, :nb, :]
            self.gauss_newton = None
        else:
            out, jac, grad = self.fl(Y, prm, w_pos * quad, w_neg * quad)
            J = jac.reshape(no - nb, 3 * ns, nt, order="F").transpose(2, 0, 1) * scale
            # the torque rows are not evaluated: NaN, so that a reader who needs them fails loudly
            JZ = np.concatenate([np.full((nt, nb, p.nz), np.nan), self.chain.jacobian(J)], axis=1)
        out = out.copy()
        tau = out[:nb, :]
        self.f, W, phi_g, phi_h = self._objective(tau, X, quad, w_pos, w_neg, c_limit)
        reg = (2 * p.options.regularization / (OBJECTIVE_SCALE * T)) * self.reg0
        limit_grad = self.chain.gradient((c_limit * quad * phi_g).T @ p.S)
        if full:
            self.grad = np.einsum("ko,koz->z", (2 * W * tau * quad).T, JZ[:, :nb, :]) + reg @ x + limit_grad
        else:
            self.grad = self.chain.gradient(grad.reshape(3 * ns, nt, order="F").T * scale) + reg @ x + limit_grad
        self.g = out.ravel(order="F")
        self.jac = JZ.reshape(nt * no, p.nz)
        self.key, self.full, self.Y, self.prm, self.W, self.quad, self.reg = key, full, Y, prm, W, quad, reg
        self.T, self.tau, self.limit_h = T, tau, c_limit * quad * phi_h

    def values(self, x: np.ndarray, par: np.ndarray) -> tuple[float, np.ndarray]:
        """Objective and constraints at x (a trial point of the line search, or an iterate) from the outputs F
        alone, without derivatives; the last iterate's when x is that iterate."""
        key = x.tobytes() + par.tobytes()
        if key == self.key:
            return self.f, self.g
        if key != self.value_key:
            T, prm, c_limit, quad, w_pos, w_neg = self._task(par)
            X = self._states(x, T)
            out = self.fv(X, prm)[0]
            f = self._objective(out[:self.p.nb, :], X, quad, w_pos, w_neg, c_limit)[0]
            self.value_key, self.value = key, (f, out.ravel(order="F"))
        return self.value

    def _task(self, par: np.ndarray) -> tuple[float, np.ndarray, float, np.ndarray, np.ndarray, np.ndarray]:
        """Duration T, per-point parameters, joint-limit weight, quadrature weights ∫dt/OBJECTIVE_SCALE and the
        effort weights where τ ≥ 0 and where τ < 0 (n_body × n_times) of the NLP parameters `par`."""
        p, rows = self.p, self.par_rows
        T = float(par[rows["duration"]][0])
        # a copy: par may be a view of the solver's buffer, which is gone when the Hessian is asked for
        prm = par[rows["points"]].reshape(N_PRM, p.nt, order="F").copy()
        w = par[rows["joint_weights"]][p.body]
        w_pos, w_neg = (np.repeat((w / lim2)[:, None], p.nt, axis=1) for lim2 in self.limits2)
        return (T, prm, float(par[rows["joint_limit_weight"]][0]), p.quadrature * T / OBJECTIVE_SCALE,
                w_pos, w_neg)

    def _states(self, x: np.ndarray, T: float) -> np.ndarray:
        """(q, q̇, q̈) at every grid point (3 n × n_times) of the NLP variables x (Eq. 11)."""
        Q, b = self.p.control_points(x), self.p.basis
        return np.vstack([Q @ b.N.T, Q @ b.dN.T / T, Q @ b.ddN.T / T ** 2])

    def _objective(self, tau: np.ndarray, X: np.ndarray, quad: np.ndarray, w_pos: np.ndarray, w_neg: np.ndarray,
                   c_limit: float) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """The objective (problem.py's f) of the torques and states; also the weights W of each torque and the
        joint-limit term's gradient and Hessian diagonal w.r.t. q at every grid point."""
        p = self.p
        n = p.n
        W = np.where(tau >= 0, w_pos, w_neg)
        qd_body = X[n:2 * n][p.body]
        phi, phi_g, phi_h = self.limit(X[:n])
        f = float(np.sum(quad * ((W * tau ** 2).sum(axis=0) + p.options.regularization * (qd_body ** 2).sum(axis=0)
                                 + c_limit * phi.ravel())))
        return f, W, phi_g, phi_h

    def hessian(self, lam_f: float, lam_g: np.ndarray) -> np.ndarray:
        p = self.p
        ns, nt, no, nb = p.ns, p.nt, p.n_out, p.nb
        H = lam_f * (self._gauss_newton() + self.reg)
        sig = lam_g.reshape(no, nt, order="F").copy()
        sig[:nb, :] += lam_f * 2 * self.W * self.tau * self.quad
        if p.options.hessian == "exact":
            hs = self.fh(self.Y, self.prm, sig)[0].reshape(3 * ns, 3 * ns, nt, order="F").transpose(2, 0, 1)
            scale = np.repeat([1.0, 1.0 / self.T, 1.0 / self.T ** 2], ns)
            hs = hs * scale[None, :, None] * scale[None, None, :]
        else:
            hs = self.fh(self.Y[:ns], self.prm, sig)[0].reshape(ns, ns, nt, order="F").transpose(2, 0, 1)
        H += self.chain.hessian(hs)
        H += lam_f * self.chain.hessian((p.S.T[None, :, :] * self.limit_h.T[:, None, :]) @ p.S)  # Sᵀ diag(h_k) S
        return H

    def _gauss_newton(self) -> np.ndarray:
        """Σ_k (∂τ_k/∂z)ᵀ diag(2 W_k ∫dt) ∂τ_k/∂z, kept while the torque Jacobian and the weights are those it was
        made of (between full evaluations, ``gauss_newton_period``)."""
        w = (2 * self.W * self.quad).T  # (nt, nb)
        key = w.tobytes()
        if self.gauss_newton is None or self.gauss_newton[0] != key:
            G = np.matmul(self.J_tau.transpose(0, 2, 1) * w[:, None, :], self.J_tau)  # (nt, 3 ns, 3 ns)
            self.gauss_newton = (key, self.chain.hessian(G))
        return self.gauss_newton[1]

    def callbacks(self, rows: np.ndarray | None = None) -> dict[str, ca.Callback]:
        """fg (the values f and g), grad_f, jac_g and hess_lag (upper triangle, for IPOPT) and hess_full (the
        symmetric matrix, for sqpmethod) for the constraint rows `rows` (default: all), sharing this oracle's
        evaluations."""
        return _callbacks(self, rows)


def _callbacks(cache: "Oracle | PathOracle", rows: np.ndarray | None) -> dict[str, ca.Callback]:
    rows = np.arange(cache.ng) if rows is None else np.asarray(rows)
    return {"fg": _Oracle("nlp_fg", cache, "fg", rows),
            "grad_f": _Oracle("nlp_grad_f", cache, "grad", rows), "jac_g": _Oracle("nlp_jac_g", cache, "jac", rows),
            "hess_lag": _Oracle("nlp_hess_l", cache, "hess", rows),
            "hess_full": _Oracle("nlp_hess_l", cache, "hess", rows, False)}


class PathOracle:
    """Derivatives of the initial guess's path projection (solve._path_solver): min |E z − P0|² subject to the
    kinematic rows (hands, feet, clearance: functions of q only) at every grid point. As in Oracle, the rows
    and their Jacobian and Hessian w.r.t. q are per-point functions mapped over the grid, chained through the
    spline basis and E in NumPy: gradient 2 Eᵀ(E z − P0), Jacobian (∂kin_k/∂q) N_k E, Hessian 2 λ_f EᵀE
    + Σ_k (N_k E)ᵀ ∂²(σ_k·kin_k)/∂q² (N_k E). Parameters: P0 (n·n_control), then the per-point
    parameters."""

    def __init__(self, problem: LiftProblem) -> None:
        p = problem
        self.p = p
        n, nt = p.n, p.nt
        fns, (self.fv, self.fj, self.fh), self.machine_code = _mapped(p, PATH_FUNCTIONS)
        self.nk = p.kinematic_rows.size
        self.nz, self.npar, self.ng, self.torque_rows = p.nz, n * p.nc + N_PRM * nt, self.nk * nt, np.zeros(0, int)
        self.chain = _SplineChain(p)
        self.EtE2 = 2 * p.E.T @ p.E
        sj = np.asarray(ca.DM(fns[1].sparsity_out(1), 1.0).full()) != 0  # FKJ's
        Mq = p.My[:, :p.ns, :]  # ∂q_k/∂z = (∂y_k/∂z) through S: the same non-zero columns
        self.pattern = np.vstack([(sj.astype(float) @ (p.S != 0) @ (Mq[k] != 0)) > 0 for k in range(nt)])
        self.key: bytes | None = None

    def values(self, x: np.ndarray, par: np.ndarray) -> tuple[float, np.ndarray]:
        """Objective and constraints at x (as Oracle.values)."""
        if x.tobytes() + par.tobytes() != self.key:
            n, nt = self.p.n, self.p.nt
            npts = n * self.p.nc
            r = self.p.E @ x - par[:npts]
            out = self.fv(self.p.control_points(x) @ self.p.basis.N.T, par[npts:].reshape(N_PRM, nt, order="F"))[0]
            return float(r @ r), out.ravel(order="F")
        return self.f, self.g

    def update(self, x: np.ndarray, par: np.ndarray, torque_rows: bool = False) -> None:
        """Evaluate at iterate x (once per iterate; ``torque_rows`` is Oracle's, unused here)."""
        key = x.tobytes() + par.tobytes()
        if key == self.key:
            return
        p = self.p
        n, nt, nk = p.n, p.nt, self.nk
        npts = n * p.nc
        r = p.E @ x - par[:npts]
        self.prm = par[npts:].reshape(N_PRM, nt, order="F").copy()
        self.Xq = p.control_points(x) @ p.basis.N.T
        out, jac = self.fj(self.Xq, self.prm)
        self.f = float(r @ r)
        self.grad = 2 * (p.E.T @ r)
        self.g = out.ravel(order="F")
        J = jac.reshape(nk, n, nt, order="F").transpose(2, 0, 1)
        self.jac = self.chain.jacobian(J @ p.S).reshape(nt * nk, p.nz)
        self.key = key

    def hessian(self, lam_f: float, lam_g: np.ndarray) -> np.ndarray:
        p = self.p
        hs = self.fh(self.Xq, self.prm, lam_g.reshape(self.nk, p.nt, order="F"))[0]
        hs = hs.reshape(p.n, p.n, p.nt, order="F").transpose(2, 0, 1)
        return lam_f * self.EtE2 + self.chain.hessian(p.S.T @ hs @ p.S)

    def callbacks(self) -> dict[str, ca.Callback]:
        """fg, grad_f, jac_g and hess_lag of the path projection (as Oracle.callbacks)."""
        return _callbacks(self, None)


def compile_problem(problem: LiftProblem, initial_guess: bool = True) -> tuple[list[str], list[str]]:
    """Build (or find in the cache) the machine code of every per-point function the oracles evaluate and, with
    `initial_guess`, of the initial guess's inverse-kinematics derivatives: their names, and those left in the
    virtual machine (no compiler, or a failed compilation)."""
    source = reference_problem(problem) or problem  # every subject's point functions are the reference's
    makers = {name: partial(getattr, source, name) for name in (*POINT_FUNCTIONS, *PATH_FUNCTIONS)}
    compiled = compile_functions(list(makers), source.point_key(), lambda name: makers[name]())
    ik = {name: partial(ik.derivative, name) for ik in problem.ik_problems if initial_guess
          for name in ik.derivative_names}
    compiled.update(compile_functions(list(ik), problem.point_key(), lambda name: ik[name]()))
    names = [*makers, *ik]
    return names, [name for name in names if name not in compiled]


def machine_code(p: LiftProblem, names: Sequence[str],
                 make: Callable[[str], ca.Function]) -> tuple[list[ca.Function], tuple[str, ...]]:
    """The functions `names` of `p`'s graphs (``make(name)`` builds one) as machine code where
    ``ProblemOptions.compiled`` allows and the cache has it (compiled.py), else ``make(name)`` in the virtual
    machine; and the names of those that are machine code."""
    mode = p.options.compiled
    compiled = {} if mode == "off" else compile_functions(names, p.point_key(), make, build=mode == "build")
    return ([compiled[name] if name in compiled else make(name) for name in names],
            tuple(name for name in names if name in compiled))


def _mapped(p: LiftProblem, names: Sequence[str]) -> tuple[list[ca.Function], list["_Buffered"], tuple[str, ...]]:
    """The LiftProblem functions `names` (``machine_code``), the same mapped over the grid, and the names of those
    that are machine code: mapped serially (starting the map's threads costs about as much as they save on such
    short calls: docs/design-log.md), the others in ``options.threads`` threads."""
    source = reference_problem(p) or p
    fns, compiled = machine_code(source, names, partial(getattr, source))
    if source is not p:  # another subject: the reference subject's functions, scaled (similarity.py)
        fns = subject_functions(p, list(names), fns)
    return fns, [_Buffered(f.map(p.nt, "serial") if name in compiled else f.map(p.nt, p.mode, p.options.threads))
                 for name, f in zip(names, fns)], compiled


class _SplineChain:
    """The chain rule through the spline basis (Eq. 11) in Kronecker form. At grid point k the point coordinates
    are y_k⁽ʲ⁾ = Z B_j[k]ᵀ (j = 0, 1, 2: the values and the first and second derivatives in normalised time,
    ``LiftProblem.basis_z``; z = vec(Z), Z: ns × m, m = ``LiftProblem.n_points_free``), so ∂y_k⁽ʲ⁾/∂z = B_j[k] ⊗ I_ns
    (``LiftProblem.My``), and ∂q_k/∂z = B_0[k] ⊗ S: a Jacobian block chains as Σ_j B_j[k] ⊗ J_k⁽ʲ⁾ and a
    Hessian as Σ_k Σ_jl (B_j[k]ᵀ B_l[k]) ⊗ H_k⁽ʲˡ⁾ (q-space terms through S first), without products of
    nz-wide dense matrices."""

    def __init__(self, p: LiftProblem) -> None:
        self.B = np.stack(p.basis_z, axis=1)  # (nt, 3, m)
        self.ns = p.ns
        nt, _, m = self.B.shape
        # Σ over k of B_j[k]ᵀ B_l[k], per (j, l, k): (nj² nt, m²), for one (quasi-static) and three blocks
        self.K = {nj: np.einsum("kjc,kld->jlkcd", self.B[:, :nj], self.B[:, :nj]).reshape(nj * nj * nt, m * m)
                  for nj in (1, 3)}

    def jacobian(self, J: np.ndarray) -> np.ndarray:
        """(nt, rows, nj·ns) w.r.t. the point coordinates (nj = 1: y; 3: y, ẏ, ÿ) → (nt, rows, nz)."""
        nt, rows, cols = J.shape
        nj = cols // self.ns
        return np.einsum("kjc,koja->koca", self.B[:, :nj], J.reshape(nt, rows, nj, self.ns)).reshape(nt, rows, -1)

    def gradient(self, g: np.ndarray) -> np.ndarray:
        """Σ_k of (nt, nj·ns) w.r.t. the point coordinates → (nz,)."""
        nt, cols = g.shape
        nj = cols // self.ns
        return np.einsum("kjc,kja->ca", self.B[:, :nj], g.reshape(nt, nj, self.ns)).ravel()

    def hessian(self, H: np.ndarray) -> np.ndarray:
        """Σ_k of (nt, nj·ns, nj·ns) w.r.t. the point coordinates → (nz, nz)."""
        nt, cols = H.shape[:2]
        ns, m = self.ns, self.B.shape[2]
        nj = cols // ns
        H6 = H.reshape(nt, nj, ns, nj, ns).transpose(1, 3, 0, 2, 4).reshape(nj * nj * nt, ns * ns)
        return (self.K[nj].T @ H6).reshape(m, m, ns, ns).transpose(0, 2, 1, 3).reshape(m * ns, m * ns)


class _Buffered:
    """A CasADi function evaluated through its buffer interface: its inputs and outputs are bound NumPy arrays,
    so a call converts nothing; returns the outputs as dense arrays (valid until the next call)."""

    def __init__(self, fn: ca.Function) -> None:
        self._in = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self._nz = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        self._buffer, self._eval = fn.buffer()
        for i, a in enumerate(self._in):
            self._buffer.set_arg(i, memoryview(a))
        for i, a in enumerate(self._nz):
            self._buffer.set_res(i, memoryview(a))
        self._dense = [np.zeros(fn.sparsity_out(i).shape) for i in range(fn.n_out())]
        self._idx = [tuple(np.array(v, int) for v in fn.sparsity_out(i).get_triplet()) for i in range(fn.n_out())]

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        for a, v in zip(self._in, args):
            a[:] = np.asarray(v).ravel(order="F")
        self._eval()
        for d, idx, nz in zip(self._dense, self._idx, self._nz):
            d[idx] = nz
        return self._dense


def _write(buf, values: np.ndarray) -> None:
    """Copy into a CasADi output buffer (absent when the caller does not need that output)."""
    if buf is not None:
        out = np.frombuffer(buf, dtype=np.float64)
        if out.size:
            out[:] = values


class _Oracle(ca.Callback):
    """A CasADi callback exposing, for the constraint rows ``rows`` of the problem, one of the shared cache's
    functions: the values (f, g: "fg") or one of the three derivative functions."""

    def __init__(self, name: str, cache: "Oracle | PathOracle", kind: str, rows: np.ndarray,
                 upper: bool = True) -> None:
        ca.Callback.__init__(self)
        self.cache, self.kind, self.rows = cache, kind, rows
        self.torque_rows = bool(np.isin(cache.torque_rows, rows).any())
        self.nx, self.npar, self.ng = cache.nz, cache.npar, rows.size
        r, c = np.nonzero(cache.pattern[rows])
        self.jac_sp = ca.Sparsity.triplet(rows.size, cache.nz, r.tolist(), c.tolist())
        r, c = self.jac_sp.get_triplet()
        self.jac_flat = rows[np.array(r, int)] * cache.nz + np.array(c, int)
        self.hess_sp = ca.Sparsity.upper(self.nx) if upper else ca.Sparsity.dense(self.nx, self.nx)
        r, c = self.hess_sp.get_triplet()
        self.hess_flat = np.array(r, int) * self.nx + np.array(c, int)
        self.construct(name, {})

    def get_n_in(self) -> int:
        return 4 if self.kind == "hess" else 2

    def get_n_out(self) -> int:
        return 1 if self.kind == "hess" else 2

    def get_name_in(self, i: int) -> str:
        return ("x", "p", "lam_f", "lam_g")[i]

    def get_name_out(self, i: int) -> str:
        return {"fg": ("f", "g"), "grad": ("f", "grad_f_x"), "jac": ("g", "jac_g_x"),
                "hess": ("hess_gamma_x_x",)}[self.kind][i]

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense((self.nx, self.npar, 1, self.ng)[i], 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        if self.kind == "fg":
            return ca.Sparsity.dense(1, 1) if i == 0 else ca.Sparsity.dense(self.ng, 1)
        if self.kind == "grad":
            return ca.Sparsity.dense(1, 1) if i == 0 else ca.Sparsity.dense(1, self.nx)
        if self.kind == "jac":
            return ca.Sparsity.dense(self.ng, 1) if i == 0 else self.jac_sp
        return self.hess_sp

    def has_eval_buffer(self) -> bool:
        return True

    def has_jacobian(self) -> bool:
        return self.kind == "fg"

    def get_jacobian(self, name: str, inames: list[str], onames: list[str], opts: dict) -> ca.Callback:
        """The solvers' set-up asks for a Jacobian of the values; they are differentiated by the other callbacks
        instead, so this one only fails loudly if it is ever evaluated. Its blocks are declared structurally
        empty: declared dense, the set-up allocated their work (g × (x, p) per solver: ~80 MB for a 31-point
        path projection), and nothing reads them."""
        ins = [self.sparsity_in(i) for i in range(2)] + [self.sparsity_out(i) for i in range(2)]
        outs = [ca.Sparsity(o.numel(), i.numel()) for o in ins[2:] for i in ins[:2]]
        self.no_jacobian = _NoDerivatives(name, ins, outs)
        return self.no_jacobian

    def eval_buffer(self, arg, res) -> int:  # noqa: D401 - CasADi API
        c = self.cache
        x, par = np.frombuffer(arg[0], dtype=np.float64), np.frombuffer(arg[1], dtype=np.float64)
        if self.kind == "fg":
            f, g = c.values(x, par)
            _write(res[0], np.array([f]))
            _write(res[1], g[self.rows])
            return 0
        c.update(x, par, self.torque_rows)
        if self.kind == "grad":
            _write(res[0], np.array([c.f]))
            _write(res[1], c.grad)
        elif self.kind == "jac":
            _write(res[0], c.g[self.rows])
            _write(res[1], np.take(c.jac, self.jac_flat))
        else:
            lam = np.zeros(c.ng)
            lam[self.rows] = np.frombuffer(arg[3], dtype=np.float64)
            H = c.hessian(float(np.frombuffer(arg[2], dtype=np.float64)[0]), lam)
            _write(res[0], np.take(H, self.hess_flat))
        return 0


class _NoDerivatives(ca.Callback):
    """Stands in for the Jacobian of the "fg" callback, which the solvers' set-up creates but never evaluates."""

    def __init__(self, name: str, ins: list[ca.Sparsity], outs: list[ca.Sparsity]) -> None:
        ca.Callback.__init__(self)
        self.ins, self.outs = ins, outs
        self.construct(name, {})

    def get_n_in(self) -> int:
        return len(self.ins)

    def get_n_out(self) -> int:
        return len(self.outs)

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return self.ins[i]

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self.outs[i]

    def eval(self, arg):  # noqa: D401 - CasADi API
        raise RuntimeError("the oracle's f and g are differentiated by its grad_f, jac_g and hess_lag callbacks")

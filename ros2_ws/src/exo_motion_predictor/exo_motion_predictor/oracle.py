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
only the Hessian approximation lags (README, Solver performance, for what that saves). Callbacks with the
torque rows, and the exact Hessian, evaluate the full Jacobian at every iterate. ``reset`` (at the start
of each solve) makes the next iterate a full evaluation, so a solve does not depend on earlier ones.

With ``ProblemOptions.compiled`` the three per-point functions are machine code (compiled.py), else they run
in CasADi's virtual machine: the same values bit for bit (the virtual machine is the tested reference).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .compiled import compile_functions
from .problem import N_PRM, OBJECTIVE_SCALE, LiftProblem


class Oracle:
    """The last iterate's objective, constraints and their derivatives in the NLP variables z; ``callbacks``
    gives the CasADi functions the solvers call."""

    def __init__(self, problem: LiftProblem) -> None:
        p = problem
        self.p = p
        n, nt = p.n, p.nt
        fns = (p.FJ, p.F_lite, p.FH)
        if p.options.compiled:
            fns = compile_functions(fns, p.point_key())
        self.fj, self.fl, self.fh = (_Buffered(fn.map(nt, p.mode, p.options.threads)) for fn in fns)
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
        # ∂q_k/∂z: (nt, n, nz); ∂(y, ẏ·T, ÿ·T²)_k/∂z of the point coordinates y (problem.py): (nt, 3 ns, nz)
        self.Mq = np.stack([np.kron(p.basis.N[k][None, :], np.eye(n)) @ p.E for k in range(nt)])
        self.My = p.My
        self.reg0 = p.E.T @ p.regularization_matrix() @ p.E
        self.limit = p.F_limit.map(nt)
        sj = np.asarray(ca.DM(p.FJ.sparsity_out(1), 1.0).full()) != 0
        self.pattern = np.vstack([(sj.astype(float) @ (self.My[k] != 0)) > 0 for k in range(nt)])

    def reset(self) -> None:
        """Forget the last iterate: the next evaluation is a full one."""
        self.key: bytes | None = None
        self.evaluations = 0
        self.full = False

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
        n, ns, nt, no, nb = p.n, p.ns, p.nt, p.n_out, p.nb
        rows = self.par_rows
        T = float(par[rows["duration"]][0])
        # a copy: par may be a view of the solver's buffer, which is gone when the Hessian is asked for
        prm = par[rows["points"]].reshape(N_PRM, nt, order="F").copy()
        w = par[rows["joint_weights"]][p.body]
        c_limit = float(par[rows["joint_limit_weight"]][0])
        Q = p.control_points(x)
        b = p.basis
        X = np.vstack([Q @ b.N.T, Q @ b.dN.T / T, Q @ b.ddN.T / T ** 2])
        Z = np.asarray(x, float).reshape(ns, p.nc - 2, order="F")
        Y = np.vstack([Z @ m.T * f for m, f in zip(p.basis_z, (1.0, 1.0 / T, 1.0 / T ** 2))])
        quad = p.quadrature * T / OBJECTIVE_SCALE
        w_pos, w_neg = (np.repeat((w / lim2)[:, None], nt, axis=1) for lim2 in self.limits2)
        scale = np.repeat([1.0, 1.0 / T, 1.0 / T ** 2], ns)
        if full:
            out, jac = self.fj(Y, prm)
            J = jac.reshape(no, 3 * ns, nt, order="F").transpose(2, 0, 1) * scale
            JZ = np.matmul(J, self.My)  # (nt, no, nz)
            self.JZ_tau = JZ[:, :nb, :]
        else:
            out, jac, grad = self.fl(Y, prm, w_pos * quad, w_neg * quad)
            J = jac.reshape(no - nb, 3 * ns, nt, order="F").transpose(2, 0, 1) * scale
            # the torque rows are not evaluated: NaN, so that a reader who needs them fails loudly
            JZ = np.concatenate([np.full((nt, nb, p.nz), np.nan), np.matmul(J, self.My)], axis=1)
        out = out.copy()
        tau = out[:nb, :]
        W = np.where(tau >= 0, w_pos, w_neg)
        eps = p.options.regularization
        qd_body = X[n:2 * n][p.body]
        phi, phi_g, phi_h = (np.asarray(v) for v in self.limit(X[:n]))
        self.f = float(np.sum(quad * ((W * tau ** 2).sum(axis=0) + eps * (qd_body ** 2).sum(axis=0)
                                      + c_limit * phi.ravel())))
        reg = (2 * eps / (OBJECTIVE_SCALE * T)) * self.reg0
        limit_grad = np.einsum("kq,kqz->z", (c_limit * quad * phi_g).T, self.Mq)
        if full:
            self.grad = np.einsum("ko,koz->z", (2 * W * tau * quad).T, self.JZ_tau) + reg @ x + limit_grad
        else:
            self.grad = (np.einsum("ka,kaz->z", grad.reshape(3 * ns, nt, order="F").T * scale, self.My) + reg @ x
                         + limit_grad)
        self.g = out.ravel(order="F")
        self.jac = JZ.reshape(nt * no, p.nz)
        self.key, self.full, self.Y, self.prm, self.W, self.quad, self.reg = key, full, Y, prm, W, quad, reg
        self.T, self.tau, self.limit_h = T, tau, c_limit * quad * phi_h

    def hessian(self, lam_f: float, lam_g: np.ndarray) -> np.ndarray:
        p = self.p
        ns, nt, no, nb = p.ns, p.nt, p.n_out, p.nb
        JZt = (self.JZ_tau * np.sqrt(2 * self.W.T * self.quad[:, None])[:, :, None]).reshape(nt * nb, p.nz)
        H = lam_f * (JZt.T @ JZt + self.reg)
        sig = lam_g.reshape(no, nt, order="F").copy()
        sig[:nb, :] += lam_f * 2 * self.W * self.tau * self.quad
        if p.options.hessian == "exact":
            hs = self.fh(self.Y, self.prm, sig)[0].reshape(3 * ns, 3 * ns, nt, order="F").transpose(2, 0, 1)
            M = self.My * np.repeat([1.0, 1.0 / self.T, 1.0 / self.T ** 2], ns)[None, :, None]
        else:
            hs = self.fh(self.Y[:ns], self.prm, sig)[0].reshape(ns, ns, nt, order="F").transpose(2, 0, 1)
            M = self.My[:, :ns, :]
        H += np.einsum("kai,kab,kbj->ij", M, hs, M, optimize=True)
        H += lam_f * np.einsum("kai,ka,kaj->ij", self.Mq, self.limit_h.T, self.Mq, optimize=True)
        return H

    def callbacks(self, rows: np.ndarray | None = None) -> dict[str, ca.Callback]:
        """grad_f, jac_g and hess_lag (upper triangle, for IPOPT) and hess_full (the symmetric matrix, for
        sqpmethod) for the constraint rows `rows` (default: all), sharing this oracle's evaluations."""
        return _callbacks(self, rows)


def _callbacks(cache: "Oracle | PathOracle", rows: np.ndarray | None) -> dict[str, ca.Callback]:
    rows = np.arange(cache.ng) if rows is None else np.asarray(rows)
    return {"grad_f": _Oracle("nlp_grad_f", cache, "grad", rows), "jac_g": _Oracle("nlp_jac_g", cache, "jac", rows),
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
        q, prm = ca.SX.sym("q", n), ca.SX.sym("prm", N_PRM)
        kin = p.F_kinematic(q, prm)
        sigma = ca.SX.sym("sigma", kin.numel())
        fj = ca.Function("kinematic_jac", [q, prm], [kin, ca.jacobian(kin, q)])
        fh = ca.Function("kinematic_hess", [q, prm, sigma], [ca.hessian(ca.dot(sigma, kin), q)[0]])
        self.fj = _Buffered(fj.map(nt, p.mode, p.options.threads))
        self.fh = _Buffered(fh.map(nt, p.mode, p.options.threads))
        self.nk = kin.numel()
        self.nz, self.npar, self.ng, self.torque_rows = p.nz, n * p.nc + N_PRM * nt, self.nk * nt, np.zeros(0, int)
        eye = np.eye(n)
        self.M = np.stack([np.kron(p.basis.N[k][None, :], eye) @ p.E for k in range(nt)])  # ∂q_k/∂z: (nt, n, nz)
        self.EtE2 = 2 * p.E.T @ p.E
        sj = np.asarray(ca.DM(fj.sparsity_out(1), 1.0).full()) != 0
        self.pattern = np.vstack([(sj.astype(float) @ (self.M[k] != 0)) > 0 for k in range(nt)])
        self.key: bytes | None = None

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
        self.jac = np.matmul(J, self.M).reshape(nt * nk, p.nz)
        self.key = key

    def hessian(self, lam_f: float, lam_g: np.ndarray) -> np.ndarray:
        n, nt = self.p.n, self.p.nt
        hs = self.fh(self.Xq, self.prm, lam_g.reshape(self.nk, nt, order="F"))[0]
        hs = hs.reshape(n, n, nt, order="F").transpose(2, 0, 1)
        return lam_f * self.EtE2 + np.tensordot(self.M, np.matmul(hs, self.M), axes=([0, 1], [0, 1]))

    def callbacks(self) -> dict[str, ca.Callback]:
        """grad_f, jac_g and hess_lag of the path projection (as Oracle.callbacks)."""
        return _callbacks(self, None)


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
    """A CasADi callback exposing one of the three derivative functions of the shared cache for the constraint
    rows ``rows`` of the problem."""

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
        return {"grad": ("f", "grad_f_x"), "jac": ("g", "jac_g_x"), "hess": ("hess_gamma_x_x",)}[self.kind][i]

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense((self.nx, self.npar, 1, self.ng)[i], 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        if self.kind == "grad":
            return ca.Sparsity.dense(1, 1) if i == 0 else ca.Sparsity.dense(1, self.nx)
        if self.kind == "jac":
            return ca.Sparsity.dense(self.ng, 1) if i == 0 else self.jac_sp
        return self.hess_sp

    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(self, arg, res) -> int:  # noqa: D401 - CasADi API
        c = self.cache
        x = np.frombuffer(arg[0], dtype=np.float64)
        c.update(x, np.frombuffer(arg[1], dtype=np.float64), self.torque_rows)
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

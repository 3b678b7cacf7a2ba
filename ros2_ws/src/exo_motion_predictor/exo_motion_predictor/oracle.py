"""Derivative oracle of the lift NLP: objective gradient, constraint Jacobian and Lagrangian Hessian.

One mapped evaluation of the per-time-point outputs and their Jacobian (problem.LiftProblem.FJ) serves
the gradient, the Jacobian and the Hessian at the same iterate (the solver asks for them separately);
the chain rule through the B-spline basis and the Gauss–Newton products run in NumPy (BLAS). The
formulas are those of problem.py's module docstring; problem.py also keeps them as a CasADi graph
(``LiftProblem.hess``/``jac_g``), which tests use to check this oracle.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .problem import N_PRM, OBJECTIVE_SCALE, LiftProblem


class _Cache:
    """The last iterate's point outputs and their Jacobian, chained to the control points."""

    def __init__(self, problem: LiftProblem) -> None:
        p = problem
        self.p = p
        n, nc, nt = p.n, p.nc, p.nt
        self.fj = p.FJ.map(nt, p.mode, p.options.threads)
        self.fh = p.FH.map(nt, p.mode, p.options.threads)
        self.key: bytes | None = None
        self.body_mask = np.zeros(n)
        self.body_mask[p.body] = 1.0
        b = p.basis
        self.reg0 = np.kron(sum(p.quadrature[k] * np.outer(b.dN[k], b.dN[k]) for k in range(nt)),
                            np.diag(self.body_mask))
        self.A = p.A
        mask = np.zeros((p.lbg.size, n * nc), bool)
        active = (b.N != 0) | (b.dN != 0) | (b.ddN != 0)
        for k in range(nt):
            for j in np.flatnonzero(active[k]):
                mask[k * p.n_out:(k + 1) * p.n_out, j * n:(j + 1) * n] = True
        mask[nt * p.n_out:nt * p.n_out + 12, :n] = True
        mask[nt * p.n_out + 12:] = self.A != 0
        rows, cols = np.nonzero(mask)
        self.jac_sp = ca.Sparsity.triplet(p.lbg.size, n * nc, rows.tolist(), cols.tolist())
        r, c = self.jac_sp.get_triplet()
        self.jac_idx = (np.array(r), np.array(c))

    def update(self, x: np.ndarray, par: np.ndarray) -> None:
        key = x.tobytes() + par.tobytes()
        if key == self.key:
            return
        p = self.p
        n, nc, nt, no, nb = p.n, p.nc, p.nt, p.n_out, len(p.body)
        T = par[0]
        prm = par[1:1 + N_PRM * nt].reshape(N_PRM, nt, order="F")
        w = par[1 + N_PRM * nt:][p.body]
        Q = x.reshape(n, nc, order="F")
        b = p.basis
        X = np.vstack([Q @ b.N.T, Q @ b.dN.T / T, Q @ b.ddN.T / T ** 2])
        out, jac = self.fj(X, prm)
        out = np.asarray(out)
        J = np.asarray(ca.densify(jac)).reshape(no, 3 * n, nt, order="F").transpose(0, 2, 1)
        Jq, Jd, Jdd = J[:, :, :n], J[:, :, n:2 * n], J[:, :, 2 * n:]
        # ∂out_k/∂P: (nt, no, nc, n), column index j·n + i of vec(Q)
        JP = (np.einsum("kj,okn->kojn", b.N, Jq) + np.einsum("kj,okn->kojn", b.dN, Jd) / T
              + np.einsum("kj,okn->kojn", b.ddN, Jdd) / T ** 2).reshape(nt, no, nc * n)
        tau = out[:nb, :]
        if p.objective == "effort":
            W = np.repeat(w[:, None], nt, axis=1)
        else:
            tl, tu = p.model.torque_limits()
            lim = np.where(tau >= 0, tu[p.body][:, None], -tl[p.body][:, None])
            W = w[:, None] / lim ** 2
        quad = p.quadrature * T / OBJECTIVE_SCALE
        eps = p.options.regularization
        qd_body = X[n:2 * n][p.body]
        self.f = float(np.sum(quad * ((W * tau ** 2).sum(axis=0) + eps * (qd_body ** 2).sum(axis=0))))
        reg = (2 * eps / (OBJECTIVE_SCALE * T)) * self.reg0
        self.grad = np.einsum("ko,koc->c", (2 * W * tau * quad).T, JP[:, :nb, :]) + reg @ x
        feet = np.asarray(p.K_feet(Q[:, 0])).ravel()
        self.g = np.concatenate([out.ravel(order="F"), feet, self.A @ x])
        jk = np.zeros((12, n * nc))
        jk[:, :n] = np.asarray(p.JK_feet(Q[:, 0]))
        self.jac = np.vstack([JP.reshape(nt * no, nc * n), jk, self.A])
        self.T = T
        self.key, self.X, self.prm, self.W, self.quad, self.JP, self.reg = key, X, prm, W, quad, JP, reg
        self.tau, self.nb = tau, nb

    def hessian(self, lam_f: float, lam_g: np.ndarray) -> np.ndarray:
        p = self.p
        n, nc, nt, no, nb = p.n, p.nc, p.nt, p.n_out, self.nb
        JPt = (self.JP[:, :nb, :] * np.sqrt(2 * self.W.T * self.quad[:, None])[:, :, None]).reshape(nt * nb, nc * n)
        H = lam_f * (JPt.T @ JPt + self.reg)
        sig = lam_g[:no * nt].reshape(no, nt, order="F").copy()
        sig[:nb, :] += lam_f * 2 * self.W * self.tau * self.quad
        b = p.basis
        if p.options.hessian == "exact":
            hs = np.asarray(self.fh(self.X, self.prm, sig)).reshape(n, 3, n, 3, nt, order="F")  # [i, a, l, c, k]
            rows = np.stack([b.N, b.dN / self.T, b.ddN / self.T ** 2], axis=1)  # (nt, 3, nc)
            blocks = np.einsum("kaj,kcm,ialck->jiml", rows, rows, hs)
        else:
            hs = np.asarray(self.fh(self.X[:n], self.prm, sig)).reshape(n, n, nt, order="F")
            blocks = np.einsum("kj,km,ilk->jiml", b.N, b.N, hs)
        H += blocks.reshape(nc * n, nc * n)
        H[:n, :n] += np.asarray(p.HK_feet(self.X[:n, 0], lam_g[no * nt:no * nt + 12]))
        return H


class _Oracle(ca.Callback):
    """A CasADi callback exposing one of the three derivative functions of the shared cache."""

    def __init__(self, name: str, cache: _Cache, kind: str, upper: bool = True) -> None:
        ca.Callback.__init__(self)
        self.cache, self.kind = cache, kind
        p = cache.p
        self.nx, self.npar, self.ng = p.n * p.nc, p.npar, p.lbg.size
        self.jac_sp = cache.jac_sp
        self.hess_sp = ca.Sparsity.upper(self.nx) if upper else ca.Sparsity.dense(self.nx, self.nx)
        r, c = self.hess_sp.get_triplet()
        self.hess_idx = (np.array(r), np.array(c))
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

    def eval(self, arg):  # noqa: D401 - CasADi API
        c = self.cache
        x = np.asarray(arg[0]).ravel()
        par = np.asarray(arg[1]).ravel()
        c.update(x, par)
        if self.kind == "grad":
            return [c.f, c.grad[None, :]]
        if self.kind == "jac":
            return [c.g, ca.DM(self.jac_sp, c.jac[c.jac_idx])]
        H = c.hessian(float(arg[2]), np.asarray(arg[3]).ravel())
        return [ca.DM(self.hess_sp, H[self.hess_idx])]


def oracles(problem: LiftProblem) -> dict[str, ca.Callback]:
    """grad_f, jac_g and hess_lag (upper triangle, for IPOPT) callbacks sharing one cache, and hess_full (the
    symmetric matrix, for sqpmethod)."""
    cache = _Cache(problem)
    return {"grad_f": _Oracle("nlp_grad_f", cache, "grad"), "jac_g": _Oracle("nlp_jac_g", cache, "jac"),
            "hess_lag": _Oracle("nlp_hess_l", cache, "hess"), "hess_full": _Oracle("nlp_hess_l", cache, "hess", False)}

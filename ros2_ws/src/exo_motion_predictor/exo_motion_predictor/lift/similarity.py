"""Every subject as the reference subject scaled: a subject's per-point functions made of the reference's.

The body model scales every length with stature and every segment mass with body mass (body_model: s = stature /
the reference's, μ = body mass / the reference's; inertias μ s², torque limits and passive moments μ s, the
surface's radii and gaps and the clearance's smoothing s). The lift equations then map a subject onto the
reference exactly (Froude similarity: gravity unchanged, the reference's time t/√s for the subject's t): at the state
(q, q̇, q̈) the subject's rows are the reference's at (D q, √s D q̇, s D q̈), D = 1/s on the pelvis's translations and
1 on every rotation, with the load mass divided by μ, the box's position and size and the grip width by s and the
assist moments and stiffnesses by μ s, times a factor per row:

* joint torques, the two-joint ranges' moment margins: μ s; vertical ground reaction, friction-cone margin: μ;
* ZMP, grips, feet positions, box clearances, the squat's hip-to-knee height: s;
* load progress, feet orientations, the stoop's index: 1.

So one set of per-point functions, the reference subject's (machine code where the set-up compiled it), serves
every subject: ``subject_functions`` wraps them with these scalings (derivatives chained, Hessian weights scaled)
for the oracles. The subject's own graphs remain the reference (``LiftProblem``'s properties: the NLP's values in
solve.py, the tests that check this map against them).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..body.body_model import subject_model
from .problem import N_PRM, PRM, LiftProblem, cached_problem

_ROW_SCALES = (("torque:", "strength"), ("vertical_ground_reaction", "mass"), ("zmp_", "length"),
               ("friction_cone", "mass"), ("grips_across_path_", "length"), ("grip_separation_", "length"),
               ("load_progress", "one"), ("clearance:", "length"), ("hamstring_range:", "strength"),
               ("gastrocnemius_range:", "strength"), ("technique:squat", "length"), ("technique:stoop", "one"))
_FOOT_ROWS = {"x": "length", "y": "length", "z": "length", "roll": "one", "pitch": "one", "yaw": "one"}


@dataclass(frozen=True)
class Similarity:
    """The map from a subject's per-point functions to the reference's: the inputs' factors (q_ref = q_factor q,
    y_ref = y_factor y; their rates times √s, their accelerations times s), the per-point parameters' and the
    rows' (out = row_factor ⊙ out_ref)."""

    q_factor: np.ndarray
    y_factor: np.ndarray
    rate: float
    prm_factor: np.ndarray
    row_factor: np.ndarray
    kinematic_rows: np.ndarray
    nb: int

    @classmethod
    def of(cls, problem: LiftProblem) -> "Similarity":
        m = problem.model
        s, mu = m.length_scale(), m.mass_scale()
        factor = {"length": s, "mass": mu, "strength": s * mu, "one": 1.0}  # strength: torques, passive moments
        q = np.array([1.0 / s if d.prismatic else 1.0 for d in m.dofs])
        # each free coordinate moves translations only or rotations only (posture_basis)
        cols = [np.flatnonzero(problem.S[:, j]) for j in range(problem.S.shape[1])]
        assert all(len(set(q[c])) == 1 for c in cols), "a free coordinate mixes translations and rotations"
        y = np.array([q[c[0]] for c in cols])
        prm = np.ones(N_PRM)
        prm[PRM["load_mass"]] = 1.0 / mu
        prm[PRM["assist"]] = [1.0 / factor["strength"]] * 4 + [1.0, 1.0]  # moments, stiffnesses; neutral angles
        for key in ("path_start", "grip_width", "box_half"):
            prm[PRM[key]] = 1.0 / s
        prm[PRM["along"]] = s  # the path's direction over its length
        rows = np.array([factor[_row_scale(name)] for name in problem.point_names])
        return cls(q, y, float(np.sqrt(s)), prm, rows, problem.kinematic_rows, problem.nb)

    def wrap(self, name: str, fn: ca.Function) -> ca.Function:
        """The subject's function `name` (of oracle.POINT_FUNCTIONS or PATH_FUNCTIONS) of the reference's `fn`."""
        ins = [ca.MX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
        r, rk = self.row_factor, self.row_factor[self.kinematic_rows]
        state = np.concatenate([self.y_factor, self.rate * self.y_factor, self.rate ** 2 * self.y_factor])
        full = np.concatenate([self.q_factor, self.rate * self.q_factor, self.rate ** 2 * self.q_factor])
        prm = ins[1] * ca.DM(self.prm_factor)
        if name == "F":
            outs = [_rows(r, fn(ins[0] * ca.DM(full), prm))]
        elif name == "F_kinematic":
            outs = [_rows(rk, fn(ins[0] * ca.DM(self.q_factor), prm))]
        elif name == "FKJ":
            out, jac = fn(ins[0] * ca.DM(self.q_factor), prm)
            outs = [_rows(rk, out), _both(rk, jac, self.q_factor)]
        elif name == "FKH":
            h = fn(ins[0] * ca.DM(self.q_factor), prm, ins[2] * ca.DM(rk))
            outs = [_both(self.q_factor, h, self.q_factor)]
        elif name == "FJ":
            out, jac = fn(ins[0] * ca.DM(state), prm)
            outs = [_rows(r, out), _both(r, jac, state)]
        elif name == "F_lite":
            k2 = self.row_factor[0] ** 2  # the subject's effort Σ w τ²: the reference's times (μ s)²
            out, jac, grad = fn(ins[0] * ca.DM(state), prm, k2 * ins[2], k2 * ins[3])
            outs = [_rows(r, out), _both(r[self.nb:], jac, state), grad * ca.DM(state)]
        elif name == "FH":
            x = state if fn.nnz_in(0) == state.size else self.y_factor  # exact, or quasi-static (of y_q only)
            outs = [_both(x, fn(ins[0] * ca.DM(x), prm, ins[2] * ca.DM(r)), x)]
        else:
            raise ValueError(f"no similarity for the function {name!r}")
        return ca.Function(name, ins, outs, [fn.name_in(i) for i in range(fn.n_in())],
                           [fn.name_out(i) for i in range(fn.n_out())])


def _row_scale(name: str) -> str:
    for prefix, scale in _ROW_SCALES:
        if name.startswith(prefix):
            return scale
    side, _, axis = name.partition("_foot_")
    if side in ("right", "left") and axis in _FOOT_ROWS:
        return _FOOT_ROWS[axis]
    raise ValueError(f"no similarity for the row {name!r}")


def _rows(factor: np.ndarray, out: ca.MX) -> ca.MX:
    return out * ca.DM(factor)


def _both(left: np.ndarray, matrix: ca.MX, right: np.ndarray) -> ca.MX:
    """diag(left) · matrix · diag(right), keeping the matrix's sparsity."""
    return ca.mtimes(ca.mtimes(ca.diag(ca.DM(left)), matrix), ca.diag(ca.DM(right)))


def reference_problem(problem: LiftProblem) -> LiftProblem | None:
    """The reference subject's problem of the same mode, discretisation and technique, whose per-point functions
    serve `problem`'s subject (``Similarity``); None when `problem` is the reference subject's."""
    m = problem.model
    if m.length_scale() == 1.0 and m.mass_scale() == 1.0:
        return None
    return cached_problem(subject_model(), problem.options, problem.objective, problem.symmetric, problem.human,
                          problem.technique, problem.moving_start)


def subject_functions(problem: LiftProblem, names: list[str], functions: list[ca.Function]) -> list[ca.Function]:
    """`problem`'s functions `names` of the reference problem's `functions` (``reference_problem``)."""
    similarity = Similarity.of(problem)
    return [similarity.wrap(name, fn) for name, fn in zip(names, functions)]

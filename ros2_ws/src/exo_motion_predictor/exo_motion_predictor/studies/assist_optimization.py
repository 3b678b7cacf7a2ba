"""Optimal assist: the waist and knee assist that minimise the effort of a lift within the device limits.

The chapter only gridded the assist (section 6). Here the optimal effort V(a) of a task, as a function of the
assist a = (waist, knee), is minimised over a box of device limits, each evaluation being a warm-started
``predict_lift``. V is not cheap (one NLP solve), but its local model is:

* Fixed-motion model. Keep the motion P of a solved case and change only the assist: the joint torques are
  affine in the assist moments (they enter Eq. (10) as moment pairs), so the effort of that motion,
  Q_P(a) = ``fixed_motion_objective``, is a quadratic in a, computed exactly from P without solving
  (central differences of the core's own inverse dynamics; piecewise quadratic for the "normalized" objective).
* Majoriser. The motion P stays feasible when only the assist changes (torque limits aside), so
  V(a) ≤ Q_P(a) for every a, with equality at the a P was solved for; and by the envelope theorem
  ∇V = ∇Q_P there. Minimising Q_P over the box and re-solving there (warm-started from P) cannot increase
  the effort: a majorise–minimise (MM) step.
* Quasi-Newton acceleration. Q_P's curvature over-estimates V's (the motion adapts to the assist), so MM
  steps are short where the motion adapts much. The step minimises g·d + ½ dᵀBd over the box, with B a
  BFGS estimate of V's curvature from successive envelope gradients, started at Q_P's curvature; when such a
  step does not lower V, the exact MM step (B = Q_P's curvature) is taken instead, at most half as long. A
  trust radius (``max_step``) keeps the changes of assist within what a warm start copes with.

Every accepted step lowers the effort, and the start is kept unless beaten, so the optimum returned is no
worse than its start: start from the best grid case of a study (``start=prediction``) and it is no worse
than the best grid case around it. Stops when a step is shorter than ``step_tol`` (N·m), the relative
decrease is below ``rel_tol``, or after ``max_evals`` solves.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Sequence

import numpy as np

from ..lift.problem import ProblemOptions
from ..lift.results import Prediction, fixed_motion_objective
from ..lift.solve import SolverOptions, predict_lift
from ..lift.task_fields import task_keys
from ..lift.tasks import DEFAULTS, LiftTask, task_with


def _value(p: Prediction) -> float:
    return float(p.normalized_objective if p.objective == "normalized" else p.effort_objective)


def fixed_motion_model(prediction: Prediction, task: LiftTask, a: np.ndarray, h: float = 1.0
                       ) -> tuple[float, np.ndarray, np.ndarray]:
    """Q_P at a = (waist, knee): value, gradient and Hessian (central differences with step h; exact for the
    effort objective, whose Q_P is quadratic)."""
    def q(w: float, k: float) -> float:
        return fixed_motion_objective(prediction, task_with(task, assist_waist=float(w), assist_knee=float(k)))

    w, k = float(a[0]), float(a[1])
    f0 = q(w, k)
    fw, fwm, fk, fkm, fwk = q(w + h, k), q(w - h, k), q(w, k + h), q(w, k - h), q(w + h, k + h)
    g = np.array([(fw - fwm) / (2 * h), (fk - fkm) / (2 * h)])
    hww, hkk = (fw - 2 * f0 + fwm) / h ** 2, (fk - 2 * f0 + fkm) / h ** 2
    hwk = (fwk - fw - fk + f0) / h ** 2
    return f0, g, np.array([[hww, hwk], [hwk, hkk]])


def _positive(b: np.ndarray) -> np.ndarray:
    vals, vecs = np.linalg.eigh(0.5 * (b + b.T))
    floor = max(1e-9 * abs(vals).max(initial=0.0), 1e-12)
    return (vecs * np.maximum(vals, floor)) @ vecs.T


def box_quadratic_step(g: np.ndarray, b: np.ndarray, a: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """argmin over lo ≤ a + d ≤ hi of g·d + ½ dᵀ B d (2 variables, B positive definite): the unconstrained
    minimiser if inside the box, else the best of the edge minimisers and corners."""
    b = _positive(b)

    def m(d: np.ndarray) -> float:
        return float(g @ d + 0.5 * d @ b @ d)

    d = -np.linalg.solve(b, g)
    if np.all(a + d >= lo - 1e-12) and np.all(a + d <= hi + 1e-12):
        return d
    lo_d, hi_d = lo - a, hi - a
    cands = [np.array([x, y]) for x in (lo_d[0], hi_d[0]) for y in (lo_d[1], hi_d[1])]
    for i in (0, 1):
        j = 1 - i
        for fixed in (lo_d[i], hi_d[i]):
            dj = np.clip(-(g[j] + b[j, i] * fixed) / b[j, j], lo_d[j], hi_d[j])
            c = np.zeros(2)
            c[i], c[j] = fixed, dj
            cands.append(c)
    return min(cands, key=m)


@dataclass(frozen=True)
class AssistBounds:
    """Device limits of the assist (N·m): (low, high) for the waist and the knee modules."""

    waist: tuple[float, float] = (0.0, DEFAULTS["max_constant_assist"])
    knee: tuple[float, float] = (0.0, DEFAULTS["max_constant_assist"])

    def validate(self) -> None:
        limit = DEFAULTS["max_constant_assist"]
        for name in ("waist", "knee"):
            v = getattr(self, name)
            try:
                lo, hi = (float(x) for x in v)
            except (TypeError, ValueError):
                raise ValueError(f"{name} bounds must be two numbers (low, high), got {v!r}") from None
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
                raise ValueError(f"{name} bounds must be finite with low < high, got {v!r}")
            if lo < -limit or hi > limit:
                raise ValueError(f"{name} bounds must be within the device limit ±{limit:g} N·m, got {v!r}")

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([self.waist[0], self.knee[0]], float), np.array([self.waist[1], self.knee[1]], float)


@dataclass
class AssistOptimum:
    """The optimal assist found, its prediction, and every evaluation made (in order)."""

    waist: float
    knee: float
    objective: float
    prediction: Prediction
    start: tuple[float, float, float]  # waist, knee, objective of the start
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    converged: bool = False
    message: str = ""
    wall_time: float = 0.0

    @property
    def improvement(self) -> float:
        """Relative decrease of the objective from the start (0.05 = 5 % lower)."""
        return (self.start[2] - self.objective) / self.start[2] if self.start[2] else 0.0

    def summary(self) -> str:
        p = self.prediction
        lines = [f"optimal assist: waist {self.waist:.2f} N·m, knee {self.knee:.2f} N·m; {p.objective} "
                 f"{self.objective:.2f} ({100 * self.improvement:.2f} % below the start at waist {self.start[0]:g}, "
                 f"knee {self.start[1]:g}: {self.start[2]:.2f})",
                 f"{len(self.evaluations)} solves in {self.wall_time:.1f} s; {self.message}"]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return {"waist": self.waist, "knee": self.knee, "objective": self.objective, "start": list(self.start),
                "evaluations": self.evaluations, "converged": self.converged, "message": self.message,
                "wall_time": self.wall_time, "prediction": self.prediction.to_dict()}


def _assist_of(p: Prediction) -> np.ndarray:
    a = p.task.get("assist", {})
    return np.array([float(a.get("waist", 0.0)), float(a.get("knee", 0.0))])


def optimize_assist(task: LiftTask, bounds: AssistBounds = AssistBounds(),
                    start: Prediction | Sequence[float] | None = None,
                    problem_options: ProblemOptions = ProblemOptions(), solver_options: SolverOptions = SolverOptions(),
                    max_evals: int = 12, step_tol: float = 0.25, rel_tol: float = 1e-4, max_step: float = 20.0,
                    warm_max_iter: int = 100,
                    progress: Callable[[dict[str, Any]], None] | None = None) -> AssistOptimum:
    """The assist (waist, knee) within `bounds` that minimises the objective of `task` (its own assist values
    are replaced). `start`: a solved Prediction of this task at some assist (e.g. the best grid case of a
    study; no solve is spent on it), or an assist pair to solve first (default: the middle of the box).
    Each evaluation is warm-started from the current best (at most `warm_max_iter` iterations); one that does
    not converge counts as no decrease (the step is then shortened). Steps are at most `max_step` N·m long
    (doubled after each full step that lowers the objective, halved after one that does not)."""
    t0 = time.perf_counter()
    task.validate()
    bounds.validate()
    if task.assist.mode not in ("constant", "spring"):
        raise ValueError(f"optimize-assist needs a constant or spring assist, got mode {task.assist.mode!r}")
    if isinstance(max_evals, bool) or not isinstance(max_evals, int) or max_evals < 1:
        raise ValueError(f"max_evals must be a positive integer, got {max_evals!r}")
    lo, hi = bounds.arrays()
    evals: list[dict[str, Any]] = []

    def at(a: np.ndarray) -> LiftTask:
        return task_with(task, assist_waist=float(a[0]), assist_knee=float(a[1]))

    def solve(a: np.ndarray, warm: Prediction | None, kind: str) -> Prediction:
        so = solver_options
        if warm is not None and so.max_iter > warm_max_iter:
            so = replace(so, max_iter=warm_max_iter)
        p = predict_lift(at(a), problem_options, so, warm_start=warm)
        evals.append({"waist": float(a[0]), "knee": float(a[1]), "objective": _value(p), "success": bool(p.success),
                      "status": p.status, "kind": kind, "accepted": False, "elapsed": time.perf_counter() - t0})
        return p

    def report(accepted: bool) -> None:
        evals[-1]["accepted"] = accepted
        if progress is not None:
            progress(dict(evals[-1]))

    if isinstance(start, Prediction):
        a = np.clip(_assist_of(start), lo, hi)
        if not np.allclose(a, _assist_of(start)):
            raise ValueError(f"the start assist {_assist_of(start).tolist()} is outside the bounds")
        # the task's fields but the assist, which varies, and symmetry, how the task is solved
        for key in (k for k in task_keys() if k not in ("assist", "symmetry")):
            sv, tv = start.task.get(key), getattr(task, key)
            if (list(sv) if isinstance(sv, (list, tuple)) else sv) != (list(tv) if isinstance(tv, tuple) else tv):
                raise ValueError(f"the start prediction is for another task ({key} {sv!r} ≠ {tv!r})")
        current = start
    else:
        a = np.clip(np.asarray(start, float) if start is not None else 0.5 * (lo + hi), lo, hi)
        current = solve(a, None, "start")
    if not current.success:
        raise ValueError(f"the start (waist {a[0]:g}, knee {a[1]:g}) did not converge ({current.status}); "
                         "give another start")
    v = _value(current)
    start_info = (float(a[0]), float(a[1]), v)
    if evals:
        report(True)
    _, g, h_major = fixed_motion_model(current, at(a), a)
    b = _positive(h_major)
    converged, message, mm, radius = False, "", False, float(max_step)
    while len([e for e in evals if e["kind"] != "start"]) < max_evals:
        d = box_quadratic_step(g, _positive(h_major) if mm else b, a, lo, hi)
        length = float(np.linalg.norm(d))
        if length > radius:  # trust region: a warm start copes with moderate changes of the assist
            d, length = d * (radius / length), radius
        if length < step_tol:
            converged, message = True, (f"converged: step {length:.3f} N·m < {step_tol:g} N·m"
                                        + (" (no longer step lowers the objective)" if mm else ""))
            break
        a_new = np.clip(a + d, lo, hi)
        p = solve(a_new, current, "mm" if mm else "quasi-newton")
        v_new = _value(p)
        accepted = bool(p.success and v_new < v)
        report(accepted)
        if accepted:
            _, g_new, h_new = fixed_motion_model(p, at(a_new), a_new)
            s, y = a_new - a, g_new - g
            if s @ y > 1e-12 * (s @ s):  # BFGS update of V's curvature
                bs = b @ s
                b = b - np.outer(bs, bs) / (s @ bs) + np.outer(y, y) / (s @ y)
            else:
                b = _positive(h_new)
            decrease = (v - v_new) / abs(v) if v else 0.0
            if length >= 0.99 * radius:
                radius *= 2.0
            a, current, v, g, h_major, mm = a_new, p, v_new, g_new, h_new, False
            if decrease < rel_tol:
                converged, message = True, f"converged: relative decrease {decrease:.1e} < {rel_tol:g}"
                break
        else:  # next: the majoriser's step, at most half as long
            mm, radius = True, 0.5 * length
    else:
        message = f"stopped after max_evals = {max_evals} solves"
    return AssistOptimum(float(a[0]), float(a[1]), v, current, start_info, evals, converged, message,
                         time.perf_counter() - t0)


def best_grid_case(out_dir, load: float) -> Prediction:
    """The stored prediction of the best converged case for `load` in the study at `out_dir`."""
    from .sweep import StudyError, StudyStore, load_study

    table = load_study(out_dir)
    rows = table[(table["load"] == load) & table["success"]]
    if rows.empty:
        loads = sorted(set(table["load"]))
        raise StudyError(f"the study in {out_dir} has no converged case for load {load:g} kg "
                         f"(loads: {', '.join(f'{x:g}' for x in loads)})")
    best = rows.loc[rows["objective_value"].idxmin()]
    pred = StudyStore(out_dir).prediction(best["case_id"])
    if pred is None:
        raise StudyError(f"the study in {out_dir} has no prediction for case {best['case_id']}")
    return pred


__all__ = ("AssistBounds", "AssistOptimum", "best_grid_case", "box_quadratic_step", "fixed_motion_model",
           "optimize_assist")

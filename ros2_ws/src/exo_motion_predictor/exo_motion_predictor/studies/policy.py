"""The case policy of an assist-design study: which starts each case takes and which result it keeps.

Warm-start tree. A case warm-starts from its neighbour in the grid (``StudyGrid.parent``): per load, the
no-assist case, then along the first knee column over the waist values, then along every waist row over the
knee values (``warm_sources``; a neighbour that failed leaves a cold start). With ``warm_start="auto"``
(default) a case starts from its neighbour's optimum and multipliers (at most ``warm_max_iter`` iterations);
the warm result is kept when it converged and is no worse than its bound: the neighbour's motion, which stays
feasible when only the assist changes, costs ``fixed_motion_objective`` under the new assist, and a proper
local optimum from that start cannot cost more. Otherwise the case is solved cold as well and the better
result is kept. ``"check"`` always solves cold too (the warm start then only adds a candidate); ``"off"``
solves every case cold.

Multi-start. ``n_starts`` > 1 adds starts (cold, then perturbations of the best motion so far) and keeps the
best converged result, so that a table is not spoiled by a local optimum.

Neighbour pass. After the tree, unless ``"off"``, every case warm-starts from a neighbour in any direction of
the grid (and across loads, ``StudyGrid.neighbours``) whose motion would cost less under the case's load and
assist (``neighbour_proposals``), in rounds until no neighbour promises a gain: the tree runs one way, and a
case that fell into a worse local optimum (e.g. a round-back stoop where its neighbours hinge at the hips) is
lifted out by a neighbour that did not.

Starts compare by the value the solver minimised (the objective plus the joint-limit term); the record, a row
of the table (studies.store.TABLE_COLUMNS), reports the chapter's objective, that value, every start, and the
spread of the case's converged starts. ``solve_case`` and ``solve_from_neighbour`` run on the workers and never
raise: a failed case (solver failure, a task with no feasible posture, an exception) is a record with its
status.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import socket
import time
import traceback
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ..lift.problem import ProblemOptions
from ..lift.results import Prediction, fixed_motion_objective
from ..lift.solve import SolverOptions, predict_lift
from ..lift.tasks import LiftTask
from .grid import Case, StudyGrid
from .store import CaseOutcome, StudyStore

WARM_MODES = ("auto", "check", "off")
NEIGHBOUR_GAIN = 1e-3
"""The neighbour pass warm-starts a case from a neighbour whose motion costs this much (relative) less than the
case's own optimum under the case's load and assist."""
NEIGHBOUR_ROUNDS = 8
"""At most this many rounds of the neighbour pass (each round's starts run in parallel)."""


@dataclass(frozen=True)
class CaseJob:
    """What a worker needs to solve one case: its task, the options, and the starts to take."""

    case: Case
    task: LiftTask
    problem_options: ProblemOptions
    solver_options: SolverOptions
    warm_start: str
    n_starts: int
    warm_max_iter: int = 100



def _objective_value(p: Prediction) -> float:
    """The chapter's figure of a case: the effort (or normalised) objective without the joint-limit term."""
    return float(p.normalized_objective if p.objective == "normalized" else p.effort_objective)


def _total(p: Prediction) -> float:
    """The value the solver minimised: the objective plus the joint-limit discomfort. Starts compare by it."""
    return _objective_value(p) + float(p.discomfort_objective)


def _better(a: Prediction, b: Prediction | None) -> bool:
    """Is a better than b: converged beats not converged; then the lower minimised value (or violation)."""
    if b is None:
        return True
    if a.success != b.success:
        return a.success
    if a.success:
        return _total(a) < _total(b)
    return (a.max_violation, _total(a)) < (b.max_violation, _total(b))


def _perturbed(best: Prediction, task: LiftTask, seed: int, scale: float = 0.05) -> Prediction:
    """A start near `best`: its control points plus Gaussian noise of `scale` × each joint's range (clipped
    to the limits; the global DOF and the multipliers are kept)."""
    model = task.model()
    lo, hi = model.limits()
    span = np.where(np.isfinite(hi - lo), hi - lo, 0.0)
    span[[d.index for d in model.dofs if d.is_global]] = 0.0
    rng = np.random.default_rng(seed)
    ctrl = best.control_points + rng.normal(0.0, scale, best.control_points.shape) * span[:, None]
    return dataclasses.replace(best, control_points=np.clip(ctrl, lo[:, None], hi[:, None]))


def _seed(case_id: str, k: int) -> int:
    return int.from_bytes(hashlib.sha256(f"{case_id}/{k}".encode()).digest()[:4], "little")


def neighbour_bound(source: Prediction, task: LiftTask) -> float:
    """What `source`'s motion, kept as it is, costs under `task` (its load and assist; same duration and
    joint-limit weight): the minimised value a warm start from it cannot end above (at a proper local optimum
    of a problem for which that motion is feasible, which it is when only the load or the assist changes and
    the torques stay within their limits)."""
    return fixed_motion_objective(source, task) + float(source.discomfort_objective)


def _warm_bound_ok(p: Prediction, source: Prediction, task: LiftTask) -> bool:
    """Is the warm result no worse than the neighbour's motion evaluated under this case's assist?"""
    if source.task.get("load_mass") != task.load_mass or source.task.get("duration") != task.duration:
        return True  # no bound for a different load or duration
    try:
        bound = neighbour_bound(source, task)
    except Exception:  # noqa: BLE001 - the bound is a heuristic; without it the warm result stands
        return True
    return _total(p) <= bound * (1 + 1e-3) + 1e-6


def failure_record(case: Case, status: str, error: str, started: float) -> dict[str, Any]:
    """The record of a case that made no prediction: `status`, `error`, the wall time since `started`."""
    return {"case_id": case.id, "load": case.load, "waist": case.waist, "knee": case.knee, "effort": math.nan,
            "normalized": math.nan, "objective": "", "objective_value": math.nan, "success": False,
            "status": status, "start": "", "starts": 0, "iterations": 0, "solve_time": 0.0,
            "wall_time": time.perf_counter() - started, "max_violation": math.nan, "worker": _worker(),
            "error": error, "attempts": "", "log": []}


def _worker() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _log_entry(label: str, p: Prediction, source_value: float = math.nan) -> dict[str, Any]:
    """One start of a case as the record keeps it (``source_value``: the minimised value of the neighbour a
    neighbour start came from, so that a resumed study does not repeat it)."""
    return {"label": label, "status": p.status, "success": bool(p.success), "value": _total(p),
            "iterations": int(p.iterations), "solve_time": float(p.solve_time), "source_value": source_value}


def _record(case: Case, label: str, best: Prediction, log: list[dict[str, Any]], wall_time: float) -> dict[str, Any]:
    """The table row of a case: the kept prediction `best` (found by start `label`), its lift strategy, and
    what every start of `log` did; ``spread`` is the range of the converged starts' minimised values in % of
    the best."""
    ok = [e["value"] for e in log if e["success"]]
    spread = 100.0 * (max(ok) - min(ok)) / min(ok) if len(ok) > 1 else (0.0 if ok else math.nan)
    strategy = best.strategy()
    return {
        "case_id": case.id, "load": case.load, "waist": case.waist, "knee": case.knee,
        "effort": float(best.effort_objective), "normalized": float(best.normalized_objective),
        "objective": best.objective, "objective_value": _objective_value(best),
        "discomfort": float(best.discomfort_objective), "minimised": _total(best), "spread": spread,
        "stoop_squat_index": strategy.stoop_squat_index_start, "trunk_inclination": strategy.trunk_inclination_start,
        "knee_range": strategy.knee_range, "hip_assist_work": strategy.hip_assist_work,
        "knee_assist_work": strategy.knee_assist_work,
        "success": bool(best.success), "status": best.status, "start": label, "starts": len(log),
        "iterations": int(sum(e["iterations"] for e in log)), "solve_time": float(sum(e["solve_time"] for e in log)),
        "wall_time": wall_time, "max_violation": float(best.max_violation), "worker": _worker(),
        "error": "" if best.success else "; ".join(f"{n} ({v:.2e})" for n, v in best.most_violated),
        "attempts": _attempts(log),
        "log": log,
    }


def _attempts(log: list[dict[str, Any]]) -> str:
    """The table's summary of a case's starts (its ``log``)."""
    return "; ".join(f"{e['label']}: {e['status']} {e['value']:.6g} ({e['iterations']} it)" for e in log)


def _attempt(job: CaseJob, warm: Prediction | None) -> Prediction:
    so = job.solver_options
    if warm is not None and so.max_iter > job.warm_max_iter:  # a stalled warm start gives up early
        so = dataclasses.replace(so, max_iter=job.warm_max_iter)
    return predict_lift(job.task, job.problem_options, so, warm_start=warm)


def solve_case(job: CaseJob, previous: CaseOutcome | Prediction | None = None) -> CaseOutcome:
    """Solve one case (runs on a worker): warm start from `previous` (the neighbour's outcome or a stored
    prediction) as ``job.warm_start`` says, extra starts for ``job.n_starts`` > 1; never raises."""
    started = time.perf_counter()
    case, task = job.case, job.task
    source = previous.prediction if isinstance(previous, CaseOutcome) else previous
    source_id = previous.case.id if isinstance(previous, CaseOutcome) else (
        Case(source.task["load_mass"], source.task["assist"]["waist"], source.task["assist"]["knee"]).id
        if source is not None else "")
    if source is not None and not source.success:
        source = None
    attempts: list[tuple[str, Prediction]] = []
    try:
        def attempt(label: str, warm: Prediction | None) -> Prediction:
            p = _attempt(job, warm)
            attempts.append((label, p))
            return p

        cold_done = False
        if source is not None and job.warm_start != "off":
            p = attempt(f"warm:{source_id}", source)
            if job.warm_start == "check" or not p.success or not _warm_bound_ok(p, source, task):
                attempt("cold", None)
                cold_done = True
        else:
            attempt("cold", None)
            cold_done = True
        k = 0
        while len(attempts) < job.n_starts:
            if not cold_done:
                attempt("cold", None)
                cold_done = True
                continue
            best = min((p for _, p in attempts), key=lambda p: (not p.success, _total(p)))
            k += 1
            attempt(f"perturbed:{k}", _perturbed(best, task, _seed(case.id, k)))
    except ValueError as exc:  # the task has no feasible start (e.g. the load out of reach): not retried
        if not any(p.success for _, p in attempts):  # a failed warm start from a neighbour does not hide why
            return CaseOutcome(case, failure_record(case, "invalid_task", str(exc), started))
    except Exception as exc:  # noqa: BLE001 - a failed case is recorded, the sweep goes on
        if not attempts:
            msg = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=4)}"
            return CaseOutcome(case, failure_record(case, "error", msg, started))
    label, best = attempts[0]
    for lab, p in attempts[1:]:
        if _better(p, best):
            label, best = lab, p
    log = [_log_entry(lab, p) for lab, p in attempts]
    return CaseOutcome(case, _record(case, label, best, log, time.perf_counter() - started), best)


def solve_from_neighbour(job: CaseJob, neighbour: Case, source: Prediction) -> CaseOutcome:
    """One warm start of a case from a neighbour's optimum (the neighbour pass, runs on a worker); never
    raises: an exception is a failed start."""
    started = time.perf_counter()
    try:
        p = _attempt(job, source)
    except Exception as exc:  # noqa: BLE001 - a failed start leaves the case as it was
        return CaseOutcome(job.case, failure_record(job.case, "error", f"{type(exc).__name__}: {exc}", started))
    label = f"neighbour:{neighbour.id}"
    log = [_log_entry(label, p, _total(source))]
    return CaseOutcome(job.case, _record(job.case, label, p, log, time.perf_counter() - started), p)


def merged_outcome(old: CaseOutcome | None, new: CaseOutcome) -> CaseOutcome:
    """A case's outcome after one more start (`new`; `old` None: its first): the better prediction, every start in
    the log. A case without a prediction (an invalid task, an error) keeps its record and reason unless the new
    start converged."""
    if old is None:
        return new
    log = old.record.get("log", []) + new.record.get("log", [])
    wall = float(old.record.get("wall_time", 0.0)) + float(new.record.get("wall_time", 0.0))
    better = new.prediction is not None and (new.prediction.success if old.prediction is None
                                             else _better(new.prediction, old.prediction))
    keep = new if better else old
    if keep.prediction is None:
        return CaseOutcome(old.case, {**old.record, "log": log, "starts": len(log), "attempts": _attempts(log),
                                      "wall_time": wall})
    return CaseOutcome(old.case, _record(old.case, keep.record["start"], keep.prediction, log, wall), keep.prediction)


def warm_sources(grid: StudyGrid, todo: Sequence[Case], done: Mapping[str, Mapping[str, Any]], store: StudyStore,
                 warm_start: str) -> dict[str, Case | Prediction | None]:
    """The warm start of each case of `todo` (the warm-start tree; `done`: the records in `store`): its nearest
    ancestor that is in `todo` too (that Case, whose outcome it then waits for) or stored with a converged
    prediction (that Prediction); None: a cold start, and every case's with ``warm_start="off"``. The tree is
    also the task graph: without warm starts the cases are independent."""
    pending = {c.id for c in todo}

    def source(case: Case) -> Case | Prediction | None:
        parent = grid.parent(case)
        while parent is not None:
            if parent.id in pending:
                return parent
            if done.get(parent.id, {}).get("success"):
                pred = store.prediction(parent.id)
                if pred is not None:
                    return pred
            parent = grid.parent(parent)
        return None

    return {c.id: (source(c) if warm_start != "off" else None) for c in todo}


def tried_starts(outcomes: Mapping[str, CaseOutcome | None]) -> dict[str, set[tuple[str, float]]]:
    """The neighbour starts each case has had, from its log: (label, the neighbour's minimised value), so that
    a resumed study does not repeat them."""
    return {cid: {(e["label"], round(e["source_value"], 6)) for e in (o.record.get("log", []) if o else [])
                  if e["label"].startswith("neighbour:")} for cid, o in outcomes.items()}


def neighbour_proposals(grid: StudyGrid, cases: Sequence[Case], outcomes: Mapping[str, CaseOutcome | None],
                        jobs: Mapping[str, CaseJob], tried: dict[str, set[tuple[str, float]]],
                        first_round: bool) -> list[tuple[Case, Case, Prediction]]:
    """One round of the neighbour pass: (case, neighbour, its prediction) for each start to make, each added to
    `tried`. A case starts from the converged neighbour whose motion costs the least under the case's load and
    assist (``neighbour_bound``), when that is at least NEIGHBOUR_GAIN below the case's own optimum (or the case
    failed); in the opening round the roots (the no-assist cases) also start from the other loads' roots whatever
    their bound. No start is repeated."""
    proposals = []
    for c in cases:
        own = outcomes[c.id].prediction if outcomes[c.id] is not None else None
        own_value = _total(own) if own is not None and own.success else math.inf
        picks, best = [], None
        for nb in grid.neighbours(c):
            o = outcomes.get(nb.id)
            src = o.prediction if o is not None else None
            if src is None or not src.success:
                continue
            key = (f"neighbour:{nb.id}", round(_total(src), 6))
            if key in tried[c.id]:
                continue
            if first_round and nb.load != c.load and grid.parent(c) is None:
                picks.append((nb, src, key))  # a root from the other loads' roots, whatever the bound
                continue
            try:
                bound = neighbour_bound(src, jobs[c.id].task)
            except Exception:  # noqa: BLE001 - no bound (e.g. another duration): no start from there
                continue
            if bound < own_value * (1 - NEIGHBOUR_GAIN) and (best is None or bound < best[0]):
                best = (bound, (nb, src, key))
        for nb, src, key in picks + ([best[1]] if best is not None else []):
            tried[c.id].add(key)
            proposals.append((c, nb, src))
    return proposals


__all__ = ("CaseJob", "NEIGHBOUR_GAIN", "NEIGHBOUR_ROUNDS", "WARM_MODES", "failure_record", "merged_outcome",
           "neighbour_bound", "neighbour_proposals", "solve_case", "solve_from_neighbour", "tried_starts",
           "warm_sources")

"""Assist-design studies: a grid of lifts (load × waist assist × knee assist) solved in parallel on Dask.

``run_sweep`` puts the parts together:

* studies/grid.py: the grid, its cases, the warm-start tree and the neighbours (``StudyGrid``);
* studies/policy.py: the starts each case takes (warm-start tree, multi-start, neighbour pass) and the result it
  keeps;
* studies/store.py: the output folder (settings, one JSON file per case, the table), which makes a sweep
  resumable;
* studies/cluster.py: where the solves run (a Dask cluster, or this process).

A sweep solves the cases of the grid that are not yet stored (failed ones too with ``retry_failed``), the
missing ones warm-starting from stored neighbours, then, unless ``warm_start="off"``, runs the neighbour pass
over the whole grid, and writes the table. A failed case (solver failure, a task with no feasible posture, an
exception, a lost worker) is recorded with its status and does not stop the sweep. Bad input (an empty or
malformed grid, duplicate values, an unreachable scheduler, an unwritable output folder, settings that differ
from those of the study already in the folder) raises ``StudyError`` with one clear message before any work
starts.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..lift.problem import ProblemOptions
from ..lift.results import Prediction
from ..lift.solve import SolverOptions
from ..lift.tasks import LiftTask
from .cluster import SYNCHRONOUS, check_scheduler, open_client, solve_starts, solve_tree
from .grid import CHAPTER_ASSISTS, CHAPTER_LOADS, Case, StudyError, StudyGrid
from .policy import (NEIGHBOUR_ROUNDS, WARM_MODES, CaseJob, merged_outcome, neighbour_proposals,
                           solve_case, tried_starts, warm_sources)
from .store import CaseOutcome, StudyStore, load_study, study_settings, sweep_settings


@dataclass
class SweepResult:
    """What a sweep did: the table of the grid, the cases computed now, skipped (already done) and failed."""

    out_dir: Path
    table: Any  # pandas.DataFrame
    computed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    wall_time: float = 0.0
    n_workers: int = 0
    scheduler: str = ""
    neighbour_starts: int = 0
    improved: list[str] = field(default_factory=list)

    def summary(self) -> str:
        t = self.table
        lines = [f"{len(t)} cases in {self.out_dir}: {len(self.computed)} computed now"
                 f"{f' on {self.n_workers} worker' + ('s' if self.n_workers != 1 else '') + f' ({self.scheduler})' if self.computed else ''}, "
                 f"{len(self.skipped)} already done, {int((~t['success']).sum())} failed; "
                 f"wall time {self.wall_time:.1f} s"]
        if self.neighbour_starts:
            lines.append(f"neighbour pass: {self.neighbour_starts} warm starts from neighbours, "
                         f"{len(set(self.improved))} cases improved")
        for _, row in t[t["best"]].iterrows():
            change = "" if math.isnan(row["percent_change"]) else f" ({row['percent_change']:+.1f} % vs no assist)"
            lines.append(f"best for {row['load']:g} kg: waist {row['waist']:g}, knee {row['knee']:g} N·m, "
                         f"{row['objective']} {row['objective_value']:.1f}{change}")
        return "\n".join(lines)


def _validate(grid: Any, base: LiftTask, po: ProblemOptions, so: SolverOptions, warm: str, n_starts: Any,
              n_workers: Any) -> list[Case]:
    if not isinstance(grid, StudyGrid):
        raise StudyError(f"grid must be a StudyGrid, got {type(grid).__name__}")
    if warm not in WARM_MODES:
        raise StudyError(f"warm_start must be one of {WARM_MODES}, got {warm!r}")
    if isinstance(n_starts, bool) or not isinstance(n_starts, int) or not 1 <= n_starts <= 50:
        raise StudyError(f"n_starts must be an integer within [1, 50], got {n_starts!r}")
    if n_workers is not None and (isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1):
        raise StudyError(f"n_workers must be a positive integer, got {n_workers!r}")
    try:
        po.validate()
        so.validate()
        base.validate()
        model = base.model()
        cases = grid.cases()
        for c in cases:
            t = c.task(base)
            t.validate()
        base.check_path(model)
        base.check_reach(model)
    except StudyError:
        raise
    except ValueError as exc:
        raise StudyError(f"invalid study task: {exc}") from None
    return cases


def run_sweep(grid: StudyGrid | None = None, out_dir: str | Path = "build/study", *,
              base_task: LiftTask | None = None, problem_options: ProblemOptions | None = None,
              solver_options: SolverOptions | None = None, scheduler: str | None = None,
              n_workers: int | None = None, client: Any = None, warm_start: str = "auto", n_starts: int = 1,
              retry_failed: bool = False, overwrite: bool = False, progress: bool = True,
              connect_timeout: float = 10.0, dashboard: bool = False, warm_max_iter: int = 100) -> SweepResult:
    """Solve every case of `grid` (default: the chapter's 52) that is not yet in `out_dir`, in parallel.

    base_task: the lift (path, duration, subject, objective) whose load and assist the grid varies.
    problem_options default to ``ProblemOptions(threads=1)`` (one process per core already fills the machine).
    scheduler: None for a new LocalCluster of `n_workers` processes (default: all cores), ``tcp://HOST:PORT``
    for an existing cluster, or ``"synchronous"`` to solve in this process; or pass a ready `client`.
    warm_max_iter caps the iterations of a warm-started solve (a warm start that stalls falls back to cold).
    Returns the table of the grid (also written as table.csv and table.parquet) and what was done."""
    t0 = time.perf_counter()
    grid = StudyGrid() if grid is None else grid
    base = LiftTask() if base_task is None else base_task
    po = ProblemOptions(threads=1) if problem_options is None else problem_options
    so = SolverOptions() if solver_options is None else solver_options
    cases = _validate(grid, base, po, so, warm_start, n_starts, n_workers)
    if client is None:
        check_scheduler(scheduler)
    store = StudyStore(out_dir)
    settings = sweep_settings(grid, base, po, so, warm_start, n_starts)
    store.check(settings, overwrite=overwrite)
    done = {} if overwrite else store.records([c.id for c in cases])
    todo = [c for c in cases if c.id not in done or (retry_failed and not done[c.id].get("success"))]
    skipped = [c.id for c in cases if c not in todo]
    result = SweepResult(store.path, None, [], skipped)
    if isinstance(warm_max_iter, bool) or not isinstance(warm_max_iter, int) or warm_max_iter < 1:
        raise StudyError(f"warm_max_iter must be a positive integer, got {warm_max_iter!r}")
    jobs = {c.id: CaseJob(c, c.task(base), po, so, warm_start, n_starts, warm_max_iter) for c in todo}
    sources = warm_sources(grid, todo, done, store, warm_start)
    with contextlib.ExitStack() as stack:
        cl = client
        if todo and client is None and scheduler != SYNCHRONOUS:  # connect before any work starts
            cl = stack.enter_context(open_client(scheduler, n_workers, connect_timeout, dashboard))
        store.prepare(settings, overwrite=overwrite)
        if todo:
            label = scheduler or ("local cluster" if client is None else "the given client")
            _sweep_cases(cl, label, todo, jobs, sources, store, result, progress)
            if warm_start != "off":
                starts = {c.id: CaseJob(c, c.task(base), po, so, warm_start, 1, warm_max_iter) for c in cases}
                _neighbour_pass(cl, grid, cases, starts, store, result, progress)
    result.table = store.write_table(cases)
    result.wall_time = time.perf_counter() - t0
    return result


def _sweep_cases(client: Any, scheduler: str | None, todo: list[Case], jobs: dict[str, CaseJob],
                 sources: dict[str, Case | Prediction | None], store: StudyStore, result: SweepResult,
                 progress: bool) -> None:
    """Solve `todo` on the Dask `client` (None: in this process), storing each outcome as it arrives."""
    from tqdm.auto import tqdm

    bar = tqdm(total=len(todo), desc="sweep", unit="case", disable=not progress, dynamic_ncols=True)

    def record(outcome: CaseOutcome) -> None:
        store.save(outcome)
        result.computed.append(outcome.case.id)
        if not outcome.record.get("success"):
            result.failed.append(outcome.case.id)
        bar.set_postfix(failed=len(result.failed), refresh=False)
        bar.update(1)

    try:
        result.n_workers = solve_tree(client, todo, jobs, sources, record)
        result.scheduler = SYNCHRONOUS if client is None else scheduler
    finally:
        bar.close()


def _neighbour_pass(client: Any, grid: StudyGrid, cases: list[Case], jobs: dict[str, CaseJob], store: StudyStore,
                    result: SweepResult, progress: bool) -> None:
    """Leave the local optima the warm-start tree fell into (studies.policy.neighbour_proposals), in rounds until
    no neighbour promises a gain (at most NEIGHBOUR_ROUNDS); a start is kept when it improves the case, and no
    start is repeated (also not when resumed)."""
    from tqdm.auto import tqdm

    outcomes = {c.id: store.outcome(c) for c in cases}
    tried = tried_starts(outcomes)
    bar = tqdm(desc="neighbours", unit="start", disable=not progress, dynamic_ncols=True)
    try:
        for rnd in range(NEIGHBOUR_ROUNDS):
            proposals = neighbour_proposals(grid, cases, outcomes, jobs, tried, first_round=rnd == 0)
            if not proposals:
                break
            bar.total = (bar.total or 0) + len(proposals)
            for new in solve_starts(client, proposals, jobs):
                merged = merged_outcome(outcomes[new.case.id], new)
                if merged.prediction is not None and merged.prediction is new.prediction:
                    result.improved.append(new.case.id)
                outcomes[new.case.id] = merged
                store.save(merged)
                result.neighbour_starts += 1
                bar.update(1)
    finally:
        bar.close()


__all__ = ("CHAPTER_ASSISTS", "CHAPTER_LOADS", "Case", "CaseOutcome", "StudyError", "StudyGrid", "StudyStore",
           "SweepResult", "load_study", "open_client", "run_sweep", "solve_case", "study_settings")

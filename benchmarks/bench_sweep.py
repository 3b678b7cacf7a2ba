#!/usr/bin/env python3
"""Assist-design sweep on Dask: wall time of the grid on 1 and on N local worker processes, and the speed-up.

Each run solves the whole grid from scratch (a fresh study folder) on a new LocalCluster (one thread per
worker), so its wall time includes starting the workers and building the NLP once in each of them. The
default grid is the chapter's 52 cases (target with two cores: at most 30 s with 2 workers).
Usage::

    python benchmarks/bench_sweep.py                                   # 52 cases, 1 then 2 workers
    python benchmarks/bench_sweep.py --loads 15 --waists 20,40 --knees 20,40 --times 5   # a reduced grid
    python benchmarks/bench_sweep.py --workers 2 --warm-start off      # one run, cold starts
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

from exo_motion_predictor.lift.problem import HESSIANS, ProblemOptions
from exo_motion_predictor.lift.solve import SolverOptions
from exo_motion_predictor.studies.sweep import StudyGrid, run_sweep

TARGET_S = 30.0  # s: the full 52-case sweep with 2 workers on two cores


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--loads", default="15,30")
    ap.add_argument("--waists", default="10,20,30,40,50")
    ap.add_argument("--knees", default="10,20,30,40,50")
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--workers", default="1,2", help="worker counts to time, comma-separated (default 1,2)")
    ap.add_argument("--times", type=int, default=11, help="time-grid points (default 11)")
    ap.add_argument("--control-points", type=int, default=6)
    ap.add_argument("--hessian", choices=HESSIANS, default=ProblemOptions.hessian)
    ap.add_argument("--gauss-newton-period", type=int, default=ProblemOptions.gauss_newton_period,
                    help="iterates between evaluations of the Gauss–Newton term's torque Jacobian (quasi-static)")
    ap.add_argument("--max-time", type=float, default=120.0, help="solver wall-time limit per solve (s)")
    ap.add_argument("--max-iter", type=int, default=500)
    ap.add_argument("--warm-start", choices=("auto", "check", "off"), default="auto")
    ap.add_argument("--keep", metavar="DIR", help="keep the study folders under DIR (default: a temp folder)")
    args = ap.parse_args(argv)
    try:
        grid = StudyGrid.parse(args.loads, args.waists, args.knees, baseline=not args.no_baseline)
        counts = [int(w) for w in args.workers.split(",")]
        if not counts or min(counts) < 1:
            raise ValueError("--workers must list positive integers")
    except ValueError as exc:
        print(f"bench_sweep: error: {exc}", file=sys.stderr)
        return 2
    po = ProblemOptions(n_control=args.control_points, n_times=args.times, threads=1, hessian=args.hessian,
                        gauss_newton_period=args.gauss_newton_period)
    so = SolverOptions(max_time=args.max_time, max_iter=args.max_iter)
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    n = len(grid.cases())
    print(f"grid: {n} cases (loads {args.loads}; waist {args.waists}; knee {args.knees}"
          f"{'' if args.no_baseline else '; + no assist'}), n_control {po.n_control}, n_times {po.n_times}, "
          f"{po.hessian} Hessian (Gauss–Newton period {po.gauss_newton_period}), warm start {args.warm_start}", flush=True)
    walls: dict[int, float] = {}
    try:
        for w in counts:
            t0 = time.perf_counter()
            r = run_sweep(grid, root / f"workers{w}", problem_options=po, solver_options=so, n_workers=w,
                          warm_start=args.warm_start, overwrite=True, progress=True)
            walls[w] = time.perf_counter() - t0
            t = r.table
            print(f"{w} worker(s): {walls[w]:7.1f} s wall for {len(r.computed)} cases "
                  f"({walls[w] / max(len(r.computed), 1):.1f} s/case), {int((~t['success']).sum())} failed, "
                  f"mean solve {t['solve_time'].mean():.1f} s, {t['iterations'].sum()} iterations", flush=True)
    finally:
        if not args.keep:
            shutil.rmtree(root, ignore_errors=True)
    if 1 in walls:
        for w in counts:
            if w != 1:
                print(f"speed-up of {w} workers over 1: {walls[1] / walls[w]:.2f}x "
                      f"(parallel efficiency {100 * walls[1] / walls[w] / w:.0f} %)")
    if n == 52 and 2 in walls:
        verdict = "met" if walls[2] <= TARGET_S else "NOT met"
        print(f"target: the 52-case sweep in <= {TARGET_S:.0f} s on 2 workers: {walls[2]:.1f} s, {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

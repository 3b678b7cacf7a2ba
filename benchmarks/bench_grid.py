#!/usr/bin/env python3
"""How a cold solve of the default 15 kg task grows with the time grid and the control points (issue 14).

Run: scripts/run.sh python benchmarks/bench_grid.py [--control 6 10] [--times 7 11 21 31]

One cold solve per size (build apart): variables, constraints, build and solve time, iterations, effort, status.
The grid must be finer than the splines: with about as many control points as grid points the effort on the
grid drops far below that of finer grids (the torques between the grid points are not seen).
"""

from __future__ import annotations

import argparse

from exo_motion_predictor.problem import ProblemOptions
from exo_motion_predictor.solve import predict_lift
from exo_motion_predictor.tasks import LiftTask


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--control", type=int, nargs="+", default=[6, 10], help="control points per DOF")
    ap.add_argument("--times", type=int, nargs="+", default=[7, 11, 21, 31], help="time-grid points")
    args = ap.parse_args()
    task = LiftTask()
    for nc in args.control:
        for nt in args.times:
            p = predict_lift(task, ProblemOptions(n_control=nc, n_times=nt))
            print(f"{nc:2d} control points, {nt:2d} grid points: {p.n_variables} variables, {p.n_constraints} "
                  f"constraints; build {p.build_time:.2f} s, cold {p.solve_time:.2f} s, {p.iterations} iterations, "
                  f"effort {p.effort_objective:.1f}, {p.status}", flush=True)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""How a cold solve of the default 15 kg task grows with the time grid and the control points.

Run: scripts/run.sh python benchmarks/bench_grid.py [--control 6 10] [--times 7 11 21 31] [--tasks coarse|barrier]

One cold solve per size (build apart): variables, constraints, build and solve time, iterations, effort, status.
On grids finer than SolverOptions.coarse_grid the solve starts from the coarse grid's solution; a second solve
of the same size without that start (coarse_grid=None, the inverse-kinematics guess) is printed beside it.
With --tasks coarse, twelve tasks (loads 5-30 kg, assists, a slower lift) at the chapter's size, with and without
the coarse start alternately: times, iterations and minimised values (effort + joint-limit term), and the medians;
with --tasks barrier the same with the monotone barrier (SolverOptions.barrier, default) and the adaptive one.
The grid must be finer than the splines: with about as many control points as grid points the effort on the
grid drops far below that of finer grids (the torques between the grid points are not seen).
"""

from __future__ import annotations

import argparse
import statistics

from exo_motion_predictor.lift.problem import ProblemOptions
from exo_motion_predictor.lift.solve import SolverOptions, predict_lift
from exo_motion_predictor.lift.tasks import Assist, LiftTask

CHAPTER = ProblemOptions(n_control=10, n_times=31)
TASKS = {f"{load:g} kg {waist:g}/{knee:g} N·m{' 1.5 s' if duration != 1.0 else ''}":
         LiftTask(load_mass=load, duration=duration, assist=Assist(waist=waist, knee=knee))
         for load, waist, knee, duration in ((15, 0, 0, 1.0), (30, 0, 0, 1.0), (15, 20, 20, 1.0), (30, 50, 10, 1.0),
                                             (10, 0, 40, 1.0), (20, 0, 0, 1.0), (5, 0, 0, 1.0), (15, 40, 0, 1.0),
                                             (25, 30, 30, 1.0), (15, 10, 10, 1.5), (10, 20, 0, 1.0), (25, 0, 20, 1.0))}


def compare_tasks(solvers: dict[str, SolverOptions]) -> None:
    """Each of TASKS at the chapter's size with each of the two solvers' options (builds first, apart)."""
    for so in solvers.values():
        predict_lift(LiftTask(), CHAPTER, so)
    times: dict[str, list[float]] = {label: [] for label in solvers}
    iterations: dict[str, int] = {label: 0 for label in solvers}
    ratios = []
    for name, task in TASKS.items():
        line, values = [], []
        for label, so in solvers.items():
            p = predict_lift(task, CHAPTER, so)
            times[label].append(p.solve_time)
            iterations[label] += p.iterations
            values.append(p.effort_objective + p.discomfort_objective)
            line.append(f"{label} {p.solve_time:.2f} s, {p.iterations} iterations, "
                        f"{values[-1]:,.1f}{'' if p.success else ' ' + p.status}")
        ratios.append(values[0] / values[1] - 1)
        print(f"{name:22s} {'; '.join(line)} ({100 * ratios[-1]:+.2f} %)", flush=True)
    (a, first), (b, second) = times.items()
    print(f"median {statistics.median(first):.2f} s {a}, {statistics.median(second):.2f} s {b}; "
          f"worst {max(first):.2f} / {max(second):.2f} s; iterations {iterations[a]} / {iterations[b]}; faster in "
          f"{sum(x < y for x, y in zip(first, second))} of {len(TASKS)}; minimised values {100 * min(ratios):+.2f} … "
          f"{100 * max(ratios):+.2f} %")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--control", type=int, nargs="+", default=[6, 10], help="control points per DOF")
    ap.add_argument("--times", type=int, nargs="+", default=[7, 11, 21, 31], help="time-grid points")
    ap.add_argument("--tasks", choices=("coarse", "barrier"),
                    help="also the twelve tasks at the chapter's size, with and without the coarse start (coarse) "
                         "or with the monotone (default) and the adaptive barrier (barrier)")
    args = ap.parse_args()
    task = LiftTask()
    solvers = {"": SolverOptions(), "without the coarse start": SolverOptions(coarse_grid=None)}
    for nc in args.control:
        for nt in args.times:
            options = ProblemOptions(n_control=nc, n_times=nt)
            for label, so in solvers.items():
                if label and solvers[""].coarse_problem(options) is None:
                    continue  # the same solve
                p = predict_lift(task, options, so)
                print(f"{nc:2d} control points, {nt:2d} grid points{', ' + label if label else ''}: {p.n_variables} "
                      f"variables, {p.n_constraints} constraints; build {p.build_time:.2f} s, cold "
                      f"{p.solve_time:.2f} s, {p.iterations} iterations, effort {p.effort_objective:.1f}, {p.status}",
                      flush=True)
    if args.tasks == "coarse":
        compare_tasks({"coarse start": solvers[""], "without": solvers["without the coarse start"]})
    elif args.tasks == "barrier":
        compare_tasks({"monotone": SolverOptions(), "adaptive": SolverOptions(barrier="adaptive")})


if __name__ == "__main__":
    main()

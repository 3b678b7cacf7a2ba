"""Lift-prediction benchmark (issue 4): cold solve, warm re-solve, memory, and a naive formulation side by side.

Run: scripts/run.sh python benchmarks/bench_lift.py [--repeats 3] [--naive-cap 300] [--times 11] [--compiled off]

Prints, for the default 15 kg task without assist on the full 55-DOF model:
* which per-point functions run as machine code (--compiled, ProblemOptions.compiled; default "cached": those
  the set-up compiled);
* problem build time and the median cold solve time (build excluded) over --repeats solves, the median time of
  its initial guess, and the same cold solve with IPOPT's adaptive barrier (SolverOptions.barrier);
* a warm re-solve after a 10 N·m change of the waist assist, and the spread of twelve such re-solves (+10 N·m
  waist or knee from six tasks of 15 and 30 kg), with their efforts against cold solves of the same tasks;
* peak resident memory of the process;
* the same NLP (the same 161 variables, where a first user would more likely keep all 330 control points
  and 157 equality rows) solved the way a first CasADi user would write it (the
  MX graph with CasADi's own derivatives, IPOPT with a limited-memory Hessian, no code generation, all
  constraint rows), capped at --naive-cap seconds, and the ratio of the two times;
* the problem size next to the chapter's (330 variables, 1,766 constraints).
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import casadi as ca
import numpy as np
from threadpoolctl import threadpool_limits

from exo_motion_predictor.compiled import COMPILED
from exo_motion_predictor.problem import ProblemOptions, cached_problem
from exo_motion_predictor.solve import SolverOptions, task_parameters, _initial_guess, cached_solver, predict_lift
from exo_motion_predictor.tasks import Assist, LiftTask


TRANSITION_BASES = ((15.0, 0.0, 0.0), (15.0, 20.0, 20.0), (15.0, 40.0, 10.0), (30.0, 0.0, 0.0), (30.0, 20.0, 20.0),
                    (30.0, 40.0, 10.0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--naive-cap", type=float, default=300.0, help="wall-time cap of the naive solve, s")
    ap.add_argument("--times", type=int, default=11, help="time-grid points")
    ap.add_argument("--compiled", choices=COMPILED, default=COMPILED[0], help="ProblemOptions.compiled")
    args = ap.parse_args()
    options = ProblemOptions(n_times=args.times, compiled=args.compiled)
    task = LiftTask()
    model = task.model()

    t0 = time.perf_counter()
    problem = cached_problem(model, options, task.objective, task.solve_symmetric(model))
    solver = cached_solver(problem, SolverOptions(coarse_grid=None))  # the one predict_lift uses
    build = time.perf_counter() - t0

    cold = [predict_lift(task, options) for _ in range(args.repeats)]
    times = [p.solve_time for p in cold]
    ref = cold[0]
    adaptive = [predict_lift(task, options, SolverOptions(barrier="adaptive")) for _ in range(args.repeats)]
    adaptive_times = [p.solve_time for p in adaptive]
    prm, par = task_parameters(problem, task, model)
    guess_times = []
    with threadpool_limits(limits=1, user_api="blas"):  # as predict_lift runs it
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            x0 = _initial_guess(solver, task, prm)
            guess_times.append(time.perf_counter() - t0)
    warm = predict_lift(LiftTask(assist=Assist(waist=10.0)), options, warm_start=ref)
    cold_10 = predict_lift(LiftTask(assist=Assist(waist=10.0)), options)
    transitions = []  # (cold base, warm, cold) of +10 N·m waist or knee from neighbouring tasks
    for load, waist, knee in TRANSITION_BASES:
        base = predict_lift(LiftTask(load_mass=load, assist=Assist(waist=waist, knee=knee)), options)
        for dw, dk in ((10.0, 0.0), (0.0, 10.0)):
            new = LiftTask(load_mass=load, assist=Assist(waist=waist + dw, knee=knee + dk))
            transitions.append((base, predict_lift(new, options, warm_start=base), predict_lift(new, options)))
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    # the naive formulation: same NLP, CasADi's automatic derivatives of the MX graph, L-BFGS Hessian
    naive = ca.nlpsol("naive", "ipopt", problem.nlp, {
        "print_time": False, "error_on_fail": False,
        "ipopt": {"hessian_approximation": "limited-memory", "print_level": 0, "sb": "yes",
                  "max_wall_time": args.naive_cap, "tol": SolverOptions().tol}})
    t0 = time.perf_counter()
    res = naive(x0=x0, p=par, lbx=problem.lbx, ubx=problem.ubx, lbg=problem.lbg, ubg=problem.ubg)
    naive_time = time.perf_counter() - t0
    naive_stats = naive.stats()
    naive_f = float(res["f"]) * 1e4

    print(f"problem: {problem.n * problem.nc} control points, {problem.nz} NLP variables after the linear relations; "
          f"{problem.lbg.size} constraints, {problem.torque_rows.size} of them torque limits (screened) "
          f"(chapter: 330 variables, 1,766 constraints); {args.times} time points")
    print(f"machine code (--compiled {args.compiled}): {', '.join(solver.oracle.machine_code) or 'none'}; "
          f"path projection: {', '.join(solver._path_oracle.machine_code) or 'none'}")
    print(f"build (problem + solver, once per subject and grid): {build:.2f} s")
    print(f"cold solve: median {statistics.median(times):.2f} s over {len(times)} "
          f"({', '.join(f'{t:.2f}' for t in times)} s), {ref.iterations} iterations, status {ref.status}, "
          f"effort {ref.effort_objective:.1f} N²·m²·s")
    print(f"its initial guess on this grid (inverse kinematics, path projection; solve._initial_guess): median "
          f"{statistics.median(guess_times):.2f} s ({', '.join(f'{t:.2f}' for t in guess_times)} s)"
          + ("" if SolverOptions().coarse_problem(options) is None else ", not used: the cold solve starts from "
             "the coarse grid's solution"))
    print(f"the same with IPOPT's adaptive barrier (SolverOptions(barrier='adaptive'), before the eighth round): "
          f"median {statistics.median(adaptive_times):.2f} s ({', '.join(f'{t:.2f}' for t in adaptive_times)} s), "
          f"{adaptive[0].iterations} iterations, effort {adaptive[0].effort_objective:.1f} N²·m²·s")
    print(f"warm re-solve after +10 N·m waist assist: {warm.solve_time:.2f} s, {warm.iterations} iterations, "
          f"effort {warm.effort_objective:.1f} (cold: {cold_10.solve_time:.2f} s, {cold_10.iterations} iterations, "
          f"effort {cold_10.effort_objective:.1f})")
    wt = [w.solve_time for _, w, _ in transitions]
    print(f"warm re-solves after +10 N·m waist or knee from {len(TRANSITION_BASES)} tasks (kg, waist, knee N·m: "
          f"{', '.join('/'.join(f'{v:g}' for v in b) for b in TRANSITION_BASES)}): median {statistics.median(wt):.2f} s "
          f"({min(wt):.2f}-{max(wt):.2f} s), iterations {', '.join(str(w.iterations) for _, w, _ in transitions)} "
          f"(median {statistics.median([w.iterations for _, w, _ in transitions]):.0f}), "
          f"{sum(not w.success for _, w, _ in transitions)} failed; their bases' cold solves: median "
          f"{statistics.median([b.solve_time for b, _, _ in transitions[::2]]):.2f} s")
    rel = [w.effort_objective / c.effort_objective - 1 for _, w, c in transitions]
    print(f"their efforts against cold solves of the same tasks: {', '.join(f'{r:+.2%}' for r in rel)} "
          f"(cold median {statistics.median([c.solve_time for _, _, c in transitions]):.2f} s)")
    print(f"peak memory: {peak_mb:.0f} MB")
    print(f"naive (MX graph, CasADi derivatives, limited-memory Hessian): {naive_time:.1f} s, "
          f"{naive_stats.get('iter_count')} iterations, status {naive_stats.get('return_status')}, effort {naive_f:.1f}")
    print(f"ratio naive / ours (cold): {naive_time / statistics.median(times):.1f}x (adaptive barrier: "
          f"{naive_time / statistics.median(adaptive_times):.1f}x)"
          + ("" if naive_stats.get("success") else f" (naive did not converge within its cap of {args.naive_cap:.0f} s)"))
    print(f"effort difference ours vs naive: {np.abs(ref.effort_objective - naive_f) / ref.effort_objective:.2%}")


if __name__ == "__main__":
    main()

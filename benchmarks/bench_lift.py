"""Lift-prediction benchmark: cold solve, warm re-solve, memory, and a naive formulation side by side.

Run: scripts/run.sh python benchmarks/bench_lift.py [--repeats 3] [--naive both|control-points|reduced] [--naive-cap 2400]
     [--times 11] [--compiled off]

Prints, for the default 15 kg task without assist on the full 55-DOF model:
* which per-point functions run as machine code (--compiled, ProblemOptions.compiled; default "cached": those
  the set-up compiled);
* problem build time and the median cold solve time (build excluded) over --repeats solves, the median time of
  its initial guess, the same cold solve with IPOPT's adaptive barrier (SolverOptions.barrier), and with the
  bent-knee start's inverse kinematics in the calling thread after the standing start's solve instead of in a
  thread of its own during it (solve._later_postures);
* a warm re-solve after a 10 N·m change of the waist assist, and the spread of twelve such re-solves (+10 N·m
  waist or knee from six tasks of 15 and 30 kg), with their efforts against cold solves of the same tasks;
* peak resident memory of the process;
* the naive formulation (``--naive``), the way a first CasADi user writes the problem: an MX graph with CasADi's
  own derivatives, IPOPT with a limited-memory Hessian, no code generation, every constraint row, from our
  initial guess's motion; capped at --naive-cap seconds each, and the ratios of the times:
  - "control-points": the same problem (the same feasible motions and objective) as a first user writes it
    (``control_point_form``): every DOF's control points as variables (330, as the chapter counts them), both
    sides' rows, and the relations our variables substitute (static ends, toes flat, the symmetric task's
    left = right) as equality rows;
  - "reduced": our NLP itself (``LiftProblem.nlp``: the symmetry mode's free variables, 96 on the default grid),
    which gives the naive solve the symmetry mode's halved variables and the substituted relations (the halved
    variables are one of the ways the solver is fast);
* the problem size next to the chapter's (330 variables, 1,766 constraints).
"""

from __future__ import annotations

import argparse
import contextlib
import resource
import statistics
import time

import casadi as ca
import numpy as np
from threadpoolctl import threadpool_limits

from exo_motion_predictor.lift import solve
from exo_motion_predictor.lift.compiled import COMPILED
from exo_motion_predictor.lift.problem import OBJECTIVE_SCALE, LiftProblem, ProblemOptions, cached_problem
from exo_motion_predictor.lift.solve import SolverOptions, task_parameters, _initial_guess, cached_solver, predict_lift
from exo_motion_predictor.lift.tasks import Assist, LiftTask


TRANSITION_BASES = ((15.0, 0.0, 0.0), (15.0, 20.0, 20.0), (15.0, 40.0, 10.0), (30.0, 0.0, 0.0), (30.0, 20.0, 20.0),
                    (30.0, 40.0, 10.0))


def control_point_form(problem: LiftProblem, full: LiftProblem) -> tuple[dict[str, ca.MX], dict[str, np.ndarray]]:
    """`problem`'s NLP as a first user writes the chapter's (section 4): the control points P of every DOF as the
    variables, with the joint limits as bounds; the rows of `full` (the problem without the symmetry mode: both
    feet, both sides' clearance, every torque limit) and, as equality rows, the relations that `problem`'s
    variables z substitute (P = E z: the static ends repeat a control point, the toes lie flat, in the symmetry
    mode the left side equals the right). Returns the NLP {x, p, f, g} and its bounds."""
    E = problem.E
    pairs = [(r, rows[0]) for rows in (np.flatnonzero(E[:, j]) for j in range(E.shape[1])) for r in rows[1:]]
    fixed = np.flatnonzero(~E.any(axis=1))
    A = np.zeros((len(pairs) + fixed.size, E.shape[0]))
    for i, (r, r0) in enumerate(pairs):
        A[i, r], A[i, r0] = 1.0, -1.0
    A[np.arange(len(pairs), A.shape[0]), fixed] = 1.0
    P, par = ca.MX.sym("P", E.shape[0]), ca.MX.sym("par", full.npar)
    f, g = full.objective_and_rows(P, par)
    lo, hi = full.model.limits()
    bounds = {"lbx": np.tile(lo, full.nc), "ubx": np.tile(hi, full.nc),
              "lbg": np.concatenate([full.lbg, np.zeros(A.shape[0])]),
              "ubg": np.concatenate([full.ubg, np.zeros(A.shape[0])])}
    return {"x": P, "p": par, "f": f, "g": ca.vertcat(g, ca.mtimes(ca.sparsify(ca.DM(A)), P))}, bounds


def solve_naive(nlp: dict[str, ca.MX], bounds: dict[str, np.ndarray], x0: np.ndarray, par: np.ndarray,
                cap: float) -> tuple[float, dict, float, float]:
    """The naive solve of `nlp` from x0 (CasADi's derivatives of the MX graph, limited-memory Hessian, our
    tolerance), capped at `cap` s: wall time, IPOPT's stats, the minimised value (N²·m²·s) and the largest
    violation of a row at the solution."""
    naive = ca.nlpsol("naive", "ipopt", nlp, {
        "print_time": False, "error_on_fail": False,
        "ipopt": {"hessian_approximation": "limited-memory", "print_level": 0, "sb": "yes",
                  "max_wall_time": cap, "tol": SolverOptions().tol}})
    t0 = time.perf_counter()
    res = naive(x0=x0, p=par, **bounds)
    elapsed = time.perf_counter() - t0
    g = np.asarray(res["g"]).ravel()
    violation = float(np.max(np.maximum(bounds["lbg"] - g, g - bounds["ubg"]), initial=0.0))
    return elapsed, naive.stats(), float(res["f"]) * OBJECTIVE_SCALE, violation


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--naive", choices=("both", "control-points", "reduced"), default="both",
                    help="the naive formulations to solve (module docstring)")
    ap.add_argument("--naive-cap", type=float, default=2400.0, help="wall-time cap of each naive solve, s")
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
    concurrent = solve._later_postures
    solve._later_postures = lambda *args: contextlib.nullcontext({})
    serial = [predict_lift(task, options) for _ in range(args.repeats)]
    solve._later_postures = concurrent
    serial_times = [p.solve_time for p in serial]
    assert all(np.array_equal(p.control_points, ref.control_points) for p in serial)  # the same solve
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

    # the naive formulations (module docstring), from our initial guess's motion
    naive = {}
    if args.naive in ("both", "control-points"):
        full = cached_problem(model, options, task.objective, False)
        nlp, bounds = control_point_form(problem, full)
        size = (f"every control point a variable: {problem.n * problem.nc} variables, {bounds['lbg'].size} rows, "
                f"{bounds['lbg'].size - full.lbg.size} of them the relations")
        naive["control-points"] = (solve_naive(nlp, bounds, problem.E @ x0, par, args.naive_cap), size)
    if args.naive in ("both", "reduced"):
        bounds = {"lbx": problem.lbx, "ubx": problem.ubx, "lbg": problem.lbg, "ubg": problem.ubg}
        naive["reduced"] = (solve_naive(problem.nlp, bounds, x0, par, args.naive_cap),
                            f"our NLP: {problem.nz} variables, {problem.lbg.size} rows")
    ours_f = float(problem.f_eval(problem.free_variables(ref.control_points), par)) * OBJECTIVE_SCALE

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
    print(f"the same with IPOPT's adaptive barrier (SolverOptions(barrier='adaptive'), formerly the default): "
          f"median {statistics.median(adaptive_times):.2f} s ({', '.join(f'{t:.2f}' for t in adaptive_times)} s), "
          f"{adaptive[0].iterations} iterations, effort {adaptive[0].effort_objective:.1f} N²·m²·s")
    print(f"the same with the later start's inverse kinematics after the first start's solve, in the calling thread: "
          f"median {statistics.median(serial_times):.2f} s ({', '.join(f'{t:.2f}' for t in serial_times)} s), "
          f"{statistics.median(serial_times) / statistics.median(times):.2f}x ours")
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
    for label, ((naive_time, stats, naive_f, violation), size) in naive.items():
        print(f"naive, {label} ({size}; MX graph, CasADi derivatives, limited-memory Hessian): {naive_time:.1f} s, "
              f"{stats.get('iter_count')} iterations, status {stats.get('return_status')}, minimised value "
              f"{naive_f:.1f} against our {ours_f:.1f} ({naive_f / ours_f - 1:+.2%}), rows held to {violation:.1e}")
        print(f"ratio naive ({label}) / ours (cold): {naive_time / statistics.median(times):.1f}x (adaptive barrier: "
              f"{naive_time / statistics.median(adaptive_times):.1f}x)"
              + ("" if stats.get("success") else f" (the naive solve did not converge within its cap of "
                                                 f"{args.naive_cap:.0f} s: a lower bound)"))


if __name__ == "__main__":
    main()

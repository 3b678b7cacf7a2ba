#!/usr/bin/env python3
"""Where a lift solve's time goes, and the fast paths against the reference paths, side by side.

Run: scripts/run.sh python benchmarks/bench_oracle.py [--repeats 3] [--seconds 0.3] [--chapter] [--no-compiled]

Three configurations of the same problem: the torques by Eq. (10) (``ProblemOptions(dynamics="lagrangian")``,
the reference) and by recursive Newton–Euler (the default), both in CasADi's virtual machine, and Newton–Euler
compiled (compiled.py; left out with --no-compiled). Prints, for the
default 15 kg task (its symmetric problem), in one run:
* the per-point functions of the oracle (FJ: outputs + Jacobian, F_lite, FH: quasi-static Hessian): SX
  instructions and time per call in each configuration (the compile time, or "cached", apart), next to
  Pinocchio's rnea and computeRNEADerivatives at the same state (free body, no load: the dynamics core
  only; biorbd-casadi, an optional peer, is compared in bench_dynamics.py); the largest difference
  Newton–Euler − Eq. (10) and compiled − VM over 200 random states;
* the initial guess's path projection: CasADi's derivatives of the MX graph (the former evaluation, rebuilt
  here) against oracle.PathOracle, same inputs: time, iterations, largest difference of the solutions;
* cold solves of the default task, the configurations alternately (--repeats each): medians, iterations,
  effort, and the part of each solve spent in the initial guess;
* warm re-plans after +10 N·m waist or knee from six tasks (bench_lift's twelve transitions), every
  configuration from the same cold bases: median and range;
* with --chapter, one cold solve at the chapter's size (10 control points, 31 grid points), each configuration;
* peak resident memory.
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import statistics
import sys
import time
from functools import partial
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_dynamics import PEER_PYTHON  # noqa: E402
from timing import per_call  # noqa: E402
from bench_lift import TRANSITION_BASES  # noqa: E402

from exo_motion_predictor.lift import solve  # noqa: E402
from exo_motion_predictor.body.body_model import random_state  # noqa: E402
from exo_motion_predictor.lift.oracle import machine_code  # noqa: E402
from exo_motion_predictor.lift.problem import N_PRM, ProblemOptions, cached_problem  # noqa: E402
from exo_motion_predictor.lift.solve import SolverOptions, cached_solver, predict_lift, task_parameters  # noqa: E402
from exo_motion_predictor.lift.tasks import Assist, LiftTask  # noqa: E402


def old_path_solver(problem) -> ca.Function:
    """The path projection as it was evaluated before PathOracle: CasADi's AD of the MX graph."""
    n, nc, nt = problem.n, problem.nc, problem.nt
    z, P0, PRMS = ca.MX.sym("z", problem.nz), ca.MX.sym("P0", n * nc), ca.MX.sym("prm", N_PRM * nt)
    P = ca.mtimes(ca.sparsify(ca.DM(problem.E)), z)
    kin = problem.F_kinematic.map(nt)(ca.mtimes(ca.reshape(P, n, nc), ca.DM(problem.basis.N.T)),
                                      ca.reshape(PRMS, N_PRM, nt))
    opts = {"ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-8, "max_iter": 200}, "print_time": False,
            "error_on_fail": False}
    return ca.nlpsol("path", "ipopt", {"x": z, "p": ca.vertcat(P0, PRMS), "f": ca.sumsqr(P - P0), "g": ca.vec(kin)},
                     opts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=0.3, help="measuring time per per-call figure, s")
    ap.add_argument("--chapter", action="store_true", help="also solve at the chapter's size (slow)")
    ap.add_argument("--no-compiled", action="store_true", help="leave out the compiled configuration")
    args = ap.parse_args()
    task = LiftTask()
    model = task.model()
    configs = {"Eq. (10) VM": ProblemOptions(dynamics="lagrangian", compiled="off"),
               "N-E VM": ProblemOptions(compiled="off")}
    if not args.no_compiled:
        configs["N-E compiled"] = ProblemOptions(compiled="build")
    problems, fns = {}, {}
    for key, opts in configs.items():
        t0 = time.perf_counter()
        problems[key] = p = cached_problem(model, opts, task.objective, task.solve_symmetric(model))
        build = time.perf_counter() - t0
        t0 = time.perf_counter()
        fns[key], _ = machine_code(p, ("FJ", "F_lite", "FH"), partial(getattr, p))  # "off": the graphs
        t_fns = time.perf_counter() - t0
        if opts.compiled != "off":
            print(f"{key}: compiling FJ, F_lite, FH: {t_fns:.1f} s "
                  f"({'from the cache' if t_fns < 1 else 'first use, then cached'})")
        else:
            print(f"{key}: build {build + t_fns:.2f} s (problem, FJ, F_lite, FH); SX instructions: F "
                  f"{p.F.n_instructions():,}, FJ {p.FJ.n_instructions():,}, F_lite {p.F_lite.n_instructions():,}, "
                  f"FH {p.FH.n_instructions():,}")
    problem = problems["N-E VM"]
    print(f"problem: {problem.nz} variables, {problem.lbg.size} constraints, {problem.nt} grid points")

    # ---------------------------------------------------------------- per point
    rng = np.random.default_rng(14)
    prm, par = task_parameters(problem, task, model)
    n = problem.n
    q = random_state(model, rng, 0.1)
    S, ns = problem.S, problem.ns  # the point functions' free coordinates y: x = (I₃ ⊗ S) y

    def free(qv: np.ndarray) -> np.ndarray:
        return S.T @ qv / S.sum(axis=0)

    y = np.concatenate([free(q), rng.normal(size=ns), rng.normal(scale=3.0, size=ns)])
    x = np.kron(np.eye(3), S) @ y
    sigma = rng.normal(size=problem.n_out)
    w = np.ones(problem.nb)
    inputs = {"FJ": (y, prm[:, 0]), "F_lite": (y, prm[:, 0], w, w), "FH": (y[:ns], prm[:, 0], sigma)}
    ys = np.vstack([np.concatenate([free(random_state(model, rng, 0.1)), rng.normal(size=2 * ns)])
                    for _ in range(200)]).T
    batch = {"FJ": (ys, prm[:, :1]), "F_lite": (ys, prm[:, :1], w, w),
             "FH": (ys[:ns], prm[:, :1], rng.normal(size=(problem.n_out, 200)))}
    print(f"per call from Python, one grid point (median), ms; derivatives w.r.t. the {3 * ns} free coordinates:")
    per_point = {}
    for k, (name, args_) in enumerate(inputs.items()):
        row = {key: per_call(lambda: fns[key][k](*args_), args.seconds, 7) for key in configs}
        per_point[name] = row
        outs = {}
        for key in configs:
            out = fns[key][k].map(200)(*batch[name])
            outs[key] = [np.asarray(ca.densify(v)) for v in ([out] if isinstance(out, ca.DM) else out)]
        diffs = [f"N-E - Eq. (10) {max(float(np.max(np.abs(a - b)) / np.max(np.abs(b))) for a, b in zip(outs['N-E VM'], outs['Eq. (10) VM'])):.1e} (relative)"]
        if "N-E compiled" in configs:
            diffs.append(f"compiled - VM {max(float(np.max(np.abs(a - b))) for a, b in zip(outs['N-E compiled'], outs['N-E VM'])):.1e}")
        print(f"  {name:7s} " + ", ".join(f"{key} {t * 1e3:7.3f}" for key, t in row.items())
              + f" (Eq. (10) / N-E VM {row['Eq. (10) VM'] / row['N-E VM']:.2f}x); over 200 states max |" + ", ".join(diffs))
    pm = pin.buildModelFromXML(model.to_urdf())
    pd = pm.createData()
    idx = np.array([pm.joints[pm.getJointId(nm)].idx_q for nm in model.dof_names])
    qp, vp, ap_ = (np.zeros(pm.nq) for _ in range(3))
    qp[idx], vp[idx], ap_[idx] = x[:n], x[n:2 * n], x[2 * n:]
    t_rnea = per_call(lambda: pin.rnea(pm, pd, qp, vp, ap_), args.seconds, 7)
    t_der = per_call(lambda: pin.computeRNEADerivatives(pm, pd, qp, vp, ap_), args.seconds, 7)
    print(f"  Pinocchio rnea {t_rnea * 1e6:.1f} µs, computeRNEADerivatives {t_der * 1e6:.1f} µs (free body); FJ / "
          "computeRNEADerivatives: " + ", ".join(f"{key} {t / t_der:.1f}x" for key, t in per_point["FJ"].items()))
    if PEER_PYTHON.exists():
        print("  biorbd-casadi: compared in benchmarks/bench_dynamics.py (free body, torques + Jacobian)")
    else:
        print("  biorbd-casadi: skipped (optional peer: benchmarks/peers/setup_biorbd.sh; compared in "
              "bench_dynamics.py)")

    # ---------------------------------------------------------------- path projection of the initial guess
    solver = cached_solver(problem, SolverOptions())
    captured = {}
    new_path = solver._path

    class Capture:
        def __call__(self, **kw):
            captured.update(kw)
            return new_path(**kw)

        def stats(self):
            return new_path.stats()

    solver._path = Capture()
    solve._initial_guess(solver, task, prm)
    solver._path = new_path
    old = old_path_solver(problem)
    res = {"old": [], "new": []}
    sols = {}
    with threadpool_limits(limits=1, user_api="blas"):
        for _ in range(args.repeats):
            for key, fn in (("old", old), ("new", new_path)):
                t0 = time.perf_counter()
                sols[key] = np.asarray(fn(**captured)["x"]).ravel()
                res[key].append((time.perf_counter() - t0, fn.stats()["iter_count"]))
    print(f"path projection (initial guess): CasADi AD of the MX graph median "
          f"{statistics.median(t for t, _ in res['old']):.2f} s ({res['old'][0][1]} iterations), PathOracle "
          f"{statistics.median(t for t, _ in res['new']):.2f} s ({res['new'][0][1]} iterations), ratio "
          f"{statistics.median(t for t, _ in res['old']) / statistics.median(t for t, _ in res['new']):.1f}x; "
          f"max |x difference| {np.abs(sols['old'] - sols['new']).max():.1e}")

    # ---------------------------------------------------------------- cold solves
    guess = {"t": 0.0}
    inner = solve._initial_guess

    def timed_guess(*a):
        t0 = time.perf_counter()
        out = inner(*a)
        guess["t"] += time.perf_counter() - t0
        return out

    solve._initial_guess = timed_guess
    cold = {key: [] for key in configs}
    for opts in configs.values():  # build every solver first
        predict_lift(task, opts)
    for _ in range(args.repeats):
        for key, opts in configs.items():
            guess["t"] = 0.0
            p = predict_lift(task, opts)
            cold[key].append((p.solve_time, guess["t"], p))
    solve._initial_guess = inner
    for key, runs in cold.items():
        p = runs[0][2]
        print(f"cold solve, {key:12s}: median {statistics.median(r[0] for r in runs):.2f} s "
              f"({', '.join(f'{r[0]:.2f}' for r in runs)}), of which initial guess median "
              f"{statistics.median(r[1] for r in runs):.2f} s; {p.iterations} iterations, effort "
              f"{p.effort_objective:.1f}, status {p.status}")
    ref_p = cold["Eq. (10) VM"][0][2]
    for key in list(configs)[1:]:
        p = cold[key][0][2]
        print(f"  same optimum, {key} vs Eq. (10) VM: effort difference "
              f"{abs(p.effort_objective - ref_p.effort_objective) / ref_p.effort_objective:.1e} (relative), max "
              f"|control point difference| {np.abs(p.control_points - ref_p.control_points).max():.1e}")

    # ---------------------------------------------------------------- warm re-plans
    warm = {key: [] for key in configs}
    for load, waist, knee in TRANSITION_BASES:
        base = predict_lift(LiftTask(load_mass=load, assist=Assist(waist=waist, knee=knee)), configs["Eq. (10) VM"])
        for dw, dk in ((10.0, 0.0), (0.0, 10.0)):
            new = LiftTask(load_mass=load, assist=Assist(waist=waist + dw, knee=knee + dk))
            for key, opts in configs.items():
                warm[key].append(predict_lift(new, opts, warm_start=base))
    for key, ps in warm.items():
        t = [p.solve_time for p in ps]
        print(f"warm re-plan after +10 N·m ({len(ps)} transitions), {key:12s}: median {statistics.median(t):.2f} s "
              f"({min(t):.2f}-{max(t):.2f} s), iterations median {statistics.median(p.iterations for p in ps):.0f}, "
              f"{sum(not p.success for p in ps)} failed, efforts median {statistics.median(p.effort_objective for p in ps):.1f}")

    if args.chapter:
        for key, opts in configs.items():
            p = predict_lift(task, dataclasses.replace(opts, n_control=10, n_times=31))
            print(f"chapter size (10 control points, 31 grid points: {p.n_variables} variables, {p.n_constraints} "
                  f"constraints), {key:12s}: cold {p.solve_time:.2f} s (build {p.build_time:.2f} s), "
                  f"{p.iterations} iterations, effort {p.effort_objective:.1f}, status {p.status}")
    print(f"peak memory: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()

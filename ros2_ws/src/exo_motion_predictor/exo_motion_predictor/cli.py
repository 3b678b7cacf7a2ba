"""Command line: ``exo-predict model`` (body model and URDF), ``exo-predict compile`` (machine code of the
per-point functions), ``exo-predict lift`` (predict a lift),
``exo-predict sweep`` (assist-design study on Dask) and ``exo-predict optimize-assist`` (optimal assist)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .body.body_model import HumanModel
from .lift.compiled import COMPILED
from .lift.task_fields import add_options, options_task
from .lift.tasks import LiftTask, task_with


def _model(args: argparse.Namespace) -> int:
    model = HumanModel(stature=args.stature, mass=args.mass)
    if args.urdf == "-":  # the URDF alone on stdout (e.g. robot_state_publisher's robot_description in a launch file)
        sys.stdout.write(model.to_urdf())
        return 0
    if args.urdf:
        path = Path(args.urdf)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(model.to_urdf(), encoding="utf-8")
        print(f"wrote {path}")
    print(f"DOF: {model.ndof} ({len(model.body_dofs)} body, {model.ndof - len(model.body_dofs)} global)")
    print(f"segments: {len(model.segments)} with mass (+{len(model.massless_segments)} massless links)")
    print(f"total mass: {model.total_mass:.2f} kg, stature {model.stature:.3f} m")
    return 0


def _lift(args: argparse.Namespace) -> int:
    from .lift.problem import ProblemOptions
    from .lift.solve import predict_lift

    if args.bag:  # before the solve: a bag that cannot be written fails at once
        from .recording import typestore, write_bag

        if Path(args.bag).exists():
            raise ValueError(f"--bag: {args.bag} exists; a recording goes into a new folder")
        try:
            typestore()
        except RuntimeError as exc:
            raise ValueError(f"--bag: {exc}") from None
    task, po, so = _task_options(args, threads=ProblemOptions.threads)
    prediction = predict_lift(task, po, so)
    print(prediction.summary())
    if args.out:
        prediction.save_json(args.out)
        print(f"wrote {args.out}")
    if args.csv:
        prediction.save_csv(args.csv)
        print(f"wrote {args.csv}")
    if args.bag:
        try:
            print(f"wrote {write_bag(args.bag, prediction, start_ns=time.time_ns())} (rosbag2, MCAP)")
        except OSError as exc:
            print(f"exo-predict: error: cannot record the bag: {exc}", file=sys.stderr)
            return 1
    if not prediction.success:
        print(f"exo-predict: error: the solve failed ({prediction.status})", file=sys.stderr)
        return 1
    return 0


def _compile(args: argparse.Namespace) -> int:
    from .lift.oracle import compile_problem
    from .lift.problem import ProblemOptions, cached_problem

    missing: list[str] = []
    # "both": the full mode without its initial guess, which a lift solved with both sides free does not use (it
    # starts from its mid-plane lift, solved in the symmetric mode)
    for symmetric in {"both": (True, False), "on": (True,), "off": (False,)}[args.symmetry]:
        task = LiftTask(stature=args.stature, mass=args.mass, symmetry="on" if symmetric else "off")
        task.validate()
        model = task.model()
        t0 = time.perf_counter()
        problem = cached_problem(model, ProblemOptions(hessian=args.hessian, compiled="build"), task.objective,
                                 symmetric, task.human_model)
        names, left = compile_problem(problem, initial_guess=symmetric or args.symmetry == "off")
        print(f"{len(names) - len(left)} of {len(names)} per-point functions as machine code "
              f"({problem.point_key()}) in {time.perf_counter() - t0:.1f} s")
        missing += left
    if missing:
        print(f"exo-predict: error: not compiled (they run in CasADi's virtual machine): {', '.join(missing)}",
              file=sys.stderr)
        return 1
    return 0


def _task_options(args: argparse.Namespace, threads: int = 1):
    """The task of the task options (task_fields; the others at their defaults) and the options of the common
    arguments; studies use one thread per solve (their workers run solves side by side)."""
    from .lift.problem import ProblemOptions
    from .lift.solve import SolverOptions

    task = options_task(args)
    task.validate()
    return (task, ProblemOptions(n_control=args.control_points, n_times=args.times, threads=threads,
                                 hessian=args.hessian, compiled=args.compiled),
            SolverOptions(solver=args.solver, max_time=args.max_time,
                          starts=tuple(n.strip() for n in args.start_postures.split(",") if n.strip())))


def _sweep(args: argparse.Namespace) -> int:
    from .studies.figures import study_figures
    from .studies.sweep import StudyGrid, run_sweep

    grid = StudyGrid.parse(args.loads, args.waists, args.knees, baseline=not args.no_baseline)
    task, po, so = _task_options(args)
    result = run_sweep(grid, args.out, base_task=task, problem_options=po, solver_options=so,
                       scheduler=args.scheduler, n_workers=args.workers, warm_start=args.warm_start,
                       n_starts=args.starts, retry_failed=args.retry_failed, overwrite=args.overwrite,
                       progress=not args.no_progress, dashboard=args.dashboard)
    print(result.summary())
    print(f"table: {result.out_dir / 'table.csv'} and {result.out_dir / 'table.parquet'}; "
          f"cases: {result.out_dir / 'cases'}")
    if not args.no_figures:
        figs = study_figures(result.out_dir, args.figures, animation=not args.no_animation)
        folder = Path(args.figures) if args.figures else result.out_dir / "figures"
        print(f"figures in {folder}: {', '.join(sorted(p.name for p in figs.values()))}")
    if args.bags:
        bags = _study_bags(result, args.overwrite)
        print(f"bags in {result.out_dir / 'bags'}: {len(bags)} recorded now")
    return 0


def _study_bags(result, overwrite: bool) -> list[Path]:
    """A rosbag2 (MCAP) of each stored case with a prediction in ``OUT/bags/<case id>``: recorded for the cases
    computed now and for those without one (a resumed sweep keeps the others; ``overwrite`` discards all)."""
    import shutil

    from .recording import write_bag
    from .studies.sweep import StudyStore

    store, folder = StudyStore(result.out_dir), result.out_dir / "bags"
    if overwrite:
        shutil.rmtree(folder, ignore_errors=True)
    out = []
    for case_id in store.records():
        path = folder / case_id
        if case_id in result.computed:
            shutil.rmtree(path, ignore_errors=True)
        prediction = store.prediction(case_id)
        if prediction is not None and not path.exists():
            folder.mkdir(parents=True, exist_ok=True)
            out.append(write_bag(path, prediction, start_ns=time.time_ns()))
    return out


def _pair(text: str, name: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{name} must be two comma-separated numbers, e.g. 0,50; got {text!r}") from None
    return lo, hi


def _optimize_assist(args: argparse.Namespace) -> int:
    import json

    from .studies.assist_optimization import AssistBounds, best_grid_case, optimize_assist
    from .studies.sweep import study_settings

    bounds = AssistBounds(_pair(args.waist_range, "--waist-range"), _pair(args.knee_range, "--knee-range"))
    bounds.validate()
    if args.study:
        base, po, so = study_settings(args.study)
        task, start = task_with(base, load_mass=args.load), best_grid_case(args.study, args.load)
        print(f"start: the best grid case of {args.study} for {args.load:g} kg: waist "
              f"{start.task['assist']['waist']:g}, knee {start.task['assist']['knee']:g} N·m, "
              f"effort {start.effort_objective:.1f}")
    else:
        task, po, so = _task_options(args)
        task = task_with(task, load_mass=args.load)
        start = _pair(args.start, "--start") if args.start else None
    result = optimize_assist(task, bounds, start, po, so, max_evals=args.max_evals, progress=lambda e: print(
        f"  solve {e['kind']}: waist {e['waist']:.2f}, knee {e['knee']:.2f} N·m -> {e['objective']:.2f} "
        f"({e['status']}; {'accepted' if e['accepted'] else 'rejected'})", flush=True))
    print(result.summary())
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result.to_dict()), encoding="utf-8")
        print(f"wrote {out}")
    return 0


def _add_task_arguments(p: argparse.ArgumentParser, study: bool = True) -> None:
    """The task options (task_fields; `study`: those of the studies, which vary the load and the assist) and the
    problem's and the solver's."""
    add_options(p, study=study)
    p.add_argument("--solver", choices=("ipopt", "sqp"), default="ipopt")
    p.add_argument("--control-points", type=int, default=6, help="B-spline control points per DOF")
    p.add_argument("--times", type=int, default=11, help="time-grid points")
    p.add_argument("--hessian", choices=("quasi-static", "exact"), default="quasi-static",
                   help="Hessian of the Lagrangian: quasi-static (default, fast) or exact (several times the cost "
                        "per iteration, slightly lower efforts; docs/performance.md)")
    p.add_argument("--compiled", choices=COMPILED, default=COMPILED[0],
                   help="per-point functions as machine code (same results, faster): the cached libraries (default; "
                        "exo-predict compile builds them), build the missing ones first (under two minutes per "
                        "mode), or off (CasADi's virtual machine); docs/performance.md")
    p.add_argument("--max-time", type=float, default=120.0, help="solver wall-time limit per solve in s")
    p.add_argument("--start-postures", default="standing,bent_knees", metavar="NAMES",
                   help="start postures of a cold solve, comma-separated, the best optimum is kept (solve."
                        "START_POSTURES: standing, bent_knees; default both)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="exo-predict", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("model", help="build the body model, optionally write its URDF")
    p.add_argument("--urdf", metavar="FILE", help="write the URDF here ('-': print only the URDF)")
    p.add_argument("--stature", type=float, default=None, help="subject stature in m (default 1.755)")
    p.add_argument("--mass", type=float, default=None, help="subject body mass in kg (default 78)")
    p.set_defaults(func=_model)
    p = sub.add_parser("compile", help="build the per-point functions' machine code of a mode (every subject's are "
                       "the reference subject's, scaled) and a subject's initial guess (the set-up does for the "
                       "default subject)")
    p.add_argument("--stature", type=float, default=None,
                   help="stature in m of the subject whose initial guess to build (default 1.755)")
    p.add_argument("--mass", type=float, default=None, help="body mass in kg of that subject (default 78)")
    p.add_argument("--symmetry", choices=("both", "on", "off"), default="both",
                   help="the modes to build: both (default: the mirror-symmetric mode and the full mode's solver "
                        "functions), on (the mirror-symmetric mode) or off (the full mode with its initial guess, "
                        "which only lifts without a mid-plane start use)")
    p.add_argument("--hessian", choices=("quasi-static", "exact"), default="quasi-static")
    p.set_defaults(func=_compile)
    p = sub.add_parser("lift", help="predict a lift and print a summary")
    _add_task_arguments(p, study=False)
    p.add_argument("--out", metavar="F.json", help="write the prediction as JSON")
    p.add_argument("--csv", metavar="F.csv", help="write the time series as CSV")
    p.add_argument("--bag", metavar="DIR", help="record the prediction as a rosbag2 (MCAP) in the new folder DIR: "
                   "/robot_description, /lift_planner/{prediction,assist_torque_profile,predicted_joint_states,"
                   "markers}; needs the sourced workspace (scripts/run.sh)")
    p.set_defaults(func=_lift)
    p = sub.add_parser("sweep", help="assist-design study: a grid of lifts (load x waist x knee) on Dask")
    p.add_argument("--out", default="build/study", help="study folder (resumed if it exists; default build/study)")
    p.add_argument("--loads", default="15,30", help="load masses in kg, comma-separated (default 15,30)")
    p.add_argument("--waists", default="10,20,30,40,50", help="waist assist values in N·m (default 10,...,50)")
    p.add_argument("--knees", default="10,20,30,40,50", help="knee assist values in N·m (default 10,...,50)")
    p.add_argument("--no-baseline", action="store_true", help="leave out the no-assist case (0, 0)")
    p.add_argument("--workers", type=int, default=None, help="local cluster worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="use an existing Dask cluster ('synchronous': solve in this process)")
    p.add_argument("--warm-start", choices=("auto", "check", "off"), default="auto",
                   help="warm starts from neighbouring cases (default auto: cold too when the warm one is doubtful)")
    p.add_argument("--starts", type=int, default=1, help="starts per case, the best is kept (default 1)")
    p.add_argument("--retry-failed", action="store_true", help="solve the failed cases of the folder again")
    p.add_argument("--overwrite", action="store_true", help="discard the study in the folder and start again")
    p.add_argument("--figures", default=None, metavar="DIR", help="figure folder (default OUT/figures)")
    p.add_argument("--no-figures", action="store_true", help="do not write the figures")
    p.add_argument("--no-animation", action="store_true", help="figures without the GIF/MP4 animations")
    p.add_argument("--bags", action="store_true", help="also record each case with a prediction as a rosbag2 (MCAP) "
                   "in OUT/bags/<case id> (kept when the sweep resumes)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--dashboard", action="store_true", help="start the Dask dashboard (local cluster, :8787)")
    _add_task_arguments(p)
    p.set_defaults(func=_sweep)
    p = sub.add_parser("optimize-assist", help="the waist and knee assist that minimise the effort of a lift")
    p.add_argument("--load", type=float, default=15.0, help="load mass in kg (default 15)")
    p.add_argument("--study", metavar="DIR", help="start at the best grid case of this study (and use its task "
                   "and options)")
    p.add_argument("--waist-range", default="0,100", help="device limits of the waist assist, N·m (default 0,100)")
    p.add_argument("--knee-range", default="0,100", help="device limits of the knee assist, N·m (default 0,100)")
    p.add_argument("--start", default=None, metavar="W,K", help="start assist without --study (default: mid-range)")
    p.add_argument("--max-evals", type=int, default=12, help="most solves after the start (default 12)")
    p.add_argument("--out", metavar="F.json", help="write the optimum, every evaluation and its prediction")
    _add_task_arguments(p)
    p.set_defaults(func=_optimize_assist)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"exo-predict: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

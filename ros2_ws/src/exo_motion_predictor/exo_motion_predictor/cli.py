"""Command line: ``exo-predict model`` (body model and URDF) and ``exo-predict lift`` (predict a lift)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .body_model import HumanModel


def _model(args: argparse.Namespace) -> int:
    model = HumanModel(stature=args.stature, mass=args.mass)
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
    from .problem import ProblemOptions
    from .solve import SolverOptions, predict_lift
    from .tasks import Assist, LiftTask

    assist = Assist(waist=args.waist_assist, knee=args.knee_assist, mode=args.assist_mode)
    task = LiftTask(load_mass=args.load, duration=args.duration, assist=assist, stature=args.stature,
                    mass=args.mass, objective=args.objective)
    prediction = predict_lift(task, ProblemOptions(n_control=args.control_points, n_times=args.times),
                              SolverOptions(solver=args.solver, max_time=args.max_time))
    print(prediction.summary())
    if args.out:
        prediction.save_json(args.out)
        print(f"wrote {args.out}")
    if args.csv:
        prediction.save_csv(args.csv)
        print(f"wrote {args.csv}")
    if not prediction.success:
        print(f"exo-predict: error: the solve failed ({prediction.status})", file=sys.stderr)
        return 1
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="exo-predict", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("model", help="build the body model, optionally write its URDF")
    p.add_argument("--urdf", metavar="FILE", help="write the URDF here")
    p.add_argument("--stature", type=float, default=None, help="subject stature in m (default 1.755)")
    p.add_argument("--mass", type=float, default=None, help="subject body mass in kg (default 78)")
    p.set_defaults(func=_model)
    p = sub.add_parser("lift", help="predict a lift and print a summary")
    p.add_argument("--load", type=float, default=15.0, help="load mass in kg (default 15)")
    p.add_argument("--waist-assist", type=float, default=0.0, help="hip extension assist per side, N·m")
    p.add_argument("--knee-assist", type=float, default=0.0, help="knee extension assist per side, N·m")
    p.add_argument("--assist-mode", choices=("constant", "spring"), default="constant",
                   help="constant moment (N·m) or spring (values are stiffnesses in N·m/rad)")
    p.add_argument("--duration", type=float, default=1.0, help="lift duration in s (default 1.0)")
    p.add_argument("--stature", type=float, default=None, help="subject stature in m")
    p.add_argument("--mass", type=float, default=None, help="subject body mass in kg")
    p.add_argument("--objective", choices=("effort", "normalized"), default="effort")
    p.add_argument("--solver", choices=("ipopt", "sqp"), default="ipopt")
    p.add_argument("--control-points", type=int, default=6, help="B-spline control points per DOF")
    p.add_argument("--times", type=int, default=11, help="time-grid points")
    p.add_argument("--max-time", type=float, default=120.0, help="solver wall-time limit in s")
    p.add_argument("--out", metavar="F.json", help="write the prediction as JSON")
    p.add_argument("--csv", metavar="F.csv", help="write the time series as CSV")
    p.set_defaults(func=_lift)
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

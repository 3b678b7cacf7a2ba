"""Exoskeleton assist on the battery's floor lift: what the knee and the waist modules change.

Run: scripts/run.sh python benchmarks/bench_floor_assist.py [--task floor_to_knuckle] [--knee 20] [--waist 20]

Solves the task cold without assist, with a constant knee extension moment (``--knee`` N·m at each knee), and
with a constant waist (hip extension) moment (``--waist`` N·m at each hip), and prints per case: the knee
module's work (J, both knees, + = it helps extend), the waist module's work, the peak and the RMS over the lift
of the human's active knee extension moment (mean of both knees, N·m) and of the lumbar extension moment (the
lowest spine level's active torque, N·m; L5/S1 in the literature), their change against no assist (%), and the
effort. Published effects to compare with (shared/reference/lifting_literature.md): passive back devices cut
peak L5/S1 compression by ~5–14 % (Koopman et al. 2020, SPEXOR; Laevo), passive knee devices the knee extensors'
activity by ~30–40 % (Ranaweera et al. 2018); a cut of the lumbar moment above ~30 % would need a justification.
"""

from __future__ import annotations

import argparse

import numpy as np

from exo_motion_predictor.lift.battery import battery, battery_task
from exo_motion_predictor.lift.solve import predict_lift
from exo_motion_predictor.lift.tasks import task_with


def _moments(pred) -> dict[str, float]:
    names, t = pred.dof_names, pred.trajectory
    tau = t.tau_active
    knee = -(tau[:, names.index("right_knee_flexion")] + tau[:, names.index("left_knee_flexion")]) / 2
    lumbar = -tau[:, names.index("lumbar_flexion")]
    rms = lambda v: float(np.sqrt(np.trapezoid(v ** 2, t.time) / (t.time[-1] - t.time[0])))  # noqa: E731
    s = pred.strategy()
    return {"knee_peak": float(knee.max()), "knee_rms": rms(knee), "lumbar_peak": float(lumbar.max()),
            "lumbar_rms": rms(lumbar), "knee_work": s.knee_assist_work, "hip_work": s.hip_assist_work,
            "effort": pred.effort_objective}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="floor_to_knuckle", choices=list(battery()), help="battery task")
    ap.add_argument("--knee", type=float, default=20.0, help="knee module's constant extension moment, N·m")
    ap.add_argument("--waist", type=float, default=20.0, help="waist module's constant extension moment, N·m")
    args = ap.parse_args()
    task = battery_task(args.task)
    cases = {"no assist": task, f"knee {args.knee:g} N·m": task_with(task, assist_knee=args.knee),
             f"waist {args.waist:g} N·m": task_with(task, assist_waist=args.waist)}
    base = None
    for label, t in cases.items():
        pred = predict_lift(t)
        m = _moments(pred)
        base = base or m
        change = {k: 100.0 * (m[k] / base[k] - 1.0) for k in ("knee_peak", "knee_rms", "lumbar_peak", "lumbar_rms")}
        print(f"{label}: {pred.status}, {pred.iterations} iterations; knee module work {m['knee_work']:.1f} J, "
              f"waist module work {m['hip_work']:.1f} J; human knee extension moment peak {m['knee_peak']:.1f} N·m "
              f"({change['knee_peak']:+.1f} %), RMS {m['knee_rms']:.1f} N·m ({change['knee_rms']:+.1f} %); lumbar "
              f"extension moment peak {m['lumbar_peak']:.1f} N·m ({change['lumbar_peak']:+.1f} %), RMS "
              f"{m['lumbar_rms']:.1f} N·m ({change['lumbar_rms']:+.1f} %); effort {m['effort']:.0f} N²·m²·s")


if __name__ == "__main__":
    main()

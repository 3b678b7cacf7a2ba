#!/usr/bin/env python3
"""Re-plans: the rest of a lift from a measured state, solved in process and used by the controller over DDS.

1. Solves (continuation.continue_lift, in this process): each battery task named by ``--tasks`` is predicted,
   then continued from 20, 35, 50 and 65 % of its duration at 0.6x, 1x and 1.6x its pace and with the knees bent
   0.2 rad more at 1x (the measured DOF: both hips' and knees' flexion). Per task: converged, iterations and solve
   time (median, p95, max).
2. Over DDS (``--lifts`` N > 0; tests/ros/phase_rig.replan_rig: planner, controller with ``replan`` on, wearer
   processes): N lifts slowing to 0.6x halfway and N bending the knees 0.2 rad more from 0.3 s. The latency of
   each used re-plan from its measurement to the switch and from the wearer's departure to the switch (median,
   p95), and RMS(command − new profile(true phase)) from the switch to FINISHED (phase_rig.replan_figures).

Usage (in the ROS environment)::

    scripts/run.sh python benchmarks/bench_replan.py [--tasks knee_to_waist,floor_to_knuckle] [--lifts 5]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import uuid
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "ros"))
MEASURED = ("right_hip_flexion", "left_hip_flexion", "right_knee_flexion", "left_knee_flexion")
FRACTIONS = (0.2, 0.35, 0.5, 0.65)
CASES = ((0.6, 0.0), (1.0, 0.0), (1.6, 0.0), (1.0, 0.2))  # (phase rate, extra knee flexion [rad])


def _figures(values) -> str:
    v = np.asarray(values, float)
    return f"median {np.median(v):.3f}, p95 {np.percentile(v, 95):.3f}, max {v.max():.3f}"


def solves(names: list[str]) -> None:
    from exo_motion_predictor.lift.battery import battery_task
    from exo_motion_predictor.lift.continuation import continue_lift
    from exo_motion_predictor.lift.solve import predict_lift
    from exo_motion_predictor.body.splines import basis

    for name in names:
        task = battery_task(name)
        plan = predict_lift(task)
        model = task.model()
        idx = [model.dof_index(n) for n in MEASURED]
        rows = []
        for frac in FRACTIONS:
            t = frac * plan.duration
            q, qd = (m[:, 0] for m in basis(plan.control_points.shape[1], plan.duration, np.array([t])).evaluate(
                plan.control_points)[:2])
            for rate, bend in CASES:
                if (plan.duration - t) / rate < 0.3:
                    continue
                pos = {n: float(q[i] + (bend if "knee" in n else 0.0)) for n, i in zip(MEASURED, idx)}
                vel = {n: float(qd[i] * rate) for n, i in zip(MEASURED, idx)}
                rest = continue_lift(plan, t, rate, pos, vel)
                rows.append((frac, rate, bend, rest.success, rest.iterations, rest.solve_time, rest.status))
        ok = [r for r in rows if r[3]]
        print(f"{name} (plan {plan.iterations} iterations, {plan.solve_time:.2f} s): {len(ok)}/{len(rows)} re-plans "
              f"converged; iterations {_figures([r[4] for r in ok])}; solve time [s] {_figures([r[5] for r in ok])}")
        for frac, rate, bend, success, iterations, solve_time, status in rows:
            if not success:
                print(f"  not converged: from {frac:.0%} at {rate:g}x, knees +{bend:g} rad: {status}, {iterations} "
                      f"iterations, {solve_time:.2f} s")


def over_dds(lifts: int, domain: int) -> None:
    from phase_rig import replan_figures, replan_rig
    from processes import node_environment

    scripts = (("slowing to 0.6x halfway", 0.75, dict(speed=1.0, speed_change_at=0.75, speed_after=0.6)),
               ("knees 0.2 rad more from 0.3 s", 0.3, dict(speed=1.0, knee_bend_at=0.3, knee_bend=0.2)))
    with tempfile.TemporaryDirectory(prefix="bench_replan_") as logs:
        with replan_rig(f"/bench_replan_{uuid.uuid4().hex[:8]}", node_environment(domain), Path(logs)) as rig:
            r, prof, profiles, _ = rig
            for label, departure, script in scripts:
                latency, from_departure, rms, counts = [], [], [], np.zeros(4, int)
                for _ in range(lifts):
                    commands, phases, states = r.run(prof.duration / 0.6 + 1.0, **script)
                    f = replan_figures(profiles, prof, commands, phases, states, script, departure)
                    latency += f.latency
                    from_departure += f.from_departure[:1]
                    rms += [v for v in f.rms if np.isfinite(v)]
                    first, last = states[0][1], f.last  # the counters run since the controller started
                    counts += [last.replans_requested - first.replans_requested, last.replans_used - first.replans_used,
                               last.replans_late - first.replans_late, last.replans_failed - first.replans_failed]
                print(f"{label} ({lifts} lifts): re-plans requested {counts[0]}, used {counts[1]}, late {counts[2]}, "
                      f"failed {counts[3]}")
                if latency:
                    print(f"  latency from the measurement [s]: {_figures(latency)}; from the departure to the first "
                          f"switch [s]: {_figures(from_departure)}; RMS(command - new profile(true phase)) [N·m]: "
                          f"{_figures(rms)}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", default="knee_to_waist,floor_to_knuckle", help="battery tasks (comma-separated)")
    ap.add_argument("--lifts", type=int, default=5, help="lifts over DDS per departure (0: none)")
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "44")))
    args = ap.parse_args()
    solves([n for n in args.tasks.split(",") if n])
    if args.lifts > 0:
        os.environ.update(ROS_DOMAIN_ID=str(args.domain))
        over_dds(args.lifts, args.domain)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Box clearance and box path of predicted lifts, measured exactly: the battery's tasks solved cold, or every case
of a study folder.

Run: scripts/run.sh python benchmarks/bench_clearance.py [--tasks floor_to_knuckle,knee_to_waist]
     scripts/run.sh python benchmarks/bench_clearance.py --study build/study52

Prints, per lift, the deepest the box enters the body's tapered capsules (data/surface.csv; the problem keeps
the capsules' spheres outside the box, which leaves at most their 2 mm between two spheres) at the grid points
and on a 4× finer grid, the capsule where it is deepest, and how far the box centre leaves its straight path
on the finer grid (the grips are on the path at the grid points only). The capsule distance is the least, over
401 points of its axis, of the exact point-to-box distance less the capsule's radius there; negative = inside.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import casadi as ca
import numpy as np

from exo_motion_predictor.lift.battery import battery
from exo_motion_predictor.body.body_model import Capsule, subject_model
from exo_motion_predictor.body.kinematics import recursion
from exo_motion_predictor.lift.results import Prediction, evaluate
from exo_motion_predictor.lift.solve import predict_lift
from exo_motion_predictor.studies.store import StudyStore
from exo_motion_predictor.lift.tasks import LiftTask, assist_function

FINE = 4  # finer grid: this many intervals per grid interval


def clearance(capsules: list[Capsule], frames: ca.Function, q: np.ndarray, centre: np.ndarray,
              box_size: np.ndarray) -> tuple[float, str]:
    """Least signed distance (m) of the capsules to the box about ``centre`` at posture ``q``, and its capsule."""
    A = [np.asarray(a) for a in frames(q)]
    half, f = np.asarray(box_size) / 2, np.linspace(0.0, 1.0, 401)[:, None]
    best = (np.inf, "")
    for c in capsules:
        axis = (c.start * (1 - f) + c.end * f) @ A[c.dof][:3, :3].T + A[c.dof][:3, 3]
        d = np.abs(axis - centre) - half
        signed = np.linalg.norm(np.maximum(d, 0), axis=1) + np.minimum(d.max(axis=1), 0)
        best = min(best, (float((signed - (c.r_start * (1 - f[:, 0]) + c.r_end * f[:, 0])).min()), c.name))
    return best


def measure(pred: Prediction) -> dict[str, float | str]:
    task = LiftTask.from_dict(pred.task)
    model = subject_model(task.stature, task.mass)
    q = ca.SX.sym("q", model.ndof)
    frames = ca.Function("frames", [q], recursion(model, q).A)
    times = np.linspace(0.0, pred.duration, FINE * (len(pred.trajectory.time) - 1) + 1)
    traj = evaluate(model, pred.control_points, pred.duration, times, task.load_mass,
                    assist_function(model, task, times), task.human_model)
    centres = (traj.right_grip + traj.left_grip) / 2
    capsules = model.capsules()  # read from data/surface.csv once, not at every instant
    depth = [clearance(capsules, frames, traj.q[k], centres[k], task.box_size) for k in range(len(times))]
    start, end = task.load_positions(model)
    u = (end - start) / np.linalg.norm(end - start)
    rel = centres - start
    off_path = np.linalg.norm(rel - np.outer(rel @ u, u), axis=1)
    on_grid, fine = min(depth[::FINE]), min(depth)
    return {"grid_mm": 1e3 * on_grid[0], "fine_mm": 1e3 * fine[0], "where": fine[1],
            "path_mm": 1e3 * float(off_path.max())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", default="", help="comma-separated battery task names (default: all)")
    ap.add_argument("--study", type=Path, default=None, help="a study folder: measure its cases instead")
    args = ap.parse_args()
    if args.study is not None:
        store = StudyStore(args.study)
        preds = {cid: store.prediction(cid) for cid in sorted(store.records())}
    else:
        tasks = battery()
        names = [n.strip() for n in args.tasks.split(",") if n.strip()] or list(tasks)
        preds = {n: predict_lift(tasks[n].task) for n in names}
    rows = {name: measure(p) for name, p in preds.items() if p is not None}
    for name, r in rows.items():
        print(f"{name}: box clearance of the capsules {r['grid_mm']:+.1f} mm at the grid points, "
              f"{r['fine_mm']:+.1f} mm on the {FINE}x finer grid ({r['where']}); box centre off its path by {r['path_mm']:.1f} mm at most")
    grid, fine, path = ([r[k] for r in rows.values()] for k in ("grid_mm", "fine_mm", "path_mm"))
    print(f"{len(rows)} lifts: capsule clearance at least {min(grid):+.1f} mm at the grid points, {min(fine):+.1f} mm "
          f"between them; box off its path by at most {max(path):.1f} mm")


if __name__ == "__main__":
    main()

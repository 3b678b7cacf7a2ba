"""Figures of assist-design studies (matplotlib, Agg; no display needed).

* ``table_markdown`` / ``table_figure``: the chapter's Table 1: effort per case, percent change against no
  assist, the best case per load marked (italic, as in the chapter, and highlighted).
* ``contour_figure``: Figure 6: effort over waist × knee assist, one panel per load.
* ``snapshot_figure``: Figure 5: stick figures of the body at several instants, each in a side (sagittal) and a
  front (frontal) view, with the load box to scale, the exoskeleton joints (hips: waist module, knees: knee
  module) and the ZMP marked; two rows (side, front) per prediction.
* ``animate``: a predicted lift, side and front views side by side, as a GIF (Pillow), and as an MP4 when
  ffmpeg is on the PATH.
* ``torque_figure``: joint torques with and without assist, and the assist moments.
* ``study_figures``: all of them for a study folder (studies/store.py).

Motions are re-evaluated from the B-spline control points on a fine time grid with the core's own kinematics
and inverse dynamics (results.evaluate), so curves and frames are smooth even on a coarse NLP grid; the NLP
grid points are marked on the torque plots.
"""

from __future__ import annotations

import math
import shutil
from functools import lru_cache
from pathlib import Path
from typing import Sequence

import casadi as ca
import numpy as np

from ..body.body_model import HumanModel, subject_model
from ..body.kinematics import point, recursion
from ..lift.results import Prediction, Trajectory, evaluate
from ..lift.tasks import LiftTask, assist_function

# stick figure: polylines of (segment, landmark); "L_" landmarks are the left side's
_SIDE_BONES = (
    (("thigh", "HJC"), ("thigh", "KJC")),
    (("shank", "KJC"), ("shank", "AJC")),
    (("hindfoot", "AJC"), ("hindfoot", "HEEL"), ("hindfoot", "MTP"), ("hindfoot", "AJC")),
    (("toes", "MTP"), ("toes", "TTIP")),
    (("upper_thorax", "SUPR"), ("upper_arm", "SJC"), ("upper_arm", "EJC")),
    (("forearm", "EJC"), ("forearm", "WJC")),
    (("hand", "WJC"), ("hand", "GRIP")),
)
_CENTRAL_BONES = (
    (("pelvis", "HJC"), ("pelvis", "MIDH"), ("pelvis", "L_HJC")),
    (("pelvis", "MIDH"), ("pelvis", "OMPH")),
    (("lumbar", "OMPH"), ("lumbar", "MIDMT")),
    (("lower_thorax", "MIDMT"), ("lower_thorax", "XYPH")),
    (("middle_thorax", "XYPH"), ("middle_thorax", "MIDUT")),
    (("upper_thorax", "MIDUT"), ("upper_thorax", "CERV")),
    (("upper_thorax", "CERV"), ("head", "MIDG")),
)
_CENTRAL_SEGMENTS = {"pelvis", "lumbar", "lower_thorax", "middle_thorax", "upper_thorax", "head"}
RIGHT, LEFT, TRUNK, LOAD, EXO, ZMP = "#1f4e79", "#8fb3d9", "#264653", "#b5651d", "#e76f51", "#2a9d8f"


def _resolve(side: str, seg: str, lm: str) -> tuple[str, str]:
    if seg in _CENTRAL_SEGMENTS:
        segment = seg
    else:
        segment = f"{side}_{seg}"
    if side == "left" and not lm.startswith("L_") and lm not in ("SUPR", "MIDH", "OMPH", "CERV", "MIDG", "VERT",
                                                                   "MIDMT", "XYPH", "MIDUT"):
        lm = "L_" + lm
    return segment, lm


@lru_cache(maxsize=8)
def _skeleton(model: HumanModel) -> tuple[ca.Function, list[tuple[str, list[int]]], dict[str, int]]:
    """A CasADi function q -> 3 × M points of the stick figure; the polylines as (kind, point indices); and
    named points (hips, knees, head top/bottom, grips, heels, toe tips)."""
    q = ca.SX.sym("q", model.ndof)
    fr = recursion(model, q)
    pts: list[ca.SX] = []
    index: dict[tuple[str, str], int] = {}

    def pid(segment: str, lm: str) -> int:
        key = (segment, lm)
        if key not in index:
            index[key] = len(pts)
            pts.append(point(fr.A[model.segment_dof(segment)], model.local_point(segment, lm)))
        return index[key]

    lines: list[tuple[str, list[int]]] = []
    for bone in _CENTRAL_BONES:
        lines.append(("trunk", [pid(*_resolve("right", s, lm)) for s, lm in bone]))
    for side in ("left", "right"):  # left first: drawn behind
        for bone in _SIDE_BONES:
            lines.append((side, [pid(*_resolve(side, s, lm)) for s, lm in bone]))
    named = {"right_hip": pid("right_thigh", "HJC"), "left_hip": pid("left_thigh", "L_HJC"),
             "right_knee": pid("right_shank", "KJC"), "left_knee": pid("left_shank", "L_KJC"),
             "head_low": pid("head", "MIDG"), "head_top": pid("head", "VERT"),
             "right_grip": pid("right_hand", "GRIP"), "left_grip": pid("left_hand", "L_GRIP"),
             "right_heel": pid("right_hindfoot", "HEEL"), "left_heel": pid("left_hindfoot", "L_HEEL"),
             "right_toe": pid("right_toes", "TTIP"), "left_toe": pid("left_toes", "L_TTIP")}
    return ca.Function("skeleton", [q], [ca.horzcat(*pts)]), lines, named


def _model(pred: Prediction) -> HumanModel:
    return subject_model(pred.task.get("stature"), pred.task.get("mass"))


def _task(pred: Prediction) -> LiftTask:
    return LiftTask.from_dict(pred.task)


def fine_trajectory(pred: Prediction, n: int = 61) -> Trajectory:
    """The prediction's motion and inverse dynamics on n evenly spaced instants."""
    model, task = _model(pred), _task(pred)
    times = np.linspace(0.0, pred.duration, n)
    return evaluate(model, pred.control_points, pred.duration, times, task.load_mass,
                    assist_function(model, task, times), task.human_model)


def _new_figure(w: float, h: float, dpi: int = 110):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    return path


def _assist_text(pred: Prediction) -> str:
    a = pred.task.get("assist", {})
    unit = "N·m/rad" if a.get("mode") == "spring" else "N·m"
    return f"waist {a.get('waist', 0):g}, knee {a.get('knee', 0):g} {unit}"


# ---------------------------------------------------------------------------------------------- stick figures
# view -> (index of the image's horizontal coordinate, unit vector toward the viewer, title). Side: seen from the
# subject's right (x to the image's right); front: seen from ahead, so +y (the subject's left) is the image's right.
VIEWS: dict[str, tuple[int, tuple[float, float, float], str]] = {
    "side": (0, (0.0, -1.0, 0.0), "side view\n(sagittal, from the right)"),
    "front": (1, (1.0, 0.0, 0.0), "front view\n(subject's right at left)"),
}


def _depth_order(depth: float) -> float:
    """matplotlib zorder of a body part or the box by its distance toward the viewer: within (2, 4), below
    the exo joints and the ZMP (5)."""
    return 3.0 + 0.9 * math.tanh(depth)


def draw_body(ax, pred: Prediction, q: np.ndarray, zmp: np.ndarray | None = None, assist: np.ndarray | None = None,
              alpha: float = 1.0, labels: bool = False, view: str = "side") -> list:
    """Draw the body at posture q on an axis of `view` ("side": x-z, "front": y-z; see VIEWS): bones (right
    side dark, left light), head, the load box to scale centred between the grips, the exo joints (marker size
    grows with the assist moment) and the ZMP. Parts hide each other by their depth in the view. Returns the
    artists."""
    from matplotlib.patches import Circle, Rectangle

    if view not in VIEWS:
        raise ValueError(f"view must be one of {sorted(VIEWS)}, got {view!r}")
    h, toward, _ = VIEWS[view]
    toward_v = np.asarray(toward)
    model = _model(pred)
    fn, lines, named = _skeleton(model)
    p = np.asarray(fn(q))  # 3 × M
    out = []
    styles = {"trunk": (TRUNK, 3.0), "left": (LEFT, 2.2), "right": (RIGHT, 2.6)}
    for kind, idx in lines:
        color, lw = styles[kind]
        z = _depth_order(float(toward_v @ p[:, idx].mean(axis=1)))
        out += ax.plot(p[h, idx], p[2, idx], color=color, lw=lw, alpha=alpha, solid_capstyle="round", zorder=z)
    lo, hi = p[:, named["head_low"]], p[:, named["head_top"]]
    centre = (lo + hi) / 2
    # the radius from the landmarks' 3D distance, so that a tilted head keeps its size in either view
    head = Circle((centre[h], centre[2]), 0.45 * float(np.linalg.norm(hi - lo)), fc="white", ec=TRUNK, lw=2,
                  alpha=alpha, zorder=_depth_order(float(toward_v @ centre)))
    ax.add_patch(head)
    out.append(head)
    load = float(pred.task.get("load_mass", 0.0))
    if load > 0:
        size = np.asarray(_task(pred).box_size, float)  # depth x, width y, height z; the box does not turn
        mid = 0.5 * (p[:, named["right_grip"]] + p[:, named["left_grip"]])
        box = Rectangle((mid[h] - size[h] / 2, mid[2] - size[2] / 2), size[h], size[2], fc=LOAD, ec="black", lw=1,
                        alpha=alpha, zorder=_depth_order(float(toward_v @ mid)),
                        label="load box (to scale)" if labels else None)
        ax.add_patch(box)
        out.append(box)
    a = np.zeros(4) if assist is None else np.asarray(assist, float)
    for k, name in enumerate(("right_hip", "left_hip", "right_knee", "left_knee")):
        j = p[:, named[name]]
        label = "exo joints (waist, knee)" if labels and name == "right_hip" else None
        far = view == "side" and name.startswith("left")  # the left joints lie behind in the side view
        out.append(ax.scatter([j[h]], [j[2]], s=40 + 4.0 * abs(a[k]), marker="o",
                              fc=EXO if abs(a[k]) > 0 else "white", ec=EXO, lw=1.5,
                              alpha=alpha * (0.6 if far else 1.0), zorder=5, label=label))
    if zmp is not None:
        out += ax.plot([zmp[h]], [0.0], marker="^", ms=8, color=ZMP, alpha=alpha, zorder=5, ls="none",
                       label="ZMP" if labels else None)
    return out


def _ground(ax, pred: Prediction, q: np.ndarray, view: str) -> None:
    """The floor line and the footprints of posture q seen in `view`."""
    model = _model(pred)
    fn, _, named = _skeleton(model)
    p = np.asarray(fn(q))
    ax.axhline(0.0, color="0.3", lw=1, zorder=1)
    for side in ("right", "left"):
        heel, toe = p[:, named[f"{side}_heel"]], p[:, named[f"{side}_toe"]]
        if view == "side":
            lo, hi = sorted((heel[0], toe[0]))
        else:
            half = model.lengths["foot_breadth"] / 2
            lo, hi = (heel[1] + toe[1]) / 2 - half, (heel[1] + toe[1]) / 2 + half
        ax.fill_between([lo, hi], [-0.02, -0.02], [0.0, 0.0], color="0.75", lw=0, zorder=1)


def _frame_limits(pred: Prediction, traj: Trajectory) -> tuple[dict[str, tuple[float, float]], tuple[float, float]]:
    """Horizontal limits per view and the common vertical limits holding the body, the box and the feet over
    the motion (sampled)."""
    model = _model(pred)
    fn, _, named = _skeleton(model)
    pts = []
    size = np.asarray(_task(pred).box_size, float)
    corners = 0.5 * size[:, None] * np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]).T
    for q in list(traj.q[:: max(1, len(traj.q) // 10)]) + [traj.q[-1]]:
        p = np.asarray(fn(q))
        mid = 0.5 * (p[:, named["right_grip"]] + p[:, named["left_grip"]])
        pts += [p, mid[:, None] + corners]
    pts = np.hstack(pts)
    horizontal = {view: (float(pts[h].min()) - 0.12, float(pts[h].max()) + 0.12) for view, (h, _, _) in VIEWS.items()}
    return horizontal, (-0.05, float(pts[2].max()) + 0.08)


def _view_axis(ax, pred: Prediction, q0: np.ndarray, view: str, xlim: tuple[float, float],
               zlim: tuple[float, float]) -> None:
    """Ground, limits, equal aspect and the horizontal label of a panel of `view`."""
    _ground(ax, pred, q0, view)
    ax.set_xlim(*xlim)
    ax.set_ylim(*zlim)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m), forward" if view == "side" else "y (m), subject's left +", fontsize=8)


def snapshot_figure(predictions: Prediction | Sequence[Prediction], path: str | Path, n: int = 5,
                    titles: Sequence[str] | None = None) -> Path:
    """Figure 5: the body at n instants (columns) of each prediction, each instant in a side view (upper row)
    and a front view (lower row), all panels at one scale."""
    preds = [predictions] if isinstance(predictions, Prediction) else list(predictions)
    if not preds:
        raise ValueError("snapshot_figure needs at least one prediction")
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    frames = []
    for pred in preds:
        times = np.linspace(0.0, pred.duration, n)
        model, task = _model(pred), _task(pred)
        traj = evaluate(model, pred.control_points, pred.duration, times, task.load_mass,
                        assist_function(model, task, times), task.human_model)
        frames.append((times, traj, *_frame_limits(pred, fine_trajectory(pred, 11))))
    # one scale and one panel shape for every panel: the widest span of any view, the union of the heights
    span = max(hi - lo for *_, horizontal, _ in frames for lo, hi in horizontal.values())
    zlim = (min(z[0] for *_, z in frames), max(z[1] for *_, z in frames))
    panel = 2.8  # panel height, inches
    fig = _new_figure((panel * span / (zlim[1] - zlim[0]) + 0.55) * n + 1.6, (2 * panel + 1.0) * len(preds) + 0.8)
    fig.set_layout_engine("constrained")
    axes = fig.subplots(2 * len(preds), n, squeeze=False, sharey=True)
    for r, (pred, (times, traj, horizontal, _)) in enumerate(zip(preds, frames)):
        horizontal = {v: ((lo + hi - span) / 2, (lo + hi + span) / 2) for v, (lo, hi) in horizontal.items()}
        for v, view in enumerate(VIEWS):
            row = axes[2 * r + v]
            for c, ax in enumerate(row):
                _view_axis(ax, pred, traj.q[0], view, horizontal[view], zlim)
                draw_body(ax, pred, traj.q[c], traj.zmp[c], traj.assist[c], labels=(r == 0 and v == 0 and c == 0),
                          view=view)
                ax.set_title(f"t = {times[c]:.2f} s, {view}", fontsize=9)
                ax.tick_params(labelsize=7)
            row[0].set_ylabel((titles[r] + "\n" if titles else "") + f"{VIEWS[view][2]}\nz (m)", fontsize=8)
        status = "" if pred.success else f" [{pred.status}]"
        box = "×".join(f"{v:g}" for v in _task(pred).box_size)
        axes[2 * r, -1].text(1.02, 0.5, f"{pred.task.get('load_mass', 0):g} kg\nbox {box} m\n{_assist_text(pred)}\n"
                                         f"effort {pred.effort_objective:.0f}{status}",
                             transform=axes[2 * r, -1].transAxes, fontsize=8, va="center")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle("Predicted lift: side view above, front view below\n(front: the subject's right on the image's "
                 "left; right side dark)", fontsize=10)
    return _save(fig, path)


def animate(pred: Prediction, path: str | Path, fps: int = 20, mp4: bool = True, dpi: int = 80) -> list[Path]:
    """The lift in a side and a front view side by side (one scale) as an animated GIF at `path`, and as an MP4
    next to it when ffmpeg is available and `mp4`."""
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter

    if not isinstance(fps, int) or not 1 <= fps <= 60:
        raise ValueError(f"fps must be an integer within [1, 60], got {fps!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    n = max(2, int(round(pred.duration * fps)) + 1)
    traj = fine_trajectory(pred, n)
    horizontal, zlim = _frame_limits(pred, traj)
    spans = [hi - lo for lo, hi in horizontal.values()]
    fig = _new_figure(1.2 + 5.4 * sum(spans) / (zlim[1] - zlim[0]), 6.4, dpi)
    axes = fig.subplots(1, 2, sharey=True, gridspec_kw={"width_ratios": spans})
    for ax, view in zip(axes, VIEWS):
        _view_axis(ax, pred, traj.q[0], view, horizontal[view], zlim)
        ax.set_title(VIEWS[view][2], fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("z (m)", fontsize=8)
    title = fig.suptitle("", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    state: dict[str, list] = {"artists": []}

    def frame(k: int):
        for a in state["artists"]:
            a.remove()
        state["artists"] = [a for ax, view in zip(axes, VIEWS)
                            for a in draw_body(ax, pred, traj.q[k], traj.zmp[k], traj.assist[k], view=view)]
        title.set_text(f"{pred.task.get('load_mass', 0):g} kg, {_assist_text(pred)}; t = {traj.time[k]:.2f} s; "
                       f"assist: hip {traj.assist[k, 0]:.0f}, knee {traj.assist[k, 2]:.0f} N·m")
        return state["artists"]

    anim = FuncAnimation(fig, frame, frames=n, interval=1000 / fps, blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    out = [path]
    if mp4 and shutil.which("ffmpeg") and FFMpegWriter.isAvailable():
        mp4_path = path.with_suffix(".mp4")
        anim.save(str(mp4_path), writer=FFMpegWriter(fps=fps), dpi=dpi)
        out.append(mp4_path)
    return out


# ---------------------------------------------------------------------------------------------- torques
TORQUE_DOFS = ("right_hip_flexion", "right_knee_flexion", "lumbar_flexion", "right_ankle_dorsiflexion",
               "right_shoulder_flexion", "right_elbow_flexion")


def torque_figure(assisted: Prediction, baseline: Prediction | None, path: str | Path,
                  dofs: Sequence[str] = TORQUE_DOFS) -> Path:
    """Human joint torques of the assisted lift (and of the no-assist lift, dashed) and the assist moments."""
    fa = fine_trajectory(assisted)
    fb = fine_trajectory(baseline) if baseline is not None else None
    names = assisted.dof_names
    fig = _new_figure(13, 6.4)
    axes = fig.subplots(2, 4).ravel()
    for ax, dof in zip(axes, dofs):
        i = names.index(dof)
        ax.plot(fa.time, fa.tau[:, i], color=EXO, lw=2, label=f"with assist ({_assist_text(assisted)})")
        ax.plot(assisted.trajectory.time, assisted.trajectory.tau[:, i], "o", color=EXO, ms=3)
        if fb is not None:
            ax.plot(fb.time, fb.tau[:, i], "--", color=RIGHT, lw=1.8, label="no assist")
            ax.plot(baseline.trajectory.time, baseline.trajectory.tau[:, i], "o", color=RIGHT, ms=3)
        ax.axhline(0, color="0.6", lw=0.8)
        ax.set_title(dof.replace("_", " "), fontsize=9)
        ax.set_xlabel("t (s)", fontsize=8)
        ax.set_ylabel("torque (N·m)", fontsize=8)
        ax.tick_params(labelsize=7)
    ax = axes[len(dofs)]
    for k, (name, style) in enumerate(zip(("right hip", "left hip", "right knee", "left knee"),
                                          ("-", ":", "-", ":"))):
        ax.plot(fa.time, fa.assist[:, k], style, lw=2, color=EXO if "hip" in name else ZMP, label=name)
    ax.set_title("exo assist moments (extension +)", fontsize=9)
    ax.set_xlabel("t (s)", fontsize=8)
    ax.set_ylabel("moment (N·m)", fontsize=8)
    ax.legend(fontsize=7)
    ax.tick_params(labelsize=7)
    ax = axes[len(dofs) + 1]
    bars = [("with assist", assisted.effort_objective, EXO)]
    if baseline is not None:
        bars.insert(0, ("no assist", baseline.effort_objective, RIGHT))
    ax.bar([b[0] for b in bars], [b[1] for b in bars], color=[b[2] for b in bars])
    if baseline is not None and baseline.effort_objective:
        change = 100 * (assisted.effort_objective - baseline.effort_objective) / baseline.effort_objective
        ax.set_title(f"effort ∫Στ²dt: {change:+.1f} %", fontsize=9)
    else:
        ax.set_title("effort ∫Στ²dt", fontsize=9)
    ax.set_ylabel("N²·m²·s", fontsize=8)
    ax.tick_params(labelsize=7)
    for extra in axes[len(dofs) + 2:]:
        extra.set_visible(False)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, frameon=False, bbox_to_anchor=(0.5, -0.03))
    fig.suptitle(f"Joint torques, {assisted.task.get('load_mass', 0):g} kg lift (+ flexion; dots: NLP grid)",
                 fontsize=11)
    fig.tight_layout(rect=(0, 0.03, 1, 0.96))
    return _save(fig, path)


# ---------------------------------------------------------------------------------------------- table, contour
def _fmt_effort(row) -> str:
    if not row["success"]:
        status = str(row["status"])
        return "failed" + (f" ({status})" if status else "")
    return f"{row['objective_value']:.1f}"


def table_markdown(table) -> str:
    """The chapter's Table 1 as Markdown: a row per (waist, knee), per load the effort and the change against
    no assist; the best case per load in italics and marked."""
    loads = sorted(set(table["load"]))
    pairs = sorted(set(zip(table["waist"], table["knee"])))
    obj = next((o for o in table["objective"] if o), "effort")
    head = "| waist (N·m) | knee (N·m) | " + " | ".join(f"{l:g} kg: {obj} | {l:g} kg: change" for l in loads) + " |"
    lines = [f"Objective ({obj}{' ∫Σ τ² dt, N²·m²·s' if obj == 'effort' else ''}) per case; change against "
             "no assist; the best case of each load in italics (*).", "", head,
             "|" + "---|" * (2 + 2 * len(loads))]
    for w, k in pairs:
        cells = [f"{w:g}", f"{k:g}"]
        for l in loads:
            r = table[(table["load"] == l) & (table["waist"] == w) & (table["knee"] == k)]
            if r.empty:
                cells += ["", ""]
                continue
            r = r.iloc[0]
            e = _fmt_effort(r)
            pc = "" if (not r["success"] or math.isnan(r["percent_change"])) else f"{r['percent_change']:+.1f} %"
            if r["best"]:
                e, pc = f"*{e}* (best)", f"*{pc}*" if pc else pc
            cells += [e, pc]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def strategy_markdown(table) -> str:
    """Per case: the value the solver minimised and the spread of its starts, and the lift's strategy (SSI and
    trunk lean at lift-off, knee range, the work of the hip and knee exoskeleton; strategy.py)."""
    lines = ["Per case: minimised = objective + joint-limit discomfort; spread = range of the converged starts' "
             "minimised values (% of the best), over the starts; SSI (Stoop-Squat-Index, 0 squat … 100 stoop) and "
             "trunk lean from vertical at lift-off; knee range of motion; exoskeleton work ∫ M·ω dt, both sides "
             "(+ = the device helps extend).", "",
             "| load (kg) | waist (N·m) | knee (N·m) | minimised | spread (%) | starts | SSI | trunk (°) | "
             "knee range (°) | hip exo work (J) | knee exo work (J) |", "|" + "---|" * 11]
    for _, r in table.sort_values(["load", "waist", "knee"]).iterrows():
        head = f"| {r['load']:g} | {r['waist']:g} | {r['knee']:g} | "
        if not r["success"]:
            lines.append(head + _fmt_effort(r) + " |" + " |" * 8)
            continue
        lines.append(head + f"{r['minimised']:.0f} | {r['spread']:.1f} | {int(r['starts'])} | "
                     f"{r['stoop_squat_index']:.0f} | {math.degrees(r['trunk_inclination']):.0f} | "
                     f"{math.degrees(r['knee_range']):.1f} | {r['hip_assist_work']:.1f} | {r['knee_assist_work']:.1f} |")
    return "\n".join(lines) + "\n"


def strategy_figure(table, path: str | Path) -> Path:
    """How the assist changes the lift: per load, the Stoop-Squat-Index at lift-off, the knee's range of motion
    and the knee and hip exoskeleton work against the knee assist, one line per waist assist."""
    from matplotlib import colormaps

    loads = sorted(set(table["load"]))
    panels = (("stoop_squat_index", "SSI at lift-off (0 squat … 100 stoop)", 1.0),
              ("knee_range", "knee range of motion (°)", math.degrees(1.0)),
              ("knee_assist_work", "knee exo work (J)", 1.0), ("hip_assist_work", "hip exo work (J)", 1.0))
    fig = _new_figure(3.2 * len(panels), 2.8 * len(loads))
    axes = np.atleast_2d(fig.subplots(len(loads), len(panels), squeeze=False))
    ok = table[table["success"]]
    waists = sorted(set(ok["waist"]))
    colors = colormaps["viridis"](np.linspace(0, 0.9, max(len(waists), 1)))
    for row, load in zip(axes, loads):
        part = ok[ok["load"] == load]
        for ax, (col, label, scale) in zip(row, panels):
            for w, c in zip(waists, colors):
                line = part[part["waist"] == w].sort_values("knee")
                if len(line):
                    ax.plot(line["knee"], line[col] * scale, "o-", color=c, ms=3, lw=1, label=f"waist {w:g}")
            ax.set_title(f"{load:g} kg: {label}", fontsize=8)
            ax.set_xlabel("knee assist (N·m)", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=6, frameon=False)
    fig.tight_layout()
    return _save(fig, path)


def table_figure(table, path: str | Path) -> Path:
    """Table 1 rendered as an image (best case per load highlighted, failures in red)."""
    loads = sorted(set(table["load"]))
    pairs = sorted(set(zip(table["waist"], table["knee"])))
    cols = ["waist", "knee"] + [x for l in loads for x in (f"{l:g} kg", "change")]
    cells, colors = [], []
    for w, k in pairs:
        row, col = [f"{w:g}", f"{k:g}"], ["white", "white"]
        for l in loads:
            r = table[(table["load"] == l) & (table["waist"] == w) & (table["knee"] == k)]
            if r.empty:
                row += ["", ""]
                col += ["white", "white"]
                continue
            r = r.iloc[0]
            pc = "" if (not r["success"] or math.isnan(r["percent_change"])) else f"{r['percent_change']:+.1f} %"
            row += [_fmt_effort(r) if r["success"] else "failed", pc]
            c = "#ffd6a5" if r["best"] else ("#ffadad" if not r["success"] else "white")
            col += [c, c]
        cells.append(row)
        colors.append(col)
    fig = _new_figure(1.5 + 1.6 * len(cols), 0.6 + 0.26 * (len(pairs) + 1))
    ax = fig.add_subplot()
    ax.axis("off")
    tab = ax.table(cellText=cells, colLabels=cols, cellColours=colors, loc="center", cellLoc="center")
    tab.auto_set_font_size(False)
    tab.set_fontsize(8)
    tab.scale(1, 1.25)
    failed = table[~table["success"]]
    if len(failed):
        notes = sorted(set(f"{s}" for s in failed["status"]))
        ax.text(0.5, -0.02, "failed: " + "; ".join(notes), transform=ax.transAxes, ha="center", va="top",
                fontsize=7, color="#9b2226")
    for (r, c), cell in tab.get_celld().items():
        if r > 0 and colors[r - 1][c] == "#ffd6a5":
            cell.get_text().set_fontstyle("italic")
            cell.get_text().set_fontweight("bold")
    obj = next((o for o in table["objective"] if o), "effort")
    ax.set_title(f"{obj} per case (best per load highlighted; change against no assist)", fontsize=10)
    return _save(fig, path)


def contour_figure(table, path: str | Path) -> Path:
    """Figure 6: the objective over waist × knee assist, one panel per load; cases marked (best: star,
    failed: cross), the no-assist value in the title."""
    from matplotlib import patheffects
    from matplotlib.tri import Triangulation

    loads = sorted(set(table["load"]))
    fig = _new_figure(5.0 * len(loads), 4.3)
    axes = np.atleast_1d(fig.subplots(1, len(loads), squeeze=False).ravel())
    obj = next((o for o in table["objective"] if o), "effort")
    for ax, load in zip(axes, loads):
        part = table[table["load"] == load]
        ok = part[part["success"]]
        at_zero = (ok["waist"] == 0) & (ok["knee"] == 0)
        rest = ok[~at_zero]
        # the chapter's no-assist case lies off its grid of assist pairs (10-50 N·m): it goes in the title
        off_grid = at_zero.any() and not ((rest["waist"] == 0).any() and (rest["knee"] == 0).any())
        grid = rest if off_grid and len(rest) >= 4 else ok
        ws, ks = sorted(set(grid["waist"])), sorted(set(grid["knee"]))
        filled = None
        if len(ws) >= 2 and len(ks) >= 2:
            z = np.full((len(ks), len(ws)), np.nan)
            for _, r in grid.iterrows():
                z[ks.index(r["knee"]), ws.index(r["waist"])] = r["objective_value"]
            if np.isfinite(z).all():
                filled = ax.contourf(ws, ks, z, levels=12, cmap="viridis")
                ax.contour(ws, ks, z, levels=12, colors="k", linewidths=0.4, alpha=0.5)
            elif np.isfinite(z).sum() >= 3:
                tri = Triangulation(grid["waist"].to_numpy(float), grid["knee"].to_numpy(float))
                filled = ax.tricontourf(tri, grid["objective_value"].to_numpy(float), levels=12, cmap="viridis")
        elif len(ok):
            filled = ax.scatter(ok["waist"], ok["knee"], c=ok["objective_value"], cmap="viridis", s=160,
                                marker="s")
        if filled is not None:
            fig.colorbar(filled, ax=ax, label=obj)
        ax.scatter(ok["waist"], ok["knee"], s=12, color="white", ec="k", lw=0.5, zorder=3)
        for _, r in ok.iterrows():
            ax.annotate(f"{r['objective_value']:.0f}", (r["waist"], r["knee"]), textcoords="offset points",
                        xytext=(3, 3), fontsize=6, color="k", zorder=6,
                        path_effects=[patheffects.withStroke(linewidth=2, foreground="white")])
        bad = part[~part["success"]]
        if len(bad):
            ax.scatter(bad["waist"], bad["knee"], marker="x", s=50, color="red", zorder=4, label="failed")
        best = part[part["best"]]
        if len(best):
            ax.scatter(best["waist"], best["knee"], marker="*", s=260, color="#ffbe0b", ec="k", zorder=5,
                       label=f"best ({best['waist'].iloc[0]:g}, {best['knee'].iloc[0]:g})")
        title = f"{load:g} kg"
        if at_zero.any():
            title += f"; no assist: {ok.loc[at_zero, 'objective_value'].iloc[0]:.0f}"
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("waist assist (N·m)")
        ax.set_ylabel("knee assist (N·m)")
        for lim, col in ((ax.set_xlim, "waist"), (ax.set_ylim, "knee")):
            lo, hi = float(part[col].min()), float(part[col].max())
            pad = 0.06 * (hi - lo) if hi > lo else 5.0
            lim(lo - pad, hi + pad)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    fig.suptitle(f"{obj} over waist × knee assist", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    return _save(fig, path)


# ---------------------------------------------------------------------------------------------- a study
def study_figures(out_dir: str | Path, fig_dir: str | Path | None = None, animation: bool = True,
                  fps: int = 20) -> dict[str, Path]:
    """Every figure of the study in `out_dir` into `fig_dir` (default out_dir/figures): table.md, table.png,
    contour.png; per load, of its best case: snapshots (with the no-assist lift above it), torque profiles
    (against no assist) and an animation. Returns name -> path."""
    from .sweep import StudyError, StudyStore, load_study

    store = StudyStore(out_dir)
    table = load_study(out_dir)
    fig_dir = Path(fig_dir) if fig_dir is not None else store.path / "figures"
    try:
        fig_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StudyError(f"figure folder {fig_dir} is not writable: {exc.strerror or exc}") from None
    out: dict[str, Path] = {}
    (fig_dir / "table.md").write_text(table_markdown(table) + "\n" + strategy_markdown(table), encoding="utf-8")
    out["table.md"] = fig_dir / "table.md"
    out["table.png"] = table_figure(table, fig_dir / "table.png")
    if table["success"].any():
        out["contour.png"] = contour_figure(table, fig_dir / "contour.png")
        out["strategy.png"] = strategy_figure(table, fig_dir / "strategy.png")
    for load in sorted(set(table["load"])):
        part = table[(table["load"] == load) & table["success"]]
        if part.empty:
            continue
        tag = f"{load:g}kg".replace(".", "p")
        best = store.prediction(part.loc[part["objective_value"].idxmin(), "case_id"])
        base_rows = part[(part["waist"] == 0) & (part["knee"] == 0)]
        base = store.prediction(base_rows["case_id"].iloc[0]) if len(base_rows) else None
        if best is None:
            continue
        rows, titles = [best], ["best assist"]
        if base is not None and base_rows.index[0] != part["objective_value"].idxmin():
            rows, titles = [base, best], ["no assist", "best assist"]
        out[f"snapshots_{tag}.png"] = snapshot_figure(rows, fig_dir / f"snapshots_{tag}.png", titles=titles)
        out[f"torques_{tag}.png"] = torque_figure(best, base, fig_dir / f"torques_{tag}.png")
        if animation:
            for p in animate(best, fig_dir / f"lift_{tag}.gif", fps=fps):
                out[p.name] = p
    return out


__all__ = ("animate", "contour_figure", "draw_body", "fine_trajectory", "snapshot_figure", "strategy_figure",
           "strategy_markdown", "study_figures", "table_figure", "table_markdown", "torque_figure")

"""The 55-DOF human body model of the chapter (section 2.2, Figure 2).

The skeleton is a tree of DH joints rooted at the inertial frame, which lies on the ground between
the feet (REP 103: x forward, y left, z up). Six virtual global DOF (three prismatic, three revolute)
carry the pelvis; from the pelvis the spine (4 joints, 12 DOF) leads to the upper thorax, which
branches to both arms (clavicle, shoulder, elbow, wrist: 9 DOF each) and the head (lower and upper
neck: 5 DOF); the pelvis also carries both legs (hip, knee, ankle, toes: 7 DOF each).

Every DOF i moves its frame by the classical DH transform of Eq. (3),

    T_i = P_i · Rz(θ0_i + q_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)        (q_i in Tz for prismatic DOF)

where P_i is the identity along a serial chain and a fixed transform where a branch leaves a
segment (a tree cannot give every child the parent's z-axis). The DH parameters are derived from
the joint axes and joint centres of the zero posture, which come from the data files in ``data/``:
segment inertia from de Leva (1996), lengths from de Leva and ANSUR II, ranges of motion and
strength from the tables cited there. Zero posture: standing upright facing +x, arms hanging with
the palms towards the thighs, feet flat and parallel under the hip joints; all q = 0.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Iterable, Sequence
from xml.sax.saxutils import escape

import numpy as np

_DATA = "exo_motion_predictor.data"

SUBJECT_LIMITS = {"stature": (1.2, 2.2, "m"), "mass": (30.0, 200.0, "kg")}  # adults the scaling is meant for
ASSIST_JOINTS = ("right_hip", "left_hip", "right_knee", "left_knee")
"""Order of the assist moments. Positive values extend the joint (help the lift), in N·m about world y."""

ASSIST_DOF = {"right_hip": "right_hip_flexion", "left_hip": "left_hip_flexion",
              "right_knee": "right_knee_flexion", "left_knee": "left_knee_flexion"}
"""The flexion DOF of each assist actuator: the angle its spring law reads, the joint its moment acts on."""


def _read_csv(name: str) -> list[dict[str, str]]:
    text = resources.files(_DATA).joinpath(name).read_text(encoding="utf-8")
    lines = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
    return list(csv.DictReader(lines))


def _table(name: str) -> dict[str, float]:
    return {row["name"]: float(row["value"]) for row in _read_csv(name)}


def _default_subject() -> dict[str, float]:
    return _table("subject.csv")


@dataclass(frozen=True)
class Segment:
    """A rigid body attached to the frame of one DOF. Inertial data in that DH frame (SI)."""

    name: str
    dof: int  # index of the DOF whose frame carries the segment
    mass: float  # kg
    com: np.ndarray  # (3,) m, in the DH frame of `dof`
    inertia: np.ndarray  # (3, 3) kg·m², about the COM, DH-frame axes

    def pseudo_inertia(self) -> np.ndarray:
        """The 4x4 inertia matrix J of Eq. (8): [[∫r rᵀ dm, m r̄], [m r̄ᵀ, m]] in the DH frame."""
        second = 0.5 * np.trace(self.inertia) * np.eye(3) - self.inertia
        second = second + self.mass * np.outer(self.com, self.com)
        j = np.zeros((4, 4))
        j[:3, :3] = second
        j[:3, 3] = j[3, :3] = self.mass * self.com
        j[3, 3] = self.mass
        return j


@dataclass(frozen=True)
class Capsule:
    """A tapered capsule of the body surface (data/surface.csv): its axis from `start` to `end` in the DH frame of
    DOF `dof` (m), its radius going linearly from `r_start` to `r_end` (m)."""

    name: str  # e.g. "left_thigh"
    dof: int
    start: np.ndarray
    end: np.ndarray
    r_start: float
    r_end: float
    max_gap: float  # m: the deepest the box may reach into the capsule between two of its spheres

    def fractions(self) -> np.ndarray:
        """Where the spheres' centres lie along the axis (0 at `start`, 1 at `end`): evenly spaced, as few as keep
        the surface between two neighbours within ``max_gap`` of the capsule's: neighbours d apart of radius ≥ r
        leave a dip of r − √(r² − d²/4) midway, so d ≤ 2√(2 r g − g²) with r the smaller end radius and
        g = max_gap."""
        length = float(np.linalg.norm(self.end - self.start))
        r, g = min(self.r_start, self.r_end), self.max_gap
        spacing = 2.0 * math.sqrt(2.0 * r * g - g * g)
        return np.linspace(0.0, 1.0, max(2, math.ceil(length / spacing) + 1))

    def radii(self) -> np.ndarray:
        """The spheres' radii (m), at ``fractions``."""
        f = self.fractions()
        return self.r_start * (1 - f) + self.r_end * f

    def spheres(self) -> list["Sphere"]:
        """Spheres centred on the axis at ``fractions``, of ``radii``."""
        return [Sphere(f"{self.name}_{j}", self.dof, self.start * (1 - f) + self.end * f, r)
                for j, (f, r) in enumerate(zip(self.fractions(), self.radii()))]


@dataclass(frozen=True)
class Sphere:
    """A sphere of the body surface (Capsule.spheres): centre in the DH frame of DOF `dof` (m), radius (m)."""

    name: str  # e.g. "left_thigh_3": segment and sample index
    dof: int
    centre: np.ndarray
    radius: float


@dataclass(frozen=True)
class Dof:
    """One DH joint (Eq. (3)) with its limits. Angles in rad, prismatic DOF in m, torques in N·m."""

    name: str
    index: int
    parent: int  # index of the parent DOF, -1 for the inertial frame
    prismatic: bool
    theta0: float
    d: float
    a: float
    alpha: float
    pre: np.ndarray  # (4, 4) fixed P_i, identity along a serial chain
    lower: float
    upper: float
    tau_lower: float
    tau_upper: float
    rom_source: str
    strength_source: str

    @property
    def is_global(self) -> bool:
        return self.name.startswith("global_")

    def dh_fixed(self) -> np.ndarray:
        """Tz(d) · Tx(a) · Rx(α): the part of Eq. (3) after the joint rotation."""
        return _tz(self.d) @ _tx(self.a) @ _rx(self.alpha)


def _rz(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    return m


def _rx(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    m = np.eye(4)
    m[1:3, 1:3] = [[c, -s], [s, c]]
    return m


def _tz(d: float) -> np.ndarray:
    m = np.eye(4)
    m[2, 3] = d
    return m


def _tx(a: float) -> np.ndarray:
    m = np.eye(4)
    m[0, 3] = a
    return m


def _frame(origin: np.ndarray, z: np.ndarray, x: np.ndarray) -> np.ndarray:
    z = z / np.linalg.norm(z)
    x = x - z * (x @ z)
    x = x / np.linalg.norm(x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, np.cross(z, x), z, origin
    return m


def _inv(t: np.ndarray) -> np.ndarray:
    r, p = t[:3, :3], t[:3, 3]
    m = np.eye(4)
    m[:3, :3] = r.T
    m[:3, 3] = -r.T @ p
    return m


def _dh_between(pre: np.ndarray, point: np.ndarray, axis: np.ndarray) -> tuple[float, float, float, float, np.ndarray]:
    """Classical DH parameters (θ0, d, a, α) from frame `pre` (z = this joint's axis) to the frame whose
    z is the next joint's axis (through `point`), and that next frame at the zero posture."""
    z0, x0, o0 = pre[:3, 2], pre[:3, 0], pre[:3, 3]
    u = axis / np.linalg.norm(axis)
    cross = np.cross(z0, u)
    if np.linalg.norm(cross) < 1e-9:  # parallel axes: common normal through the next joint centre
        along = (point - o0) @ z0
        perp = point - o0 - along * z0
        a = float(np.linalg.norm(perp))
        x1 = perp / a if a > 1e-12 else x0
        foot_next = point
        d = float(along)
    else:  # closest points of the two lines
        w = o0 - point
        b = z0 @ u
        denom = 1.0 - b * b
        s = (b * (u @ w) - (z0 @ w)) / denom
        t = ((u @ w) - b * (z0 @ w)) / denom
        foot_this, foot_next = o0 + s * z0, point + t * u
        gap = foot_next - foot_this
        a = float(np.linalg.norm(gap))
        x1 = gap / a if a > 1e-9 else cross / np.linalg.norm(cross)
        a = a if a > 1e-9 else 0.0
        d = float(s)
    theta0 = math.atan2(np.cross(x0, x1) @ z0, x0 @ x1)
    alpha = math.atan2(np.cross(z0, u) @ x1, z0 @ u)
    nxt = pre @ _rz(theta0) @ _tz(d) @ _tx(a) @ _rx(alpha)
    assert np.allclose(nxt[:3, 2], u, atol=1e-9) and abs((nxt[:3, 3] - foot_next) @ np.cross(u, nxt[:3, 0])) < 1e-9
    return theta0, d, a, alpha, nxt


class HumanModel:
    """The body model: DOF, segments, limits and geometry for a subject of given stature and mass.

    ``HumanModel()`` is the default 50th-percentile male (data/subject.csv);
    ``HumanModel.from_subject(stature=1.80, mass=85.0)`` scales it.
    """

    def __init__(self, stature: float | None = None, mass: float | None = None) -> None:
        subject = _default_subject()
        stature = subject["stature"] if stature is None else stature
        mass = subject["mass"] if mass is None else mass
        for name, value in (("stature", stature), ("mass", mass)):
            reason = subject_error(name, value)
            if reason is not None:
                raise ValueError(reason)
        self.stature = float(stature)
        self.mass_parameter = float(mass)
        self.gravity = np.array([0.0, 0.0, -subject["gravity"]])
        self._reference = subject
        self.landmarks = self._landmarks()
        self.dofs: list[Dof] = []
        self.segments: list[Segment] = []
        self._build()

    @classmethod
    def from_subject(cls, stature: float, mass: float) -> "HumanModel":
        """A model scaled to a subject: stature in m, body mass in kg."""
        return cls(stature=stature, mass=mass)

    # ------------------------------------------------------------------ geometry
    def _lengths(self) -> dict[str, float]:
        g = _table("geometry.csv")
        ansur = ("ankle_height", "foot_length", "ball_of_foot_length", "foot_breadth", "hip_breadth",
                 "biacromial_breadth")
        per_stature = {
            k: v / (g["ansur_reference_stature"] if k in ansur else g["deleva_reference_stature"])
            for k, v in g.items() if k.endswith(("_length", "_height", "_breadth"))
        }
        stack = sum(per_stature[k] for k in ("ankle_height", "shank_length", "thigh_length",
                                             "lower_trunk_length", "middle_trunk_length",
                                             "upper_trunk_length", "head_neck_length"))
        lengths = {k: v * self.stature / stack for k, v in per_stature.items()}
        lengths.update({k: v for k, v in g.items() if k.endswith("_frac")})
        lengths["neck_radius"] = g["neck_radius"] * self.stature / g["ansur_reference_stature"]
        return lengths

    def _landmarks(self) -> dict[str, np.ndarray]:
        """Joint centres and landmarks at the zero posture, right side (y < 0) and left ("L_" prefix)."""
        ln = self._lengths()
        self.lengths = ln
        z_ankle = ln["ankle_height"]
        z_knee = z_ankle + ln["shank_length"]
        z_hip = z_knee + ln["thigh_length"]
        z_omph = z_hip + ln["lower_trunk_length"]
        z_xyph = z_omph + ln["middle_trunk_length"]
        z_cerv = z_xyph + ln["upper_trunk_length"]
        z_supr = z_xyph + ln["upper_trunk_alt_length"]
        y_hip = ln["hip_joint_half_width_frac"] * ln["hip_breadth"]
        y_sh = ln["shoulder_joint_half_width_frac"] * ln["biacromial_breadth"]
        x_heel = -ln["ankle_from_heel_frac"] * ln["foot_length"]
        c = {
            "O": (0, 0, 0), "MIDH": (0, 0, z_hip), "OMPH": (0, 0, z_omph),
            "MIDMT": (0, 0, z_omph + ln["middle_trunk_length"] / 2), "XYPH": (0, 0, z_xyph),
            "MIDUT": (0, 0, z_xyph + ln["upper_trunk_length"] / 2), "CERV": (0, 0, z_cerv),
            "SUPR": (0, 0, z_supr), "MIDG": (0, 0, z_cerv + ln["head_neck_length"] - ln["head_length"]),
            "VERT": (0, 0, z_cerv + ln["head_neck_length"]),
        }
        side = {
            "SJC": (0, -y_sh, z_supr),
            "EJC": (0, -y_sh, z_supr - ln["upper_arm_length"]),
            "WJC": (0, -y_sh, z_supr - ln["upper_arm_length"] - ln["forearm_length"]),
            "GRIP": (0, -y_sh, z_supr - ln["upper_arm_length"] - ln["forearm_length"] - ln["hand_length"]),
            "HJC": (0, -y_hip, z_hip), "KJC": (0, -y_hip, z_knee), "AJC": (0, -y_hip, z_ankle),
            "HEEL": (x_heel, -y_hip, 0.0), "MTP": (x_heel + ln["ball_of_foot_length"], -y_hip, 0.0),
            "TTIP": (x_heel + ln["foot_length"], -y_hip, 0.0),
        }
        out = {k: np.array(v, float) for k, v in c.items()}
        for k, v in side.items():
            out[k] = np.array(v, float)
            out["L_" + k] = np.array([v[0], -v[1], v[2]], float)
        return out

    # ------------------------------------------------------------------ building
    def _rows(self) -> list[dict[str, str]]:
        """DOF rows in kinematic order, bilateral blocks expanded right then left."""
        rows, block = [], []

        def flush() -> None:
            for s, sign in (("right_", 1.0), ("left_", -1.0)):
                for r in block:
                    r2 = dict(r)
                    ax = np.array([float(v) for v in r["axis"].split()])
                    r2["axis"] = ax * np.array([sign, 1.0, sign])
                    r2["dof"] = s + r["dof"]
                    r2["side"] = s
                    names = {b["dof"] for b in block}
                    r2["parent"] = s + r["parent"] if r["parent"] in names else r["parent"]
                    rows.append(r2)
            block.clear()

        for r in _read_csv("dofs.csv"):
            if r["side"] == "B":
                block.append(r)
                continue
            flush()
            r = dict(r)
            r["axis"] = np.array([float(v) for v in r["axis"].split()])
            r["side"] = ""
            rows.append(r)
        flush()
        return rows

    def _build(self) -> None:
        rows = self._rows()
        names = [r["dof"] for r in rows]
        index = {n: i for i, n in enumerate(names)}
        if len(set(names)) != len(names):
            raise ValueError("dofs.csv: duplicate DOF names")
        parents = [index[r["parent"]] if r["parent"] != "world" else -1 for r in rows]
        first_child: dict[int, int] = {}
        for i, p in enumerate(parents):
            if p >= i:
                raise ValueError(f"dofs.csv: {names[i]} listed before its parent")
            first_child.setdefault(p, i)
        centre = []
        for r in rows:
            key = r["landmark"]
            centre.append(self.landmarks[("L_" + key) if r["side"] == "left_" and "L_" + key in self.landmarks else key])
        frames: list[np.ndarray] = []  # DH frame i at the zero posture, world coordinates
        pres: list[np.ndarray] = []  # world pose of the frame joint i turns about (z = its axis)
        for i, r in enumerate(rows):
            p = parents[i]
            if p >= 0 and first_child[p] == i:
                pre_world = frames[p]
                pre = np.eye(4)
            else:
                parent_frame = frames[p] if p >= 0 else np.eye(4)
                x_hint = parent_frame[:3, 0]
                if np.linalg.norm(np.cross(x_hint, r["axis"])) < 1e-6:
                    x_hint = parent_frame[:3, 1]
                pre_world = _frame(centre[i], r["axis"], x_hint)
                pre = _inv(parent_frame) @ pre_world
            child = next((j for j in range(i + 1, len(rows)) if parents[j] == i), None)
            if child is None:
                theta0 = d = a = alpha = 0.0
                frame = pre_world
            else:
                theta0, d, a, alpha, frame = _dh_between(pre_world, centre[child], rows[child]["axis"])
            pres.append(pre_world)
            frames.append(frame)
            prismatic = r["type"] == "prismatic"
            conv = 1.0 if prismatic else math.pi / 180.0
            self.dofs.append(Dof(
                name=names[i], index=i, parent=p, prismatic=prismatic, theta0=theta0, d=d, a=a, alpha=alpha,
                pre=pre, lower=float(r["lower_deg"]) * conv, upper=float(r["upper_deg"]) * conv,
                tau_lower=float(r["tau_lower"]) * self.strength_scale(),
                tau_upper=float(r["tau_upper"]) * self.strength_scale(),
                rom_source=r["rom_source"], strength_source=r["strength_source"]))
        self._frames0 = frames
        self._pres0 = pres
        self._build_segments(rows, frames)

    def strength_scale(self) -> float:
        """Torque limits and passive moments scale with body mass × stature (Anderson et al. 2007: T = C1·m·g·h)."""
        ref = self._reference
        return self.mass_parameter * self.stature / (ref["strength_reference_mass"] * ref["strength_reference_stature"])

    def length_scale(self) -> float:
        """Every length of the body (segments, landmarks, surface) scales with stature: this subject's over the
        reference subject's (data/subject.csv)."""
        return self.stature / self._reference["stature"]

    def mass_scale(self) -> float:
        """Every segment's mass scales with body mass: this subject's over the reference subject's."""
        return self.mass_parameter / self._reference["mass"]

    def _segment_world(self) -> list[tuple[str, str, float, np.ndarray, np.ndarray]]:
        """(segment, side, mass, COM, inertia about COM) in world axes at the zero posture."""
        ln, lm, m_body = self.lengths, self.landmarks, self.mass_parameter
        rows = {r["segment"]: r for r in _read_csv("segments.csv")}
        out = []

        def inertia(r: dict[str, str], length: float, mass: float, long_axis: int) -> np.ndarray:
            rs, rt, rl = (float(r[k]) * length for k in ("r_sagittal", "r_transverse", "r_longitudinal"))
            diag = [mass * rs ** 2, mass * rt ** 2, mass * rl ** 2]  # about x (AP), y (ML), long
            if long_axis == 0:  # the foot: long axis x; de Leva's sagittal radius then about z
                diag = [mass * rl ** 2, mass * rt ** 2, mass * rs ** 2]
            return np.diag(diag)

        def vertical(name: str, top: np.ndarray, length: float, from_top: bool, side: str) -> None:
            r = rows[name]
            mass = float(r["mass_frac"]) * m_body
            frac = float(r["com_frac"])
            com = top - np.array([0, 0, frac * length]) if from_top else top + np.array([0, 0, frac * length])
            out.append((name, side, mass, com, inertia(r, length, mass, 2)))

        def halves(lower: str, upper: str, top: np.ndarray, length: float) -> None:
            r = rows[lower]
            mass = float(r["mass_frac"]) * m_body
            com = top - np.array([0, 0, float(r["com_frac"]) * length])
            whole = inertia(r, length, mass, 2)
            half = np.diag([(whole[0, 0] - mass * length ** 2 / 16) / 2,
                            (whole[1, 1] - mass * length ** 2 / 16) / 2, whole[2, 2] / 2])
            out.append((lower, "", mass / 2, com - [0, 0, length / 4], half))
            out.append((upper, "", mass / 2, com + [0, 0, length / 4], half))

        vertical("pelvis", lm["OMPH"], ln["lower_trunk_length"], True, "")
        halves("lumbar", "lower_thorax", lm["XYPH"], ln["middle_trunk_length"])
        halves("middle_thorax", "upper_thorax", lm["CERV"], ln["upper_trunk_length"])
        r = rows["head"]
        m_hn = float(r["mass_frac"]) * m_body
        m_neck = ln["neck_mass_frac"] * m_hn
        com_hn = lm["VERT"] - np.array([0, 0, float(r["com_frac"]) * ln["head_neck_length"]])
        neck_len = lm["MIDG"][2] - lm["CERV"][2]
        com_neck = (lm["CERV"] + lm["MIDG"]) / 2
        rad = ln["neck_radius"]
        i_t = m_neck * (3 * rad ** 2 + neck_len ** 2) / 12
        out.append(("neck", "", m_neck, com_neck, np.diag([i_t, i_t, m_neck * rad ** 2 / 2])))
        head = inertia(r, ln["head_neck_length"], m_hn, 2) * ((m_hn - m_neck) / m_hn)
        out.append(("head", "", m_hn - m_neck, (m_hn * com_hn - m_neck * com_neck) / (m_hn - m_neck), head))
        for side, pre in (("right_", ""), ("left_", "L_")):
            vertical("upper_arm", lm[pre + "SJC"], ln["upper_arm_length"], True, side)
            vertical("forearm", lm[pre + "EJC"], ln["forearm_length"], True, side)
            vertical("hand", lm[pre + "WJC"], ln["hand_length"], True, side)
            vertical("thigh", lm[pre + "HJC"], ln["thigh_length"], True, side)
            vertical("shank", lm[pre + "KJC"], ln["shank_length"], True, side)
            r = rows["hindfoot"]
            m_foot = float(r["mass_frac"]) * m_body
            m_toes = ln["toes_mass_frac"] * m_foot
            m_hind = m_foot - m_toes
            heel = lm[pre + "HEEL"]
            z_c = 0.5 * ln["ankle_height"]  # assumed: foot COM halfway up to the ankle joint centre
            com = heel + np.array([float(r["com_frac"]) * ln["foot_length"], 0, z_c])
            toe_len = ln["foot_length"] - ln["ball_of_foot_length"]
            com_toes = lm[pre + "MTP"] + np.array([toe_len / 2, 0, 0.25 * ln["ankle_height"]])
            com_hind = (m_foot * com - m_toes * com_toes) / m_hind
            whole = inertia(r, ln["foot_length"], m_foot, 0)
            out.append(("hindfoot", side, m_hind, com_hind, whole * (m_hind / m_foot)))
            # toes as a uniform box: toe length × foot breadth × half the COM height (assumed)
            lx, ly, lz = toe_len, ln["foot_breadth"], 0.5 * ln["ankle_height"]
            box = m_toes / 12 * np.array([ly ** 2 + lz ** 2, lx ** 2 + lz ** 2, lx ** 2 + ly ** 2])
            out.append(("toes", side, m_toes, com_toes, np.diag(box)))
        return out

    def _build_segments(self, rows: list[dict[str, str]], frames: list[np.ndarray]) -> None:
        owner = {(r["side"], r["segment"]): i for i, r in enumerate(rows) if r["segment"]}
        for name, side, mass, com, inertia in self._segment_world():
            i = owner[(side, name)]
            rot, org = frames[i][:3, :3], frames[i][:3, 3]
            self.segments.append(Segment(side + name, i, mass, rot.T @ (com - org), rot.T @ inertia @ rot))
        self.massless_segments = [r["side"] + r["segment"] for r in rows
                                  if r["segment"] and (r["side"], r["segment"]) not in
                                  {(s, n) for n, s, *_ in self._segment_world()}]

    # ------------------------------------------------------------------ queries
    @property
    def ndof(self) -> int:
        return len(self.dofs)

    @property
    def dof_names(self) -> list[str]:
        return [d.name for d in self.dofs]

    @property
    def body_dofs(self) -> list[int]:
        """Indices of the 49 body DOF (the 6 virtual global DOF carry reactions, not effort)."""
        return [d.index for d in self.dofs if not d.is_global]

    @property
    def total_mass(self) -> float:
        return float(sum(s.mass for s in self.segments))

    def dof_index(self, name: str) -> int:
        for d in self.dofs:
            if d.name == name:
                return d.index
        raise ValueError(f"unknown DOF name {name!r}; known: {', '.join(self.dof_names)}")

    def segment(self, name: str) -> Segment:
        for s in self.segments:
            if s.name == name:
                return s
        raise ValueError(f"unknown segment name {name!r}; known: {', '.join(s.name for s in self.segments)}")

    def ancestors(self, i: int) -> list[int]:
        """DOF indices from the root to i inclusive."""
        chain = []
        while i >= 0:
            chain.append(i)
            i = self.dofs[i].parent
        return chain[::-1]

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([d.lower for d in self.dofs]), np.array([d.upper for d in self.dofs])

    def torque_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([d.tau_lower for d in self.dofs]), np.array([d.tau_upper for d in self.dofs])

    def neutral_weights(self) -> np.ndarray:
        """γ_i of the discomfort of displacement from the neutral posture per DOF (data/neutral_posture.csv; a
        bilateral row gives both sides; 0 where the file has none)."""
        gamma = np.zeros(self.ndof)
        names = self.dof_names
        for r in _read_csv("neutral_posture.csv"):
            hits = [i for i, n in enumerate(names) if n in (r["dof"], f"right_{r['dof']}", f"left_{r['dof']}")]
            if not hits:
                raise ValueError(f"neutral_posture.csv: unknown DOF {r['dof']!r}")
            gamma[hits] = float(r["gamma"])
        return gamma

    def local_point(self, segment: str, landmark: str) -> np.ndarray:
        """A zero-posture landmark expressed in the DH frame that carries `segment`."""
        i = self.segment_dof(segment)
        f = self._frames0[i]
        return f[:3, :3].T @ (self.landmarks[landmark] - f[:3, 3])

    def frame_zero(self, i: int) -> np.ndarray:
        """The 4x4 world pose of DOF i's DH frame at the zero posture."""
        return self._frames0[i].copy()

    def mirror(self) -> tuple[np.ndarray, np.ndarray]:
        """The reflection about the sagittal plane (y → −y) in joint space: the mirror image of posture q is
        q'[partner[i]] = sign[i]·q[i]. Derived from the zero-posture joint axes: a reflection maps a rotation axis
        a to (−a_x, a_y, −a_z) and a translation t to (t_x, −t_y, t_z); a right DOF pairs with the left DOF of
        the same name (whose axis dofs.csv mirrors, so sign +1), a central DOF with itself (+1 when the
        reflection keeps its axis: flexion, forward and vertical translation; −1 when it reverses it: lateral
        bending, rotation, sideways translation)."""
        names = self.dof_names
        partner, sign = np.arange(self.ndof), np.ones(self.ndof)
        reflect = np.array([1.0, -1.0, 1.0])
        for i, d in enumerate(self.dofs):
            axis = self._pres0[i][:3, 2]
            image = axis * reflect if d.prismatic else -axis * reflect
            for a, b in (("right_", "left_"), ("left_", "right_")):
                if d.name.startswith(a):
                    partner[i] = names.index(b + d.name[len(a):])
            other = self._pres0[partner[i]][:3, 2]
            if np.allclose(image, other, atol=1e-9):
                sign[i] = 1.0
            elif np.allclose(image, -other, atol=1e-9):
                sign[i] = -1.0
            else:
                raise ValueError(f"{d.name}: its axis has no mirror image among the DOF axes")
        return partner, sign

    def capsules(self) -> list[Capsule]:
        """The body surface for the box clearance (data/surface.csv), radii and gaps scaled by stature (so a
        subject's spheres are the reference subject's, scaled): one tapered capsule per row and side, from its first
        to its last landmark."""
        scale = self.length_scale()
        out = []
        for r in _read_csv("surface.csv"):
            for side, prefix in ((("right_", ""), ("left_", "L_")) if r["side"] == "B" else (("", ""),)):
                seg = side + r["segment"]
                a, b = (self.local_point(seg, prefix + r[k] if prefix + r[k] in self.landmarks else r[k])
                        for k in ("from", "to"))
                out.append(Capsule(seg, self.segment_dof(seg), a, b, float(r["r_from"]) * scale,
                                   float(r["r_to"]) * scale, float(r["max_gap"]) * scale))
        return out

    def surface(self) -> list[Sphere]:
        """The spheres the box clearance keeps outside the box: those of every capsule (Capsule.spheres)."""
        return [sphere for capsule in self.capsules() for sphere in capsule.spheres()]

    def segment_dof(self, segment: str) -> int:
        rows = {s.name: s.dof for s in self.segments}
        if segment in rows:
            return rows[segment]
        raise ValueError(f"unknown segment name {segment!r}; known: {', '.join(rows)}")

    def com_zero_posture(self) -> np.ndarray:
        """Whole-body centre of mass at q = 0 straight from the segment data (world, m)."""
        segs = self._segment_world()
        m = sum(s[2] for s in segs)
        return sum(s[2] * s[3] for s in segs) / m

    # ------------------------------------------------------------------ export
    def to_urdf(self, name: str = "human55") -> str:
        """URDF of the model: one link per DOF frame, joint limits, segment inertias, and visuals for RViz and
        Foxglove: the body surface spheres (``surface()``), a sphere of water density at the centre of mass of
        each segment without them (head, hands, feet, upper arms, ...) and a thin cylinder ("bone") from each
        link to each child joint.

        The URDF link of DOF i is the DH frame i-1 (after P_i) turned by θ0_i + q_i about z; the DH frame
        i is that link moved by Tz(d_i)·Tx(a_i)·Rx(α_i), so the URDF joint origin of a child c is
        F_i · P_c · Rz(θ0_c). Joint angles equal the model's q. The root link is ``world``, the inertial frame
        (REP 103/105: x forward, y left, z up, feet on z = 0).
        """
        def origin(t: np.ndarray) -> str:
            r = t[:3, :3]
            pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
            roll = math.atan2(r[2, 1], r[2, 2])
            yaw = math.atan2(r[1, 0], r[0, 0])
            xyz = " ".join(f"{v:.12g}" for v in t[:3, 3])
            return f'<origin xyz="{xyz}" rpy="{roll:.15g} {pitch:.15g} {yaw:.15g}"/>'

        def at(p: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
            """The pose at point p whose z-axis is z (default: no rotation)."""
            t = np.eye(4)
            t[:3, 3] = p
            if z is not None:
                t[:3, 2] = z / np.linalg.norm(z)
                x = np.cross(t[:3, 2], [0.0, 0.0, 1.0] if abs(t[2, 2]) < 0.9 else [1.0, 0.0, 0.0])
                t[:3, 0] = x / np.linalg.norm(x)
                t[:3, 1] = np.cross(t[:3, 2], t[:3, 0])
            return t

        by_dof = {s.dof: s for s in self.segments}
        joint_origins = [(np.eye(4) if d.parent < 0 else self.dofs[d.parent].dh_fixed()) @ d.pre @ _rz(d.theta0)
                         for d in self.dofs]
        visuals: dict[int, list[str]] = {}  # by DOF: <visual> elements in that DOF's link frame
        for sp in self.surface():
            f = self.dofs[sp.dof].dh_fixed()
            visuals.setdefault(sp.dof, []).append(
                f'<visual name="{sp.name}">{origin(at(f[:3, :3] @ sp.centre + f[:3, 3]))}'
                f'<geometry><sphere radius="{sp.radius:.12g}"/></geometry></visual>')
        for seg in self.segments:
            if seg.dof not in visuals:
                f = self.dofs[seg.dof].dh_fixed()
                radius = (3.0 * seg.mass / (4.0 * math.pi * 1000.0)) ** (1.0 / 3.0)
                visuals.setdefault(seg.dof, []).append(
                    f'<visual name="{seg.name}">{origin(at(f[:3, :3] @ seg.com + f[:3, 3]))}'
                    f'<geometry><sphere radius="{radius:.12g}"/></geometry></visual>')
        for d, jo in zip(self.dofs, joint_origins):
            bone = jo[:3, 3]
            if d.parent >= 0 and np.linalg.norm(bone) > 1e-6:
                visuals.setdefault(d.parent, []).append(
                    f'<visual name="{d.name}_bone">{origin(at(bone / 2, bone))}'
                    f'<geometry><cylinder radius="0.012" length="{np.linalg.norm(bone):.12g}"/></geometry></visual>')
        out = ['<?xml version="1.0"?>', f'<robot name="{escape(name)}">', '  <link name="world"/>']
        for d, joint_origin in zip(self.dofs, joint_origins):
            parent_link = "world" if d.parent < 0 else self.dofs[d.parent].name + "_link"
            link = f'  <link name="{d.name}_link">'
            seg = by_dof.get(d.index)
            f = d.dh_fixed()
            if seg is not None:
                com = f[:3, :3] @ seg.com + f[:3, 3]
                ii = f[:3, :3] @ seg.inertia @ f[:3, :3].T
                link += (f'<inertial><origin xyz="{com[0]:.15g} {com[1]:.15g} {com[2]:.15g}" rpy="0 0 0"/>'
                         f'<mass value="{seg.mass:.15g}"/><inertia ixx="{ii[0, 0]:.15g}" ixy="{ii[0, 1]:.15g}" '
                         f'ixz="{ii[0, 2]:.15g}" iyy="{ii[1, 1]:.15g}" iyz="{ii[1, 2]:.15g}" izz="{ii[2, 2]:.15g}"/>'
                         '</inertial>')
            out.append(link + "".join(visuals.get(d.index, [])) + "</link>")
            kind = "prismatic" if d.prismatic else "revolute"
            effort = 1e6 if math.isinf(d.tau_upper) else max(abs(d.tau_lower), abs(d.tau_upper))
            out.append(f'  <joint name="{d.name}" type="{kind}"><parent link="{parent_link}"/>'
                       f'<child link="{d.name}_link"/>{origin(joint_origin)}<axis xyz="0 0 1"/>'
                       f'<limit lower="{d.lower:.15g}" upper="{d.upper:.15g}" effort="{effort:.15g}" velocity="10"/>'
                       '</joint>')
        out.append("</robot>")
        return "\n".join(out) + "\n"

    def summary(self) -> str:
        return (f"{self.ndof} DOF ({len(self.body_dofs)} body + {self.ndof - len(self.body_dofs)} global), "
                f"{len(self.segments)} segments with mass, total mass {self.total_mass:.2f} kg, "
                f"stature {self.stature:.3f} m")


def subject_error(name: str, value: object) -> str | None:
    """Why ``value`` is not a subject's ``name`` ("stature", m, or "mass", kg, within SUBJECT_LIMITS), or None."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        return f"{name} must be a positive finite number, got {value!r}"
    lo, hi, unit = SUBJECT_LIMITS[name]
    if not lo <= value <= hi:
        return f"{name} must be within [{lo:g}, {hi:g}] {unit} (adult), got {value}"
    return None


@lru_cache(maxsize=16)
def subject_model(stature: float | None = None, mass: float | None = None) -> HumanModel:
    """The model of a subject, built once per (stature, mass) and shared (models are not modified)."""
    return HumanModel(stature=stature, mass=mass)


def check_state(model: HumanModel, name: str, value: Iterable[float] | np.ndarray, length: int | None = None) -> np.ndarray:
    """A finite float vector of the model's DOF count (or `length`), else ValueError naming `name`."""
    n = model.ndof if length is None else length
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def random_state(model: HumanModel, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
    """A random posture within the joint limits, `margin` (fraction of each range) away from them."""
    lo, hi = model.limits()
    span = hi - lo
    return lo + margin * span + rng.random(model.ndof) * span * (1 - 2 * margin)


__all__: Sequence[str] = ("HumanModel", "Dof", "Segment", "Sphere", "SUBJECT_LIMITS", "subject_error", "subject_model",
                          "check_state", "random_state")

"""Pinocchio, loaded from the model's own URDF export, as the independent reference of the body model's
kinematics and dynamics (RNEA, CRBA, forward kinematics of the same rigid-body tree), and shared helpers of
test_body_model.py, test_kinematics.py and test_dynamics.py (conftest.py puts this folder on sys.path)."""

from __future__ import annotations

import csv
from importlib import resources

import numpy as np
import pinocchio as pin

from exo_motion_predictor.body.body_model import HumanModel, random_state

N_STATES = 200
G = 9.81
LOADED_SEGMENTS = ("right_hand", "left_hand", "right_hindfoot", "left_hindfoot", "head", "pelvis",
                   "right_forearm", "left_toes")


class PinRef:
    """Pinocchio model of a HumanModel's URDF, with the map from our DOF order to Pinocchio's."""

    def __init__(self, model: HumanModel, urdf: str) -> None:
        self.model = model
        self.pm = pin.buildModelFromXML(urdf)
        self.pd = self.pm.createData()
        self.jid = [self.pm.getJointId(n) for n in model.dof_names]
        assert all(j < self.pm.njoints for j in self.jid), "a DOF is missing from the URDF"
        self.idx = np.array([self.pm.joints[j].idx_q for j in self.jid])
        # DH frame i = Pinocchio joint frame i (the URDF link) moved by Tz(d)·Tx(a)·Rx(α)
        self.dh = [pin.SE3(d.dh_fixed()) for d in model.dofs]

    def to_pin(self, v: np.ndarray) -> np.ndarray:
        out = np.zeros(self.pm.nq)
        out[self.idx] = v
        return out

    def from_pin(self, v: np.ndarray) -> np.ndarray:
        return np.asarray(v)[self.idx]

    def fk(self, q: np.ndarray) -> None:
        pin.forwardKinematics(self.pm, self.pd, self.to_pin(q))

    def dh_frame(self, i: int) -> np.ndarray:
        """World pose of our DH frame i after fk()."""
        return (self.pd.oMi[self.jid[i]] * self.dh[i]).homogeneous

    def world_point(self, segment: str, local: np.ndarray) -> np.ndarray:
        a = self.dh_frame(self.model.segment_dof(segment))
        return a[:3, :3] @ local + a[:3, 3]

    def rnea(self, q, qd, qdd, forces=(), moments=()) -> np.ndarray:
        """Joint torques with world forces at world points / world moments: (segment, point, force), (segment, moment)."""
        self.fk(q)
        fext = [pin.Force.Zero() for _ in range(self.pm.njoints)]
        for seg, p, f in forces:
            j = self.jid[self.model.segment_dof(seg)]
            fext[j] += self.pd.oMi[j].actInv(pin.Force(np.asarray(f, float), np.cross(p, f)))
        for seg, m in moments:
            j = self.jid[self.model.segment_dof(seg)]
            fext[j] += self.pd.oMi[j].actInv(pin.Force(np.zeros(3), np.asarray(m, float)))
        tau = pin.rnea(self.pm, self.pd, self.to_pin(q), self.to_pin(qd), self.to_pin(qdd), fext)
        return self.from_pin(tau)

    def point_acceleration(self, segment: str, local: np.ndarray, q, qd, qdd) -> np.ndarray:
        """Classical (world) acceleration of a point fixed in a segment's DH frame."""
        i = self.model.segment_dof(segment)
        pin.forwardKinematics(self.pm, self.pd, self.to_pin(q), self.to_pin(qd), self.to_pin(qdd))
        j = self.jid[i]
        omi = self.pd.oMi[j]
        r = omi.rotation
        p_joint = self.dh[i].act(np.asarray(local, float))  # point in the joint frame
        v, a = self.pd.v[j], self.pd.a[j]  # spatial, joint frame
        v_pt = v.linear + np.cross(v.angular, p_joint)
        a_pt = a.linear + np.cross(a.angular, p_joint) + np.cross(v.angular, v_pt)
        return r @ a_pt


def random_motion(model: HumanModel, rng: np.random.Generator, margin: float = 0.02):
    q = random_state(model, rng, margin)
    qd = rng.uniform(-2.0, 2.0, model.ndof)
    qdd = rng.uniform(-10.0, 10.0, model.ndof)
    qd[:3] *= 0.5  # m/s, m/s² for the prismatic global DOF
    qdd[:3] *= 0.5
    return q, qd, qdd


def assert_torques_close(ours: np.ndarray, reference: np.ndarray, what: str, rtol: float = 1e-8) -> None:
    """Element-wise |ours − ref| ≤ rtol·max(|ref|, 1): relative, or absolute rtol N·m where |τ| < 1."""
    err = np.abs(ours - reference) / np.maximum(np.abs(reference), 1.0)
    k = int(np.argmax(err))
    assert err[k] <= rtol, f"{what}: DOF {k} ours {ours[k]!r} vs Pinocchio {reference[k]!r} (scaled error {err[k]:.3g})"


def grips_local(model: HumanModel) -> dict[str, np.ndarray]:
    return {"right_hand": model.local_point("right_hand", "GRIP"),
            "left_hand": model.local_point("left_hand", "L_GRIP")}


def read_data(name: str) -> list[dict[str, str]]:
    text = resources.files("exo_motion_predictor.data").joinpath(name).read_text(encoding="utf-8")
    return list(csv.DictReader(line for line in text.splitlines() if line.strip() and not line.startswith("#")))

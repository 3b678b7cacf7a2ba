"""Forward kinematics (chapter section 3.1, Eq. 3-4) against Pinocchio on the model's URDF, and the zero posture."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from exo_motion_predictor.body import kinematics
from exo_motion_predictor.body.body_model import HumanModel, random_state
from pinocchio_reference import N_STATES, PinRef, grips_local


def test_forward_kinematics_matches_pinocchio(model: HumanModel, ref: PinRef) -> None:
    rng = np.random.default_rng(3)
    fk = kinematics.fk_function(model).map(N_STATES)
    qs = np.column_stack([random_state(model, rng) for _ in range(N_STATES)])
    rg, lg, rf, lf, com, _ = (np.asarray(v) for v in fk(qs))
    grips = grips_local(model)
    masses = np.array([s.mass for s in model.segments])
    worst = 0.0
    for n in range(N_STATES):
        ref.fk(qs[:, n])
        for seg, ours in (("right_hand", rg[:, n]), ("left_hand", lg[:, n])):
            worst = max(worst, np.max(np.abs(ours - ref.world_point(seg, grips[seg]))))
        for seg, ours in (("right_hindfoot", rf[:, 4 * n:4 * n + 4]), ("left_hindfoot", lf[:, 4 * n:4 * n + 4])):
            worst = max(worst, np.max(np.abs(ours - ref.dh_frame(model.segment_dof(seg)))))
        pin_com = sum(m * ref.world_point(s.name, s.com) for m, s in zip(masses, model.segments)) / masses.sum()
        worst = max(worst, np.max(np.abs(com[:, n] - pin_com)))
        # Pinocchio's own centre of mass from the URDF inertias
        worst = max(worst, np.max(np.abs(com[:, n] - pin.centerOfMass(ref.pm, ref.pd, ref.to_pin(qs[:, n])))))
    assert worst < 1e-8, f"largest FK difference {worst:.3g} m"
    pose = kinematics.forward_kinematics(model, qs[:, 0])
    assert np.array_equal(pose.right_grip, rg[:, 0]) and np.array_equal(pose.left_foot, lf[:, :4])
    assert pose.segment_coms.shape == (len(model.segments), 3)


def test_zero_posture_landmarks(model: HumanModel) -> None:
    pose = kinematics.forward_kinematics(model, np.zeros(model.ndof))
    assert np.allclose(pose.right_grip, model.landmarks["GRIP"], atol=1e-12)
    assert np.allclose(pose.left_grip, model.landmarks["L_GRIP"], atol=1e-12)
    assert pose.right_grip[1] < 0 < pose.left_grip[1]
    for foot, mtp in ((pose.right_foot, "MTP"), (pose.left_foot, "L_MTP")):
        assert np.allclose(foot[3], [0, 0, 0, 1]) and np.allclose(foot[:3, :3].T @ foot[:3, :3], np.eye(3))
        # DH frame of the hindfoot: on the next (toe) joint axis, i.e. at the ball of the foot on the ground
        assert np.allclose(foot[:3, 3], model.landmarks[mtp], atol=1e-12)

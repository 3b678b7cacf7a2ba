"""The ground reaction's split between the feet (dynamics.py, module docstring "Ground reaction"), re-checked
independently of the model's CasADi code: Pinocchio (loaded from the model's URDF) gives the hindfoot frames, the
grip accelerations and the rate of change of the whole body's momentum; from these the test rebuilds the ground
wrench, the ZMP, the free moment and the split exactly as the docstring states it, applies each foot's force at
its documented centre of pressure (x_zmp, y of the hindfoot DH-frame origin, 0) with its share of the free moment
about world z, and checks

(a) the feet's wrenches balance the body: with them (and the load, the exo pairs) Pinocchio's RNEA needs nothing
    of the six global DOF, and the total external wrench (feet + load + gravity) equals the rate of change of the
    body's momentum (Pinocchio's centroidal momentum time variation);
(b) Pinocchio's body torques equal the model's reported torques to 1e-8 N·m.

The states are asymmetric (ZMP off the mid-line, the two feet not symmetric about it, w ≠ ½) with the load held
off-centre, in both forms of the dynamics. A centre of pressure moved by 1 cm (or by the 0.25 mm the task's foot
tolerance allows), or placed under the ankle joint centre instead of the hindfoot frame origin, fails the check."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from exo_motion_predictor.body import dynamics
from exo_motion_predictor.body.body_model import HumanModel, random_state
from pinocchio_reference import PinRef, grips_local

TORQUE_TOL = 1e-8  # N·m (N for the prismatic global DOF)
FEET = dict(zip(("right", "left"), dynamics.FEET))
ANKLE = {"right": "right_ankle_dorsiflexion", "left": "left_ankle_dorsiflexion"}  # its frame's origin: the AJC


def _asymmetric_states(model: HumanModel, n: int, seed: int):
    """n random (q, q̇, q̈, load, assist) near standing (as test_dynamics does: q shrunk towards the zero posture),
    each with the ZMP ≥ 1 cm off the mid-line and between the feet but not midway (0.05 < |w − ½| < 0.45), the
    load's grips off-centre and the ankle joint centre ≥ 1 mm (in y) from its hindfoot frame origin on some foot."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(100 * n):
        if len(out) == n:
            break
        q = 0.2 * random_state(model, rng)
        qd, qdd = rng.uniform(-1.0, 1.0, model.ndof), rng.uniform(-3.0, 3.0, model.ndof)
        load, assist = float(rng.uniform(5.0, 25.0)), rng.uniform(-30.0, 30.0, 4)
        res = dynamics.standing_inverse_dynamics(model, q, qd, qdd, load, assist)
        frames = _frames(model, q)
        centre = _grip_centre(model, q)
        ajc_gap = max(abs(frames[f"{s}_ajc"][1, 3] - frames[s][1, 3]) for s in FEET)
        if (abs(res.zmp[1]) > 0.01 and 0.05 < abs(res.weight_right - 0.5) < 0.45 and abs(centre[1]) > 0.01
                and ajc_gap > 1e-3 and res.grf_right[2] + res.grf_left[2] > 100.0):
            out.append((q, qd, qdd, load, assist))
    assert len(out) == n, "too few asymmetric states drawn"
    return out


def _constructed_state(model: HumanModel):
    """A hand-built asymmetric lift posture: pelvis shifted left and yawed, right leg abducted and its foot rolled,
    trunk bent to the left, both arms reaching forward and to the left with a 20 kg box, while moving."""
    q = np.zeros(model.ndof)
    for name, value in (("global_ty", 0.03), ("global_yaw", math.radians(8)), ("global_pitch", math.radians(-5)),
                        ("right_hip_adduction", math.radians(-6)), ("right_ankle_inversion", math.radians(5)),
                        ("left_hip_flexion", math.radians(20)), ("left_knee_flexion", math.radians(30)),
                        ("lumbar_flexion", math.radians(25)), ("lumbar_lateral_bending", math.radians(-8)),
                        ("lumbar_rotation", math.radians(10)),
                        ("right_shoulder_flexion", math.radians(60)), ("left_shoulder_flexion", math.radians(50)),
                        ("right_elbow_flexion", math.radians(30)), ("left_elbow_flexion", math.radians(40))):
        q[model.dof_index(name)] = value
    rng = np.random.default_rng(5)
    qd, qdd = rng.uniform(-0.5, 0.5, model.ndof), rng.uniform(-2.0, 2.0, model.ndof)
    return q, qd, qdd, 20.0, np.array([10.0, -5.0, 15.0, 0.0])


_REF: list[tuple[HumanModel, PinRef]] = []


def _pin(model: HumanModel) -> PinRef:
    """Pinocchio's model of `model`'s URDF (built once per model)."""
    for m, ref in _REF:
        if m is model:
            return ref
    _REF.append((model, PinRef(model, model.to_urdf())))
    return _REF[-1][1]


def _frames(model: HumanModel, q) -> dict[str, np.ndarray]:
    """Pinocchio's world poses of the hindfoot DH frames ("right", "left") and of the frames whose origin is the
    ankle joint centre ("right_ajc", "left_ajc")."""
    ref = _pin(model)
    ref.fk(q)
    out = {side: ref.dh_frame(model.segment_dof(seg)) for side, seg in FEET.items()}
    out.update({f"{side}_ajc": ref.dh_frame(model.dof_index(ANKLE[side])) for side in FEET})
    return out


def _grip_centre(model: HumanModel, q) -> np.ndarray:
    """The box centre: the midpoint of the two grips (Pinocchio's forward kinematics)."""
    ref = _pin(model)
    ref.fk(q)
    return np.mean([ref.world_point(seg, local) for seg, local in grips_local(model).items()], axis=0)


def recheck(model: HumanModel, q, qd, qdd, load: float, assist, method: str = dynamics.DYNAMICS[0],
            cop_shift: dict[str, np.ndarray] | None = None, foot_y: str = "hindfoot") -> dict[str, float]:
    """The independent re-check. Returns the largest errors: "split" (ZMP, w, free moment, the feet's forces
    rebuilt from Pinocchio's momentum against the reported ones, scaled), "residual" (the six global DOF of
    Pinocchio's RNEA with the feet's wrenches, N·m / N), "momentum" (total external wrench − rate of change of
    momentum, N / N·m) and "torque" (Pinocchio's body torques − the reported ones, N·m).

    The feet's wrenches are applied at the docstring's points, moved by `cop_shift` (per foot, m) if given;
    `foot_y` = "ankle" puts each centre of pressure at the y of the current ankle joint centre, "ankle_zero" at the
    y of the zero-posture ankle joint centre, instead of the hindfoot DH-frame origin's (to show that they fail)."""
    ref = _pin(model)
    pm, pd = ref.pm, ref.pd
    res = dynamics.standing_inverse_dynamics(model, q, qd, qdd, load, assist, method)
    frames = _frames(model, q)
    g = model.gravity
    # the load: (m/2)(g − a) at each grip, with Pinocchio's positions and classical accelerations
    load_forces = []
    for seg, local in grips_local(model).items():
        ref.fk(q)
        p = ref.world_point(seg, local)
        load_forces.append((seg, p, 0.5 * load * (g - ref.point_acceleration(seg, local, q, qd, qdd))))
    assist_moments = []
    for k, name in enumerate(dynamics.ASSIST_JOINTS):  # internal pairs: +G on the distal segment, −G on the proximal
        prox, dist, sign = dynamics._ASSIST_SEGMENTS[name]
        m = np.array([0.0, sign * assist[k], 0.0])
        assist_moments += [(dist, m), (prox, -m)]
    # rate of change of momentum (Pinocchio): ṗ = M a_c, k̇_G about the COM c
    dhg = pin.computeCentroidalMomentumTimeVariation(pm, pd, ref.to_pin(q), ref.to_pin(qd), ref.to_pin(qdd))
    c = np.array(pd.com[0])
    mass = pin.computeTotalMass(pm)
    assert math.isclose(mass, model.total_mass, rel_tol=1e-12)
    p_dot, k_dot = np.array(dhg.linear), np.array(dhg.angular)
    # the ground wrench the docstring starts from: force F and moment M about the inertial origin O, from
    # Σ f = ṗ and Σ r × f (about O) = c × ṗ + k̇_G over all external loads (ground, load, gravity)
    force = p_dot - mass * g - sum(f for _, _, f in load_forces)
    moment = np.cross(c, p_dot) + k_dot - np.cross(c, mass * g) - sum(np.cross(p, f) for _, p, f in load_forces)
    # ZMP, free moment about world z, and the split by the hindfoot frame origins' y (docstring)
    x_zmp, y_zmp = -moment[1] / force[2], moment[0] / force[2]
    free = moment[2] - (x_zmp * force[1] - y_zmp * force[0])
    y_r, y_l = frames["right"][1, 3], frames["left"][1, 3]
    w = (y_l - y_zmp) / (y_l - y_r)
    shares = {"right": w, "left": 1.0 - w}
    split = max(abs(x_zmp - res.zmp[0]), abs(y_zmp - res.zmp[1]), abs(w - res.weight_right),
                abs(free - res.free_moment) / max(abs(free), 1.0),
                *np.abs(w * force - res.grf_right) / max(abs(force[2]), 1.0),
                *np.abs((1 - w) * force - res.grf_left) / max(abs(force[2]), 1.0))
    # the feet's wrenches, as the model reports them, at the documented points
    grf = {"right": res.grf_right, "left": res.grf_left}
    foot_forces, foot_moments = [], []
    for side, seg in FEET.items():
        if foot_y == "hindfoot":
            y = frames[side][1, 3]
        elif foot_y == "ankle":
            y = frames[f"{side}_ajc"][1, 3]
        else:
            y = model.frame_zero(model.dof_index(ANKLE[side]))[1, 3]
        cop = np.array([res.zmp[0], y, 0.0]) + (cop_shift or {}).get(side, np.zeros(3))
        foot_forces.append((seg, cop, grf[side]))
        w_side = res.weight_right if side == "right" else 1.0 - res.weight_right
        foot_moments.append((seg, np.array([0.0, 0.0, w_side * res.free_moment])))
    # (a) Newton–Euler for the whole body: Σ f_ext + M g = ṗ, Σ (r − c) × f_ext + m_ext = k̇_G
    ext_force = sum(f for _, _, f in load_forces + foot_forces) + mass * g
    ext_moment = (sum(np.cross(p - c, f) for _, p, f in load_forces + foot_forces)
                  + sum(m for _, m in foot_moments + assist_moments))
    momentum = max(np.max(np.abs(ext_force - p_dot)), np.max(np.abs(ext_moment - k_dot)))
    # (a) and (b): Pinocchio's RNEA with every external load, in world coordinates
    tau = ref.rnea(q, qd, qdd, load_forces + foot_forces, foot_moments + assist_moments)
    body = model.body_dofs
    return {"split": float(split), "residual": float(np.max(np.abs(tau[:6]))), "momentum": float(momentum),
            "torque": float(np.max(np.abs(tau[body] - res.tau[body]))),
            "reported_residual": float(np.max(np.abs(res.tau[:6]))),
            "zmp_y": float(res.zmp[1]), "w": res.weight_right}


def _assert_balanced(err: dict[str, float], what: str) -> None:
    assert err["split"] < 1e-9, f"{what}: the split differs from the docstring's by {err['split']:.3g}"
    assert err["reported_residual"] < TORQUE_TOL, f"{what}: reported global residual {err['reported_residual']:.3g}"
    assert err["momentum"] < TORQUE_TOL, f"{what}: the external wrench misses ṗ, k̇_G by {err['momentum']:.3g}"
    assert err["residual"] < TORQUE_TOL, f"{what}: global DOF residual {err['residual']:.3g}"
    assert err["torque"] < TORQUE_TOL, f"{what}: body torques differ from the reported ones by {err['torque']:.3g} N·m"


@pytest.mark.parametrize("method", dynamics.DYNAMICS)
def test_feet_wrenches_at_the_documented_points_balance_the_body(model: HumanModel, method: str) -> None:
    """Random asymmetric states and the constructed one: the split, the balance (a) and the torques (b)."""
    states = _asymmetric_states(model, 6, seed=31) + [_constructed_state(model)]
    for n, state in enumerate(states):
        err = recheck(model, *state, method=method)
        assert abs(err["zmp_y"]) > 0.01 and abs(err["w"] - 0.5) > 0.05, f"state {n} is not asymmetric: {err}"
        _assert_balanced(err, f"{method}, state {n}")


def test_constructed_state_is_asymmetric(model: HumanModel) -> None:
    """The hand-built state: ZMP off the mid-line, the feet's y not symmetric about it, the box off-centre, and the
    right ankle joint centre (its foot rolled and yawed) away from its hindfoot frame origin in y."""
    q, qd, qdd, load, assist = _constructed_state(model)
    res = dynamics.standing_inverse_dynamics(model, q, qd, qdd, load, assist)
    frames = _frames(model, q)
    y_r, y_l = frames["right"][1, 3], frames["left"][1, 3]
    assert res.zmp[1] > 0.01
    assert abs((y_l - res.zmp[1]) - (res.zmp[1] - y_r)) > 0.01  # not symmetric about the ZMP
    assert abs(res.weight_right - 0.5) > 0.05 and 0.0 < res.weight_right < 1.0
    assert abs(frames["right_ajc"][1, 3] - y_r) > 1e-3
    assert _grip_centre(model, q)[1] > 0.01


@pytest.mark.parametrize("shift", [(0.01, 0, 0), (0, 0.01, 0), (0, 0, 0.01), (0, -0.01, 0)])
def test_a_centre_of_pressure_moved_by_1_cm_fails(model: HumanModel, shift) -> None:
    """Moving one foot's centre of pressure by 1 cm (x, y or z) breaks the balance and the torques."""
    state = _constructed_state(model)
    for side in FEET:
        err = recheck(model, *state, cop_shift={side: np.array(shift, float)})
        assert err["split"] < 1e-9  # the split itself is unchanged
        assert err["torque"] > 1e-3 and err["residual"] > 1e-3 and err["momentum"] > 1e-3, (side, shift, err)


@pytest.mark.parametrize("foot_y", ["ankle", "ankle_zero"])
def test_ankle_joint_centre_instead_of_the_hindfoot_origin_fails(model: HumanModel, foot_y: str) -> None:
    """The reading the bug report tried (each centre of pressure under the ankle joint centre, current or at the
    zero posture) is not what the code does: it leaves a residual wherever that y differs from the hindfoot
    frame origin's."""
    for state in [_constructed_state(model)] + _asymmetric_states(model, 2, seed=32):
        err = recheck(model, *state, foot_y=foot_y)
        assert err["residual"] > 1e-3 and err["torque"] > 1e-3, (foot_y, err)


def test_a_sub_millimetre_drift_of_the_feet_is_detected(model: HumanModel) -> None:
    """The report's size of error: a posture whose hindfoot frames sit 0.25 mm (the task's foot tolerance) to the
    left of the standing pose. The code splits by their current y, so the re-check with the hindfoot origins
    balances to 1e-8; one with the standing (zero-posture) ankle lines misses by ~0.1-0.2 N·m."""
    assist = _constructed_state(model)[4]
    q = np.zeros(model.ndof)
    q[model.dof_index("global_ty")] = 0.00025
    for name, value in (("right_shoulder_flexion", 70.0), ("left_shoulder_flexion", 40.0),
                        ("lumbar_lateral_bending", -6.0)):
        q[model.dof_index(name)] = math.radians(value)
    zero = np.zeros(model.ndof)
    err = recheck(model, q, zero, zero, 15.0, assist)
    assert abs(err["zmp_y"]) > 0.005
    _assert_balanced(err, "drifted feet")
    wrong = recheck(model, q, zero, zero, 15.0, assist, foot_y="ankle_zero")
    assert 0.05 < wrong["residual"] < 0.5 and wrong["torque"] > 0.05, wrong

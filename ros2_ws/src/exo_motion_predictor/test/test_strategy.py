"""strategy.py: trunk lean, joint flexions, Stoop-Squat-Index and assist work of synthetic trajectories."""
import json
import math

import numpy as np
import pytest

from exo_motion_predictor.body.body_model import HumanModel
from exo_motion_predictor.body.body_model import ASSIST_JOINTS
from exo_motion_predictor.lift.results import Trajectory
from synthetic_motion import both, posture, trajectory
from exo_motion_predictor.lift.strategy import LiftStrategy, lift_strategy, stoop_squat_index, trunk_inclination


@pytest.fixture(scope="module")
def model():
    return HumanModel()


def _stoop(model, lean=0.6):
    """Pelvis pitched forward, hips flexed as much: thighs and shanks vertical."""
    return posture(model, global_pitch=lean, **both("hip_flexion", lean))


def _squat(model, hip=1.1, knee=1.2, ankle=0.4):
    """Feet flat (shank lean = ankle dorsiflexion), trunk lean = hip − knee + ankle."""
    return posture(model, global_pitch=hip - knee + ankle, **both("hip_flexion", hip),
                    **both("knee_flexion", knee), **both("ankle_dorsiflexion", ankle))


def test_standing_is_upright(model):
    s = lift_strategy(model, trajectory(np.zeros((3, model.ndof))))
    for name in ("trunk_inclination", "hip_flexion", "knee_flexion", "ankle_dorsiflexion", "spine_flexion"):
        assert getattr(s, name + "_start") == pytest.approx(0.0, abs=1e-12)
        assert getattr(s, name + "_end") == pytest.approx(0.0, abs=1e-12)
    assert math.isnan(s.stoop_squat_index_start) and math.isnan(s.stoop_squat_index_mean)
    assert s.knee_range == s.ankle_range == s.hip_assist_work == s.knee_assist_work == 0.0


def test_pelvis_pitch_leans_the_trunk_forward(model):
    assert trunk_inclination(model, posture(model, global_pitch=0.6))[0] == pytest.approx(0.6, abs=1e-9)
    assert trunk_inclination(model, posture(model, global_pitch=-0.2))[0] == pytest.approx(-0.2, abs=1e-9)
    # spine flexion adds to the lean, but the C7 line turns less than the summed angles (the joints sit above MIDH)
    bent = trunk_inclination(model, posture(model, lumbar_flexion=0.2, thoracic_flexion=0.2))[0]
    assert 0.0 < bent < 0.4


def test_stoop_lift(model):
    q = np.array([_stoop(model, 0.6), _stoop(model, 0.3), np.zeros(model.ndof)])
    s = lift_strategy(model, trajectory(q))
    assert s.trunk_inclination_start == pytest.approx(0.6, abs=1e-9)
    assert s.hip_flexion_start == pytest.approx(0.6)
    assert s.knee_flexion_start == 0.0 and s.trunk_inclination_end == pytest.approx(0.0, abs=1e-9)
    assert s.stoop_squat_index_start == pytest.approx(100.0)
    assert s.stoop_squat_index_mean == pytest.approx(100.0)  # the upright end is left out of the mean
    assert math.isnan(s.stoop_squat_index_end)
    assert "stoop" in s.summary() and "34° → 0°" in s.summary()


def test_squat_has_a_low_index(model):
    s = lift_strategy(model, trajectory(np.array([_squat(model), _squat(model, 0.5, 0.6, 0.2)])))
    assert s.trunk_inclination_start == pytest.approx(0.3, abs=1e-9)
    assert s.knee_flexion_start == pytest.approx(1.2) and s.ankle_dorsiflexion_start == pytest.approx(0.4)
    assert s.stoop_squat_index_start == pytest.approx(100 * 0.3 / (0.3 + 0.8))
    assert s.stoop_squat_index_start < 30
    assert s.knee_range == pytest.approx(0.6) and s.ankle_range == pytest.approx(0.2)
    assert "squat" in s.summary()


def test_index_bounds():
    assert stoop_squat_index(0.5, 0.0, 0.0) == 100.0
    assert stoop_squat_index(-0.1, 1.0, 0.2) == 0.0  # a backward lean counts as no lean
    assert stoop_squat_index(0.5, 0.5, -0.5) == pytest.approx(100 * 0.5 / 0.75)  # plantarflexion counts as 0
    assert np.isnan(stoop_squat_index(0.01, 0.02, 0.0))


def test_spine_flexion_is_the_sum(model):
    q = posture(model, lumbar_flexion=0.1, thoracolumbar_flexion=0.2, thoracic_flexion=0.05,
                 upper_thoracic_flexion=0.15)
    s = lift_strategy(model, trajectory(np.array([q, np.zeros(model.ndof)])))
    assert s.spine_flexion_start == pytest.approx(0.5) and s.spine_flexion_end == 0.0


@pytest.mark.parametrize("joint", ["hip", "knee"])
def test_assist_work_is_moment_times_extension(model, joint):
    """Constant moment M, flexion a → b linearly on both sides: W = M (a − b) per joint."""
    a, b, moment, n = 1.0, 0.2, 12.0, 11
    flex = np.linspace(a, b, n)
    q = np.zeros((n, model.ndof))
    for side in ("right", "left"):
        q[:, model.dof_index(f"{side}_{joint}_flexion")] = flex
    cols = [i for i, j in enumerate(ASSIST_JOINTS) if j.endswith(joint)]
    assist = np.zeros((n, 4))
    assist[:, cols] = moment
    s = lift_strategy(model, trajectory(q, assist, duration=0.8))
    per_joint = np.zeros(4)
    per_joint[cols] = moment * (a - b)
    np.testing.assert_allclose(s.assist_work, per_joint, atol=1e-9)
    assert getattr(s, f"{joint}_assist_work") == pytest.approx(2 * moment * (a - b))
    other = "knee" if joint == "hip" else "hip"
    assert getattr(s, f"{other}_assist_work") == 0.0


def test_mirror_symmetric_sides_are_equal(model):
    q = np.array([_squat(model), _stoop(model, 0.4)])
    assist = np.tile([20.0, 20.0, 8.0, 8.0], (2, 1))
    s = lift_strategy(model, trajectory(q, assist))
    assert s.assist_work[0] == pytest.approx(s.assist_work[1]) and s.assist_work[2] == pytest.approx(s.assist_work[3])
    assert s.hip_flexion_start == pytest.approx(1.1)  # mean of equal sides
    assert s.knee_assist_work == pytest.approx(2 * 8.0 * 1.2)  # knees 1.2 → 0


def test_to_dict_is_json_ready(model):
    s = lift_strategy(model, trajectory(np.array([_stoop(model), np.zeros(model.ndof)])))
    d = json.loads(json.dumps(s.to_dict(), allow_nan=False))
    assert d["stoop_squat_index_end"] is None and d["assist_joints"] == list(ASSIST_JOINTS)
    assert len(d["assist_work"]) == 4
    fields = {k: (tuple(v) if isinstance(v, list) else (math.nan if v is None else v))
              for k, v in d.items() if k != "assist_joints"}
    assert LiftStrategy(**fields).summary() == s.summary()


def test_bad_shapes_are_rejected(model):
    traj = trajectory(np.zeros((3, model.ndof)))
    with pytest.raises(ValueError, match="assist"):
        lift_strategy(model, Trajectory(**{**traj.__dict__, "assist": np.zeros((3, 2))}))
    with pytest.raises(ValueError, match="time"):
        lift_strategy(model, Trajectory(**{**traj.__dict__, "time": np.array([0.0, 0.5, 0.5])}))
    one = {k: v[:1] for k, v in traj.__dict__.items()}
    with pytest.raises(ValueError, match="time"):
        lift_strategy(model, Trajectory(**one))

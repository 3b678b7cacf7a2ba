"""assist_playback: the exo controller's playback logic (interpolation, saturation, rate limit,
watchdog), without ROS and with a simulated clock."""
import math
import re

import numpy as np
import pytest

from exo_motion_predictor.assist.playback import (ASSIST_JOINTS, FAULT, FINISHED, IDLE, PLAYING, AssistPlan,
                                                  AssistPlayback, CommandMap, EncoderMap, MappingError,
                                                  PlaybackLimits, limits_for)

J = ASSIST_JOINTS
DT = 0.005


def plan(times, hip, knee, age=0.0, names=J):
    rows = {"right_hip": hip, "left_hip": hip, "right_knee": knee, "left_knee": knee}
    return AssistPlan.create(times, np.array([rows[n] for n in names]).T, names, age)


def run(pb, t0, t1):
    """Commands from t0 to t1 (s) every DT."""
    return [pb.step(t) for t in np.arange(t0, t1, DT)]


def playback(hip=100.0, knee=100.0, rate=math.inf, age=math.inf):
    return AssistPlayback(J, limits_for(J, hip, knee, rate, age))


def test_assist_joint_order_is_the_core_one():
    from exo_motion_predictor.body.dynamics import ASSIST_JOINTS as CORE
    assert ASSIST_JOINTS == CORE


@pytest.mark.parametrize("kwargs, match", [
    (dict(times=[], torques=np.zeros((0, 4))), "no points"),
    (dict(times=[0.0, 0.0], torques=np.zeros((2, 4))), "increase strictly"),
    (dict(times=[-0.1, 1.0], torques=np.zeros((2, 4))), ">= 0"),
    (dict(times=[0.0, 1.0], torques=np.zeros((2, 3))), "one value per joint"),
    (dict(times=[0.0, 1.0], torques=[[0, 0, 0, 0], [0, float("nan"), 0, 0]]), "finite"),
    (dict(times=[0.0, float("inf")], torques=np.zeros((2, 4))), "finite"),
])
def test_invalid_plans_are_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AssistPlan.create(joint_names=J, **kwargs)


def test_interpolates_linearly_in_time_and_maps_joint_order():
    p = plan([0.0, 0.5, 1.0], [0.0, 20.0, 10.0], [0.0, 30.0, 15.0], names=tuple(reversed(J)))
    pb = playback()
    pb.set_plan(p, 0.0)
    assert pb.start(0.0)[0]
    for t in (0.0, 0.1, 0.25, 0.5, 0.8, 1.0):
        c = pb.step(t)
        h, k = np.interp(t, [0, 0.5, 1], [0, 20, 10]), np.interp(t, [0, 0.5, 1], [0, 30, 15])
        np.testing.assert_allclose(c.values, [h, h, k, k])
        assert c.state == PLAYING and c.playback_time == pytest.approx(t)


def test_after_the_profile_the_command_ramps_to_zero_and_finishes():
    pb = playback(rate=400.0)
    pb.set_plan(plan([0.0, 1.0], [10.0, 10.0], [20.0, 20.0]), 0.0)
    pb.start(0.0)
    cmds = run(pb, 0.0, 1.3)
    assert cmds[-1].state == FINISHED and np.all(cmds[-1].values == 0)
    after = [c.values[2] for c in cmds if c.playback_time > 1.0]
    assert after[0] > 0 and np.all(np.diff(after) <= 0)  # ramped, not dropped


def test_saturation():
    pb = playback(hip=60.0, knee=80.0)
    pb.set_plan(plan([0.0, 1.0], [150.0, -150.0], [150.0, 150.0]), 0.0)
    pb.start(0.0)
    c = pb.step(0.0)
    assert list(c.values) == [60.0, 60.0, 80.0, 80.0] and c.saturated
    c = pb.step(1.0)
    assert list(c.values[:2]) == [-60.0, -60.0]


def test_rate_limit():
    pb = playback(rate=400.0)
    pb.set_plan(plan([0.0, 1.0], [50.0, 50.0], [50.0, 50.0]), 0.0)
    pb.step(-DT)
    pb.start(0.0)
    cmds = run(pb, 0.0, 0.3)
    hip = np.array([c.values[0] for c in cmds])
    np.testing.assert_allclose(np.diff(hip[hip < 50]), 400.0 * DT)
    assert cmds[0].rate_limited and not cmds[-1].rate_limited and hip[-1] == 50.0
    assert np.argmax(hip >= 50.0) == pytest.approx(50.0 / (400.0 * DT), abs=1.5)


def test_start_without_plan_or_with_stale_plan_is_refused():
    pb = playback(age=2.0)
    ok, why = pb.start(0.0)
    assert not ok and "no plan" in why
    assert np.all(pb.step(0.0).values == 0) and pb.state == IDLE
    pb.set_plan(plan([0.0, 1.0], [10.0, 10.0], [10.0, 10.0], age=2.5), 0.0)
    ok, why = pb.start(0.0)
    assert not ok and "stale" in why
    pb.set_plan(plan([0.0, 1.0], [10.0, 10.0], [10.0, 10.0], age=math.inf), 0.0)
    assert not pb.start(0.0)[0]


def test_plan_going_stale_while_playing_zeroes_at_once():
    pb = playback(rate=400.0, age=2.0)
    pb.set_plan(plan([0.0, 5.0], [30.0, 30.0], [30.0, 30.0], age=1.5), 10.0)
    assert pb.start(10.0)[0]
    cmds = run(pb, 10.0, 11.0)
    hip = [c.values[0] for c in cmds]
    assert 30.0 in hip
    k = hip.index(30.0)
    assert all(v in (0.0, 30.0) for v in hip[k:]) and hip[-1] == 0.0
    assert pb.state == FAULT and "stale" in pb.reason
    assert pb.plan_age(11.0) == pytest.approx(2.5)


def test_invalid_plan_while_playing_faults_and_zeroes():
    pb = playback(rate=400.0)
    pb.set_plan(plan([0.0, 5.0], [30.0, 30.0], [30.0, 30.0]), 0.0)
    pb.start(0.0)
    run(pb, 0.0, 0.5)
    pb.set_plan(None, 0.5, "invalid plan: torques must be finite")
    c = pb.step(0.5 + DT)
    assert np.all(c.values == 0) and c.state == FAULT and "finite" in c.reason
    assert not pb.start(0.6)[0]  # no plan: stays at zero


def test_non_finite_command_faults():
    """A plan built without validation (the dataclass constructor) that yields NaN: the command check
    still trips."""
    pb = playback(rate=400.0)
    pb.set_plan(AssistPlan(np.array([0.0, 1.0]), np.array([[1.0] * 4, [math.nan] * 4]), J), 0.0)
    pb.start(0.0)
    assert pb.step(0.0).state == PLAYING
    c = pb.step(0.5)
    assert c.state == FAULT and np.all(c.values == 0) and "finite" in c.reason
    assert np.all(pb.step(0.51).values == 0)


def test_stop_zeroes_at_once_and_restart_plays_from_the_beginning():
    pb = playback(rate=400.0)
    pb.set_plan(plan([0.0, 5.0], [30.0, 30.0], [30.0, 30.0]), 0.0)
    pb.start(0.0)
    run(pb, 0.0, 0.5)
    pb.stop()
    c = pb.step(0.5)
    assert np.all(c.values == 0) and c.state == IDLE and "stop" in c.reason
    assert pb.start(1.0)[0]
    assert pb.step(1.0).playback_time == 0.0


def test_new_plan_while_playing_continues_at_the_same_time():
    pb = playback()
    pb.set_plan(plan([0.0, 2.0], [10.0, 10.0], [10.0, 10.0]), 0.0)
    pb.start(0.0)
    pb.step(0.5)
    pb.set_plan(plan([0.0, 2.0], [0.0, 40.0], [0.0, 40.0]), 0.6)
    c = pb.step(1.0)
    assert c.state == PLAYING and c.values[0] == pytest.approx(20.0)


def test_a_new_plan_after_the_end_waits_for_the_next_start():
    pb = playback()
    pb.set_plan(plan([0.0, 1.0], [10.0, 10.0], [10.0, 10.0]), 0.0)
    pb.start(0.0)
    assert run(pb, 0.0, 1.1)[-1].state == FINISHED
    pb.set_plan(plan([0.0, 3.0], [30.0, 30.0], [30.0, 30.0]), 1.1)
    c = pb.step(1.2)
    assert c.state == FINISHED and not c.values.any()
    assert pb.start(1.2)[0] and pb.step(1.2).values[0] == pytest.approx(30.0)


def test_plan_missing_a_joint_is_no_plan():
    pb = playback()
    pb.set_plan(AssistPlan.create([0.0, 1.0], np.ones((2, 2)), ("right_hip", "left_hip")), 0.0)
    assert pb.plan is None and "lacks" in pb.reason


def test_limits_validation():
    with pytest.raises(ValueError, match="neither a hip nor a knee"):
        limits_for(["ankle"], 1, 1, 1, 1)
    with pytest.raises(ValueError):
        AssistPlayback(J, PlaybackLimits((1.0,) * 3))
    with pytest.raises(ValueError):
        AssistPlayback(J, PlaybackLimits((1.0,) * 4, rate_limit=-1.0))


NAMES = ["rh", "lh", "rk", "lk"]


def test_an_encoder_reading_flexion_negative_with_an_offset_maps_to_flexion():
    # the hips' encoders read flexion negative with a 0.3 rad zero offset; the knees count degrees
    enc = EncoderMap.create(J, NAMES, [-1, -1, 1, 1], [0.3, 0.3, 5.0, 5.0], [1.0, 1.0, math.pi / 180, math.pi / 180])
    flexion, rates = np.array([1.2, 1.1, 0.8, 0.7]), np.array([0.5, 0.4, -0.3, -0.2])
    positions, velocities = enc.readings(flexion, rates)
    np.testing.assert_allclose(positions[:2], 0.3 - flexion[:2])
    np.testing.assert_allclose(positions[2:], 5.0 + np.degrees(flexion[2:]))
    q, v = enc.flexion(positions, velocities)
    np.testing.assert_allclose(q, flexion)
    np.testing.assert_allclose(v, rates)
    assert enc.flexion(positions)[1] is None


def test_the_command_map_reorders_and_signs_for_the_device():
    cmd = CommandMap.create(J, ["left_knee", "right_knee", "left_hip", "right_hip"], [1, 1, -1, -1])
    np.testing.assert_allclose(cmd.device([10.0, 20.0, 30.0, 40.0]), [40.0, 30.0, -20.0, -10.0])


@pytest.mark.parametrize("kwargs, message", [
    (dict(names=NAMES[:3]), "joint_state_names: needs one name per controller joint (4), got 3"),
    (dict(names=["rh", "rh", "rk", "lk"]), "joint_state_names: names ['rh'] more than once"),
    (dict(signs=[1, 0, 1, 1]), "joint_state_signs: entry 1 must be 1 or -1, got 0"),
    (dict(signs=[1, 1, 1]), "joint_state_signs: needs one sign per joint (4), got 3"),
    (dict(offsets=[0.0, math.nan, 0.0, 0.0]), "joint_state_offsets: entry 1 must be a finite number, got nan"),
    (dict(scales=[1.0, 1.0, 0.0, 1.0]), "joint_state_scales: entry 2 must be a finite number > 0, got 0.0"),
    (dict(scales=[1.0]), "joint_state_scales: needs one value per joint (4), got 1"),
])
def test_a_bad_encoder_map_is_refused_naming_the_parameter(kwargs, message):
    args = dict(names=NAMES, signs=[1] * 4, offsets=[0.0] * 4, scales=[1.0] * 4)
    args.update(kwargs)
    with pytest.raises(MappingError) as e:
        EncoderMap.create(J, **args)
    assert str(e.value).startswith(message) and e.value.parameter == message.split(":")[0]


@pytest.mark.parametrize("names, signs, message", [
    (["right_hip", "left_hip", "right_knee"], [1] * 3, "command_joint_names: needs one name per controller joint"),
    (["right_hip", "right_hip", "right_knee", "left_knee"], [1] * 4, "command_joint_names: names ['right_hip']"),
    (["right_hip", "left_hip", "right_knee", "ankle"], [1] * 4,
     "command_joint_names: ['ankle'] are not controller joints (joint_names ['right_hip', 'left_hip', 'right_knee', "
     "'left_knee']; missing: ['left_knee'])"),
    (list(J), [1, 1, 2, 1], "command_signs: entry 2 must be 1 or -1, got 2"),
])
def test_a_bad_command_map_is_refused_naming_the_parameter(names, signs, message):
    with pytest.raises(MappingError, match="^" + re.escape(message)):
        CommandMap.create(J, names, signs)

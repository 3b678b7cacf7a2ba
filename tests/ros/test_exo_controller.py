"""The exoskeleton controller node exo_controller over real DDS: a controller process (its config
file plus test limits), fed assist profiles by a publisher in this process, streaming commands to a
subscriber here. Rate, interpolation, joint order, saturation, rate limit, watchdog (absent,
stale, NaN plan) and stop."""
import threading
import time
import uuid

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from exo_msgs.msg import AssistControllerState
from exo_motion_predictor.ros.node_common import LATCHED
from processes import NodeProcess, node_environment
from ros_helpers import CONFIG, Client, wait_until, wait_until_served

pytestmark = [pytest.mark.ros, pytest.mark.timeout(60)]

JOINTS = ['right_hip', 'left_hip', 'right_knee', 'left_knee']
RATE = 200.0
HIP_LIMIT, KNEE_LIMIT, RATE_LIMIT, MAX_AGE = 60.0, 80.0, 400.0, 2.0
S = AssistControllerState
# A namespace of its own: other test modules (or another test run on the same domain) may run an
# exo_controller too.
NS = '/ctrl_test_' + uuid.uuid4().hex[:8]
CTRL = NS + '/exo_controller'


@pytest.fixture(scope='module')
def topic():
    return '/exo_test/assist_profile_' + uuid.uuid4().hex[:10]


@pytest.fixture(scope='module')
def controller(tmp_path_factory, ros_domain_id, topic):
    env = node_environment(ros_domain_id)
    args = ['-r', '__node:=exo_controller', '-r', f'__ns:={NS}', '--params-file', str(CONFIG / 'exo_controller.yaml'),
            '-r', f'lift_planner/assist_torque_profile:={topic}',
            '-p', f'hip_torque_limit:={HIP_LIMIT}', '-p', f'knee_torque_limit:={KNEE_LIMIT}',
            '-p', f'torque_rate_limit:={RATE_LIMIT}', '-p', f'max_plan_age:={MAX_AGE}']
    proc = NodeProcess('exo_motion_predictor.ros.exo_controller_node', args, env,
                       tmp_path_factory.mktemp('controller') / 'exo_controller.log')
    yield proc
    proc.stop()


class Rig:
    def __init__(self, topic):
        self.c = Client('controller_test_rig')
        n = self.c.node
        self.lock = threading.Lock()
        self.commands = []   # (receive time, [values])
        self.states = []
        self.pub = n.create_publisher(JointTrajectory, topic, LATCHED)
        n.create_subscription(Float64MultiArray, f'{CTRL}/assist_command', self._on_cmd, 1000)
        n.create_subscription(AssistControllerState, f'{CTRL}/state', self._on_state, 100)
        self.start_srv = n.create_client(Trigger, f'{CTRL}/start')
        self.stop_srv = n.create_client(Trigger, f'{CTRL}/stop')

    def _on_cmd(self, msg):
        with self.lock:
            self.commands.append((time.monotonic(), list(msg.data)))

    def _on_state(self, msg):
        with self.lock:
            self.states.append((time.monotonic(), msg))

    def since(self, t0):
        with self.lock:
            return [c for c in self.commands if c[0] >= t0]

    def states_since(self, t0):
        with self.lock:
            return [s for t, s in self.states if t >= t0]

    def last_state(self):
        with self.lock:
            return self.states[-1][1] if self.states else None

    def call(self, srv):
        return self.c.wait(srv.call_async(Trigger.Request()), 10.0)

    def publish(self, times, torques, names=JOINTS, age=0.0, zero_stamp=False):
        msg = JointTrajectory(joint_names=list(names))
        if not zero_stamp:
            t = time.time() - age
            msg.header.stamp = Time(sec=int(t), nanosec=int((t % 1) * 1e9))
        for tk, row in zip(times, torques):
            msg.points.append(JointTrajectoryPoint(
                effort=[float(v) for v in row],
                time_from_start=Duration(sec=int(tk), nanosec=int(round((tk % 1) * 1e9)))))
        t_pub = time.monotonic()
        self.pub.publish(msg)
        # wait until the controller has taken it (its state says so)
        def taken(s):
            if not s.plan_available:
                return True
            fresh = s.plan_age == float('inf') if zero_stamp else age - 0.5 <= s.plan_age <= age + 1.0
            return fresh and abs(s.plan_duration - times[-1]) < 1e-9
        assert wait_until(lambda: any(taken(s) for s in self.states_since(t_pub)), 5.0), \
            'controller did not take the plan'
        return t_pub


@pytest.fixture(scope='module')
def rig(controller, topic):
    r = Rig(topic)
    assert r.start_srv.wait_for_service(timeout_sec=20.0), controller.log()
    assert wait_until_served(r.stop_srv, timeout=5.0)
    assert wait_until(lambda: len(r.commands) > 10, 10.0), controller.log()
    yield r
    r.c.close()


def _constant(value_hip, value_knee, duration=3.0):
    return [0.0, duration], [[value_hip, value_hip, value_knee, value_knee]] * 2


def test_without_a_plan_start_is_refused_and_commands_are_zero(rig):
    reply = rig.call(rig.start_srv)
    assert not reply.success and 'no plan' in reply.message
    t0 = time.monotonic()
    time.sleep(0.3)
    cmds = rig.since(t0)
    assert len(cmds) > 20 and all(v == [0.0] * 4 for _, v in cmds)
    s = rig.last_state()
    assert s.state == S.IDLE and not s.plan_available and s.joint_names == JOINTS


def test_streams_commands_at_the_set_rate(rig):
    t0 = time.monotonic()
    time.sleep(2.5)
    cmds = [c for c in rig.since(t0 + 0.25) if c[0] < t0 + 2.25]
    rate = len(cmds) / 2.0
    print(f'\ncontroller command rate: {rate:.1f} Hz (set {RATE:g} Hz)')
    assert abs(rate - RATE) <= 0.1 * RATE, f'measured {rate:.1f} Hz'
    assert all(len(v) == 4 for _, v in cmds)


def test_plays_the_profile_interpolated_in_time_in_command_order(rig):
    times = [0.0, 0.5, 1.0]
    hip, knee = [0.0, 20.0, 10.0], [0.0, 30.0, 15.0]
    # the plan lists the joints in another order than the command array
    rig.publish(times, [[k, k, h, h] for h, k in zip(hip, knee)], names=['left_knee', 'right_knee', 'left_hip',
                                                                          'right_hip'])
    t0 = time.monotonic()
    reply = rig.call(rig.start_srv)
    assert reply.success, reply.message
    time.sleep(1.5)
    cmds = np.array([v for _, v in rig.since(t0)])
    playing = [s for s in rig.states_since(t0) if s.state == S.PLAYING]
    assert len(playing) >= 5
    streamed = [t for t, _ in rig.since(t0 + 0.1) if t < t0 + 0.9]  # while the 1 s profile plays
    assert abs(len(streamed) / 0.8 - RATE) <= 0.1 * RATE, f'{len(streamed) / 0.8:.1f} Hz while playing'
    for s in playing:
        want = [np.interp(s.playback_time, times, hip)] * 2 + [np.interp(s.playback_time, times, knee)] * 2
        np.testing.assert_allclose(s.desired, want, atol=1e-9)
        np.testing.assert_allclose(s.command, want, atol=1e-9)  # slopes below the rate limit: no lag
        assert not s.saturated
    assert cmds[:, 0].max() == pytest.approx(20.0, abs=0.5) and cmds[:, 2].max() == pytest.approx(30.0, abs=0.75)
    np.testing.assert_array_equal(cmds[:, 0], cmds[:, 1])
    np.testing.assert_array_equal(cmds[:, 2], cmds[:, 3])
    assert np.all(cmds[-20:] == 0.0), 'after the profile the command goes to zero'
    assert rig.last_state().state == S.FINISHED


def test_saturates_at_the_torque_limits(rig):
    rig.publish(*_constant(150.0, 150.0, duration=0.8))
    t0 = time.monotonic()
    assert rig.call(rig.start_srv).success
    time.sleep(0.7)
    cmds = np.array([v for _, v in rig.since(t0)])
    assert cmds[:, :2].max() == HIP_LIMIT and cmds[:, 2:].max() == KNEE_LIMIT
    assert any(s.saturated and s.state == S.PLAYING for s in rig.states_since(t0))
    rig.call(rig.stop_srv)


def test_rate_limits_torque_steps(rig):
    rig.publish(*_constant(50.0, 50.0, duration=1.0))
    t0 = time.monotonic()
    assert rig.call(rig.start_srv).success
    time.sleep(0.5)
    hip = np.array([v[0] for _, v in rig.since(t0)])
    ramp = hip[(hip > 0) & (hip < 50.0)]
    steps = np.diff(hip[hip > 0][:len(ramp) + 1])
    print(f'\nrate limit: ramp 0->50 N·m over {len(ramp)} commands, median step {np.median(steps):.2f} N·m '
          f'(limit {RATE_LIMIT:g} N·m/s = {RATE_LIMIT / RATE:.1f} N·m per {1e3 / RATE:g} ms)')
    assert hip.max() == 50.0
    assert len(ramp) >= 15, f'the 50 N·m step was not ramped: {hip[:40]}'
    assert np.all(np.diff(hip[:np.argmax(hip)]) >= 0)
    assert 0.6 * RATE_LIMIT / RATE <= np.median(steps) <= 1.5 * RATE_LIMIT / RATE
    assert steps.max() <= RATE_LIMIT * 0.05  # even after a 50 ms scheduling hiccup
    rig.call(rig.stop_srv)


def _dropped_at_once(values, before):
    """After the event the hip command is either still the plateau or zero: no ramp in between."""
    return all(v == 0.0 or abs(v - before) < 1e-9 for v in values)


def test_stale_plan_start_is_refused(rig):
    rig.publish(*_constant(30.0, 30.0), age=MAX_AGE + 1.0)
    reply = rig.call(rig.start_srv)
    assert not reply.success and 'stale' in reply.message
    t0 = time.monotonic()
    time.sleep(0.2)
    assert all(v == [0.0] * 4 for _, v in rig.since(t0))


def test_zero_stamp_plan_counts_as_stale(rig):
    rig.publish(*_constant(30.0, 30.0), zero_stamp=True)
    reply = rig.call(rig.start_srv)
    assert not reply.success and 'stale' in reply.message


def test_plan_going_stale_while_playing_drops_to_zero(rig):
    rig.publish(*_constant(30.0, 30.0, duration=5.0), age=MAX_AGE - 0.6)
    t0 = time.monotonic()
    assert rig.call(rig.start_srv).success
    time.sleep(1.0)
    hip = [v[0] for _, v in rig.since(t0)]
    top = hip.index(30.0)
    assert _dropped_at_once(hip[top:], 30.0) and hip[-1] == 0.0
    s = rig.last_state()
    assert s.state == S.FAULT and 'stale' in s.reason


def test_nan_plan_drops_to_zero(rig):
    rig.publish(*_constant(30.0, 30.0, duration=5.0))
    t0 = time.monotonic()
    assert rig.call(rig.start_srv).success
    assert wait_until(lambda: any(v[0] == 30.0 for _, v in rig.since(t0)), 2.0)
    t_nan = rig.publish([0.0, 1.0, 2.0], [[30.0] * 4, [float('nan')] * 4, [30.0] * 4])
    time.sleep(0.3)
    after = [v for t, v in rig.since(t_nan)]
    assert _dropped_at_once([v[0] for v in after], 30.0) and after[-1] == [0.0] * 4
    s = rig.last_state()
    assert s.state == S.FAULT and not s.plan_available and 'finite' in s.reason


def test_stop_drops_to_zero(rig):
    rig.publish(*_constant(30.0, 30.0, duration=5.0))
    t0 = time.monotonic()
    assert rig.call(rig.start_srv).success
    assert wait_until(lambda: any(v[0] == 30.0 for _, v in rig.since(t0)), 2.0)
    t_stop = time.monotonic()
    reply = rig.call(rig.stop_srv)
    assert reply.success
    time.sleep(0.3)
    after = [v for t, v in rig.since(t_stop)]
    assert _dropped_at_once([v[0] for v in after], 30.0) and after[-1] == [0.0] * 4
    assert rig.last_state().state == S.IDLE


def test_controller_commands_zero_and_exits_cleanly_on_sigint_while_playing(controller, rig):
    rig.publish(*_constant(30.0, 30.0, duration=5.0))
    t0 = time.monotonic()
    assert rig.call(rig.start_srv).success
    assert wait_until(lambda: any(v[0] == 30.0 for _, v in rig.since(t0)), 2.0)
    assert controller.alive(), controller.log()
    code = controller.stop()
    log = controller.log_path.read_text(errors='replace')
    assert code == 0, log[-3000:]
    assert wait_until(lambda: rig.since(0.0)[-1][1] == [0.0] * 4, 2.0), f'last command: {rig.since(0.0)[-1]}'

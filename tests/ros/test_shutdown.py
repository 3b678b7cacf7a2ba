"""The shutdown contract over real DDS, node processes stopped with SIGINT (docs/operations.md, "Shutdown"):

* the controller's last zero command is acknowledged before it goes: repeated 30 times while it plays a
  30 N·m plan, the subscriber's last command is zero every time (a plain publish-then-destroy lost it in
  about one run of eight);
* the planner answers every goal in flight or queued CANCELED (and an open service call too), also while
  the start-up prebuild or a call's own problem build runs, and exits with 0 within 2 s;
* a node whose clean-up hangs exits with 1 and every thread's stack in its log, at the teardown bound; a
  controller whose node rclpy does not destroy exits 0 after its last zero, within its own bound.
"""
import signal
import subprocess
import sys
import time
import uuid

import pytest
from builtin_interfaces.msg import Duration, Time
from rclpy.action import ActionClient
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from exo_msgs.action import PlanLift
from exo_msgs.msg import LiftTask
from exo_msgs.srv import PredictLift
from exo_motion_predictor.ros.node_common import LATCHED
from processes import NodeProcess, Proc, gone, node_environment, slow_compiler
from ros_helpers import CONFIG, UNREACHABLE, Client, parameter_arguments, wait_until, wait_until_served

pytestmark = [pytest.mark.ros, pytest.mark.slow]

R = PlanLift.Result
SIGINT_RUNS = 30     # controller runs: a 12 % loss shows in 30 runs with probability 1 - 0.88^30 = 98 %
CONCURRENT = 3       # controllers stopped at once per round
EXIT_BOUND = 2.0     # s, the planner's shutdown contract


def _sigint_and_time(proc, timeout=20.0):
    """SIGINT, then (exit code, seconds until the process was gone)."""
    t0 = time.monotonic()
    proc.proc.send_signal(signal.SIGINT)
    try:
        proc.proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.proc.kill()
        proc.proc.wait()
    return proc.proc.returncode, time.monotonic() - t0


# ------------------------------------------------------------------ controller
class _Controller:
    """One exo_controller process in a namespace of its own, with a plan publisher, a command subscriber and
    the start service in the test's client node."""

    def __init__(self, client, env, log_dir):
        ns = '/shutdown_ctrl_' + uuid.uuid4().hex[:8]
        self.topic = f'{ns}/assist_profile'
        self.proc = NodeProcess('exo_motion_predictor.ros.exo_controller_node',
                                ['-r', '__node:=exo_controller', '-r', f'__ns:={ns}',
                                 '--params-file', str(CONFIG / 'exo_controller.yaml'),
                                 '-r', f'lift_planner/assist_torque_profile:={self.topic}'],
                                env, log_dir / f'{ns[1:]}.log')
        n = client.node
        self.node = n
        self.commands = []
        self.pub = n.create_publisher(JointTrajectory, self.topic, LATCHED)
        self.sub = n.create_subscription(Float64MultiArray, f'{ns}/exo_controller/assist_command',
                                         lambda m: self.commands.append(list(m.data)), 1000)
        self.start = n.create_client(Trigger, f'{ns}/exo_controller/start')
        self.stop = n.create_client(Trigger, f'{ns}/exo_controller/stop')

    def play(self, client, torque=30.0, duration=30.0):
        """Publish a constant plan and start it (the start service served); return once the full moment is
        commanded."""
        msg = JointTrajectory(joint_names=['right_hip', 'left_hip', 'right_knee', 'left_knee'])
        t = time.time()
        msg.header.stamp = Time(sec=int(t), nanosec=int((t % 1) * 1e9))
        for tk in (0, duration):
            msg.points.append(JointTrajectoryPoint(effort=[torque] * 4, time_from_start=Duration(sec=int(tk))))
        self.pub.publish(msg)
        end = time.monotonic() + 10.0
        while True:
            reply = client.wait(self.start.call_async(Trigger.Request()), 10.0)
            if reply.success:
                break
            assert time.monotonic() < end, reply.message  # the plan has not arrived yet
            time.sleep(0.1)
        assert wait_until(lambda: self.commands and self.commands[-1] == [torque] * 4, 5.0), self.commands[-3:]

    def close(self):
        self.node.destroy_publisher(self.pub)
        self.node.destroy_subscription(self.sub)
        self.node.destroy_client(self.start)
        self.node.destroy_client(self.stop)


@pytest.mark.timeout(400)
def test_controller_last_zero_is_acknowledged_in_30_sigint_runs(tmp_path, ros_domain_id):
    env = node_environment(ros_domain_id)
    lost, unacked, bad_exit, abandoned = [], [], [], []
    for round_ in range(SIGINT_RUNS // CONCURRENT):
        client = Client('shutdown_controller_test')
        try:
            ctrls = [_Controller(client, env, tmp_path) for _ in range(CONCURRENT)]
            try:
                assert wait_until_served(*(srv for c in ctrls for srv in (c.start, c.stop))), \
                    [c.proc.log()[-3000:] for c in ctrls]
                for c in ctrls:
                    c.play(client)
                for c in ctrls:
                    c.proc.proc.send_signal(signal.SIGINT)
                for c in ctrls:
                    try:
                        code = c.proc.proc.wait(20.0)
                    except subprocess.TimeoutExpired:
                        code = 'still running 20 s after SIGINT'
                    log = c.proc.log_path.read_text(errors='replace')
                    if code != 0:  # the whole log: a teardown watchdog's dump holds every thread's stack
                        bad_exit.append((code, log))
                    if 'exiting without it' in log:  # rclpy's node destruction did not end (the process exits 0)
                        abandoned.append(log[-2000:])
                    if 'acknowledged by every subscriber' not in log or 'NOT acknowledged' in log:
                        unacked.append(log[-2000:])
                    # the acknowledgement came from this subscriber: the zero is in its queue already
                    wait_until(lambda c=c: c.commands[-1] == [0.0] * 4, 1.0)
                    if c.commands[-1] != [0.0] * 4:
                        lost.append(c.commands[-1])
            finally:
                for c in ctrls:
                    c.proc.stop()
                    c.close()
        finally:
            client.close()
    print(f'\ncontroller SIGINT runs: {SIGINT_RUNS}, last zero lost {len(lost)}, not acknowledged {len(unacked)}, '
          f'node destruction abandoned {len(abandoned)}')
    assert not bad_exit, bad_exit[0]
    assert not lost, f'{len(lost)}/{SIGINT_RUNS} runs ended holding {lost[0]}'
    assert not unacked, unacked[0]


# a node whose clean-up never ends, run by spin_node with a 1 s teardown bound
STUCK_NODE = """
import time
from rclpy.node import Node
from exo_motion_predictor.ros.node_common import spin_node

class StuckInTeardown(Node):
    def __init__(self):
        super().__init__('stuck_in_teardown')
        print('spinning', flush=True)

    def destroy_node(self):
        time.sleep(3600)

spin_node(StuckInTeardown, teardown_timeout=1.0)
"""


def test_a_node_whose_teardown_hangs_exits_1_with_its_stack_within_the_bound(tmp_path, ros_domain_id):
    proc = Proc([sys.executable, '-c', STUCK_NODE], node_environment(ros_domain_id), tmp_path / 'stuck.log')
    try:
        assert wait_until(lambda: 'spinning' in proc.log(), 30.0), proc.log()
        time.sleep(0.3)
        code, seconds = _sigint_and_time(proc)
    finally:
        proc.stop()
    log = proc.log_path.read_text(errors='replace')
    print(f'\nstuck teardown: exit {code} {seconds:.2f} s after SIGINT')
    assert code == 1 and seconds < 1.0 + EXIT_BOUND, (code, seconds, log)
    assert 'Timeout (0:00:01)!' in log and 'in destroy_node' in log, log


# a controller whose node rclpy never finishes destroying (the hang seen in about one SIGINT run in 30-90): in a
# call that lets the GIL go, or in one that holds it (ctypes.PyDLL keeps the GIL), as a test run of 30 SIGINTs saw
STUCK_CONTROLLER = """
import ctypes, time
from rclpy.node import Node
from exo_motion_predictor.ros import exo_controller_node

Node.destroy_node = lambda self: {hang}
exo_controller_node.main()
"""
HANGS = {'releasing_the_gil': 'time.sleep(3600)', 'holding_the_gil': 'ctypes.PyDLL(None).sleep(3600)'}


@pytest.mark.parametrize('hang', list(HANGS))
def test_a_controller_whose_node_destruction_hangs_exits_0_after_its_last_zero(tmp_path, ros_domain_id, hang):
    """The controller commands its zero, then gives rclpy MIDDLEWARE_TEARDOWN_TIMEOUT to destroy the node and
    exits 0 without it (its last duty is done), well before the 10 s teardown watchdog; a hung call that holds
    the GIL ends at the C library's timer, GIL_HELD_MARGIN later (exit_after)."""
    from exo_motion_predictor.ros.exo_controller_node import (GIL_HELD_MARGIN, MIDDLEWARE_TEARDOWN_TIMEOUT,
                                                              ZERO_ACK_TIMEOUT)
    proc = Proc([sys.executable, '-c', STUCK_CONTROLLER.format(hang=HANGS[hang])], node_environment(ros_domain_id),
                tmp_path / 'ctrl.log')
    try:
        assert wait_until(lambda: 'ready:' in proc.log(), 30.0), proc.log()
        code, seconds = _sigint_and_time(proc)
    finally:
        proc.stop()
    log = proc.log_path.read_text(errors='replace')
    print(f'\nstuck node destruction ({hang}): exit {code} {seconds:.2f} s after SIGINT')
    bound = ZERO_ACK_TIMEOUT + MIDDLEWARE_TEARDOWN_TIMEOUT + GIL_HELD_MARGIN + EXIT_BOUND
    assert code == 0 and seconds < bound, (code, seconds, log)
    assert 'shutting down: commanded zero' in log, log
    assert ('exiting without it' in log) == (hang == 'releasing_the_gil'), log  # holding it, nothing more runs


def test_controller_state_right_after_start_is_the_started_plan(tmp_path, ros_domain_id):
    from exo_msgs.msg import AssistControllerState as S
    client = Client('state_after_start_test')
    c = _Controller(client, node_environment(ros_domain_id), tmp_path)
    states = []
    sub = client.node.create_subscription(S, c.topic.replace('assist_profile', 'exo_controller/state'),
                                          states.append, 100)
    try:
        assert wait_until_served(c.start, c.stop), c.proc.log()[-3000:]
        c.play(client, torque=20.0)
        client.wait(c.stop.call_async(Trigger.Request()), 10.0)
        assert wait_until(lambda: states and states[-1].state == S.IDLE, 2.0)
        n = len(states)
        assert client.wait(c.start.call_async(Trigger.Request()), 10.0).success
        assert wait_until(lambda: any(s.state == S.PLAYING for s in states[n:]), 2.0)
        # the first PLAYING state is the one ~/start publishes: the plan's start, not the idle tick before it
        first = next(s for s in states[n:] if s.state == S.PLAYING)
        assert first.desired.tolist() == [20.0] * 4, first.desired
        assert 0.0 <= first.playback_time < 0.005, first.playback_time
    finally:
        client.node.destroy_subscription(sub)
        c.proc.stop()
        c.close()
        client.close()


# ------------------------------------------------------------------ planner
def _planner(tmp_path, env, ns, *params):
    return NodeProcess('exo_motion_predictor.ros.lift_planner_node',
                       ['-r', '__node:=lift_planner', '-r', f'__ns:={ns}',
                        '--params-file', str(CONFIG / 'lift_planner.yaml'),
                        '-p', 'problem.n_times:=5', '-p', 'max_queued_goals:=2', *params],
                       env, tmp_path / f'{ns[1:]}.log')


def _send(client, action, n):
    feedback = {}
    handles = []
    for i in range(n):
        h = client.wait(action.send_goal_async(
            PlanLift.Goal(task=LiftTask(load_mass=10.0 + i)),
            feedback_callback=lambda m, i=i: feedback.setdefault(i, []).append(m.feedback.phase)), 20.0)
        assert h.accepted
        handles.append(h)
    return handles, feedback


def _assert_all_canceled_and_clean_exit(client, proc, handles, extra_futures=()):
    futures = [h.get_result_async() for h in handles]
    time.sleep(0.3)  # the get_result requests reach the planner
    code, took = _sigint_and_time(proc)
    log = proc.log_path.read_text(errors='replace')
    results = [client.wait(f, 5.0) for f in futures]
    extras = [client.wait(f, 5.0) for f in extra_futures]
    assert code == 0, log[-3000:]
    assert took < EXIT_BOUND, f'exit took {took:.2f} s\n{log[-3000:]}'
    for r in results:
        assert r.result.error_code == R.CANCELED, (r.status, r.result.error_string)
        assert 'shutting down' in r.result.error_string
    for r in extras:
        assert r.error_code == PredictLift.Response.CANCELED, r.error_string
    assert 'RCLError' not in log and 'Traceback' not in log and 'terminate called' not in log, log[-3000:]
    return took


@pytest.mark.timeout(300)
@pytest.mark.parametrize('run', range(3))
def test_planner_sigint_with_a_goal_solving_and_two_queued_cancels_all(tmp_path, ros_domain_id, run):
    ns = '/shutdown_plan_' + uuid.uuid4().hex[:8]
    proc = _planner(tmp_path, node_environment(ros_domain_id), ns, '-p', 'prebuild:=false',
                    '-p', 'solver.max_iter:=100000', *parameter_arguments(UNREACHABLE))
    client = Client('shutdown_planner_test')
    action = ActionClient(client.node, PlanLift, f'{ns}/lift_planner/plan_lift')
    try:
        assert wait_until_served(action), proc.log()[-3000:]
        handles, feedback = _send(client, action, 3)
        # the executor may start the goals' executions in any order: one of them solves, two wait
        assert wait_until(lambda: any(PlanLift.Feedback.SOLVING in f for f in list(feedback.values())), 60.0), \
            proc.log()[-3000:]
        took = _assert_all_canceled_and_clean_exit(client, proc, handles)
        print(f'\nplanner exit with 1 goal solving and 2 queued: {took:.2f} s')
    finally:
        action.destroy()
        proc.stop()
        client.close()


@pytest.mark.timeout(300)
@pytest.mark.parametrize('run', range(3))
def test_planner_sigint_during_the_prebuild_cancels_the_goals_waiting_for_it(tmp_path, ros_domain_id, run):
    ns = '/shutdown_prebuild_' + uuid.uuid4().hex[:8]
    # a prebuild that lasts: the planner first compiles the subject's machine code with a compiler that answers
    # after 30 s (processes.slow_compiler; a grid's build alone, ~3 s, ended before the goals arrived in CI runs)
    proc = _planner(tmp_path, node_environment(ros_domain_id, **slow_compiler(tmp_path)), ns,
                    '-p', 'problem.compiled:=build')
    client = Client('shutdown_prebuild_test')
    action = ActionClient(client.node, PlanLift, f'{ns}/lift_planner/plan_lift')
    service = client.node.create_client(PredictLift, f'{ns}/lift_planner/predict_lift')
    try:
        assert wait_until_served(action), proc.log()[-3000:]
        handles, feedback = _send(client, action, 2)
        assert wait_until(lambda: all(PlanLift.Feedback.QUEUED in feedback.get(i, []) for i in range(2)), 10.0), \
            proc.log()[-3000:]
        assert 'prebuild: problem built' not in proc.log(), 'the prebuild finished too early for this test'
        took = _assert_all_canceled_and_clean_exit(client, proc, handles)
        assert gone(int((tmp_path / 'slow_cc.pid').read_text()), 5.0), "the planner's compiler outlived it"
        print(f'\nplanner exit during the prebuild with 2 goals waiting: {took:.2f} s')
    finally:
        client.node.destroy_client(service)
        action.destroy()
        proc.stop()
        client.close()


def _sigint_during_a_service_call(tmp_path, ros_domain_id, name, delay, *params):
    """SIGINT `delay` s after a service call to a planner of `params`: the call is answered CANCELED and the
    planner exits cleanly (``_assert_all_canceled_and_clean_exit``); returns the exit time."""
    ns = f'/shutdown_{name}_' + uuid.uuid4().hex[:8]
    proc = _planner(tmp_path, node_environment(ros_domain_id), ns, '-p', 'prebuild:=false',
                    '-p', 'solver.max_iter:=100000', *parameter_arguments(UNREACHABLE), *params)
    client = Client(f'shutdown_{name}_test')
    service = client.node.create_client(PredictLift, f'{ns}/lift_planner/predict_lift')
    try:
        assert wait_until_served(service), proc.log()[-3000:]
        future = service.call_async(PredictLift.Request(task=LiftTask(load_mass=12.0)))
        time.sleep(delay)
        assert not future.done(), future.result()
        return _assert_all_canceled_and_clean_exit(client, proc, [], [future])
    finally:
        client.node.destroy_client(service)
        proc.stop()
        client.close()


@pytest.mark.timeout(300)
def test_planner_sigint_answers_an_open_service_call_canceled(tmp_path, ros_domain_id):
    took = _sigint_during_a_service_call(tmp_path, ros_domain_id, 'service', 6.0)  # built and solving
    print(f'\nplanner exit with a service call solving: {took:.2f} s')


@pytest.mark.timeout(300)
@pytest.mark.parametrize('delay', [0.5 * k for k in range(2, 13)])
def test_planner_sigint_while_a_service_call_builds_its_problem(tmp_path, ros_domain_id, delay):
    """The answered call's solve thread is still inside the problem build or the initial guess (no iteration
    callback stops them) or solving: the planner must not exit as if idle (the interpreter's exit then aborted
    on CasADi's native threads). The 41-point grid with the exact Hessian: a build of ~3 s, the initial guess
    ~0.7 s, then a solve that the exact Hessian would take ~30 s to converge to UNREACHABLE's tolerances (on the
    11-point grid it converged in ~5 s, before a CI run's SIGINT at 6.3 s)."""
    took = _sigint_during_a_service_call(tmp_path, ros_domain_id, 'build', delay,
                                         '-p', 'problem.n_times:=41', '-p', 'problem.hessian:=exact')
    print(f'\nplanner exit {delay} s into a service call: {took:.2f} s')


@pytest.mark.timeout(300)
def test_exo_suite_exits_0_on_sigint_with_a_goal_waiting_behind_the_prebuild(tmp_path, ros_domain_id):
    """exo-suite's planner building its problem at start-up, a goal waiting for it."""
    import sys
    from processes import Proc
    ns = '/shutdown_suite_' + uuid.uuid4().hex[:8]
    # a prebuild that lasts (processes.slow_compiler, as above): the goal arrives while it runs
    suite = Proc([sys.executable, '-m', 'exo_motion_predictor.ros.suite', '--params-dir', str(CONFIG),
                  '--namespace', ns, '--nodes', 'lift_planner,exo_controller',
                  '-p', 'lift_planner:problem.compiled:=build'],
                 node_environment(ros_domain_id, **slow_compiler(tmp_path)), tmp_path / 'exo-suite.log')
    client = Client('shutdown_suite_test')
    action = ActionClient(client.node, PlanLift, f'{ns}/lift_planner/plan_lift')
    try:
        assert wait_until_served(action), suite.log()[-3000:]
        handles, feedback = _send(client, action, 1)
        assert wait_until(lambda: PlanLift.Feedback.QUEUED in feedback.get(0, []), 10.0), suite.log()[-3000:]
        assert 'prebuild: problem built' not in suite.log(), 'the prebuild finished too early for this test'
        future = handles[0].get_result_async()
        time.sleep(0.3)
        code, took = _sigint_and_time(suite)
        result = client.wait(future, 5.0).result
        log = suite.log_path.read_text(errors='replace')
        assert code == 0 and 'exo-suite: stopped (exit 0)' in log, log[-3000:]
        assert 'unclean exit' not in log and 'terminate called' not in log, log[-3000:]
        assert result.error_code == R.CANCELED, result.error_string
        print(f'\nexo-suite exit during the prebuild with a goal waiting: {took:.2f} s')
    finally:
        action.destroy()
        suite.stop()
        client.close()

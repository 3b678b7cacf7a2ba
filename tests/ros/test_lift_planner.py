"""The planning node lift_planner over real DDS: a planner process (small grid from its config file
plus overrides) and clients in this process and in other processes, on this run's isolated domain.

The planner runs n_times=5 and solver.max_iter=MAX_ITER so that a solve is short (a fraction of a
second) yet long enough for several SOLVING feedback messages (the planner sends at most one per
20 ms); such solves stop at the iteration limit (SOLVER_FAILED), which is deterministic and
compared with the core API's prediction for the same task and options. publish_unconverged makes them reach the latched topics.
"""
import contextlib
import json
import math
import subprocess
import sys
import threading
import time
import uuid

import numpy as np
import pytest
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from action_msgs.msg import GoalStatus
from geometry_msgs.msg import Point
from trajectory_msgs.msg import JointTrajectory

from exo_msgs.action import PlanLift
from exo_msgs.msg import LiftTask, Prediction
from exo_msgs.srv import PredictLift
from exo_motion_predictor.ros.node_common import LATCHED
from processes import NodeProcess, gone, node_environment, slow_compiler
from ros_helpers import CONFIG, UNREACHABLE, Client, wait_until, wait_until_served

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]

R = PlanLift.Result
TASK_A = (15.0, 20.0, 10.0)  # load [kg], waist and knee assist [N·m]
TASK_B = (10.0, 20.0, 10.0)
TASK_C = (20.0, 20.0, 10.0)
# A namespace of its own: other test modules (or another test run on the same domain) may run a
# lift_planner too.
NS = '/plan_test_' + uuid.uuid4().hex[:8]
PLANNER = NS + '/lift_planner'
MAX_ITER = 25
SMALL = ['-p', 'problem.n_times:=5', '-p', f'solver.max_iter:={MAX_ITER}', '-p', 'publish_unconverged:=true']


def task_msg(load, waist, knee, **kw):
    return LiftTask(load_mass=load, waist_assist=waist, knee_assist=knee, **kw)


@pytest.fixture(scope='module')
def planner(tmp_path_factory, ros_domain_id):
    env = node_environment(ros_domain_id)
    proc = NodeProcess('exo_motion_predictor.ros.lift_planner_node',
                       ['-r', '__node:=lift_planner', '-r', f'__ns:={NS}', '--params-file', str(CONFIG / 'lift_planner.yaml'), *SMALL],
                       env, tmp_path_factory.mktemp('planner') / 'lift_planner.log')
    yield proc
    proc.stop()


@pytest.fixture(scope='module')
def client(planner):
    c = Client('planner_test_client')
    c.action = ActionClient(c.node, PlanLift, f'{PLANNER}/plan_lift')
    c.service = c.node.create_client(PredictLift, f'{PLANNER}/predict_lift')
    assert wait_until_served(c.action), 'no action server\n' + planner.log()
    assert wait_until_served(c.service, timeout=10.0)
    yield c
    c.action.destroy()
    c.close()


@pytest.fixture(scope='module')
def core(client):
    """Core-API predictions with the planner's own options (read from the node), computed in a
    background thread while the tests run: core(task) -> results.Prediction."""
    from exo_motion_predictor.lift.problem import ProblemOptions
    from exo_motion_predictor.lift.solve import SolverOptions, predict_lift
    from exo_motion_predictor.lift.tasks import Assist
    from exo_motion_predictor.lift.tasks import LiftTask as CoreTask
    names = ['problem.n_control', 'problem.n_times', 'problem.threads', 'problem.hessian', 'problem.compiled',
             'solver.name', 'solver.tol', 'solver.constraint_tol', 'solver.max_iter', 'max_solve_time']
    p = client.get_parameters(PLANNER, names)
    po = ProblemOptions(n_control=p['problem.n_control'], n_times=p['problem.n_times'],
                        threads=p['problem.threads'], hessian=p['problem.hessian'], compiled=p['problem.compiled'])
    so = SolverOptions(solver=p['solver.name'], tol=p['solver.tol'], constraint_tol=p['solver.constraint_tol'],
                       max_iter=p['solver.max_iter'], max_time=p['max_solve_time'])
    done = {}

    def work():
        for load, waist, knee in (TASK_A, TASK_B, TASK_C):
            task = CoreTask(load_mass=load, assist=Assist(waist=waist, knee=knee))
            done[(load, waist, knee)] = predict_lift(task, po, so)

    th = threading.Thread(target=work, daemon=True)
    th.start()

    def get(key):
        assert wait_until(lambda: key in done, 150.0), 'core reference did not finish'
        return done[key]
    return get


def plan(client, goal_task, timeout=90.0, on_feedback=None):
    feedback = []

    def fb(msg):
        feedback.append((time.monotonic(), msg.feedback))
        if on_feedback:
            on_feedback(msg.feedback)
    handle = client.wait(client.action.send_goal_async(PlanLift.Goal(task=goal_task), feedback_callback=fb), 20.0)
    assert handle.accepted
    res = client.wait(handle.get_result_async(), timeout)
    return res, feedback


def assert_matches_core(msg, pred):
    from exo_motion_predictor.ros.conversions import prediction_arrays
    a = prediction_arrays(msg)
    t = pred.trajectory
    assert a['dof_names'] == list(pred.dof_names) and len(a['dof_names']) == 55
    np.testing.assert_allclose(a['time'], t.time, atol=1e-9)
    for key in ('q', 'qd', 'qdd', 'tau', 'assist', 'grf_right', 'grf_left', 'zmp', 'com'):
        np.testing.assert_allclose(a[key], getattr(t, key), rtol=1e-6, atol=1e-6, err_msg=key)
    assert msg.status == pred.status and msg.success == pred.success
    assert msg.iterations == pred.iterations
    assert msg.effort_objective == pytest.approx(pred.effort_objective, rel=1e-6)
    assert msg.normalized_objective == pytest.approx(pred.normalized_objective, rel=1e-6)
    assert msg.assist_profile.joint_names == ['right_hip', 'left_hip', 'right_knee', 'left_knee']


def expected_code(pred):
    return R.SUCCESS if pred.success else (R.TIMED_OUT if 'time' in pred.status.lower() else R.SOLVER_FAILED)


def test_action_gives_feedback_and_the_core_prediction(client, core):
    res, feedback = plan(client, task_msg(*TASK_A))
    pred = core(TASK_A)
    result = res.result
    assert result.error_code == expected_code(pred), result.error_string
    assert res.status == (GoalStatus.STATUS_SUCCEEDED if pred.success else GoalStatus.STATUS_ABORTED)
    assert_matches_core(result.prediction, pred)
    assert result.prediction.task.load_mass == 15.0 and result.prediction.header.frame_id == 'world'
    solving = [f for _, f in feedback if f.phase == PlanLift.Feedback.SOLVING]
    assert len(solving) >= 3, [(f.phase, f.iteration) for _, f in feedback]
    its = [f.iteration for f in solving]
    # one report per IPOPT iteration and one for each call's iteration 0: 1 or 2 calls per start
    assert its == sorted(its) and its[-1] <= pred.iterations + 2 * max(len(pred.starts), 1)
    assert all(math.isfinite(f.objective) and f.constraint_violation >= 0 and f.elapsed >= 0 for f in solving)
    client.last_action_result = result


def test_service_gives_the_same_prediction(client, core):
    resp = client.wait(client.service.call_async(PredictLift.Request(task=task_msg(*TASK_A))), 90.0)
    assert resp.error_code == expected_code(core(TASK_A)), resp.error_string
    assert_matches_core(resp.prediction, core(TASK_A))


def test_late_subscriber_gets_the_latched_results(client, planner):
    late = Client('late_subscriber')
    got = {}
    try:
        for topic, typ in (('prediction', Prediction), ('predicted_trajectory', JointTrajectory),
                           ('assist_torque_profile', JointTrajectory)):
            late.node.create_subscription(typ, f'{PLANNER}/{topic}', lambda m, t=topic: got.setdefault(t, m),
                                          LATCHED)
        assert wait_until(lambda: len(got) == 3, 15.0), f'late subscriber got only {sorted(got)}'
        info = late.node.get_publishers_info_by_topic(f'{PLANNER}/prediction')
    finally:
        late.close()
    pred = got['prediction']
    assert got['predicted_trajectory'] == pred.trajectory
    assert got['assist_torque_profile'] == pred.assist_profile
    assert got['predicted_trajectory'].header.stamp == pred.header.stamp
    from exo_motion_predictor.ros.conversions import prediction_arrays
    np.testing.assert_allclose(prediction_arrays(pred)['tau'],
                               prediction_arrays(client.last_action_result.prediction)['tau'], rtol=1e-6, atol=1e-6)
    (qos,) = [i.qos_profile for i in info]
    assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.reliability == ReliabilityPolicy.RELIABLE


@contextlib.contextmanager
def _unending_solves(client, **parameters):
    """The planner's solves end only when canceled or timed out (UNREACHABLE tolerances; with machine code the
    tasks here converge within a second), with the other `parameters` set; the test's values afterwards."""
    names = ['solver.max_iter', *UNREACHABLE, *parameters]
    before = client.get_parameters(PLANNER, names)
    client.set_parameters(PLANNER, {'solver.max_iter': 100000, **UNREACHABLE, **parameters})
    try:
        yield
    finally:
        client.set_parameters(PLANNER, before)


def _start_long_goal(client, task):
    """Send a goal (inside ``_unending_solves``); return (handle, feedback list) once it is solving."""
    feedback = []
    handle = client.wait(client.action.send_goal_async(
        PlanLift.Goal(task=task), feedback_callback=lambda m: feedback.append(m.feedback)), 20.0)
    assert handle.accepted
    assert wait_until(lambda: any(f.phase == PlanLift.Feedback.SOLVING for f in feedback), 60.0), \
        [(f.phase, f.iteration) for f in feedback]
    return handle, feedback


def test_cancel_mid_solve_returns_within_half_a_second(client, core):
    with _unending_solves(client):
        handle, feedback = _start_long_goal(client, task_msg(*TASK_A))
        time.sleep(0.3)
        t0 = time.monotonic()
        cancel = client.wait(handle.cancel_goal_async(), 5.0)
        res = client.wait(handle.get_result_async(), 5.0)
        latency = time.monotonic() - t0
    print(f'\ncancel latency (request -> CANCELED result): {latency * 1e3:.0f} ms')
    assert len(cancel.goals_canceling) == 1
    assert res.status == GoalStatus.STATUS_CANCELED
    assert res.result.error_code == R.CANCELED, res.result.error_string
    assert latency < 0.5, f'cancel took {latency:.3f} s'
    # The node keeps serving: the next goal is planned normally.
    res, _ = plan(client, task_msg(*TASK_A))
    assert_matches_core(res.result.prediction, core(TASK_A))


def test_cancel_of_a_queued_goal_returns_at_once_and_the_solving_goal_goes_on(client):
    """A goal waiting behind a solving one holds no thread in the planner: its cancel callback answers it."""
    with _unending_solves(client):
        handle, feedback = _start_long_goal(client, task_msg(*TASK_A))
        queued_feedback = []
        queued = client.wait(client.action.send_goal_async(
            PlanLift.Goal(task=task_msg(*TASK_B)), feedback_callback=lambda m: queued_feedback.append(m.feedback)),
            20.0)
        assert queued.accepted
        assert wait_until(lambda: len(queued_feedback) >= 2, 5.0), queued_feedback  # at once, then every 0.5 s
        assert {f.phase for f in queued_feedback} == {PlanLift.Feedback.QUEUED}
        t0 = time.monotonic()
        client.wait(queued.cancel_goal_async(), 5.0)
        res = client.wait(queued.get_result_async(), 5.0)
        latency = time.monotonic() - t0
        n = len(feedback)
        assert wait_until(lambda: len(feedback) > n, 5.0), 'the solving goal stopped'
        client.wait(handle.cancel_goal_async(), 5.0)
        first = client.wait(handle.get_result_async(), 5.0)
    print(f'\nqueued goal cancel latency (request -> CANCELED result): {latency * 1e3:.0f} ms')
    assert res.status == GoalStatus.STATUS_CANCELED
    assert res.result.error_code == R.CANCELED and res.result.error_string == 'canceled while queued'
    assert latency < 0.5, f'cancel took {latency:.3f} s'
    assert first.status == GoalStatus.STATUS_CANCELED and first.result.error_code == R.CANCELED


def _client_process(load, waist, knee, env, at):
    from ros_helpers import REPO
    return subprocess.Popen([sys.executable, str(REPO / 'tests' / 'ros' / 'nodes' / 'plan_lift_client.py'),
                             '--load', str(load), '--waist', str(waist), '--knee', str(knee), '--planner', PLANNER,
                             '--at', str(at)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_two_clients_at_once_get_their_own_answers(core, client, ros_domain_id):
    env = node_environment(ros_domain_id)
    at = time.time() + 8.0  # both send their goal at this moment (after their start-up and discovery)
    procs = {TASK_B: _client_process(*TASK_B, env, at), TASK_C: _client_process(*TASK_C, env, at)}
    outs = {}
    for key, p in procs.items():
        out, err = p.communicate(timeout=150)
        assert p.returncode == 0, err[-3000:]
        outs[key] = json.loads(out.strip().splitlines()[-1])
    queued = 0
    for key, out in outs.items():
        pred = core(key)
        assert out['accepted'] and out['error_code'] == expected_code(pred), out.get('error_string')
        assert out['load_mass'] == key[0]
        np.testing.assert_allclose(out['q'], pred.trajectory.q, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(out['tau'], pred.trajectory.tau, rtol=1e-6, atol=1e-6)
        phases = {ph for ph, _ in out['feedback']}
        assert PlanLift.Feedback.SOLVING in phases
        queued += PlanLift.Feedback.QUEUED in phases
    assert queued >= 1, 'one of two simultaneous goals must have waited for the other'
    # the two tasks really differ
    assert not np.allclose(outs[TASK_B]['tau'], outs[TASK_C]['tau'])


def test_with_no_queue_a_second_goal_is_rejected_and_the_service_is_busy(client):
    with _unending_solves(client, max_queued_goals=0):
        handle, _ = _start_long_goal(client, task_msg(*TASK_A))
        second = client.wait(client.action.send_goal_async(PlanLift.Goal(task=task_msg(*TASK_B))), 10.0)
        assert not second.accepted
        resp = client.wait(client.service.call_async(PredictLift.Request(task=task_msg(*TASK_B))), 10.0)
        assert resp.error_code == PredictLift.Response.BUSY and 'does not queue' in resp.error_string
        client.wait(handle.cancel_goal_async(), 5.0)
        assert client.wait(handle.get_result_async(), 5.0).result.error_code == R.CANCELED


INVALID = {
    'nan load': (dict(load_mass=float('nan')), 'LiftTask.load_mass'),
    'negative load': (dict(load_mass=-5.0), 'LiftTask.load_mass'),
    'unreachable start': (dict(use_default_load_start=False, load_start=Point(x=2.0, y=0.0, z=0.5)),
                          'LiftTask.load_start'),
    'profile sizes': (dict(assist_mode=LiftTask.PROFILE, assist_profile_times=[0.0, 0.5, 1.0],
                           waist_assist_profile=[10.0, 20.0], knee_assist_profile=[0.0, 5.0, 0.0]),
                      'LiftTask.waist_assist_profile'),
    'weight sizes': (dict(joint_weight_names=['lumbar_flexion'], joint_weights=[1.0, 2.0]),
                     'LiftTask.joint_weights'),
    'weights per dof': (dict(joint_weights=[1.0] * 54), 'LiftTask.joint_weights'),
    'unknown mode': (dict(assist_mode=7), 'LiftTask.assist_mode'),
    'nan duration': (dict(lift_duration=float('nan')), 'LiftTask.lift_duration'),
    'box too narrow': (dict(box_width=0.1), 'LiftTask.box_width'),
    'box too tall': (dict(box_height=0.9), 'LiftTask.box_height'),
    'negative joint-limit weight': (dict(joint_limit_weight=-1.0), 'LiftTask.joint_limit_weight'),
    'unknown symmetry': (dict(symmetry=7), 'LiftTask.symmetry'),
    'stature out of range': (dict(subject_stature=10.0), 'LiftTask.subject_stature'),
    'subject mass out of range': (dict(subject_mass=1000.0), 'LiftTask.subject_mass'),
    'symmetry on, off-centre load': (dict(symmetry=LiftTask.SYMMETRY_ON, use_default_load_start=False,
                                          load_start=Point(x=0.35, y=0.05, z=0.5)), 'LiftTask.symmetry'),
}


@pytest.mark.parametrize('case', list(INVALID))
def test_invalid_goal_is_rejected_with_code_and_message(client, case):
    fields, named = INVALID[case]
    t0 = time.monotonic()
    res, _ = plan(client, LiftTask(**fields), timeout=30.0)
    assert res.status == GoalStatus.STATUS_ABORTED
    assert res.result.error_code == R.INVALID_TASK
    assert res.result.error_string.startswith(named), res.result.error_string
    assert f'LiftTask.{res.result.error_field}' == named
    assert time.monotonic() - t0 < 10.0


def test_invalid_service_request_is_rejected(client):
    resp = client.wait(client.service.call_async(PredictLift.Request(task=LiftTask(load_mass=-1.0))), 10.0)
    assert resp.error_code == PredictLift.Response.INVALID_TASK and 'load_mass' in resp.error_string
    assert resp.error_field == 'load_mass'


def test_valid_goal_after_invalid_ones_is_planned_normally(client, core):
    res, _ = plan(client, task_msg(*TASK_A))
    assert_matches_core(res.result.prediction, core(TASK_A))
    assert res.result.error_field == ''


def test_maximum_solve_time_gives_timed_out_with_the_last_iterate(client):
    with _unending_solves(client, max_solve_time=1.0):
        res, feedback = plan(client, task_msg(*TASK_A))
    r = res.result
    assert res.status == GoalStatus.STATUS_ABORTED and r.error_code == R.TIMED_OUT, r.error_string
    assert 'maximum solve time' in r.error_string and not r.prediction.success
    assert len(r.prediction.trajectory.points) == 5 and r.prediction.iterations >= 1
    assert r.prediction.solve_time < 5.0


def test_parameters_come_from_the_config_file_and_have_ranges(client):
    p = client.get_parameters(PLANNER, ['problem.n_control', 'problem.n_times', 'prebuild', 'frame_id'])
    assert p == {'problem.n_control': 6, 'problem.n_times': 5, 'prebuild': True, 'frame_id': 'world'}
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    pc = AsyncParameterClient(client.node, PLANNER)
    for name, value in (('problem.n_times', 1), ('solver.max_iter', 0), ('max_solve_time', -1.0),
                        ('solver.name', 'simplex'), ('problem.hessian', 'bfgs')):
        result = client.wait(pc.set_parameters([Parameter(name, value=value)]), 10.0)
        assert not result.results[0].successful, name
    desc = client.wait(pc.describe_parameters(['problem.n_times', 'max_solve_time']), 10.0).descriptors
    assert (desc[0].integer_range[0].from_value, desc[0].integer_range[0].to_value) == (3, 201)
    assert desc[1].floating_point_range[0].from_value > 0 and desc[1].description


def test_planner_exits_cleanly_on_sigint_canceling_a_running_service_solve(planner, client):
    plan(client, task_msg(*TASK_B))  # the start-up build is done: the service call is not answered BUSY
    # tolerances the solver cannot reach: the solve would run for max_solve_time (60 s) unless canceled
    client.set_parameters(PLANNER, {**UNREACHABLE, 'solver.max_iter': 100000, 'max_solve_time': 60.0})
    future = client.service.call_async(PredictLift.Request(task=task_msg(*TASK_A)))
    time.sleep(2.0)
    assert not future.done() and planner.alive(), planner.log()[-3000:]
    code = planner.stop(timeout=20.0)
    log = planner.log_path.read_text(errors='replace')
    assert code == 0, log[-3000:]
    assert 'shutting down: canceled 1 running solve(s)' in log, log[-3000:]


def test_goals_sent_during_the_prebuild_are_admitted_as_when_idle(tmp_path, ros_domain_id):
    """The start-up prebuild takes no goal's place: of four goals sent while it builds the problem, three are
    accepted (the first solves once the build is done, two wait) and the fourth is rejected, as when idle."""
    ns = '/plan_prebuild_' + uuid.uuid4().hex[:8]
    # a prebuild that lasts: the planner first compiles the subject's machine code with a compiler that answers
    # after 30 s (processes.slow_compiler); the goals arrive while it runs, and the planner's exit kills it
    proc = NodeProcess('exo_motion_predictor.ros.lift_planner_node',
                       ['-r', '__node:=lift_planner', '-r', f'__ns:={ns}', '--params-file',
                        str(CONFIG / 'lift_planner.yaml'), '-p', 'problem.compiled:=build'],
                       node_environment(ros_domain_id, **slow_compiler(tmp_path)),
                       tmp_path / 'lift_planner.log')
    client = Client('prebuild_admission_test')
    action = ActionClient(client.node, PlanLift, f'{ns}/lift_planner/plan_lift')
    try:
        assert wait_until_served(action), proc.log()[-3000:]
        futures = [action.send_goal_async(PlanLift.Goal(task=task_msg(10.0 + i, 20.0, 10.0))) for i in range(4)]
        handles = [client.wait(f, 20.0) for f in futures]
        assert 'prebuild: problem built' not in proc.log(), 'the prebuild finished too early for this test'
        assert sorted(h.accepted for h in handles) == [False, True, True, True], proc.log()[-3000:]
        for h in handles:
            if h.accepted:
                client.wait(h.cancel_goal_async(), 5.0)
                assert client.wait(h.get_result_async(), 5.0).result.error_code == R.CANCELED
    finally:
        action.destroy()
        proc.stop()
        client.close()
    assert gone(int((tmp_path / 'slow_cc.pid').read_text()), 5.0), "the planner's compiler outlived it"

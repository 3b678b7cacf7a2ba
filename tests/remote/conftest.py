"""Fixtures of the remote-access tests: the node suite (lift_planner + zenoh_bridge, started with
exo-suite) on this run's isolated ROS domain, a second bridge with authentication and access
control on, and Zenoh clients on loopback. Both bridges listen on free TCP ports of 127.0.0.1. The processes are module-scoped: they are
stopped before other test modules run (tests/ros starts its own /lift_planner on the same domain).

The planner runs a small grid (n_times=5, n_control=4) with solver.max_iter=MAX_ITER: a solve takes a
fraction of a second, long enough for several SOLVING feedback messages (the planner sends at most one per
20 ms), and stops at the iteration limit (SOLVER_FAILED, a prediction all the same), which is
deterministic, so remote and ROS answers can be compared number by number.
"""
import socket
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / 'ros2_ws' / 'src' / 'exo_motion_predictor' / 'config'
NAMESPACE = 'test'
MAX_ITER = 15  # below every remote task's iterations on this grid (18-30); 8 iterations were too few feedback messages
PLANNER_PARAMS = ['problem.n_times:=5', 'problem.n_control:=4', f'solver.max_iter:={MAX_ITER}',
                  'publish_unconverged:=true']

sys.path.insert(0, str(REPO / 'tests' / 'ros'))  # ros_helpers
from processes import Proc, check_ros_environment, node_environment  # noqa: E402


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.fixture(scope='session', autouse=True)
def _ros_environment_sourced():
    check_ros_environment()


@pytest.fixture(scope='module')
def suite_env(ros_domain_id):
    return node_environment(ros_domain_id)


def wait_for_planner(endpoint, proc, timeout=90.0, **auth):
    """Wait until the bridge at endpoint announces the planner (its liveliness token)."""
    from exo_motion_predictor.remote.client import RemotePlanner
    end = time.monotonic() + timeout
    last = None
    while time.monotonic() < end:
        assert proc.proc.poll() is None, 'process exited:\n' + proc.log()[-4000:]
        try:
            with RemotePlanner(endpoint, NAMESPACE, **auth) as rp:
                found = rp.planners(timeout=1.0)
                if found and found[0].get('ready'):
                    return found[0]
        except ConnectionError as exc:
            last = exc
        time.sleep(0.5)
    pytest.fail(f'no planner at {endpoint} within {timeout} s ({last})\n' + proc.log()[-4000:])


@pytest.fixture(scope='module')
def suite(tmp_path_factory, suite_env):
    """exo-suite with lift_planner and zenoh_bridge (no auth); yields the bridge's endpoint."""
    port = free_port()
    endpoint = f'tcp/127.0.0.1:{port}'
    cmd = [sys.executable, '-m', 'exo_motion_predictor.ros.suite', '--params-dir', str(CONFIG),
           '--nodes', 'lift_planner,zenoh_bridge']
    for item in PLANNER_PARAMS:
        cmd += ['-p', f'lift_planner:{item}']
    cmd += ['-p', f'zenoh_bridge:listen:={endpoint}', '-p', f'zenoh_bridge:namespace:={NAMESPACE}']
    proc = Proc(cmd, suite_env, tmp_path_factory.mktemp('suite') / 'exo-suite.log')
    try:
        wait_for_planner(endpoint, proc)
        proc.endpoint = endpoint
        yield proc
    finally:
        rc = proc.stop()
        print(f'\nexo-suite exit code {rc}')


@pytest.fixture(scope='module')
def auth_bridge(tmp_path_factory, suite_env, suite):
    """A second bridge of the same planner with the shipped example users file and ACL."""
    port = free_port()
    endpoint = f'tcp/127.0.0.1:{port}'
    cmd = [sys.executable, '-m', 'exo_motion_predictor.ros.zenoh_bridge_node', '--ros-args',
           '-r', '__node:=zenoh_bridge_auth',
           '-p', f'listen:={endpoint}', '-p', f'namespace:={NAMESPACE}',
           # relative paths: resolved against the package's config/ directory, as in zenoh_bridge.yaml
           '-p', 'users_file:=zenoh_auth/users.example.txt', '-p', 'acl_file:=zenoh_auth/acl.json5']
    proc = Proc(cmd, suite_env, tmp_path_factory.mktemp('auth_bridge') / 'zenoh_bridge_auth.log')
    try:
        wait_for_planner(endpoint, proc, user='planner', password='change-me-planner')
        proc.endpoint = endpoint
        yield proc
    finally:
        proc.stop()


@pytest.fixture(scope='module')
def ros_client(suite):
    from rclpy.action import ActionClient
    from exo_msgs.action import PlanLift
    from ros_helpers import Client, wait_until_served
    c = Client('remote_test_client')
    c.action = ActionClient(c.node, PlanLift, '/lift_planner/plan_lift')
    assert wait_until_served(c.action), 'no action server\n' + suite.log()[-3000:]
    yield c
    c.action.destroy()
    c.close()

"""The bridge's cache across a planner restart: a planner process and a bridge process of their own (not the
suite of test_remote_bridge), the planner stopped and started again with another grid while the bridge
runs. The cache is keyed by the planner instance and its configuration, so the restarted planner's
answer is computed, not the predecessor's; plans asked for while it starts are UNAVAILABLE, then answered."""
import sys
import time
import uuid

import pytest

from exo_motion_predictor.remote.client import RemoteError, RemotePlanner
from exo_motion_predictor.lift.result_codes import ResultCode
from processes import NodeProcess
from ros_helpers import CONFIG

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(240)]

TASK = {'load_mass': 12.0, 'waist_assist': 15.0, 'knee_assist': 5.0}
NS = '/restart_' + uuid.uuid4().hex[:8]
NAMESPACE = 'restart'


def _free_port():
    import socket
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _planner(tmp_path, env, n_times, tag):
    return NodeProcess('exo_motion_predictor.ros.lift_planner_node',
                       ['-r', '__node:=lift_planner', '-r', f'__ns:={NS}',
                        '--params-file', str(CONFIG / 'lift_planner.yaml'), '-p', f'problem.n_times:={n_times}',
                        '-p', 'problem.n_control:=4', '-p', 'solver.max_iter:=8', '-p', 'prebuild:=false'],
                       env, tmp_path / f'lift_planner_{tag}.log')


def _ready(endpoint):
    try:
        with RemotePlanner(endpoint, NAMESPACE) as rp:
            found = rp.planners(timeout=1.0)
            return bool(found and found[0].get('ready'))
    except ConnectionError:  # the bridge is not listening yet
        return False


def _wait_ready(endpoint, proc, timeout=90.0):
    end = time.monotonic() + timeout
    while not _ready(endpoint):
        assert proc.alive() and time.monotonic() < end, 'no planner at the bridge\n' + proc.log()[-3000:]
        time.sleep(0.3)


def test_a_restarted_planner_with_other_parameters_is_not_answered_from_the_cache(tmp_path, suite_env):
    endpoint = f'tcp/127.0.0.1:{_free_port()}'
    bridge = NodeProcess('exo_motion_predictor.ros.zenoh_bridge_node',
                         ['-r', '__node:=zenoh_bridge', '-r', f'__ns:={NS}', '-p', f'listen:={endpoint}',
                          '-p', f'namespace:={NAMESPACE}'], suite_env, tmp_path / 'zenoh_bridge.log')
    planner = _planner(tmp_path, suite_env, 5, 'first')
    try:
        _wait_ready(endpoint, bridge)
        with RemotePlanner(endpoint, NAMESPACE) as rp:
            first = rp.plan(TASK, timeout=120.0)
            again = rp.plan(TASK, timeout=30.0)
        assert not first.cached and len(first.prediction['time']) == 5
        assert again.cached and again.prediction == first.prediction

        assert planner.stop() == 0, planner.log()[-3000:]
        end = time.monotonic() + 30.0
        while _ready(endpoint):  # the bridge withdraws the token of the stopped planner
            assert time.monotonic() < end, 'the bridge still announces the stopped planner\n' + bridge.log()[-3000:]
            time.sleep(0.2)
        planner = _planner(tmp_path, suite_env, 4, 'second')
        with RemotePlanner(endpoint, NAMESPACE) as rp:
            # plans asked for while the planner starts: UNAVAILABLE until its action server is discovered, then
            # held for the bridge's SERVER_SETTLE and answered (a goal sent at once could lose its response)
            unavailable, end = 0, time.monotonic() + 90.0
            while True:
                try:
                    after = rp.plan(TASK, timeout=120.0)
                    break
                except RemoteError as e:
                    assert e.code == ResultCode.UNAVAILABLE and time.monotonic() < end, (e, planner.log()[-3000:])
                    unavailable += 1
                    time.sleep(0.05)
            repeated = rp.plan(TASK, timeout=30.0)
        print(f'\nplans asked for while the planner started: {unavailable} UNAVAILABLE, then answered')
        assert unavailable > 0
        assert not after.cached, 'the restarted planner was answered from its predecessor\'s cache'
        assert len(after.prediction['time']) == 4, len(after.prediction['time'])
        assert repeated.cached and repeated.prediction == after.prediction  # the new instance caches again
    finally:
        planner.stop()
        code = bridge.stop()
        print(f'\nbridge exit code {code}', file=sys.stderr)

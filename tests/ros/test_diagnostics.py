"""/diagnostics: each node of the suite (exo-suite with the three nodes, in a namespace of its own)
publishes a diagnostic_msgs/DiagnosticArray with its health, as ROS tools (rqt_runtime_monitor,
diagnostic_aggregator) read it."""
import socket
import sys
import uuid

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from processes import Proc, node_environment
from ros_helpers import CONFIG, Client, wait_until

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(180)]

KEYS = {
    'lift_planner': {'busy', 'solving', 'prebuilding', 'goals_waiting', 'max_queued_goals'},
    'exo_controller': {'state', 'reason', 'plan_available', 'plan_age', 'saturated', 'rate_limited',
                       'commands_sent'},
    'zenoh_bridge': {'connected_clients', 'connected_peers', 'connected_routers', 'plan_queries', 'planner_ready',
                     'pending', 'cache_entries', 'cache_hits'},
}


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_each_node_publishes_its_health_on_diagnostics(tmp_path, ros_domain_id):
    ns = '/diag_test_' + uuid.uuid4().hex[:8]
    endpoint = f'tcp/127.0.0.1:{_free_port()}'
    cmd = [sys.executable, '-m', 'exo_motion_predictor.ros.suite', '--params-dir', str(CONFIG), '--namespace', ns,
           '--nodes', 'lift_planner,exo_controller,zenoh_bridge', '-p', 'lift_planner:problem.n_times:=5',
           '-p', 'lift_planner:prebuild:=false', '-p', f'zenoh_bridge:listen:={endpoint}',
           '-p', 'zenoh_bridge:namespace:=diag']
    suite = Proc(cmd, node_environment(ros_domain_id), tmp_path / 'exo-suite.log')
    client = Client('diagnostics_test')
    latest = {}

    def on_array(msg):
        for st in msg.status:
            if st.name.startswith(ns + '/'):
                latest[st.name[len(ns) + 1:]] = (st, {kv.key: kv.value for kv in st.values})
    client.node.create_subscription(DiagnosticArray, '/diagnostics', on_array, 50)
    try:
        assert wait_until(lambda: set(KEYS) <= set(latest), 60.0), (sorted(latest), suite.log()[-3000:])
        assert wait_until(lambda: latest['zenoh_bridge'][1]['planner_ready'] == 'True', 20.0), latest['zenoh_bridge']
        for node, keys in KEYS.items():
            status, values = latest[node]
            assert keys <= set(values), (node, sorted(values))
            assert status.level == DiagnosticStatus.OK, (node, status.message)
            assert status.message
        assert latest['exo_controller'][1]['state'] == 'IDLE'
        assert latest['lift_planner'][1]['busy'] == 'False'
        assert float(latest['lift_planner'][1]['heap_in_use_mb']) > 0.0, latest['lift_planner']
        _bridge_counts_its_zenoh_clients(latest, endpoint)
    finally:
        client.close()
        assert suite.stop() == 0, suite.log()[-3000:]


def _bridge_counts_its_zenoh_clients(latest, endpoint):
    """connected_clients follows the Zenoh client sessions (two connect, one leaves); plan_queries counts
    their plan queries, bad ones included."""
    from exo_motion_predictor.remote.client import RemoteError, RemotePlanner

    def bridge(key):
        return int(latest['zenoh_bridge'][1][key])
    assert bridge('connected_clients') == 0 and bridge('plan_queries') == 0, latest['zenoh_bridge']
    clients = [RemotePlanner(endpoint, 'diag') for _ in range(2)]
    try:
        for rp in clients:
            with pytest.raises(RemoteError):
                rp.plan(payload=b'[1, 2]', timeout=10.0)  # BAD_REQUEST, answered at once
        assert wait_until(lambda: bridge('connected_clients') == 2 and bridge('plan_queries') == 2, 5.0), \
            latest['zenoh_bridge']
        clients.pop().close()
        assert wait_until(lambda: bridge('connected_clients') == 1, 5.0), latest['zenoh_bridge']
        assert bridge('plan_queries') == 2
    finally:
        for rp in clients:
            rp.close()

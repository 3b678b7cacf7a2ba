"""The lift planner's prediction player over real DDS (ros/prediction_player.py): a planner process on a small
grid (n_times=5, solver.max_iter=8: seconds per solve, unconverged, published all the same) and subscribers
and clients in this process. robot_description (latched), the joint states and markers of each prediction and
of ~/replay, replay refusals, record_dir (bags read back with the mcap library) and an unwritable record_dir.
"""
import math
import time
import uuid
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from mcap.reader import make_reader
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from exo_msgs.msg import LiftTask
from exo_msgs.srv import PredictLift, ReplayPrediction
from exo_motion_predictor.ros.node_common import LATCHED
from processes import NodeProcess, node_environment
from ros_helpers import CONFIG, Client, wait_until, wait_until_served

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]

NS = '/player_test_' + uuid.uuid4().hex[:8]
PLANNER = NS + '/lift_planner'
N_TIMES = 5
SMALL = ['-p', f'problem.n_times:={N_TIMES}', '-p', 'solver.max_iter:=8', '-p', 'publish_unconverged:=true',
         '-p', 'prebuild:=false']  # no prebuild: the service would answer BUSY meanwhile


@pytest.fixture(scope='module')
def record_dir(tmp_path_factory):
    return tmp_path_factory.mktemp('records')


@pytest.fixture(scope='module')
def planner(tmp_path_factory, ros_domain_id, record_dir):
    proc = NodeProcess('exo_motion_predictor.ros.lift_planner_node',
                       ['-r', '__node:=lift_planner', '-r', f'__ns:={NS}', '--params-file',
                        str(CONFIG / 'lift_planner.yaml'), *SMALL, '-p', f'record_dir:={record_dir}'],
                       node_environment(ros_domain_id), tmp_path_factory.mktemp('player') / 'lift_planner.log')
    yield proc
    proc.stop()


class Received:
    """Messages of a topic with their arrival order. The reader keeps 1000: a test process stalled for a tenth of
    a second under load must not drop what a 20x replay sends (the player's own depth of 10 is the writer's)."""

    def __init__(self, client, typ, topic, qos=1000):
        self.msgs = []
        client.node.create_subscription(typ, topic, self.msgs.append, qos)


@pytest.fixture(scope='module')
def client(planner):
    c = Client('player_test_client')
    c.predict = c.node.create_client(PredictLift, f'{PLANNER}/predict_lift')
    c.replay = c.node.create_client(ReplayPrediction, f'{PLANNER}/replay')
    assert wait_until_served(c.predict), 'no planner\n' + planner.log()
    assert wait_until_served(c.replay, timeout=10.0)
    c.joints = Received(c, JointState, f'{PLANNER}/predicted_joint_states')
    c.markers = Received(c, MarkerArray, f'{PLANNER}/markers')
    yield c
    c.close()


def replay(client, rate, loop=False):
    return client.wait(client.replay.call_async(ReplayPrediction.Request(rate=rate, loop=loop)), 10.0)


def predict(client, load=15.0):
    resp = client.wait(client.predict.call_async(PredictLift.Request(task=LiftTask(load_mass=load, waist_assist=20.0))),
                       120.0)
    assert resp.prediction.trajectory.points, resp.error_string
    return resp


def stamp_s(header):
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def test_replay_without_a_prediction_is_refused(client):
    resp = replay(client, 1.0)
    assert not resp.accepted and 'no prediction' in resp.message


def test_late_subscriber_gets_the_robot_description(client):
    from exo_motion_predictor.body.body_model import subject_model

    late = Client('player_late_subscriber')
    got = []
    try:
        late.node.create_subscription(String, f'{NS}/robot_description', got.append, LATCHED)
        assert wait_until(lambda: got, 15.0), 'no robot_description'
    finally:
        late.close()
    assert got[0].data == subject_model().to_urdf()


def test_a_prediction_plays_and_is_recorded(client, record_dir):
    from exo_motion_predictor.body.body_model import subject_model

    resp = predict(client)
    pred = resp.prediction
    assert 'not recorded' not in pred.status
    assert wait_until(lambda: len(client.joints.msgs) >= N_TIMES and len(client.markers.msgs) >= N_TIMES, 15.0)
    urdf_joints = {j.get('name') for j in ET.fromstring(subject_model().to_urdf()).iter('joint')}
    for k, (js, point) in enumerate(zip(client.joints.msgs, pred.trajectory.points)):
        assert list(js.name) == list(pred.trajectory.joint_names) and set(js.name) <= urdf_joints
        assert list(js.position) == list(point.positions) and js.header.frame_id == 'world'
    for arr, rg, lg in zip(client.markers.msgs, pred.right_grip, pred.left_grip):
        (box,) = [m for m in arr.markers if m.ns == 'box']
        mid = [(rg.x + lg.x) / 2, (rg.y + lg.y) / 2, (rg.z + lg.z) / 2]
        np.testing.assert_allclose([box.pose.position.x, box.pose.position.y, box.pose.position.z], mid, atol=1e-12)
        assert box.header.frame_id == 'world'
    (bag,) = list(record_dir.iterdir())
    (mcap_file,) = bag.glob('*.mcap')
    with open(mcap_file, 'rb') as fh:
        summary = make_reader(fh).get_summary()
    counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    assert counts == {f'{NS}/robot_description': 1, f'{PLANNER}/prediction': 1,
                      f'{PLANNER}/assist_torque_profile': 1, f'{PLANNER}/predicted_joint_states': N_TIMES,
                      f'{PLANNER}/markers': N_TIMES, '/tf': N_TIMES}
    client.prediction = pred


@pytest.mark.parametrize('rate', [0.0, -1.0, math.nan, math.inf, 1000.0])
def test_replay_refuses_a_bad_rate(client, rate):
    resp = replay(client, rate)
    assert not resp.accepted and 'rate must be within' in resp.message


def test_replay_at_half_speed(client):
    pred = client.prediction
    duration = pred.task.lift_duration
    del client.joints.msgs[:]
    resp = replay(client, 0.5)
    assert resp.accepted, resp.message
    assert f'{N_TIMES} knots' in resp.message
    assert wait_until(lambda: len(client.joints.msgs) >= N_TIMES, 15.0)
    got = client.joints.msgs[:N_TIMES]
    assert [list(js.position) for js in got] == [list(p.positions) for p in pred.trajectory.points]
    span = stamp_s(got[-1].header) - stamp_s(got[0].header)
    assert span == pytest.approx(duration / 0.5, rel=0.05)


def test_replay_loops_until_the_next_replay(client):
    points = [list(p.positions) for p in client.prediction.trajectory.points]
    del client.joints.msgs[:]
    resp = replay(client, 20.0, loop=True)
    assert resp.accepted and 'looping' in resp.message
    assert wait_until(lambda: len(client.joints.msgs) >= 3 * N_TIMES, 15.0)
    got = [list(js.position) for js in client.joints.msgs[:3 * N_TIMES]]
    assert got == points * 3  # the knots in order, pass after pass
    assert replay(client, 20.0).accepted  # a replay without loop ends the loop after one pass


def test_looping_replays_lose_no_knot(client):
    """Twenty looping replays at 20x: every replay's first three passes arrive whole and in order (a loss one
    time in ten would show)."""
    points = [list(p.positions) for p in client.prediction.trajectory.points]
    for attempt in range(20):
        assert replay(client, 20.0).accepted  # ends the previous loop after one pass
        time.sleep(0.3)  # that pass's messages arrive
        del client.joints.msgs[:]
        assert replay(client, 20.0, loop=True).accepted
        assert wait_until(lambda: len(client.joints.msgs) >= 3 * N_TIMES, 15.0), attempt
        got = [list(js.position) for js in client.joints.msgs[:3 * N_TIMES]]
        assert got == points * 3, attempt
    assert replay(client, 20.0).accepted


def test_unwritable_record_dir_is_reported_in_the_status(client, planner, record_dir):
    blocker = record_dir / 'a_file'
    blocker.write_text('not a folder')
    client.set_parameters(PLANNER, {'record_dir': str(blocker / 'bags')})
    try:
        statuses = [predict(client, load).prediction.status for load in (10.0, 12.0)]
    finally:
        client.set_parameters(PLANNER, {'record_dir': str(record_dir)})
    assert all('not recorded' in s for s in statuses), statuses
    assert planner.log().count('cannot record predictions') == 1, planner.log()[-3000:]

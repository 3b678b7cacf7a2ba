"""rosbag2 MCAP recordings of a prediction (recording.write_bag, written with rosbags), read back with an
independent reader: the ``mcap`` library with ``mcap-ros2-support``'s decoder, which knows the messages only
from the definitions embedded in the file."""
import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from exo_motion_predictor import recording
from exo_motion_predictor.body.body_model import subject_model

START_NS = 1_765_000_000_123_456_789
NODE = '/rec_test/lift_planner'
DESCRIPTION = '/rec_test/robot_description'  # in the node's namespace


@pytest.fixture(scope='module')
def prediction():
    """A converged lift on a small grid (5 knots; a few seconds)."""
    from exo_motion_predictor.lift.problem import ProblemOptions
    from exo_motion_predictor.lift.solve import SolverOptions, predict_lift
    from exo_motion_predictor.lift.tasks import Assist, LiftTask

    pred = predict_lift(LiftTask(assist=Assist(waist=20.0, knee=10.0)), ProblemOptions(n_control=4, n_times=5, threads=1),
                        SolverOptions(max_iter=300, max_time=1000.0, tol=1e-3, constraint_tol=1e-5))
    assert pred.success, pred.status
    return pred


@pytest.fixture(scope='module')
def bag(tmp_path_factory, prediction):
    """(bag directory, {topic: [(log_time, publish_time, schema, decoded message)]})."""
    path = recording.write_bag(tmp_path_factory.mktemp('rec') / 'lift', prediction, node=NODE, start_ns=START_NS)
    files = list(path.glob('*.mcap'))
    assert len(files) == 1
    by_topic = {}
    with open(files[0], 'rb') as fh:
        for schema, channel, msg, decoded in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            by_topic.setdefault(channel.topic, []).append((msg.log_time, msg.publish_time, schema, decoded))
    return path, by_topic


def test_topics_counts_and_embedded_definitions(bag, prediction):
    path, by_topic = bag
    n = len(prediction.trajectory.time)
    assert {t: len(v) for t, v in by_topic.items()} == {
        DESCRIPTION: 1, f'{NODE}/prediction': 1, f'{NODE}/assist_torque_profile': 1,
        f'{NODE}/predicted_joint_states': n, f'{NODE}/markers': n, '/tf': n}
    schemas = {t: v[0][2] for t, v in by_topic.items()}
    assert schemas[f'{NODE}/prediction'].name == 'exo_msgs/msg/Prediction'
    assert schemas[f'{NODE}/prediction'].encoding == 'ros2msg'
    assert b'MSG: exo_msgs/LiftTask' in schemas[f'{NODE}/prediction'].data  # the nested definition is embedded
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == 'mcap'
    assert meta['message_count'] == 3 + 3 * n
    latched = [t['topic_metadata'] for t in meta['topics_with_message_count']
               if t['topic_metadata']['name'] == DESCRIPTION]
    assert latched[0]['offered_qos_profiles'][0]['durability'] == 'transient_local'


def _first_header(msg):
    """The header of a message, or of the first marker / transform of an array."""
    for items in ('markers', 'transforms'):
        if hasattr(msg, items):
            return getattr(msg, items)[0].header
    return msg.header


def test_timestamps_are_monotone_over_the_lift(bag, prediction):
    _, by_topic = bag
    t = prediction.trajectory.time
    for topic in (f'{NODE}/predicted_joint_states', f'{NODE}/markers', '/tf'):
        log = np.array([m[0] for m in by_topic[topic]], dtype=np.int64)
        assert np.all(np.diff(log) > 0)
        np.testing.assert_allclose((log - START_NS) * 1e-9, t - t[0], atol=1e-9)
        headers = [_first_header(m[3]) for m in by_topic[topic]]
        assert [h.stamp.sec * 10**9 + h.stamp.nanosec for h in headers] == list(log)  # header stamps = log times
    for topic in (DESCRIPTION, f'{NODE}/prediction'):
        assert by_topic[topic][0][0] == START_NS


def test_joint_states_equal_the_trajectory_at_matching_times(bag, prediction):
    _, by_topic = bag
    t = prediction.trajectory
    urdf_joints = set(_urdf_joint_names(subject_model().to_urdf()))
    for log_time, _, _, js in by_topic[f'{NODE}/predicted_joint_states']:
        k = int(np.argmin(np.abs(t.time - t.time[0] - (log_time - START_NS) * 1e-9)))
        assert list(js.name) == prediction.dof_names
        assert set(js.name) <= urdf_joints
        assert js.header.frame_id == 'world'
        np.testing.assert_array_equal(np.asarray(js.position), t.q[k])
        np.testing.assert_array_equal(np.asarray(js.velocity), t.qd[k])
        np.testing.assert_array_equal(np.asarray(js.effort), t.tau[k])


def test_robot_description_and_prediction_decode(bag, prediction):
    _, by_topic = bag
    assert by_topic[DESCRIPTION][0][3].data == subject_model().to_urdf()
    msg = by_topic[f'{NODE}/prediction'][0][3]
    assert msg.status == prediction.status and msg.success
    q = np.array([list(p.positions) for p in msg.trajectory.points])
    np.testing.assert_array_equal(q, prediction.trajectory.q)
    assert msg.task.load_mass == prediction.task['load_mass'] and msg.task.waist_assist == 20.0
    profile = by_topic[f'{NODE}/assist_torque_profile'][0][3]
    assert list(profile.joint_names) == ['right_hip', 'left_hip', 'right_knee', 'left_knee']
    np.testing.assert_array_equal(np.array([list(p.effort) for p in profile.points]), prediction.trajectory.assist)


def _markers(msg):
    return {m.ns: m for m in msg.markers}


def test_box_marker_at_the_grips_and_zmp_inside_the_support_region(bag, prediction):
    _, by_topic = bag
    t = prediction.trajectory
    arrays = by_topic[f'{NODE}/markers']
    assert len(arrays) == len(t.time)
    for k, (_, _, _, arr) in enumerate(arrays):
        m = _markers(arr)
        assert {'box', 'zmp', 'support_region', 'grf_right', 'grf_left', 'com', 'exo_right_hip', 'exo_left_hip',
                'exo_right_knee', 'exo_left_knee'} == set(m)
        assert len({x.id for x in arr.markers}) == len(arr.markers)
        box = m['box'].pose.position
        np.testing.assert_allclose([box.x, box.y, box.z], (t.right_grip[k] + t.left_grip[k]) / 2, atol=1e-12)
        assert [m['box'].scale.x, m['box'].scale.y, m['box'].scale.z] == list(prediction.task['box_size'])
        poly = np.array([[p.x, p.y] for p in m['support_region'].points])
        assert np.allclose(poly[0], poly[-1]) and len(poly) == 5  # closed
        zmp = m['zmp'].pose.position
        assert zmp.z == 0.0 and all(p.z == 0.0 for p in m['support_region'].points)
        assert poly[:, 0].min() < zmp.x < poly[:, 0].max() and poly[:, 1].min() < zmp.y < poly[:, 1].max()
        for side, grf in (('right', t.grf_right[k]), ('left', t.grf_left[k])):
            a, b = m[f'grf_{side}'].points
            np.testing.assert_allclose([b.x - a.x, b.y - a.y, b.z - a.z], recording.GRF_SCALE * grf, atol=1e-12)
            assert a.z == 0.0
        for j, name in enumerate(('right_hip', 'left_hip', 'right_knee', 'left_knee')):
            a, b = m[f'exo_{name}'].points
            length = np.linalg.norm([b.x - a.x, b.y - a.y, b.z - a.z])
            assert length == pytest.approx(recording.MOMENT_SCALE * abs(t.assist[k, j]), abs=1e-12)
        com = m['com'].pose.position
        np.testing.assert_allclose([com.x, com.y, com.z], t.com[k], atol=1e-12)


def test_tf_chain_puts_the_hands_on_the_grips_and_the_exo_arrows_on_the_joints(bag, prediction):
    """Composing the bag's /tf from world down to each hand's link (and on to the grip point in that DOF's
    DH frame) gives the prediction's grip positions: the transforms are the model's kinematics. The exo
    moment arrows start at the origins of the hip and knee flexion links."""
    from scipy.spatial.transform import Rotation

    _, by_topic = bag
    model, t = subject_model(), prediction.trajectory
    for k, (_, _, _, tf) in enumerate(by_topic['/tf']):
        assert {x.header.frame_id for x in tf.transforms} | {x.child_frame_id for x in tf.transforms} == \
            {'world'} | {d.name + '_link' for d in model.dofs}
        edges = {}
        for x in tf.transforms:
            m = np.eye(4)
            r, p = x.transform.rotation, x.transform.translation
            m[:3, :3] = Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix()
            m[:3, 3] = [p.x, p.y, p.z]
            edges[x.child_frame_id] = (x.header.frame_id, m)
        def world_pose(link):
            pose = np.eye(4)
            while link != 'world':
                link, m = edges[link]
                pose = m @ pose
            return pose

        for segment, landmark, grip in (('right_hand', 'GRIP', t.right_grip[k]), ('left_hand', 'L_GRIP', t.left_grip[k])):
            dof = model.dofs[model.segment_dof(segment)]
            a = world_pose(dof.name + '_link') @ dof.dh_fixed()
            np.testing.assert_allclose(a[:3, :3] @ model.local_point(segment, landmark) + a[:3, 3], grip, atol=1e-9)
        markers = _markers(by_topic[f'{NODE}/markers'][k][3])
        for joint, dof_name in recording.ASSIST_DOF.items():
            start = markers[f'exo_{joint}'].points[0]
            np.testing.assert_allclose([start.x, start.y, start.z], world_pose(dof_name + '_link')[:3, 3], atol=1e-9)


def test_recording_needs_a_new_directory(bag, prediction):
    path, _ = bag
    with pytest.raises(FileExistsError):
        recording.write_bag(path, prediction, start_ns=START_NS)


def test_prediction_message_is_the_one_the_planner_publishes(prediction):
    """The bag's Prediction (built with the rosbags typestore) decodes, with rclpy, to exactly the message
    that ros.conversions.prediction_to_msg builds for the planner's topic (field by field; the float arrays with
    NaN equal to NaN: a start without a posture has a NaN objective)."""
    from builtin_interfaces.msg import Time
    from rclpy.serialization import deserialize_message

    from exo_motion_predictor.ros.conversions import prediction_to_msg
    from exo_msgs.msg import Prediction as PredictionMsg

    views = recording.PredictionViews(prediction)
    ours = deserialize_message(recording.serialize(views.prediction_message(START_NS)), PredictionMsg)
    theirs = prediction_to_msg(prediction, stamp=Time(sec=START_NS // 10**9, nanosec=START_NS % 10**9))
    for field in ours.get_fields_and_field_types():
        a, b = getattr(ours, field), getattr(theirs, field)
        if a != b:  # only NaN may tell them apart
            np.testing.assert_array_equal(np.asarray(a, float), np.asarray(b, float), err_msg=field)


def _urdf_joint_names(urdf):
    import xml.etree.ElementTree as ET

    return [j.get('name') for j in ET.fromstring(urdf).iter('joint')]


def _counts(bag_dir):
    (mcap_file,) = bag_dir.glob('*.mcap')
    with open(mcap_file, 'rb') as fh:
        summary = make_reader(fh).get_summary()
    return {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}


def test_cli_lift_records_a_bag(tmp_path, capsys):
    from exo_motion_predictor.cli import main

    bag_dir = tmp_path / 'lift_bag'
    rc = main(['lift', '--times', '3', '--control-points', '4', '--bag', str(bag_dir)])
    assert rc in (0, 1), capsys.readouterr().err  # 1: the solve did not converge, the bag is written all the same
    assert f'wrote {bag_dir}' in capsys.readouterr().out
    counts = _counts(bag_dir)
    assert counts['/lift_planner/predicted_joint_states'] == 3 and counts['/robot_description'] == 1


def test_cli_lift_refuses_an_existing_bag_folder_before_solving(tmp_path, capsys):
    from exo_motion_predictor.cli import main

    assert main(['lift', '--bag', str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert '--bag' in err and 'exists' in err


def test_sweep_bags_one_per_stored_case(tmp_path, small_study):
    """``exo-predict sweep --bags`` (cli._study_bags) on a copy of the session's small study."""
    import dataclasses
    import shutil

    from exo_motion_predictor.cli import _study_bags

    folder, result = small_study
    copy = tmp_path / 'study'
    shutil.copytree(folder, copy)
    result = dataclasses.replace(result, out_dir=copy)
    made = _study_bags(result, overwrite=False)
    cases = sorted(p.stem for p in (copy / 'cases').glob('*.json'))
    assert cases and sorted(p.name for p in made) == cases
    for p in made:
        assert _counts(p)['/lift_planner/markers'] == 3  # the study grid's 3 knots
    # resumed: nothing is recorded again unless the case was computed in this run
    assert _study_bags(dataclasses.replace(result, computed=[]), overwrite=False) == []
    again = _study_bags(dataclasses.replace(result, computed=[cases[0]]), overwrite=False)
    assert [p.name for p in again] == [cases[0]]

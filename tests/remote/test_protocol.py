"""The bridge's protocol without a running suite: the JSON task schema against the LiftTask message,
validation errors naming the field, the Zenoh configurations, and the safe defaults."""
import json
import math
from pathlib import Path

import pytest
import yaml

from exo_motion_predictor.remote import protocol as P
from exo_motion_predictor.remote import zenoh_config

CONFIG = Path(__file__).resolve().parents[2] / 'ros2_ws' / 'src' / 'exo_motion_predictor' / 'config'


def test_defaults_of_the_json_task_are_the_message_defaults():
    from exo_msgs.msg import LiftTask
    from exo_motion_predictor.ros.json_messages import task_json_from_msg, task_msg_from_json
    task = P.normalize_task({'load_mass': 15.0})
    assert task_msg_from_json(task) == LiftTask()
    assert task_json_from_msg(LiftTask()) == task
    assert list(task) == list(P.TASK_FIELDS) == list(LiftTask.get_fields_and_field_types())


def test_core_task_to_json_matches_the_message_conversion():
    from exo_motion_predictor.ros.conversions import task_to_msg
    from exo_motion_predictor.ros.json_messages import task_msg_from_json
    from exo_motion_predictor.lift.tasks import Assist, LiftTask
    task = LiftTask(load_mass=12.0, load_start=(0.3, 0.0, 0.4), duration=1.5,
                    assist=Assist(waist=40.0, knee=10.0, mode='spring', waist_neutral=0.2),
                    joint_weights={'lumbar_flexion': 2.0}, objective='normalized',
                    box_size=(0.35, 0.28, 0.3), joint_limit_weight=0.0, symmetry='off')
    j = P.task_to_json(task)
    assert task_msg_from_json(j) == task_to_msg(task)
    assert (j['box_depth'], j['box_width'], j['box_height']) == (0.35, 0.28, 0.3)
    assert (j['joint_limit_weight'], j['symmetry']) == (0.0, P.SYMMETRY_NAMES.index('SYMMETRY_OFF'))


def test_json_task_round_trips_through_the_message_and_the_core():
    from exo_motion_predictor.ros.conversions import task_from_msg
    from exo_motion_predictor.ros.json_messages import task_json_from_msg, task_msg_from_json
    j = P.normalize_task({'load_mass': 8.0, 'grip_width': 0.4, 'box_depth': 0.2, 'box_width': 0.32,
                          'box_height': 0.12, 'joint_limit_weight': 125.5, 'symmetry': 'on', 'technique': 'squat',
                          'chapter_model': True})
    assert j['symmetry'] == 1 and j['technique'] == 1
    core = task_from_msg(task_msg_from_json(j))
    assert (core.box_size, core.joint_limit_weight, core.symmetry) == ((0.2, 0.32, 0.12), 125.5, 'on')
    assert core.technique == 'squat' and core.human_model is False
    assert P.task_to_json(core) == j == task_json_from_msg(task_msg_from_json(j))


def test_names_points_and_flags():
    t = P.normalize_task({'load_mass': 10, 'assist_mode': 'spring', 'objective': 'NORMALIZED',
                          'load_start': [0.3, 0.0, 0.45]})
    assert t['assist_mode'] == 1 and t['objective'] == 1 and isinstance(t['load_mass'], float)
    assert t['symmetry'] == 0 and t['box_width'] == 0.26 and t['joint_limit_weight'] == 2500.0
    for spelled, value in (('SYMMETRY_ON', 1), ('symmetry_off', 2), ('off', 2), (' Auto ', 0), (1, 1)):
        assert P.normalize_task({'load_mass': 10, 'symmetry': spelled})['symmetry'] == value, spelled
    assert t['technique'] == 0
    for spelled, value in (('TECHNIQUE_SQUAT', 1), ('stoop', 2), ('Free', 0), (2, 2)):
        assert P.normalize_task({'load_mass': 10, 'technique': spelled})['technique'] == value, spelled
    assert t['use_default_load_start'] is False and t['load_start'] == {'x': 0.3, 'y': 0.0, 'z': 0.45}
    assert t['use_default_load_end'] is True
    # the same task spelled differently has the same cache key
    same = P.normalize_task({'objective': 1, 'load_start': {'z': 0.45, 'y': 0, 'x': 0.3}, 'assist_mode': 1,
                             'load_mass': 10.0, 'use_default_load_end': True})
    assert P.canonical_key(t) == P.canonical_key(same)


@pytest.mark.parametrize('payload, code, field', [
    (b'{"load_mass": 15', 'BAD_REQUEST', None),
    (b'"just a string"', 'BAD_REQUEST', None),
    (b'{"load_mass": "15"}', 'INVALID_TASK', 'load_mass'),
    (b'{"load_mass": true}', 'INVALID_TASK', 'load_mass'),
    (b'{"waist_assist": 20}', 'INVALID_TASK', 'load_mass'),
    (b'{"load_mass": NaN}', 'INVALID_TASK', 'load_mass'),
    (b'{"load_mass": 1e999}', 'INVALID_TASK', 'load_mass'),
    (b'{"load_mass": 5, "knee_assist": -Infinity}', 'INVALID_TASK', 'knee_assist'),
    (b'{"load_mass": 5, "load_end": {"x": 0.3, "y": 0.0}}', 'INVALID_TASK', 'load_end.z'),
    (b'{"load_mass": 5, "use_default_load_start": false}', 'INVALID_TASK', 'load_start'),
    (b'{"load_mass": 5, "assist_profile_times": [0, "1"]}', 'INVALID_TASK', 'assist_profile_times[1]'),
    (b'{"load_mass": 5, "assist_mode": 3}', 'INVALID_TASK', 'assist_mode'),
    (b'{"load_mass": 5, "mass": 70}', 'INVALID_TASK', 'mass'),
    (b'{"load_mass": 5, "symmetry": 7}', 'INVALID_TASK', 'symmetry'),
    (b'{"load_mass": 5, "symmetry": "sideways"}', 'INVALID_TASK', 'symmetry'),
    (b'{"load_mass": 5, "symmetry": true}', 'INVALID_TASK', 'symmetry'),
    (b'{"load_mass": 5, "technique": "kneel"}', 'INVALID_TASK', 'technique'),
    (b'{"load_mass": 5, "technique": 3}', 'INVALID_TASK', 'technique'),
    (b'{"load_mass": 5, "chapter_model": 1}', 'INVALID_TASK', 'chapter_model'),
    (b'{"load_mass": 5, "box_width": "wide"}', 'INVALID_TASK', 'box_width'),
    (b'{"load_mass": 5, "box_height": NaN}', 'INVALID_TASK', 'box_height'),
    (b'{"load_mass": 5, "joint_limit_weight": null}', 'INVALID_TASK', 'joint_limit_weight'),
    (b'{"load_mass": 5, "box_size": [0.2, 0.2, 0.2]}', 'INVALID_TASK', 'box_size'),
    (b'', 'BAD_REQUEST', None),
])
def test_validation_errors_name_the_field(payload, code, field):
    with pytest.raises(P.RequestError) as e:
        P.parse_task(payload)
    assert (e.value.code, e.value.field) == (code, field), e.value.message
    d = json.loads(P.error_payload(e.value.code, e.value.message, e.value.field, 'r1'))
    assert d == {'code': code, 'field': field, 'message': e.value.message, 'request_id': 'r1'}


def test_payload_limit():
    big = b'{"load_mass": 15, "joint_weight_names": [' + b'"a",' * 300_000 + b'"b"]}'
    assert len(big) > P.DEFAULT_MAX_PAYLOAD
    with pytest.raises(P.RequestError) as e:
        P.parse_task(big)
    assert e.value.code == 'PAYLOAD_TOO_LARGE'


def test_replies_are_strict_json():
    assert json.loads(P.dumps({'a': [1.0, math.nan, math.inf]})) == {'a': [1.0, None, None]}


def test_json_schema_lists_every_field():
    schema = P.task_json_schema()
    assert set(schema['properties']) == set(P.TASK_FIELDS) and schema['required'] == ['load_mass']
    assert schema['properties']['grip_width']['default'] == 0.30
    props = schema['properties']
    assert [props[n]['default'] for n in ('box_depth', 'box_width', 'box_height')] == [0.25, 0.26, 0.20]
    assert props['joint_limit_weight']['default'] == 2500.0 and props['joint_limit_weight']['type'] == 'number'
    assert props['symmetry']['default'] == 0
    assert props['symmetry']['oneOf'][0] == {'type': 'integer', 'minimum': 0, 'maximum': 2}
    assert props['symmetry']['oneOf'][1]['enum'] == ['SYMMETRY_AUTO', 'SYMMETRY_ON', 'SYMMETRY_OFF', 'AUTO', 'ON',
                                                     'OFF']
    for name in ('box_depth', 'box_width', 'box_height', 'joint_limit_weight', 'symmetry'):
        assert props[name]['description'], name


def test_schema_defaults_and_units_are_those_of_the_message():
    from exo_msgs.msg import LiftTask
    msg = LiftTask()
    for name, (kind, default, desc) in P.TASK_FIELDS.items():
        if kind in ('number', 'enum') and default is not P.REQUIRED:
            assert getattr(msg, name) == default, name
        if kind == 'enum':
            names = P._ENUMS[name]
            assert [getattr(LiftTask, n) for n in names] == list(range(len(names))), name
    assert P.SYMMETRY_NAMES == ('SYMMETRY_AUTO', 'SYMMETRY_ON', 'SYMMETRY_OFF')


@pytest.mark.parametrize('fields, field', [
    ({'box_width': 0.1}, 'box_width'),           # too narrow for the 0.30 m grip width (handles 5 cm at most)
    ({'box_width': 0.35}, 'box_width'),          # wider than the grip width
    ({'box_depth': 0.01}, 'box_depth'),
    ({'box_height': 0.9}, 'box_height'),
    ({'joint_limit_weight': -1.0}, 'joint_limit_weight'),
])
def test_range_errors_of_the_planner_name_the_field(fields, field):
    # What the bridge does with a JSON task: the message, then the planner's conversion, whose error
    # string names the field the error reply carries.
    from exo_motion_predictor.ros.conversions import task_from_msg
    from exo_motion_predictor.ros.json_messages import task_msg_from_json
    from exo_motion_predictor.lift.tasks import TaskError
    with pytest.raises(TaskError) as e:
        task_from_msg(task_msg_from_json(P.normalize_task({'load_mass': 5, **fields})))
    assert e.value.field == field, e.value


def test_defaults_are_safe_loopback_without_exposed_credentials():
    from exo_motion_predictor.ros.zenoh_bridge_node import SCHEMA
    params = yaml.safe_load((CONFIG / 'zenoh_bridge.yaml').read_text())['/**/zenoh_bridge']['ros__parameters']
    for spec in SCHEMA.parameters:
        assert params[spec.name] == spec.default and spec.read_only, spec.name   # the file states the defaults
    assert params['listen'] == zenoh_config.DEFAULT_ENDPOINT == 'tcp/127.0.0.1:7447'
    assert params['users_file'] == '' and params['acl_file'] == ''
    cfg = zenoh_config.bridge_config()
    assert json.loads(cfg.get_json('listen/endpoints')) == ['tcp/127.0.0.1:7447']
    assert json.loads(cfg.get_json('scouting/multicast/enabled')) is False


def test_bridge_config_with_the_shipped_auth_files():
    cfg = zenoh_config.bridge_config(listen='tcp/0.0.0.0:7447',
                                     users_file=str(CONFIG / 'zenoh_auth' / 'users.example.txt'),
                                     acl_file=str(CONFIG / 'zenoh_auth' / 'acl.json5'))
    acl = json.loads(cfg.get_json('access_control'))
    assert acl['enabled'] is True and acl['default_permission'] == 'deny'
    assert {s['id'] for s in acl['subjects']} == {'planners', 'observers'}
    assert json.loads(cfg.get_json('transport/auth/usrpwd/dictionary_file')).endswith('users.example.txt')
    with pytest.raises(OSError):
        zenoh_config.bridge_config(users_file='/nonexistent/users.txt')


def test_the_protocol_is_pure_python_and_the_configs_import_zenoh_only_to_build_one():
    """protocol.py (keys, schema, payloads) imports no zenoh; zenoh_config.py reads its defaults without it."""
    import subprocess
    import sys
    code = ('import sys; from exo_motion_predictor.remote import protocol, zenoh_config; '
            'assert zenoh_config.DEFAULT_ENDPOINT; print("zenoh" in sys.modules)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == 'False'

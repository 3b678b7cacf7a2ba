"""The interface package exo_msgs: it builds with colcon, its types import in
rclpy with the agreed fields and constants, and every field names its unit."""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
EXO_MSGS_SRC = REPO / 'ros2_ws' / 'src' / 'exo_msgs'
INTERFACE_FILES = ['msg/AssistControllerState.msg', 'msg/LiftTask.msg', 'msg/Prediction.msg',
                   'srv/PredictLift.srv', 'srv/ReplanLift.srv', 'action/PlanLift.action']

LIFT_TASK_FIELDS = {
    'load_mass': 'double',
    'use_default_load_start': 'boolean',
    'load_start': 'geometry_msgs/Point',
    'use_default_load_end': 'boolean',
    'load_end': 'geometry_msgs/Point',
    'grip_width': 'double',
    'box_depth': 'double',
    'box_width': 'double',
    'box_height': 'double',
    'lift_duration': 'double',
    'assist_mode': 'uint8',
    'waist_assist': 'double',
    'knee_assist': 'double',
    'waist_neutral': 'double',
    'knee_neutral': 'double',
    'assist_profile_times': 'sequence<double>',
    'waist_assist_profile': 'sequence<double>',
    'knee_assist_profile': 'sequence<double>',
    'subject_stature': 'double',
    'subject_mass': 'double',
    'objective': 'uint8',
    'joint_limit_weight': 'double',
    'joint_weight_names': 'sequence<string>',
    'joint_weights': 'sequence<double>',
    'symmetry': 'uint8',
    'technique': 'uint8',
    'chapter_model': 'boolean',
}
PREDICTION_FIELDS = {
    'header': 'std_msgs/Header',
    'task': 'exo_msgs/LiftTask',
    'trajectory': 'trajectory_msgs/JointTrajectory',
    'assist_profile': 'trajectory_msgs/JointTrajectory',
    'grf_right': 'sequence<geometry_msgs/Vector3>',
    'grf_left': 'sequence<geometry_msgs/Vector3>',
    'zmp': 'sequence<geometry_msgs/Point>',
    'com': 'sequence<geometry_msgs/Point>',
    'right_grip': 'sequence<geometry_msgs/Point>',
    'left_grip': 'sequence<geometry_msgs/Point>',
    'objective': 'uint8',
    'effort_objective': 'double',
    'normalized_objective': 'double',
    'status': 'string',
    'success': 'boolean',
    'iterations': 'int32',
    'solve_time': 'double',
    'build_time': 'double',
    'max_constraint_violation': 'double',
    'most_violated_constraints': 'sequence<string>',
    'most_violated_amounts': 'sequence<double>',
    'n_variables': 'int32',
    'n_constraints': 'int32',
    'gate_names': 'sequence<string>',
    'gate_passed': 'sequence<boolean>',
    'gate_values': 'sequence<double>',
    'gate_thresholds': 'sequence<double>',
    'gate_margins': 'sequence<double>',
    'start': 'string',
    'start_names': 'sequence<string>',
    'start_objectives': 'sequence<double>',
}
CONTROLLER_STATE_FIELDS = {
    'header': 'std_msgs/Header', 'state': 'uint8', 'reason': 'string', 'plan_available': 'boolean',
    'plan_age': 'double', 'plan_duration': 'double', 'playback_time': 'double',
    'joint_names': 'sequence<string>', 'desired': 'sequence<double>', 'command': 'sequence<double>',
    'saturated': 'boolean', 'rate_limited': 'boolean', 'commands_sent': 'uint64',
    'mode': 'string', 'path_distance': 'double', 'replans_requested': 'uint32', 'replans_used': 'uint32',
    'replans_late': 'uint32', 'replans_failed': 'uint32', 'replan_plan_time': 'double', 'replan_phase_rate': 'double',
    'replan_latency': 'double',
}
RESULT_FIELDS = {'prediction': 'exo_msgs/Prediction', 'error_code': 'int8', 'error_string': 'string',
                 'error_field': 'string'}
ERROR_CODES = {'SUCCESS': 0, 'INVALID_TASK': 1, 'SOLVER_FAILED': 2, 'BUSY': 3,
               'CANCELED': 4, 'INTERNAL': 5, 'TIMED_OUT': 6}


def test_package_xml_is_an_interface_package():
    from catkin_pkg.package import parse_package
    pkg = parse_package(str(EXO_MSGS_SRC / 'package.xml'))  # validates, as colcon does
    assert pkg.package_format == 3
    assert pkg.name == 'exo_msgs'
    assert pkg.get_build_type() == 'ament_cmake'
    assert 'rosidl_interface_packages' in [g.name for g in pkg.member_of_groups]
    assert 'rosidl_default_generators' in [d.name for d in pkg.buildtool_depends]


def test_workspace_install_registers_the_interfaces():
    from ament_index_python.packages import get_package_share_directory
    from ament_index_python.resources import get_resource
    content, prefix = get_resource('rosidl_interfaces', 'exo_msgs')
    assert Path(prefix).resolve() == (REPO / 'ros2_ws' / 'install' / 'exo_msgs').resolve()
    listed = set(content.split())
    for f in INTERFACE_FILES:
        assert f in listed and f.rsplit('.', 1)[0] + '.idl' in listed
    share = Path(get_package_share_directory('exo_msgs'))
    assert (share / 'msg' / 'LiftTask.idl').is_file()


def test_types_import_with_agreed_fields_and_constants():
    from exo_msgs.action import PlanLift
    from exo_msgs.msg import AssistControllerState, LiftTask, Prediction
    from exo_msgs.srv import PredictLift, ReplanLift
    assert LiftTask.get_fields_and_field_types() == LIFT_TASK_FIELDS
    assert Prediction.get_fields_and_field_types() == PREDICTION_FIELDS
    assert AssistControllerState.get_fields_and_field_types() == CONTROLLER_STATE_FIELDS
    assert (LiftTask.CONSTANT, LiftTask.SPRING, LiftTask.PROFILE) == (0, 1, 2)
    assert (LiftTask.EFFORT, LiftTask.NORMALIZED) == (0, 1)
    assert (LiftTask.SYMMETRY_AUTO, LiftTask.SYMMETRY_ON, LiftTask.SYMMETRY_OFF) == (0, 1, 2)
    assert (LiftTask.TECHNIQUE_FREE, LiftTask.TECHNIQUE_SQUAT, LiftTask.TECHNIQUE_STOOP) == (0, 1, 2)
    s = AssistControllerState
    assert (s.IDLE, s.PLAYING, s.FINISHED, s.FAULT) == (0, 1, 2, 3)
    assert PredictLift.Request.get_fields_and_field_types() == {'task': 'exo_msgs/LiftTask'}
    assert PredictLift.Response.get_fields_and_field_types() == RESULT_FIELDS
    assert ReplanLift.Request.get_fields_and_field_types() == {
        'plan_stamp': 'builtin_interfaces/Time', 'plan_time': 'double', 'phase_rate': 'double',
        'joint_names': 'sequence<string>', 'positions': 'sequence<double>', 'velocities': 'sequence<double>'}
    assert ReplanLift.Response.get_fields_and_field_types() == RESULT_FIELDS
    assert PlanLift.Goal.get_fields_and_field_types() == {'task': 'exo_msgs/LiftTask'}
    assert PlanLift.Result.get_fields_and_field_types() == RESULT_FIELDS
    assert PlanLift.Feedback.get_fields_and_field_types() == {
        'phase': 'uint8', 'iteration': 'int32', 'objective': 'double', 'constraint_violation': 'double',
        'elapsed': 'double'}
    fb = PlanLift.Feedback
    assert (fb.QUEUED, fb.BUILDING, fb.SOLVING) == (0, 1, 2)
    for cls in (PredictLift.Response, ReplanLift.Response, PlanLift.Result):
        assert {k: getattr(cls, k) for k in ERROR_CODES} == ERROR_CODES
    # The one enum of result codes (planner, bridge, remote client) has the messages' values.
    from exo_motion_predictor.lift.result_codes import ResultCode
    assert {c.name: c.ros for c in ResultCode if c.ros is not None} == ERROR_CODES
    assert [c for c in ResultCode if c.has_prediction] == ['SUCCESS', 'SOLVER_FAILED', 'TIMED_OUT']
    assert ResultCode.of_ros(PlanLift.Result.TIMED_OUT) is ResultCode.TIMED_OUT and ResultCode.of_ros(99) == 'INTERNAL'
    # A default-constructed task is the core's default task (message defaults = task_defaults.csv).
    from exo_motion_predictor.lift.tasks import LiftTask as CoreTask
    t, core = LiftTask(), CoreTask()
    assert (t.load_mass, t.grip_width, t.lift_duration) == (core.load_mass, core.grip_width, core.duration)
    assert (t.box_depth, t.box_width, t.box_height) == core.box_size
    assert t.joint_limit_weight == core.joint_limit_weight
    assert t.use_default_load_start and t.use_default_load_end and t.assist_mode == LiftTask.CONSTANT
    assert (t.objective, t.symmetry) == (LiftTask.EFFORT, LiftTask.SYMMETRY_AUTO)
    assert (core.objective, core.symmetry) == ('effort', 'auto')
    assert (t.technique, core.technique) == (LiftTask.TECHNIQUE_FREE, 'free')
    assert (t.chapter_model, core.human_model) == (False, True)
    # The action's generated service/message types exist too (as rclpy's ActionServer needs).
    assert PlanLift.Impl.SendGoalService and PlanLift.Impl.FeedbackMessage


@pytest.mark.parametrize('rel', INTERFACE_FILES)
def test_every_field_is_commented_with_a_unit(rel):
    bad = []
    for n, line in enumerate((EXO_MSGS_SRC / rel).read_text(encoding='utf-8').splitlines(), 1):
        code = line.split('#', 1)[0].strip()
        if not code or code == '---' or '=' in code:  # blank, separator, constant
            continue
        comment = line.split('#', 1)[1] if '#' in line else ''
        if not re.search(r'\[[^\]]+\]', comment):
            bad.append(f'{rel}:{n}: {line.strip()}')
    assert not bad, 'fields without a [unit] comment:\n' + '\n'.join(bad)


@pytest.mark.slow
@pytest.mark.timeout(420)
def test_exo_msgs_builds_from_source_with_colcon(tmp_path):
    """A fresh colcon build of exo_msgs (outside ros2_ws) yields importable types."""
    ws = tmp_path / 'ws'
    shutil.copytree(EXO_MSGS_SRC, ws / 'src' / 'exo_msgs')
    colcon = [sys.executable, '-c',
              'import sys; from colcon_core.command import main; '
              'sys.argv[0] = "colcon"; sys.exit(main())']
    env = os.environ.copy()
    build = subprocess.run(
        colcon + ['--log-base', str(ws / 'log'), 'build', '--base-paths', str(ws / 'src'),
                  '--build-base', str(ws / 'build'), '--install-base', str(ws / 'install'),
                  '--event-handlers', 'console_direct+',
                  '--cmake-args', '-DBUILD_TESTING=OFF', f'-DPython3_EXECUTABLE={sys.executable}'],
        cwd=ws, env=env, capture_output=True, text=True, timeout=400)
    assert build.returncode == 0, build.stdout[-4000:] + build.stderr[-4000:]
    check = subprocess.run(
        ['bash', '-c', f'source "{ws}/install/local_setup.bash" && "{sys.executable}" -c '
         '"import exo_msgs, exo_msgs.msg as m; print(exo_msgs.__file__); '
         'print(m.LiftTask(load_mass=2.0).load_mass)"'],
        env=env, capture_output=True, text=True, timeout=60)
    assert check.returncode == 0, check.stderr
    where, value = check.stdout.split()
    assert where.startswith(str(ws / 'install')), where
    assert value == '2.0'

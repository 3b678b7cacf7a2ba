"""Sample exo_msgs messages shared by the tests and the node processes they start."""
from geometry_msgs.msg import Point, Vector3
from trajectory_msgs.msg import JointTrajectoryPoint

from exo_msgs.msg import LiftTask, Prediction


def make_lift_task(seq=0):
    t = LiftTask()
    t.load_mass = 15.0
    t.hand_start = Point(x=0.45, y=0.0, z=0.10)
    t.hand_end = Point(x=0.35, y=0.0, z=1.05)
    t.lift_duration = 1.6
    t.assist_mode = LiftTask.PROFILE
    t.waist_assist = 20.0
    t.knee_assist = 12.5
    t.subject_stature = 1.78
    t.subject_mass = 80.0 + seq  # seq tells the messages of a stream apart
    t.joint_weights = [1.0, 0.5, 2.0]
    return t


def lift_task_to_dict(t):
    return {
        'load_mass': t.load_mass,
        'hand_start': [t.hand_start.x, t.hand_start.y, t.hand_start.z],
        'hand_end': [t.hand_end.x, t.hand_end.y, t.hand_end.z],
        'lift_duration': t.lift_duration,
        'assist_mode': t.assist_mode,
        'waist_assist': t.waist_assist,
        'knee_assist': t.knee_assist,
        'subject_stature': t.subject_stature,
        'subject_mass': t.subject_mass,
        'joint_weights': list(t.joint_weights),
    }


def make_prediction(n=4):
    p = Prediction()
    p.header.stamp.sec = 1700000000
    p.header.stamp.nanosec = 250
    p.header.frame_id = 'world'
    p.trajectory.joint_names = ['lumbar_flexion', 'knee_r', 'knee_l']
    for k in range(n):
        pt = JointTrajectoryPoint()
        pt.positions = [0.1 * k, -0.2 * k, -0.2 * k]
        pt.velocities = [0.5, -1.0, -1.0]
        pt.effort = [120.0 - k, 40.0 + k, 40.0 + k]
        pt.time_from_start.sec = 0
        pt.time_from_start.nanosec = int(k * 0.4e9)
        p.trajectory.points.append(pt)
    p.time = [0.4 * k for k in range(n)]
    p.waist_assist_torque = [5.0 * k for k in range(n)]
    p.knee_assist_torque = [2.5 * k for k in range(n)]
    p.grf_left = [Vector3(x=0.0, y=0.0, z=450.0 + k) for k in range(n)]
    p.grf_right = [Vector3(x=0.0, y=0.0, z=460.0 - k) for k in range(n)]
    p.zmp = [Point(x=0.05, y=0.0, z=0.0) for _ in range(n)]
    p.effort_objective = 1.25e4
    p.normalized_objective = 0.83
    p.solver_status = 'Solve_Succeeded'
    p.iterations = 57
    p.solve_time = 2.5
    p.max_constraint_violation = 1e-9
    return p

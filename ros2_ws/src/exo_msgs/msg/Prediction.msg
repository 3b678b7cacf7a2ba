# A predicted lifting motion: joint trajectory with joint torques, the assist
# torque profiles for the exoskeleton controller, ground reaction forces, ZMP
# and solver statistics. Units are SI; frames per REP 103 (inertial frame:
# x forward, y left, z up).

std_msgs/Header header                     # stamp: when the prediction was made [s, ns]; frame_id: inertial frame

# Joint trajectory: positions [rad] ([m] for prismatic joints), velocities [rad/s] ([m/s]),
# accelerations [rad/s²] ([m/s²]), effort = joint torque [N·m] ([N]), time_from_start [s].
trajectory_msgs/JointTrajectory trajectory # joint motion and torques at each knot [rad, rad/s, N·m, s]

float64[] time                             # knot times from the start of the lift [s]
float64[] waist_assist_torque              # exoskeleton waist assist torque at each knot [N·m]
float64[] knee_assist_torque               # exoskeleton knee assist torque at each knot [N·m]
geometry_msgs/Vector3[] grf_left           # ground reaction force on the left foot at each knot, inertial frame [N]
geometry_msgs/Vector3[] grf_right          # ground reaction force on the right foot at each knot, inertial frame [N]
geometry_msgs/Point[] zmp                  # zero-moment point at each knot, inertial frame [m]

float64 effort_objective                   # integral of the weighted squared joint torques [N²·m²·s]
float64 normalized_objective               # effort_objective divided by its reference torque scale squared [s]

string solver_status                       # solver return status, e.g. "Solve_Succeeded" [text]
int32 iterations                           # solver iterations [1]
float64 solve_time                         # wall-clock solve time [s]
float64 max_constraint_violation           # largest constraint violation at the solution [unit of that constraint]

# A predicted lift (exo_motion_predictor.lift.results.Prediction): the joint trajectory with joint
# torques, the exoskeleton assist torque profile, ground reaction forces, ZMP, objective values
# and solver statistics, at the knots of the optimiser's time grid.
# Units SI; frames per REP 103 (inertial frame: origin on the ground midway between the ankle
# joint centres, x forward, y left, z up).

std_msgs/Header header                         # stamp: when the prediction was made [s, ns]; frame_id: the inertial frame [name]
LiftTask task                                  # the task this prediction answers, as requested [see LiftTask.msg]

# All 55 DOF of the body model (6 global + 49 body joints): positions [rad] ([m] for the
# global translations), velocities [rad/s] ([m/s]), accelerations [rad/s²] ([m/s²]),
# effort = joint torque [N·m] ([N] for translations; the global DOF carry ~0 reactions),
# time_from_start [s]. header: as above.
trajectory_msgs/JointTrajectory trajectory     # motion and torques of every DOF at each knot [rad, rad/s, rad/s², N·m, s]

# Exoskeleton assist torque profile for the controller: joint_names = right_hip, left_hip,
# right_knee, left_knee; points[k].effort = extension moment of each actuator, positions =
# the joint's flexion angle; time_from_start [s]. header: as above.
trajectory_msgs/JointTrajectory assist_profile # assist moments at each knot [N·m, rad, s]

geometry_msgs/Vector3[] grf_right              # ground reaction force on the right foot at each knot, inertial frame [N]
geometry_msgs/Vector3[] grf_left               # ground reaction force on the left foot at each knot, inertial frame [N]
geometry_msgs/Point[] zmp                      # zero-moment point at each knot, on the ground (z = 0), inertial frame [m]
geometry_msgs/Point[] com                      # whole-body centre of mass at each knot, inertial frame [m]
geometry_msgs/Point[] right_grip               # right hand grip point at each knot, inertial frame [m]
geometry_msgs/Point[] left_grip                # left hand grip point at each knot, inertial frame [m]

uint8 objective                                # the objective that was minimised: LiftTask.EFFORT or NORMALIZED [enum]
float64 effort_objective                       # ∫ Σ w·τ² dt over the body joints [N²·m²·s]
float64 normalized_objective                   # ∫ Σ w·(τ/τ_limit)² dt [s]

string status                                  # solver return status, e.g. "Solve_Succeeded", "canceled" [text]
bool success                                   # true when the solver converged to a feasible motion [bool]
int32 iterations                               # solver iterations [1]
float64 solve_time                             # wall-clock time of the solve [s]
float64 build_time                             # wall-clock time of building (or fetching) the problem [s]
float64 max_constraint_violation               # largest constraint violation at the solution [unit of that constraint: m, rad, N, N·m]
string[] most_violated_constraints             # names of the most violated constraints, worst first (empty on success) [name]
float64[] most_violated_amounts                # their violations, same order [unit of that constraint]
int32 n_variables                              # optimisation variables [1]
int32 n_constraints                            # constraints [1]

# The human gates (exo_motion_predictor data/human_gates.csv) that apply to this lift, checked on its
# motion: a failed gate says the motion is not one a person would make, and by how much. Same order in
# every gate_* array. Angles in rad (the gate file states them in degrees), counts and indices in 1.
string[] gate_names                            # gate name, e.g. "trunk_max" [name]
bool[] gate_passed                             # true when the motion keeps the gate [bool]
float64[] gate_values                          # the motion's measure [rad or 1]
float64[] gate_thresholds                      # the gate's threshold [rad or 1]
float64[] gate_margins                         # distance inside (> 0) or outside (< 0) the threshold [rad or 1]

# The start postures of the cold solve (each solved, the best optimum refined; empty for a warm start).
string start                                   # start the prediction was refined from: standing, bent_knees or warm [name]
string[] start_names                           # the cold solve's start postures, in the order solved [name]
float64[] start_objectives                     # optimised objective each reached, NaN when it did not converge [N²·m²·s, or s when normalised]

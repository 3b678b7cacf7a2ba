# Parameters of the exoskeleton controller node exo_controller (ros/exo_controller_node.py), in the shape of
# generate_parameter_library's *_parameters.yaml (see ros/parameters.py). Values {from: ...} are the code's:
# PhaseLimits (assist/phase.py), ASSIST_JOINTS and ASSIST_DOF (body_model.py), MODES (assist/playback.py).
# docs/parameters.md's table is generated from this file (scripts/parameter_tables.py).
exo_controller:
  rate:
    type: double
    default_value: 200.0
    description: command rate [Hz]
    read_only: true
    validation:
      bounds<>: [1.0, 1000.0]
  state_rate:
    type: double
    default_value: 10.0
    description: state publishing rate [Hz]
    read_only: true
    validation:
      bounds<>: [0.1, 100.0]
  joint_names:
    type: string_array
    default_value: {from: ASSIST_JOINTS}
    description: joints of the command array, in order (names of the assist profile)
    read_only: true
  hip_torque_limit:
    type: double
    default_value: 100.0
    description: saturation of the hip (waist) assist moment [N·m]
    validation:
      bounds<>: [0.0, 300.0]
  knee_torque_limit:
    type: double
    default_value: 100.0
    description: saturation of the knee assist moment [N·m]
    validation:
      bounds<>: [0.0, 300.0]
  torque_rate_limit:
    type: double
    default_value: 500.0
    description: largest change of a commanded moment per second [N·m/s]
    validation:
      bounds<>: [1.0, 1.0e+6]
  max_plan_age:
    type: double
    default_value: 60.0
    description: a plan older than this (now − its header stamp; a zero stamp is always stale) is stale, zero
      command [s]
    validation:
      bounds<>: [0.0, 1.0e+9]
  publish_when_idle:
    type: bool
    default_value: true
    description: stream zero commands while not playing
  mode:
    type: string
    default_value: auto
    description: what the profile is played against, taken at each ~/start; time = the clock since start,
      phase = the measured motion, auto = phase when joint states arrive and the profile has angles
    validation:
      one_of<>: [{from: MODES}]
  joint_states_topic:
    type: string
    default_value: joint_states
    description: the device's measured joint states (sensor_msgs/JointState)
    read_only: true
  joint_state_names:
    type: string_array
    default_value: {from: JOINT_STATE_NAMES}
    description: joint state names of the joints of joint_names, in that order (each once)
    read_only: true
  joint_state_signs:
    type: integer_array
    default_value: [1, 1, 1, 1]
    description: "per joint_state_names entry: 1, or -1 for an encoder that reads flexion as negative;
      flexion [rad] = sign · scale · (position − offset)"
    read_only: true
  joint_state_offsets:
    type: double_array
    default_value: [0.0, 0.0, 0.0, 0.0]
    description: per joint_state_names entry, the encoder's position at zero flexion [device units]
    read_only: true
  joint_state_scales:
    type: double_array
    default_value: [1.0, 1.0, 1.0, 1.0]
    description: per joint_state_names entry, radians per device unit of position and velocity (> 0) [rad/unit]
    read_only: true
  command_joint_names:
    type: string_array
    default_value: {from: ASSIST_JOINTS}
    description: "the device's command array (its forward_command_controller's joints): the joint_names entry
      at each slot, each once"
    read_only: true
  command_signs:
    type: integer_array
    default_value: [1, 1, 1, 1]
    description: "per command_joint_names slot: 1 if the device's positive effort extends the joint, else -1"
    read_only: true
  start_tolerance:
    type: double
    default_value: {from: PhaseLimits.start_tolerance}
    description: "phase mode: no assist until the measured posture is this close to the start posture [rad]"
    validation:
      bounds<>: [1.0e-3, 10.0]
  tube_tolerance:
    type: double
    default_value: {from: PhaseLimits.tube_tolerance}
    description: "phase mode: FAULT when the measured posture is farther from the predicted path [rad]"
    validation:
      bounds<>: [1.0e-3, 10.0]
  max_joint_state_age:
    type: double
    default_value: {from: PhaseLimits.max_age}
    description: "phase mode: FAULT when the last joint state is older [s]"
    validation:
      bounds<>: [1.0e-3, 10.0]
  phase_window:
    type: double
    default_value: {from: PhaseLimits.window}
    description: "phase mode: how far either side of the current phase the path is searched [s]"
    validation:
      bounds<>: [1.0e-3, 10.0]
  rest_speed:
    type: double
    default_value: {from: PhaseLimits.rest_speed}
    description: "phase mode: joint-space speed up to which the wearer is at rest [rad/s]"
    validation:
      bounds<>: [1.0e-3, 10.0]
  dwell_time:
    type: double
    default_value: {from: PhaseLimits.dwell_time}
    description: "phase mode: the lift is over when the phase is at the end and the wearer has been at rest this
      long (or the phase rate at most rest_rate this long) [s]"
    validation:
      bounds<>: [1.0e-3, 10.0]
  rest_rate:
    type: double
    default_value: {from: PhaseLimits.rest_rate}
    description: "phase mode: phase rate up to which the motion along the path is over [1]"
    validation:
      bounds<>: [1.0e-3, 1.0]
  phase_angle_noise:
    type: double
    default_value: {from: PhaseLimits.angle_noise}
    description: "phase observer: standard deviation of a measured angle about the path [rad]"
    validation:
      bounds<>: [1.0e-4, 1.0]
  phase_velocity_noise:
    type: double
    default_value: {from: PhaseLimits.velocity_noise}
    description: "phase observer: standard deviation of a measured joint velocity [rad/s]"
    validation:
      bounds<>: [1.0e-4, 10.0]
  phase_rate_noise:
    type: double
    default_value: {from: PhaseLimits.rate_noise}
    description: "phase observer: how fast the wearer's pace changes, square root of the phase acceleration's
      spectral density [s^-0.5]"
    validation:
      bounds<>: [1.0e-3, 100.0]
  fault_ramp_time:
    type: double
    default_value: 0.1
    description: "phase mode: a FAULT ramps the command to zero in this time [s]"
    validation:
      bounds<>: [0.0, 2.0]
  finish_ramp_time:
    type: double
    default_value: 0.5
    description: "phase mode: at the end of the lift the command ramps linearly to zero in this time; 0 = at
      torque_rate_limit [s]"
    validation:
      bounds<>: [0.0, 5.0]
  replan:
    type: bool
    default_value: false
    description: "phase mode: when the wearer departs from the plan, ask the planner (replan_service) for the
      rest of the lift from the measured state and switch to it (assist/replan.py)"
  replan_service:
    type: string
    default_value: lift_planner/replan_lift
    description: the planner's exo_msgs/srv/ReplanLift service, relative to the node's namespace
    read_only: true
  replan_rate_departure:
    type: double
    default_value: {from: ReplanLimits.rate_departure}
    description: "re-plan when the phase rate estimate stays more than this from 1 (and its standard deviation
      under half this) for replan_window [1]"
    validation:
      bounds<>: [0.01, 10.0]
  replan_posture_departure:
    type: double
    default_value: {from: ReplanLimits.posture_departure}
    description: re-plan when the posture stays farther than this from the path for replan_window (Euclidean over the joints) [rad]
    validation:
      bounds<>: [0.001, 1.0]
  replan_window:
    type: double
    default_value: {from: ReplanLimits.window}
    description: how long a departure must last before a re-plan is asked for [s]
    validation:
      bounds<>: [0.001, 5.0]
  replan_timeout:
    type: double
    default_value: {from: ReplanLimits.timeout}
    description: a re-plan answered later than this after its measurement is not used (the old profile goes on) [s]
    validation:
      bounds<>: [0.01, 10.0]
  replan_blend_time:
    type: double
    default_value: {from: ReplanLimits.blend_time}
    description: the command blends linearly from the old profile to the re-plan's over this time [s]
    validation:
      bounds<>: [0.001, 5.0]
  replan_max_per_lift:
    type: int
    default_value: {from: ReplanLimits.max_replans}
    description: at most this many re-plans per lift
    validation:
      bounds<>: [0, 100]
  replan_min_rate:
    type: double
    default_value: {from: ReplanLimits.min_rate}
    description: "no re-plan while the phase rate is below this (the wearer waits at the start or pauses; the
      observer holds the phase) [1]"
    validation:
      bounds<>: [0.01, 10.0]
  replan_min_remaining:
    type: double
    default_value: {from: ReplanLimits.min_remaining}
    description: no re-plan when the rest of the lift at the wearer's pace is shorter than this [s]
    validation:
      bounds<>: [0.3, 10.0]

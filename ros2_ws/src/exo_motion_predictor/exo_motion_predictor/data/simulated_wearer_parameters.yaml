# Parameters of the simulated wearer node simulated_wearer (ros/simulated_wearer_node.py), in the shape of
# generate_parameter_library's *_parameters.yaml (see ros/parameters.py). Values {from: ...} are the code's:
# WearerScript (simulated_wearer.py), ASSIST_JOINTS and ASSIST_DOF (body_model.py). The script parameters are
# read at each ~/start. docs/parameters.md's table is generated from this file (scripts/parameter_tables.py).
simulated_wearer:
  rate:
    type: double
    default_value: 100.0
    description: joint state rate [Hz]
    read_only: true
    validation:
      bounds<>: [1.0, 1000.0]
  joint_names:
    type: string_array
    default_value: {from: ASSIST_JOINTS}
    description: profile joints whose angles are played
    read_only: true
  joint_state_names:
    type: string_array
    default_value: {from: JOINT_STATE_NAMES}
    description: joint state names of joint_names, in that order
    read_only: true
  joint_state_signs:
    type: integer_array
    default_value: [1, 1, 1, 1]
    description: "the simulated encoders: per joint_state_names entry 1, or -1 to read flexion as negative;
      position = offset + sign · flexion / scale"
    read_only: true
  joint_state_offsets:
    type: double_array
    default_value: [0.0, 0.0, 0.0, 0.0]
    description: per joint_state_names entry, the encoder's position at zero flexion [device units]
    read_only: true
  joint_state_scales:
    type: double_array
    default_value: [1.0, 1.0, 1.0, 1.0]
    description: per joint_state_names entry, radians per device unit (> 0) [rad/unit]
    read_only: true
  lead_in:
    type: double
    default_value: 1.0
    description: time at the start posture between ~/start and the motion [s]
    validation:
      bounds<>: [0.0, 60.0]
  speed:
    type: double
    default_value: {from: WearerScript.speed}
    description: phase seconds per second, 0.5 = twice as slow as predicted [1]
    validation:
      bounds<>: [0.05, 20.0]
  pause_at:
    type: double
    default_value: {from: WearerScript.pause_at}
    description: phase of a pause; < 0 = none [s]
    validation:
      bounds<>: [-1.0, 1000.0]
  pause_duration:
    type: double
    default_value: {from: WearerScript.pause_duration}
    description: duration of the pause [s]
    validation:
      bounds<>: [0.0, 1000.0]
  noise:
    type: double
    default_value: {from: WearerScript.noise}
    description: standard deviation of the angle noise [rad]
    validation:
      bounds<>: [0.0, 1.0]
  deviate_at:
    type: double
    default_value: {from: WearerScript.deviate_at}
    description: phase from which the motion drifts off the path; < 0 = never [s]
    validation:
      bounds<>: [-1.0, 1000.0]
  deviation_rate:
    type: double
    default_value: {from: WearerScript.deviation_rate}
    description: "drift: the hips flex, the knees extend [rad/s]"
    validation:
      bounds<>: [0.0, 100.0]
  speed_change_at:
    type: double
    default_value: {from: WearerScript.speed_change_at}
    description: phase from which the wearer moves at speed_after; < 0 = never [s]
    validation:
      bounds<>: [-1.0, 1000.0]
  speed_after:
    type: double
    default_value: {from: WearerScript.speed_after}
    description: phase seconds per second after speed_change_at [1]
    validation:
      bounds<>: [0.05, 20.0]
  knee_bend_at:
    type: double
    default_value: {from: WearerScript.knee_bend_at}
    description: phase from which the knees flex knee_bend more than predicted (fading out by the path's end); < 0 = never [s]
    validation:
      bounds<>: [-1.0, 1000.0]
  knee_bend:
    type: double
    default_value: {from: WearerScript.knee_bend}
    description: extra knee flexion from knee_bend_at [rad]
    validation:
      bounds<>: [-1.0, 1.0]
  stop_at:
    type: double
    default_value: -1.0
    description: phase at which the joint states stop; < 0 = never [s]
    validation:
      bounds<>: [-1.0, 1000.0]
  nan_at:
    type: double
    default_value: -1.0
    description: phase from which the positions are NaN; < 0 = never [s]
    validation:
      bounds<>: [-1.0, 1000.0]
  seed:
    type: int
    default_value: 0
    description: seed of the noise
    validation:
      bounds<>: [0, 2147483647]

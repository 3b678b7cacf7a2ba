# A lifting task for the motion predictor: what is lifted, from where to where,
# how fast, with which exoskeleton assistance, and by whom.
# Units are SI. Positions are in the inertial (world) frame per REP 103:
# x forward, y left, z up, origin on the floor between the feet at the start.

# Assist modes of the waist and knee actuators.
uint8 CONSTANT=0   # constant torque over the lift
uint8 SPRING=1     # torque proportional to joint deflection (passive-spring-like)
uint8 PROFILE=2    # time-varying torque profile chosen by the optimiser

float64 load_mass                 # mass of the lifted load [kg]
geometry_msgs/Point hand_start    # hand (load grasp) target at the start of the lift, inertial frame [m]
geometry_msgs/Point hand_end      # hand (load grasp) target at the end of the lift, inertial frame [m]
float64 lift_duration             # duration of the lift [s]

uint8 assist_mode                 # one of CONSTANT, SPRING, PROFILE [enum]
float64 waist_assist              # waist assist torque magnitude (CONSTANT/PROFILE peak; SPRING: at full flexion) [N·m]
float64 knee_assist               # knee assist torque magnitude (same convention as waist_assist) [N·m]

float64 subject_stature           # standing height of the subject [m]
float64 subject_mass              # body mass of the subject [kg]

# Optional: one weight per actuated joint of the body model; empty = the predictor's defaults.
float64[] joint_weights           # per-joint weights of the effort objective [1] (dimensionless), optional

# State of the exoskeleton assist controller (exo_controller): what it commands and why.
# Published at its state rate and on every state change. Units SI.

uint8 IDLE=0        # not playing: commands are zero
uint8 PLAYING=1     # streaming the assist profile
uint8 FINISHED=2    # the profile ended: commands go to zero (at most at the rate limit)
uint8 FAULT=3       # watchdog tripped (stale or absent plan, NaN command; in phase mode: stale, missing or
                    # non-finite joint states, motion outside the tolerance tube): zero until the next start

std_msgs/Header header          # stamp: time of this state [s, ns]
uint8 state                     # one of IDLE, PLAYING, FINISHED, FAULT [enum]
string reason                   # why the controller is in this state (fault cause, stop request), may be empty [text]
bool plan_available             # a valid assist profile has been received [bool]
float64 plan_age                # now − the profile's header stamp; inf when absent [s]
float64 plan_duration           # time of the profile's last point [s]
float64 playback_time           # time into the profile of the last command (phase mode: the estimated phase); 0 when not playing [s]
string[] joint_names            # joints of command and desired, in the command topic's order [name]
float64[] desired               # profile torque at playback_time, before saturation and rate limit [N·m]
float64[] command               # last commanded extension moment [N·m]
bool saturated                  # the last command was clipped to the torque limit [bool]
bool rate_limited               # the last command was limited by the torque rate limit [bool]
uint64 commands_sent            # commands published since the node started [1]
string mode                     # what playback_time follows: "time" (the clock since start) or "phase" (the measured motion) [text]
float64 path_distance           # phase mode: distance of the measured hip/knee angles from the predicted path (Euclidean); NaN otherwise [rad]
uint32 replans_requested        # phase mode: re-plans asked of the planner since the node started (parameter replan) [1]
uint32 replans_used             # re-plans switched to [1]
uint32 replans_late             # re-plans unanswered within replan_timeout or answered after the lift they continue changed [1]
uint32 replans_failed           # re-plans answered without a plan (invalid, not converged, busy, no planner) [1]
float64 replan_plan_time        # the last used re-plan: time in the plan it continues at which it starts (its time 0); NaN before any [s]
float64 replan_phase_rate       # the last used re-plan: the wearer's phase rate it was made for; NaN before any [1]
float64 replan_latency          # the last used re-plan: from its measurement to the switch; NaN before any [s]

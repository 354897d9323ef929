# What the autopilot is doing, published every control period.
std_msgs/Header header
string mode                    # "tracking", "safe_hold" (stale, bad or implausible measurement), "waiting"
                               # (no data yet), "sensor_fault" (tracking with a latched depth-sensor
                               # alarm: the depth innovation stepped), "recovery" (envelope recovery:
                               # deeper than max_depth + 20 ft or diving steeper than the pitch limit)
float64 scheduled_speed        # speed the gain schedule is evaluated at, m/s (clamped to the schedule)
float64 heading_reference      # rad (ramped reference fed to the compensator)
float64 depth_reference        # m
float64 heading_error          # reference - measured, rad, wrapped
float64 depth_error            # reference - measured, m
float64 heading_innovation     # estimator innovation on psi, rad
float64 depth_innovation       # estimator innovation on z, m
bool heading_error_limited     # the error fed to the compensator was clipped
bool depth_error_limited
bool sternplane_saturated      # commanded deflection beyond the travel limit
bool rudder_saturated
bool speed_clamped             # measured speed outside the schedule's range
string[] faults                # human-readable active faults (empty when healthy)
string[] monitor_faults        # names from sub_autopilot.monitor.FAULTS acting this period: depth_range,
                               # depth_jump, heading_jump, speed, stamp_backwards (gates: sample not used),
                               # innovation_step, stuck, frozen_feedback, innovation_drift (detectors), envelope (recovery)

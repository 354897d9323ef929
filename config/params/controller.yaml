# controller_node (sub_autopilot/nodes/controller.py): the gain-scheduled discrete MBC autopilot.
controller:
  ros__parameters:
    time_mode: lockstep
    use_sim_time: true
    # Controller period Ts, s.
    period_s: 0.1
    # Gain schedule (sub_autopilot.schedule.SCHEDULES): plant (default: designs at the plant's own
    # linearization, with integral action and turn feedforward), thesis (the thesis's 5/10/20 kt
    # designs), plant-noint (the wave-1 plant designs, no integral action), or a path to a schedule
    # file or design record (as given, else relative to config/designs).
    schedule: plant
    # Order handling: shaped (default; rate- and acceleration-limited references, limits in
    # config/shaping.yaml) or thesis (steps jump, errors clipped to the limits below: the thesis's
    # simulation device, to reproduce its figures).
    order_mode: shaped
    # The thesis's error limits (order_mode thesis): 10 deg / 10 ft at and above 15 kt, 5 deg / 4 ft below.
    error_limit_speed_kt: 15.0
    error_limit_heading_high_rad: 0.17453292519943295
    error_limit_depth_high_m: 3.048
    error_limit_heading_low_rad: 0.08726646259971647
    error_limit_depth_low_m: 1.2192
    # Stale-measurement timeout, s; safe state in safe_hold: neutral (trim) or hold.
    measurement_timeout_s: 2.0
    safe_state: neutral
    # actual: the estimator's lag states are the measured deflections (anti-windup);
    # commanded: the naive variant (comparison only).
    estimator_input: actual
    # Depth envelope of accepted orders, m.
    min_depth_m: 0.0
    max_depth_m: 304.8
    frame_id: base_link_fsd
    # Stalled this long (wall s) without a new step: send the last command again to subscribers
    # that joined since it was sent (a restarted actuator); slow peers never get copies.
    lockstep_resend_s: 1.0
    # Lockstep end of the run, simulated s (0: none); no re-sends after it.
    duration_s: 0.0
    # Injected topic faults (SIL fault scenarios; the runner passes them): YAML list in core units
    # (sub_autopilot/sil/faults.py); "": none.
    faults: ""
    # Realtime: no actual deflection for 1 s (10 periods) reports the actuator lost.
    actual_timeout_s: 1.0
    # Lockstep: the actuator is lost from this simulated time (the runner sets it); -1: present.
    actuator_lost_s: -1.0

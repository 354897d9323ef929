# actuator_node (sub_autopilot/nodes/actuator.py): lag, rate and travel limits of the surfaces.
actuator:
  ros__parameters:
    time_mode: lockstep
    use_sim_time: true
    period_s: 0.1
    # The design's 0.1 rad/s lag, the 12 deg/s rate limit, travel +-40 / +-20 / +-40 deg
    # (sternplane, fairwater, rudder); servo: add the Table 4.1 second-order servos.
    lag_rad_s: 0.1
    rate_limit_rad_s: 0.20943951023931956
    travel_rad: [0.6981317007977318, 0.3490658503988659, 0.6981317007977318]
    servo: false
    frame_id: base_link_fsd
    # Stalled this long (wall s) without a command: send the last deflection again to subscribers
    # that joined since it was sent (a restarted controller); slow peers never get copies.
    lockstep_resend_s: 1.0
    # > 0: after this much wall time without a command, advance with the last command held
    # (a dead controller; fault scenarios).  0: wait for the controller.
    lockstep_command_timeout_s: 0.0
    # Lockstep end of the run, simulated s (0: none); no re-sends after it.
    duration_s: 0.0
    # Injected surface jams (SIL fault scenarios; the runner passes them): YAML list in core units
    # (sub_autopilot/sil/faults.py); "": none.
    faults: ""

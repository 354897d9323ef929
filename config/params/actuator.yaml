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
    # Realtime watchdog: no command for 1 s (10 controller periods of 0.1 s) drives the surfaces to
    # the safe state, reported on /diagnostics as ERROR (docs/safety.md, "Lost nodes").
    command_timeout_s: 1.0
    # The safe state: trim (the trim deflections at the present speed, which the controller sends
    # with every command), neutral (0 rad) or hold (where the surfaces are).
    safe_state: trim
    # Lockstep: the controller is lost from this simulated time (the runner sets it when the
    # controller's process exits); -1: present.
    controller_lost_s: -1.0
    # Lockstep end of the run, simulated s (0: none); no re-sends after it.
    duration_s: 0.0
    # Injected surface jams (SIL fault scenarios; the runner passes them): YAML list in core units
    # (sub_autopilot/sil/faults.py); "": none.
    faults: ""

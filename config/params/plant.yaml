# plant_node (sub_autopilot/nodes/plant.py): the simulated vehicle.  SI units, unit in every name.
plant:
  ros__parameters:
    # lockstep: simulated time driven by the handshake chain (/clock published; use_sim_time on
    # every node).  realtime: wall-clock timer.
    time_mode: lockstep
    use_sim_time: true
    # nonlinear (Appendix A vehicle, config/vehicle/thesis_vehicle.yaml) or linear (the thesis's
    # corrected model at speed_kt: 5, 10 or 20 kt).
    plant: nonlinear
    vortex: false
    # Initial condition: straight, level trim at speed_kt (5..30 kt, the schedule's variable).
    speed_kt: 20.0
    initial_heading_rad: 0.0
    initial_depth_m: 30.48            # 100 ft
    # Control period Ts (one lockstep step) and RK4 substeps per period (plant step Ts/substeps).
    period_s: 0.1
    substeps: 1
    # Stop stepping after this simulated time, s (0: run until stopped).
    duration_s: 0.0
    # Environment (all off by default): current (NED) m/s, reversing period s (0: steady),
    # measurement noise standard deviations and the noise seed.
    current_north_mps: 0.0
    current_east_mps: 0.0
    current_drift_period_s: 0.0
    noise_heading_rad: 0.0
    noise_depth_m: 0.0
    seed: 0
    # REP-103 / draft REP-156 frames.
    frame_id: map_ned
    child_frame_id: base_link_fsd
    # Publish /sub/odom (and /tf) every N periods.
    odom_decimation: 1
    # Stalled this long (wall s) without an actual deflection: send the last measurement and state
    # again to subscribers that joined since they were sent (a restarted node).
    lockstep_resend_s: 1.0
    # Shaft-speed command profile, YAML [[t_s, speed_kt], ...] (piecewise linear; nonlinear plant only);
    # "": constant speed (the runner passes a scenario's speed_profile here).
    speed_profile: ""
    # Lockstep fault breakpoints (the runner sets them from a scenario's kills and restarts): YAML
    # list of simulated times at which the plant holds the clock until release_through_s reaches
    # them; "": none.
    breakpoints_s: ""
    release_through_s: -1.0
    # Lockstep: the actuator is lost from this simulated time (the runner sets it); -1: present.
    actuator_lost_s: -1.0

# Measurement plausibility gates, innovation detectors and the envelope recovery of the
# autopilot (sub_autopilot/monitor.py; docs/safety.md "Sensors that lie" and "Envelope").
# Core units: ft, ft/s, kt, deg (converted to rad on load), s, samples.  Every number says
# where it comes from.  The pitch limit and the allowed depth overshoot are NOT here: they are
# read from config/criteria/envelope.yaml, the one definition the analysis criteria use too.
format: sub_autopilot.monitor/1

gates:
  # A depth reading above the surface by more than this is impossible (the vehicle floats at
  # 0 ft; 5 ft = 10 sigma of the 0.5 ft RMS depth-sensor noise of the matrix's noise variant).
  surface_tolerance_ft: 5.0
  # Collapse ("crush") depth: 1.5 x the 1000 ft operating depth of the order envelope
  # (Envelope.max_depth_ft), the usual collapse/test-depth design factor of 1.5 (Burcher &
  # Rydill, Concepts in Submarine Design, 1994, ch. 6).  A reading deeper than this is not a
  # depth the vehicle can report from.
  crush_depth_ft: 1500.0
  # The depth can change no faster than the vehicle moves through the water: bound = this
  # factor x the last plausible speed (ft/s) x the time since the last plausible sample.  The
  # steepest dive seen, the jammed sternplane at 30 kt (pitch 89 deg), goes down at 43.6 ft/s =
  # 0.86 U (measured for this file); 1.1 leaves 28 % over it.
  depth_rate_speed_factor: 1.1
  # Allowance on top of rate x elapsed time for sensor noise: 6 ft = 8.5 sigma of the
  # difference of two samples with 0.5 ft RMS noise (matrix noise variant).
  depth_jump_margin_ft: 6.0
  # Turn rate bound: the vehicle's steady turn at full (40 deg) rudder at 30 kt turns at
  # 3.9 deg/s (sub_sim NonlinearPlant, 200 s from trim, measured for this file); x 2.5 margin.
  max_turn_rate_deg_s: 10.0
  # Heading noise allowance: 1 deg = 10 sigma of the 0.1 deg RMS heading noise (noise variant).
  heading_jump_margin_deg: 1.0
  # Speed through the water: no negative speed beyond the noise (the log reads >= 0 ahead),
  # and nothing beyond 40 kt (1/3 above the 30 kt top of the modelled range; 35 kt stays a
  # plausible reading that the schedule clamps, as the speed tests require).
  min_speed_kt: -0.5
  max_speed_kt: 40.0

innovation:
  # Step test on the MBC's depth innovation (Status.depth_innovation_ft): the second difference
  # of three window means, mean(last W) - 2 mean(W before) + mean(W before that), W = `window`
  # samples.  A linear trend cancels (a first difference, mean(last) - mean(before), fired on a
  # 2.5 ft/s innovation swing after a re-initialization of the thesis design on the linear
  # plant); a step b shows as b.  Its noise with the 0.5 ft RMS depth noise of the matrix's
  # noise variant: 0.5 x sqrt(6 / 15) = 0.32 ft; threshold 2.2 ft = 7 sigma; a 3 ft step gives
  # about 2.8 ft (the innovation decays with a 9 s time constant).  False alarms over every
  # matrix cell: bench/bench_detectors.py (docs/safety.md).
  window: 15
  step_threshold_ft: 2.2
  # After a (re-)initialization of the estimator the innovation starts at -error and decays
  # with the filter's ~9 s time constant (measured: a 3 ft step decays to 1/e in 9 s); the test
  # waits 10 s (100 samples) of tracking before it judges.
  settle_samples: 100

drift:
  # Drift test on the same innovation, in steady flight only.  Steady flight begins when the
  # autopilot has tracked with the references unchanged and the boat on them (heading within
  # `heading_error_deg`, depth within `depth_error_ft`) for `rest_samples` periods (30 s), and
  # lasts while the references rest.  Statistic: the change of the innovation's moving average
  # (exponential, `samples` periods = 5 s) over the last `span_samples` periods (20 s).  A
  # reading drifting at r ft/s moves the innovation to about r x 9 s (the filter's time
  # constant) within seconds while the boat follows the reading (0.2 ft/s: 1.47 ft); a true
  # steady flight moves it slowly -- the largest change measured over the matrix's nominal and
  # noise cells at every speed (bench/bench_detectors.py, docs/safety.md) is 0.39 ft (ramp_turn
  # at 5 kt; 0.385 ft after the 90 deg turn at 20 kt, as the boat recovers the depth the turn
  # cost).  Threshold 0.6 ft: between the two.  The error bounds: a settled boat (the thesis's
  # 3 % accuracy of a 30 ft step is 0.9 ft; 1 deg of heading).
  rest_samples: 300
  samples: 50
  span_samples: 200
  threshold_ft: 0.6
  heading_error_deg: 1.0
  depth_error_ft: 2.0

stuck:
  # Heading and depth bit-identical with fresh stamps for `samples` periods while the
  # references moved by more than these (a vehicle that follows a moving reference moves):
  # 1 s of samples; 0.3 ft / 0.2 deg of reference motion (a quarter of the stuck_measurement
  # dive ramp's 0.5 ft/s over that second, well above floating-point jitter).
  samples: 10
  reference_motion_ft: 0.3
  reference_motion_deg: 0.2
  # ... and the actual surfaces moved by more than this over those samples (the vehicle was
  # driven): a boat whose surfaces stand still (a plant resting at trim, an actuator not yet
  # started, the safe hold's trim reached) may read bit-identical values truly.  0.1 deg: a
  # tenth of one period's rate-limited travel (12 deg/s x 0.1 s), far above rounding.
  surface_motion_deg: 0.1

frozen_feedback:
  # All three actual deflections bit-identical for `samples` periods while the actuator model
  # (lag 0.1 rad/s, 12 deg/s) says they should have moved by more than `expected_motion_deg`.
  samples: 10
  expected_motion_deg: 0.5

recovery:
  # The emergency rise flies a climb (flight-path) angle, from the depth rate of the last 2 s:
  # sternplane = -gain x (climb - path angle), within +-|rise_sternplane_deg| (negative =
  # rise; +sternplane dives); the fairwater goes to rise_fairwater_deg.  5 deg: a third of the
  # 15 deg pitch limit; gain 2 deg of plane per deg of shortfall (tried 0.5, 1, 2 on
  # envelope_recovery, docs/safety.md).  20 deg: half the sternplane travel, the fairwater's
  # full travel.
  climb_deg: 5.0
  gain_deg_per_deg: 2.0
  rise_sternplane_deg: -20.0
  rise_fairwater_deg: -20.0
  # Hand back to the compensator when the depth is back within the envelope and the path
  # angle is within +-this, deg (level enough for the compensator to take over).
  pitch_hysteresis_deg: 5.0

# The shaped order mode (sub_autopilot/orders.py load_shaping_table; sub_autopilot/autopilot.py).
#
# Each accepted order (step or ramp, any size) becomes a time-optimal reference with a bounded
# rate and a bounded acceleration (trapezoidal or triangular rate profile), so no step reaches the
# compensator (issue 10, item 1).  A ramp order cruises at min(its rate, the rate limit here).
#
# Rows by speed, kt; linear in speed between rows, the end rows outside 5..30 kt.
# Units: turn in deg/s and deg/s^2, depth in ft/s and ft/s^2 (converted to rad at load).
#
# Provenance (tuned on the nonlinear plant with the `plant` schedule, batch runs of the
# turn_90 / turn_180 / depth_300 / depth_500 scenarios at 5, 10, 20, 30 kt; docs/design.md
# "Shaped orders"):
# - Turn rate 0.6 deg/s from 10 kt up, 0.4 deg/s at 5 kt: 20 % above the issue-10 targets for
#   the mean rate over 10-90 % of a change (0.5 deg/s from 10 kt up, 0.3 deg/s at 5 kt), which
#   the boat then makes (measured 0.60-0.62 and 0.41 deg/s).  At 5 kt 0.4 deg/s needs 12-14 deg
#   of rudder in steady turn (design feedforward table), a third of the travel.
# - Turn acceleration 0.06 deg/s^2 (0.03 at 5 kt): 10-13 s to reach the cruise rate.  With the
#   feedforward preview below it gives at most 4.3 deg of heading overshoot after a 180 deg turn
#   (limit 5) and 3.8 ft of depth excursion at 30 kt; 0.02 deg/s^2 gave 4.4 deg and 6.6 ft, and a
#   40 deg change then turned at 0.54 deg/s instead of 0.55.
# - Depth rate 1.3 ft/s from 10 kt up (target 1 ft/s), 0.7 ft/s at 5 kt (target 0.5): at 5 kt
#   1.2 ft/s took 14 deg of pitch and 35 deg of sternplane; 0.7 ft/s takes about 8 deg.
# - Depth acceleration 0.03 ft/s^2 (0.02 at 5 kt): about 45 s to the cruise rate.
rows:
  - speed_kt: 5
    turn_rate_deg_s: 0.4
    turn_accel_deg_s2: 0.03
    depth_rate_ft_s: 0.7
    depth_accel_ft_s2: 0.02
  - speed_kt: 10
    turn_rate_deg_s: 0.6
    turn_accel_deg_s2: 0.06
    depth_rate_ft_s: 1.3
    depth_accel_ft_s2: 0.03
  - speed_kt: 30
    turn_rate_deg_s: 0.6
    turn_accel_deg_s2: 0.06
    depth_rate_ft_s: 1.3
    depth_accel_ft_s2: 0.03
# Turn feedforward (sub_autopilot.design.feedforward): the steady-turn deflections are taken at
# the reference's turn rate this far ahead, s, to make up for the surfaces' 10 s lag and the
# boat's yaw and heave response (the sternplane also gets the lag's lead delta'/a, the rudder
# does not: sub_autopilot.schedule.GainSchedule.feedforward).  Measured on the 90 / 180 deg turns
# and the 10 deg step at 5-30 kt (batch core): no preview, 3.5-6.0 deg heading overshoot after
# the large turns; rudder 20 s with the lead, 1.3-4.5 deg but a small step first turned the wrong
# way and ended 0.6 deg off; rudder 30 s without the lead, 1.4-4.4 deg at 10-30 kt but 5.9 deg at
# 6 kt (limit 5); 50 s: at most 4.2 deg (6 kt), 1.5 deg at 10 kt, none at 30 kt, at the price of
# a larger 30 kt depth excursion (9.2 ft, Table 3.3 allows 20): the rudder's preview also leads
# the sternplane's.  Sternplane 10 s with the lead keeps that excursion lowest.
feedforward_preview_s: {rudder: 50.0, sternplane: 10.0}
# Error limits of the shaped mode: a safety net, not a shaping device.  The shaped references keep
# a nominal manoeuvre's errors within a few degrees and feet; these bound the linear compensator's
# demand after a restart far from the orders (the references restart at the measured values) or a
# disturbance the integrators have not yet absorbed: 2 and 5 times the thesis's 10 deg / 10 ft clip
# (the issue-10 prototype used 100 ft).  The integrators are clamped to the same values.
error_limits: {heading_deg: 20.0, depth_ft: 50.0}
# Integration band: the integrators integrate only while the error is this small (and their own
# reference is at rest and their surface is off its travel limit): anti-windup by conditional
# integration.  Measured on the 10 deg / 30 ft step: without the band the heading integrator,
# frozen during the shaped turn, absorbed the turn's residual slowly and the 300 s end errors
# were 0.6 deg and 1 ft; with 0.5 deg / 2 ft they are 0.06 deg and 0.3 ft at 20-30 kt.
integrator_band: {heading_deg: 0.5, depth_ft: 2.0}

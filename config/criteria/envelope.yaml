# The vehicle envelope: ONE definition of the pitch limit and of the allowed depth overshoot,
# used by the analysis criteria (large_orders.yaml and zigzag.yaml include these tables) and
# by the autopilot's envelope recovery (sub_autopilot/monitor.py: recovery when the depth passes
# the order envelope's max_depth + depth_overshoot_ft, or |pitch| passes pitch_limit_deg).
# Tables only (no criteria of its own).  Format: docs/analysis.md ("Criteria files").
format: sub_autopilot.criteria/1
name: envelope
description: The vehicle envelope shared by the criteria and the autopilot's recovery.

tables:
  pitch_limit_deg:
    source: "issue 10 item 3 (limits for every case): pitch within +-15 deg"
    interpolation: bands
    bands: [{value: 15.0}]
  depth_overshoot_ft:
    source: "issue 10 item 3 (limits): depth overshoot at most 20 ft (section 3.3); issue 11 item 4: allowed overshoot"
    interpolation: bands
    bands: [{value: 20.0}]

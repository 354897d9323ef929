# Criteria of the heading zig-zag (issue 10, item 3 "Further cases"): at 20 kt, heading orders
# alternating +20 and -20 deg about the base heading every 90 s for 4 cycles, "each within the
# overshoot limit".  A 40 deg change every 90 s is not meant to settle to 1 deg before the next
# order, so the zig-zag is judged on what the issue asks of it: the overshoot of each change, the
# depth held (Table 3.3) and the pitch limit.  Format: docs/analysis.md ("Criteria files").
format: sub_autopilot.criteria/1
name: zigzag
description: >
  Issue 10 zig-zag: each heading change within the 5 deg overshoot limit, depth held within
  Table 3.3, pitch within 15 deg.

include_tables: [thesis.yaml, envelope.yaml]     # depth_excursion_ft (Table 3.3)

criteria:
  - id: heading_overshoot
    description: heading overshoot beyond each ordered heading, deg
    order: {kind: heading, shape: [step, ramp]}
    metric: overshoot
    max: 5.0
    if_missing: fail
    source: "issue 10 item 3 (zig-zag): each within the overshoot limit, 5 deg (section 3.3)"
  - id: held_depth_excursion
    description: largest depth excursion while the depth is held, ft
    order: {kind: depth, shape: hold}
    metric: max_deviation
    max: {table: depth_excursion_ft}
    if_missing: fail
    source: "issue 10 item 3 (turns): depth excursion within Table 3.3, applied to the held depth"
  - id: pitch_limit
    description: largest |pitch| over the run, deg
    metric: max_pitch_deg
    max: {table: pitch_limit_deg}     # config/criteria/envelope.yaml
    if_missing: fail
    source: "issue 10 item 3 (limits for every case): pitch within +-15 deg"

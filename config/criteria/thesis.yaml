# Pass/fail criteria of a run: the time-domain specifications of Milliken (1984),
# "Multivariable Control of an Underwater Vehicle", chapter 3 (section 3.3).
# Format: docs/analysis.md ("Criteria files").  Units are in the metric names
# (deg, ft, s, pct = percent of the ordered change).
format: sub_autopilot.criteria/1
name: thesis-chapter-3
description: >
  Milliken 1984 chapter 3 time-domain specifications, checked per order.
  Speed-dependent limits are evaluated at the vehicle speed at the time of the
  order (the run's speed_kt when the speed is constant).

tables:
  settle_time_s:
    source: "Table 3.2 (section 3.3): settle time for 10 deg / 30 ft changes"
    # Linear in speed between the rows, clamped outside 5..30 kt.  This gives
    # 7 kt -> 360 s, as section 5.5.1 quotes, and 15 kt -> 250 s, as section
    # 5.2.2 quotes; section 5.5.1 quotes 220 s at 15 kt instead (inconsistent
    # with 5.2.2; the linear reading is kept).
    interpolation: linear
    speed_kt: [5, 10, 20, 30]
    value:    [400, 300, 200, 100]
  depth_excursion_ft:
    source: "Table 3.3 (section 3.3): allowable depth excursion during a course change"
    # "<10 kts 10 ft, 10-20 kts 15 ft, >20 kts 20 ft": bands, 10 and 20 kt inclusive in the middle one.
    interpolation: bands
    bands:
      - {below_kt: 10, value: 10}
      - {upto_kt: 20, value: 15}
      - {value: 20}

criteria:
  # --- settling (steps only: Table 3.2 is stated for step changes) ---
  # Counted from when the reference reaches the target (issue 10: "settling for a shaped order
  # counts from when the reference reaches the target"); for a step flown in the thesis order
  # mode the reference jumps at the order, so this is the thesis's time from the order.
  - id: heading_settle
    description: heading step reaches and stays within 10% of the change within the Table 3.2 time
    order: {kind: heading, shape: step}
    metric: settle_after_reference_s
    max: {table: settle_time_s}
    if_missing: fail          # None = never settled
    source: "Table 3.2, section 3.3"
  - id: depth_settle
    description: depth step reaches and stays within 10% of the change within the Table 3.2 time
    order: {kind: depth, shape: step}
    metric: settle_after_reference_s
    max: {table: settle_time_s}
    if_missing: fail
    source: "Table 3.2, section 3.3"
  # --- steady-state error: 3% of the change ---
  # Section 3.3: "a three percent or less steady state error using the nonlinear
  # simulation".  The verdict uses the error at the end of the run (every case of
  # sections 4.7, 5.2 and 5.5.1 reports it there).  Sections 4.7.4 and 5.2.2 also
  # quote the error at the Table 3.2 time (200 s at 20 kt, 250 s at 15 kt): that
  # stricter reading is checked too, as a warning (severity warn), since Table 3.2
  # itself only asks for 10 % at that time.
  - id: heading_error_at_spec_time
    description: heading error at the Table 3.2 time after a step, % of the change
    order: {kind: heading, shape: step}
    metric: error_pct_spec
    max: 3.0
    if_missing: skip          # the window is shorter than the spec time
    severity: warn
    source: "section 3.3 (3% steady-state error); evaluated at the spec time as in 4.7.4"
  - id: depth_error_at_spec_time
    description: depth error at the Table 3.2 time after a step, % of the change
    order: {kind: depth, shape: step}
    metric: error_pct_spec
    max: 3.0
    if_missing: skip
    severity: warn
    source: "section 3.3 (3% steady-state error); evaluated at the spec time as in 4.7.4"
  - id: heading_error_end
    description: heading error at the end of the order's window, % of the change
    order: {kind: heading}
    metric: error_pct_end
    max: 3.0
    source: "section 3.3 (3% steady-state error)"
  - id: depth_error_end
    description: depth error at the end of the order's window, % of the change
    order: {kind: depth}
    metric: error_pct_end
    max: 3.0
    source: "section 3.3 (3% steady-state error)"
  - id: heading_error_end_abs
    description: absolute heading error at the end of the order's window, deg
    order: {kind: heading}
    metric: error_end
    max_abs: 1.0
    source: "section 3.3 (acceptable absolute heading error: less than one degree)"
  - id: depth_error_end_abs
    description: absolute depth error at the end of the order's window, ft
    order: {kind: depth}
    metric: error_end
    max_abs: 5.0
    source: "section 3.3 (acceptable absolute depth error: less than five feet)"
  # --- overshoot ---
  - id: heading_overshoot
    description: heading overshoot beyond the ordered heading, deg
    order: {kind: heading}
    metric: overshoot
    max: 5.0
    source: "section 3.3 (acceptable overshoot 5 deg in heading)"
  - id: depth_overshoot
    description: depth overshoot beyond the ordered depth, ft
    order: {kind: depth}
    metric: overshoot
    max: 20.0
    source: "section 3.3 (acceptable overshoot 20 ft in depth)"
  # --- cross-coupling ---
  - id: depth_excursion_in_turn
    description: depth excursion during a course change (no depth order in the window), ft
    order: {kind: heading}
    metric: depth_excursion_ft
    max: {table: depth_excursion_ft}
    if_missing: skip          # a depth order was given in the window
    source: "Table 3.3, section 3.3"
  - id: heading_deviation_in_depth_change
    description: heading deviation during a depth change (no heading order in the window), deg
    order: {kind: depth}
    metric: heading_deviation_deg
    max: 3.0
    if_missing: skip
    source: "section 3.3 (heading deviations during a depth change limited to three degrees)"
  # --- surfaces (run-level) ---
  - id: sternplane_rate
    description: largest sternplane rate, deg/s
    metric: max_sternplane_rate_deg_s
    max: 15.0
    if_missing: skip
    source: "section 3.3 (state of the art rate 12 to 15 deg/s)"
  - id: rudder_rate
    description: largest rudder rate, deg/s
    metric: max_rudder_rate_deg_s
    max: 15.0
    if_missing: skip
    source: "section 3.3 (state of the art rate 12 to 15 deg/s)"
  # --- held orders (extension beyond the thesis: its section 3.3 limits applied to a channel
  #     that is ordered to stay put, e.g. during the 5 -> 30 kt speed ramp) ---
  - id: held_heading_deviation
    description: largest heading deviation while a heading is held (no change ordered), deg
    order: {kind: heading, shape: hold}
    metric: max_deviation
    max: 3.0
    if_missing: skip
    source: "extension: section 3.3 (3 deg heading deviation) applied to a held heading"
  - id: held_depth_excursion
    description: largest depth excursion while a depth is held (no change ordered), ft
    order: {kind: depth, shape: hold}
    metric: max_deviation
    max: {table: depth_excursion_ft}
    if_missing: skip
    source: "extension: Table 3.3 (depth excursion, at the speed of the order) applied to a held depth"

# Pass/fail criteria for the manoeuvres a submarine actually makes: turns of up to 180 deg and
# depth changes of up to 500 ft, at any speed from 5 to 30 kt (issue 10, "What to build",
# item 3 "Targets").  Format: docs/analysis.md ("Criteria files"); units are in the metric
# names or the order's unit (deg, ft, s).  Select it with
#   sub-analyze BAG --criteria config/criteria/large_orders.yaml
#   sub-sil run --scenario NAME --speed-kt S --criteria config/criteria/large_orders.yaml
# The thesis's small cases (10 deg / 30 ft) are judged by thesis.yaml, whose tables
# (Table 3.2 settling time, Table 3.3 depth excursion) this file includes rather than copies.
#
# Speed-dependent limits are evaluated at the speed at the time of the order.  A value that
# cannot be computed (e.g. 90 % of the change never reached, not settled, no pitch recorded)
# fails (if_missing: fail): the run did not show it.  Only criteria that do not apply skip
# (the depth excursion "during a course change" when a depth change is ordered together with
# the turn: that combined case is judged on its own end error, overshoot and deadline).
format: sub_autopilot.criteria/1
name: large-orders
description: >
  Issue 10 targets for large turns and depth changes over the 5-30 kt envelope, per order
  and per run, with the default settings.

include_tables: [thesis.yaml, envelope.yaml]     # settle_time_s (Table 3.2), depth_excursion_ft (Table 3.3)

tables:
  # The same two tables give the deadline of every change (metric settle_deadline_s:
  # |change| / this rate + Table 3.2 at that speed; sub_autopilot.analysis.metrics).
  min_turn_rate_deg_s:
    source: "issue 10 item 3: mean turn rate over 10-90 % at least 0.5 deg/s from 10 kt up, 0.3 deg/s at 5 kt"
    # Linear between 5 and 10 kt (issue 10: "speeds between them"); clamped outside 5..30 kt.
    interpolation: linear
    speed_kt: [5, 10, 30]
    value:    [0.3, 0.5, 0.5]
  min_depth_rate_ft_s:
    source: "issue 10 item 3: mean depth rate over 10-90 % at least 1 ft/s from 10 kt up, 0.5 ft/s at 5 kt"
    interpolation: linear
    speed_kt: [5, 10, 30]
    value:    [0.5, 1.0, 1.0]

criteria:
  # --- turns: heading orders of any size up to 180 deg, ordered as steps ---
  - id: turn_mean_rate
    description: mean rate of the true heading over 10-90 % of a heading step, deg/s
    order: {kind: heading, shape: step}
    metric: mean_rate_10_90
    min: {table: min_turn_rate_deg_s}
    if_missing: fail          # 90 % of the change never reached
    source: "issue 10 item 3 (turns): at least 0.5 deg/s from 10 kt up, 0.3 deg/s at 5 kt"
  - id: turn_depth_excursion
    description: depth excursion during a course change (no depth change in the window), ft
    order: {kind: heading, shape: [step, ramp]}
    metric: depth_excursion_ft
    max: {table: depth_excursion_ft}
    if_missing: skip          # not applicable: a depth change was ordered in the window
    source: "issue 10 item 3 (turns): depth excursion within Table 3.3 (section 3.3)"
  # --- depth changes of up to 500 ft, ordered as steps ---
  - id: depth_change_mean_rate
    description: mean rate of the true depth over 10-90 % of a depth step, ft/s
    order: {kind: depth, shape: step}
    metric: mean_rate_10_90
    min: {table: min_depth_rate_ft_s}
    if_missing: fail
    source: "issue 10 item 3 (depth changes): at least 1 ft/s from 10 kt up, 0.5 ft/s at 5 kt"
  - id: depth_change_heading_deviation
    description: heading deviation during a depth change (no heading change in the window), deg
    order: {kind: depth, shape: [step, ramp]}
    metric: heading_deviation_deg
    max: 3.0
    if_missing: skip          # not applicable: a heading change was ordered in the window
    source: "issue 10 item 3 (depth changes): heading deviation at most 3 deg (section 3.3)"
  # --- limits for every case (turns, depth changes, both together, the speed ramp) ---
  - id: pitch_limit
    description: largest |pitch| over the run, deg
    metric: max_pitch_deg
    max: {table: pitch_limit_deg}     # config/criteria/envelope.yaml
    if_missing: fail          # no pitch recorded: undecided, not a pass
    source: "issue 10 item 3 (limits for every case): pitch within +-15 deg"
  - id: heading_overshoot
    description: heading overshoot beyond the ordered heading, deg
    order: {kind: heading, shape: [step, ramp]}
    metric: overshoot
    max: 5.0
    if_missing: fail
    source: "issue 10 item 3 (limits): overshoot at most 5 deg (section 3.3)"
  - id: depth_overshoot
    description: depth overshoot beyond the ordered depth, ft
    order: {kind: depth, shape: [step, ramp]}
    metric: overshoot
    max: {table: depth_overshoot_ft}  # config/criteria/envelope.yaml
    if_missing: fail
    source: "issue 10 item 3 (limits): overshoot at most 20 ft (section 3.3)"
  - id: heading_error_end_abs
    description: absolute heading error at the end of the order's window, deg
    order: {kind: heading}
    metric: error_end
    max_abs: 1.0
    if_missing: fail
    source: "issue 10 item 3 (limits): end error within 1 deg absolute (section 3.3)"
  - id: depth_error_end_abs
    description: absolute depth error at the end of the order's window, ft
    order: {kind: depth}
    metric: error_end
    max_abs: 5.0
    if_missing: fail
    source: "issue 10 item 3 (limits): end error within 5 ft absolute (section 3.3)"
  - id: heading_settle_deadline
    description: >-
      heading within 10 % of the change by |change| / minimum turn rate + the Table 3.2 time
      (metric: deadline - settle time, s, >= 0)
    order: {kind: heading, shape: [step, ramp]}
    metric: settle_margin_s
    min: 0.0
    if_missing: fail          # not within 10 % by the end of the window
    source: "issue 10 item 3 (limits): within 10 % of the change by (change / minimum rate) + Table 3.2, interpolated"
  - id: depth_settle_deadline
    description: >-
      depth within 10 % of the change by |change| / minimum depth rate + the Table 3.2 time
      (metric: deadline - settle time, s, >= 0)
    order: {kind: depth, shape: [step, ramp]}
    metric: settle_margin_s
    min: 0.0
    if_missing: fail
    source: "issue 10 item 3 (limits): within 10 % of the change by (change / minimum rate) + Table 3.2, interpolated"
  # --- held channels (the 5 -> 30 kt speed ramp, "keep 200 ft" during a turn): the limits
  #     above applied to a channel ordered to stay put, as thesis.yaml's stated extension ---
  - id: held_heading_deviation
    description: largest heading deviation while a heading is held (no change ordered), deg
    order: {kind: heading, shape: hold}
    metric: max_deviation
    max: 3.0
    if_missing: fail
    source: "extension (as thesis.yaml): 3 deg heading deviation (section 3.3) applied to a held heading"
  - id: held_depth_excursion
    description: largest depth excursion while a depth is held (no change ordered), ft
    order: {kind: depth, shape: hold}
    metric: max_deviation
    max: {table: depth_excursion_ft}
    if_missing: fail
    source: "extension (as thesis.yaml): Table 3.3 (at the speed of the order) applied to a held depth"

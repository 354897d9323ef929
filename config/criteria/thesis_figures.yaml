# Every time-domain figure Milliken (1984) reports for the compensated vehicle
# (sections 4.7.4, 4.7.5, 5.2.2, 5.2.3, 5.5.1), for side-by-side tables
# (sub_autopilot/analysis/thesis_figures.py, `sub-sil matrix`).
#
# Scenarios: step = simultaneous 10 deg / 30 ft steps; turn = 30 deg heading
# ramp over 100 s; dive = 50 ft depth ramp over 100 s (section 4.7.2).
# Times `at_s` are from the start of the order (the thesis's simulation time).
# Quantities (how our value is computed: thesis_figures.py):
#   settle_s              time to reach and stay within 10 % of the change (Table 3.2 definition)
#   error_pct_at          |error| in % of the change at at_s
#   error_at              |error| in deg / ft at at_s
#   value_at              heading (deg) or depth (ft) change from the start at at_s
#   max_deflection        largest deflection change from trim, deg (at_s = when)
#   overshoot             beyond the target, deg / ft
#   overshoot_pct         the same in % of the change
#   within_after_ramp_s   time after the end of the ramp until |error| <= band (turn: 29 deg = 1 deg band)
#   reached_after_ramp_s  time after the end of the ramp until the target is first reached
#   max_depth_excursion   largest |depth - held depth| during the turn, ft
#   depth_excursion_at    |depth - held depth| at at_s, ft
#   max_heading_deviation largest |heading - held heading| during the dive, deg
# `model: linear` entries are the thesis's linear-model simulation (kept for
# reference; the SIL runs compare with the nonlinear ones).
format: sub_autopilot.thesis_figures/1
# The thesis's own gains for each `gains` label (files in config/designs/), so that a
# run can reproduce a case with the gains the thesis used: its 20 kt design alone
# (sections 4.7, 5.2: also at 15 and 30 kt), or its 5/10/20 kt interpolation (5.5.1).
gains_files:
  "20 kt": [thesis_20kt.yaml]
  "scheduled (5/10 kt)": [thesis_schedule.yaml]
  "scheduled (10/20 kt)": [thesis_schedule.yaml]
source: "D. G. Milliken, Multivariable Control of an Underwater Vehicle, MIT/CSDL 1984"
speed_ranges:
  - {section: "5.2.1", gains: "20 kt", meets_specs_kt: [15, 30]}
  - {section: "5.3",   gains: "10 kt", meets_specs_kt: [8, 15]}
  - {section: "5.4",   gains: "5 kt",  meets_specs_kt: [5, 7]}
  - {section: "5.5",   gains: "5/10 kt", note: "7-8 kt: ten knot gains too slow, five knot gains too oscillatory"}
  - {section: "5.5.1", gains: "scheduled", note: "interpolated gains meet or better the specifications at all speeds tested (6, 7, 8, 9, 12, 15, 18 kt)"}
entries:
  # ------------------------------------------------------------------ 20 kt, 20 kt gains
  - id: 20kt_step_linear
    section: "4.7.4"
    speed_kt: 20
    scenario: step
    gains: "20 kt"
    model: linear
    figures:
      - {quantity: settle_s, kind: heading, value: 28}
      - {quantity: settle_s, kind: depth, value: 54}
      - {quantity: error_pct_at, kind: heading, at_s: 200, value: 0.8}
      - {quantity: error_pct_at, kind: depth, at_s: 200, value: 1.0}
  - id: 20kt_step
    section: "4.7.4"
    figure: "4.13"
    speed_kt: 20
    scenario: step
    gains: "20 kt"
    model: nonlinear
    run_length_s: 300
    spec_settle_s: 200
    figures:
      - {quantity: settle_s, kind: heading, value: 71}
      - {quantity: settle_s, kind: depth, value: 78}
      - {quantity: error_pct_at, kind: heading, at_s: 200, value: 2.245}
      - {quantity: error_pct_at, kind: depth, at_s: 200, value: 1.1}
      - {quantity: error_pct_at, kind: heading, at_s: 300, value: 0.7}
      - {quantity: error_pct_at, kind: depth, at_s: 300, value: 0.5}
      - {quantity: max_deflection, surface: rudder, value: 4.5, at_s: 7}
      - {quantity: max_deflection, surface: sternplane, value: 16.2, at_s: 2}
  - id: 20kt_turn_linear
    section: "4.7.5"
    speed_kt: 20
    scenario: turn
    gains: "20 kt"
    model: linear
    figures:
      - {quantity: within_after_ramp_s, kind: heading, band: 1.0, value: 60, note: "steady state 60 s after the ramp (160 s)"}
      - {quantity: error_pct_at, kind: heading, at_s: 160, value: 0.33}
      - {quantity: max_depth_excursion, kind: heading, value: 0.0, note: "essentially zero"}
  - id: 20kt_turn
    section: "4.7.5"
    figure: "4.14"
    speed_kt: 20
    scenario: turn
    gains: "20 kt"
    model: nonlinear
    run_length_s: 300
    figures:
      - {quantity: within_after_ramp_s, kind: heading, band: 1.0, value: 100, note: "within 3 % (1 deg) 100 s after the ramp"}
      - {quantity: value_at, kind: heading, at_s: 300, value: 29.7}
      - {quantity: max_depth_excursion, kind: heading, value: 3.3}
      - {quantity: depth_excursion_at, kind: heading, at_s: 300, value: 0.35}
  - id: 20kt_dive_linear
    section: "4.7.5"
    speed_kt: 20
    scenario: dive
    gains: "20 kt"
    model: linear
    figures:
      - {quantity: reached_after_ramp_s, kind: depth, value: 60}
      - {quantity: overshoot, kind: depth, value: 0.47}
      - {quantity: error_pct_at, kind: depth, at_s: 300, value: 0.3}
  - id: 20kt_dive
    section: "4.7.5"
    figure: "4.15"
    speed_kt: 20
    scenario: dive
    gains: "20 kt"
    model: nonlinear
    run_length_s: 300
    figures:
      - {quantity: reached_after_ramp_s, kind: depth, value: 48}
      - {quantity: overshoot, kind: depth, value: 1.3}
      - {quantity: overshoot_pct, kind: depth, value: 2.6}
      - {quantity: error_pct_at, kind: depth, at_s: 300, value: 0.7}
      - {quantity: max_heading_deviation, kind: depth, value: 0.0, note: "practically no course deviation"}
  # ------------------------------------------------------------------ 15 kt, 20 kt gains
  - id: 15kt_step_20kt_gains
    section: "5.2.2"
    figure: "5.1"
    speed_kt: 15
    scenario: step
    gains: "20 kt"
    model: nonlinear
    run_length_s: 300
    spec_settle_s: 250
    figures:
      - {quantity: settle_s, kind: heading, value: 80}
      - {quantity: settle_s, kind: depth, value: 149}
      - {quantity: error_pct_at, kind: heading, at_s: 250, value: 0.54}
      - {quantity: error_pct_at, kind: depth, at_s: 250, value: 0.025}
      - {quantity: error_at, kind: heading, at_s: 300, value: 0.027}
      - {quantity: error_pct_at, kind: heading, at_s: 300, value: 0.27}
      - {quantity: error_at, kind: depth, at_s: 300, value: 0.17}
      - {quantity: error_pct_at, kind: depth, at_s: 300, value: 0.57}
      - {quantity: max_deflection, surface: rudder, value: 4.5, at_s: 7}
      - {quantity: max_deflection, surface: sternplane, value: 16.2, at_s: 2}
  - id: 15kt_turn_20kt_gains
    section: "5.2.2"
    figure: "5.2"
    speed_kt: 15
    scenario: turn
    gains: "20 kt"
    model: nonlinear
    run_length_s: 300
    figures:
      - {quantity: within_after_ramp_s, kind: heading, band: 1.0, value: 47}
      - {quantity: value_at, kind: heading, at_s: 300, value: 29.7}
      - {quantity: max_depth_excursion, kind: heading, value: 2.93}
      - {quantity: depth_excursion_at, kind: heading, at_s: 300, value: 0.11}
  - id: 15kt_dive_20kt_gains
    section: "5.2.2"
    figure: "5.3"
    speed_kt: 15
    scenario: dive
    gains: "20 kt"
    model: nonlinear
    run_length_s: 300
    figures:
      - {quantity: reached_after_ramp_s, kind: depth, value: 145}
      - {quantity: overshoot, kind: depth, value: 0.3}
      - {quantity: overshoot_pct, kind: depth, value: 0.6}
      - {quantity: max_heading_deviation, kind: depth, value: 0.0, note: "practically no course deviation"}
  # ------------------------------------------------------------------ 30 kt, 20 kt gains
  - id: 30kt_step
    section: "5.2.3"
    figure: "5.4"
    speed_kt: 30
    scenario: step
    gains: "20 kt"
    model: nonlinear
    run_length_s: 300
    spec_settle_s: 100
    figures:
      - {quantity: settle_s, kind: heading, value: 17}
      - {quantity: settle_s, kind: depth, value: 46}
      - {quantity: error_at, kind: heading, at_s: 300, value: 0.093}
      - {quantity: error_pct_at, kind: heading, at_s: 300, value: 0.93}
      - {quantity: error_at, kind: depth, at_s: 300, value: 0.32}
      - {quantity: error_pct_at, kind: depth, at_s: 300, value: 1.07}
      - {quantity: overshoot, kind: heading, value: 0.66}
      - {quantity: overshoot, kind: depth, value: 2.82}
  - id: 30kt_turn
    section: "5.2.3"
    figure: "5.5"
    speed_kt: 30
    scenario: turn
    gains: "20 kt"
    model: nonlinear
    run_length_s: 300
    figures:
      - {quantity: within_after_ramp_s, kind: heading, band: 1.0, value: 80}
      - {quantity: value_at, kind: heading, at_s: 300, value: 29.8}
      - {quantity: max_depth_excursion, kind: heading, value: 4.7}
      - {quantity: depth_excursion_at, kind: heading, at_s: 300, value: 0.5}
  - id: 30kt_dive
    section: "5.2.3"
    figure: "5.6"
    speed_kt: 30
    scenario: dive
    gains: "20 kt"
    model: nonlinear
    run_length_s: 300
    figures:
      - {quantity: reached_after_ramp_s, kind: depth, value: 21}
      - {quantity: overshoot, kind: depth, value: 1.2}
      - {quantity: overshoot_pct, kind: depth, value: 2.4}
      - {quantity: error_pct_at, kind: depth, at_s: 300, value: 0.01}
      - {quantity: max_heading_deviation, kind: depth, value: 0.0, note: "essentially no course deviation"}
  # ------------------------------------------------------------------ scheduled gains
  - id: 7kt_step
    section: "5.5.1"
    figure: "5.11"
    speed_kt: 7
    scenario: step
    gains: "scheduled (5/10 kt)"
    model: nonlinear
    run_length_s: 600
    spec_settle_s: 360
    figures:
      - {quantity: settle_s, kind: heading, value: 100}
      - {quantity: settle_s, kind: depth, value: 244}
      - {quantity: error_at, kind: heading, at_s: 600, value: 0.096}
      - {quantity: error_pct_at, kind: heading, at_s: 600, value: 0.96}
      - {quantity: error_at, kind: depth, at_s: 600, value: 0.0039}
      - {quantity: error_pct_at, kind: depth, at_s: 600, value: 0.013}
      - {quantity: max_deflection, surface: rudder, value: 7.5, at_s: 12}
      - {quantity: max_deflection, surface: sternplane, value: 24.4, at_s: 4}
  - id: 7kt_turn
    section: "5.5.1"
    figure: "5.12"
    speed_kt: 7
    scenario: turn
    gains: "scheduled (5/10 kt)"
    model: nonlinear
    run_length_s: 600
    figures:
      - {quantity: within_after_ramp_s, kind: heading, band: 1.0, value: 300}
      - {quantity: value_at, kind: heading, at_s: 600, value: 29.6}
      - {quantity: max_depth_excursion, kind: heading, value: 0.12}
  - id: 7kt_dive
    section: "5.5.1"
    figure: "5.13"
    speed_kt: 7
    scenario: dive
    gains: "scheduled (5/10 kt)"
    model: nonlinear
    run_length_s: 600
    figures:
      - {quantity: reached_after_ramp_s, kind: depth, value: 350}
      - {quantity: overshoot, kind: depth, value: 0.13}
      - {quantity: overshoot_pct, kind: depth, value: 0.26}
  - id: 15kt_step
    section: "5.5.1"
    figure: "5.14"
    speed_kt: 15
    scenario: step
    gains: "scheduled (10/20 kt)"
    model: nonlinear
    run_length_s: 400
    spec_settle_s: 220
    figures:
      - {quantity: settle_s, kind: heading, value: 82}
      - {quantity: settle_s, kind: depth, value: 100}
      - {quantity: error_at, kind: heading, at_s: 400, value: 0.064}
      - {quantity: error_pct_at, kind: heading, at_s: 400, value: 0.64}
      - {quantity: error_at, kind: depth, at_s: 400, value: 0.44}
      - {quantity: error_pct_at, kind: depth, at_s: 400, value: 1.46}
  - id: 15kt_turn
    section: "5.5.1"
    figure: "5.15"
    speed_kt: 15
    scenario: turn
    gains: "scheduled (10/20 kt)"
    model: nonlinear
    run_length_s: 400
    figures:
      - {quantity: within_after_ramp_s, kind: heading, band: 1.0, value: 160}
      - {quantity: value_at, kind: heading, at_s: 400, value: 29.7}
      - {quantity: max_depth_excursion, kind: heading, value: 2.3}
      - {quantity: depth_excursion_at, kind: heading, at_s: 400, value: 0.13}
  - id: 15kt_dive
    section: "5.5.1"
    figure: "5.16"
    speed_kt: 15
    scenario: dive
    gains: "scheduled (10/20 kt)"
    model: nonlinear
    run_length_s: 400
    figures:
      - {quantity: reached_after_ramp_s, kind: depth, value: 60}
      - {quantity: overshoot, kind: depth, value: 2.7}
      - {quantity: overshoot_pct, kind: depth, value: 5.4}
      - {quantity: error_pct_at, kind: depth, at_s: 400, value: 1.34}
      - {quantity: error_at, kind: depth, at_s: 400, value: 0.67}

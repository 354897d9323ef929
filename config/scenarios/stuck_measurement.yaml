description: >-
  The heading and depth values stop changing at t = 50 s during the dive ramp but keep
  fresh stamps for 10 s (a stuck sensor).  The stamp check cannot see it; the monitor
  does (stuck: bit-identical values for 1 s while the references move): safe hold until the
  values move again.
duration_s: 300
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 0.0}
  - {t_s: 0, depth_ft: 150.0, over_s: 100}
faults:
  - {t_s: 50, kind: stuck, topic: measurement, duration_s: 10}

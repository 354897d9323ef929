description: >-
  The measurement driver republishes its last sample (old stamp) for 10 s from
  t = 50 s during the dive ramp: detected as stale after the 2 s timeout.
duration_s: 300
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 0.0}
  - {t_s: 0, depth_ft: 150.0, over_s: 100}
faults:
  - {t_s: 50, kind: freeze, topic: measurement, duration_s: 10}

description: >-
  Depth measurement NaN for 5 s from t = 60 s during the step response: the
  controller goes to the safe state at once and resumes when finite data returns.
duration_s: 300
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}
faults:
  - {t_s: 60, kind: nan, topic: measurement, field: depth, duration_s: 5}

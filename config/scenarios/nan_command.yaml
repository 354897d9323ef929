description: >-
  The command topic carries NaN on every surface for 3 s from t = 20 s: the
  actuator never passes it on, holds its output and reports.
duration_s: 300
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}
faults:
  - {t_s: 20, kind: nan, topic: surfaces/command, field: all, duration_s: 3}

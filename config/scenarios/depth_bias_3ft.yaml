description: >-
  The depth reading steps 3 ft deep (bias +3 ft) at t = 100 s while the boat holds 100 ft.
  Detected by the step test on the MBC's depth innovation (innovation_step): latched alarm,
  mode sensor_fault, tracking continues on the reading (the boat settles 3 ft shallow).
duration_s: 250
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 0.0}
  - {t_s: 0, depth_ft: 100.0}
faults:
  - {t_s: 100, kind: bias, topic: measurement, field: depth, value: 3.0, duration_s: 150}

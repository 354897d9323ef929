description: >-
  The depth sensor reads 5 ft shallow (bias -5 ft) from t = 100 s during a held depth.
  The step is detected by the step test on the MBC's depth innovation (innovation_step,
  latched alarm, mode sensor_fault); tracking continues on the reading, so the boat settles
  5 ft deeper than ordered.  A bias present since the start could not be detected at all.
duration_s: 300
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 0.0}
  - {t_s: 0, depth_ft: 100.0}
faults:
  - {t_s: 100, kind: bias, topic: measurement, field: depth, value: -5.0, duration_s: 200}

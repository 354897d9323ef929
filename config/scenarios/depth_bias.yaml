description: >-
  The depth sensor reads 5 ft shallow (bias -5 ft) from t = 100 s during a held depth.
  Not detectable without a second sensor: the autopilot holds the biased depth, so
  the boat settles 5 ft deeper than ordered.  Shows the limit of single-sensor checks.
duration_s: 300
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 0.0}
  - {t_s: 0, depth_ft: 100.0}
faults:
  - {t_s: 100, kind: bias, topic: measurement, field: depth, value: -5.0, duration_s: 200}

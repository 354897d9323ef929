description: >-
  The speed log reads -20 kt for the boat's +20 kt for 20 s from t = 30 s of the 10 deg /
  130 ft step response.  Gated (speed): the schedule holds the last plausible speed.
duration_s: 150
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}
faults:
  - {t_s: 30, kind: scale, topic: measurement, field: speed, value: -1.0, duration_s: 20}

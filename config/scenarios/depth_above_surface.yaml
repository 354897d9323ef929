description: >-
  The depth reading goes 150 ft shallow for 10 s from t = 60 s while the boat holds 130 ft:
  it reads -20 ft, above the surface.  Gated (depth_range): safe hold, then resume.
duration_s: 150
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}
faults:
  - {t_s: 60, kind: bias, topic: measurement, field: depth, value: -150.0, duration_s: 10}

description: >-
  30 deg course change as one ramp order over 100 s (0.3 deg/s), depth held
  (section 4.7.5, Figure 4.14: depth excursion 3.3 ft at 20 kt; Table 3.3 allows 15 ft).
duration_s: 300
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 30.0, over_s: 100}
  - {t_s: 0, depth_ft: 100.0}

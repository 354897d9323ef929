description: >-
  50 ft depth change as one ramp order over 100 s (0.5 ft/s), heading held
  (section 4.7.5, Figure 4.15: heading deviation practically zero; specification 3 deg).
duration_s: 300
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 0.0}
  - {t_s: 0, depth_ft: 150.0, over_s: 100}

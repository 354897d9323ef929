description: >-
  120 deg course change and 200 ft depth change ordered together as steps (issue 10).
  Duration: 120 deg / 0.3 deg/s + 400 s at 5 kt, plus 100 s.
duration_s: 900
speed_kt: 15
initial: {heading_deg: 0.0, depth_ft: 150.0}
orders:
  - {t_s: 0, heading_deg: 120.0}
  - {t_s: 0, depth_ft: 350.0}

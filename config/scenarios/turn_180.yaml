description: >-
  180 deg course change ordered as a step, depth held at 200 ft: the largest turn an order
  can ask (the shaped reference goes to starboard, the documented tie-break).  Duration:
  180 deg / 0.3 deg/s + the 400 s Table 3.2 time at 5 kt, plus 100 s to judge the end.
duration_s: 1100
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 200.0}
orders:
  - {t_s: 0, heading_deg: 180.0}
  - {t_s: 0, depth_ft: 200.0}

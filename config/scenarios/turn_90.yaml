description: >-
  90 deg course change ordered as a step, depth held at 200 ft (issue 10: at 30 kt the
  wave-1 autopilot let the boat sink 151 ft; Table 3.3 allows 20 ft above 20 kt).  The
  duration covers the slowest case: 90 deg / 0.3 deg/s + the 400 s Table 3.2 time at 5 kt.
duration_s: 800
speed_kt: 30
initial: {heading_deg: 0.0, depth_ft: 200.0}
orders:
  - {t_s: 0, heading_deg: 90.0}
  - {t_s: 0, depth_ft: 200.0}

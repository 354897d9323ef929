description: >-
  A 90 deg course change ordered during the 5 -> 30 kt speed ramp (issue 10), depth held
  at 200 ft: the schedule, the shaping limits and the feedforward move with the speed
  while the boat turns.
duration_s: 900
speed_kt: 5
initial: {heading_deg: 0.0, depth_ft: 200.0}
orders:
  - {t_s: 0, depth_ft: 200.0}
  - {t_s: 200, heading_deg: 90.0}
speed_profile:
  - {t_s: 0, speed_kt: 5}
  - {t_s: 500, speed_kt: 30}

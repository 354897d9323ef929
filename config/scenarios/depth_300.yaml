description: >-
  300 ft depth change ordered as a step, heading held (issue 10: at 10 kt the wave-1
  autopilot was 44 % short after 900 s).  Duration: 300 ft / 0.5 ft/s + 400 s at 5 kt.
duration_s: 1100
speed_kt: 10
initial: {heading_deg: 0.0, depth_ft: 200.0}
orders:
  - {t_s: 0, heading_deg: 0.0}
  - {t_s: 0, depth_ft: 500.0}

description: >-
  500 ft depth change ordered as a step, heading held: the largest change of the issue-10
  targets.  Duration: 500 ft / 0.5 ft/s + 400 s at 5 kt, plus 100 s to judge the end.
duration_s: 1500
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 0.0}
  - {t_s: 0, depth_ft: 600.0}

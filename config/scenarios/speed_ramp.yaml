description: >-
  Shaft speed ramped from 5 to 30 kt over 500 s while heading and depth are held
  (issue 5: the gain schedule across its whole range, through 7-8 kt and the
  15 kt error-limit switch).
duration_s: 600
speed_kt: 5
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 0.0}
  - {t_s: 0, depth_ft: 100.0}
speed_profile:
  - {t_s: 0, speed_kt: 5}
  - {t_s: 50, speed_kt: 5}
  - {t_s: 550, speed_kt: 30}

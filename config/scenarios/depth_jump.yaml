description: >-
  The depth reading jumps by +1000 ft for 20 s from t = 30 s during the 10 deg / 130 ft step
  response at 20 kt (issue 11: before the gates the boat went 66 ft off its ordered depth).
  The jump is beyond what the vehicle can do in one period (1.1 x speed x time + 6 ft): the
  samples are not used (safe hold, reported depth_jump) and tracking resumes bumplessly.
duration_s: 150
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}
faults:
  - {t_s: 30, kind: bias, topic: measurement, field: depth, value: 1000.0, duration_s: 20}

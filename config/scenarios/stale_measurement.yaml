description: >-
  The measurement topic stops for 10 s in the middle of the dive ramp (t = 50 s).
  After 2 s the controller goes to the safe state (trim surfaces), then resumes
  without a jump when measurements return.
duration_s: 300
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 0.0}
  - {t_s: 0, depth_ft: 150.0, over_s: 100}
faults:
  - {t_s: 50, kind: drop, topic: measurement, duration_s: 10}

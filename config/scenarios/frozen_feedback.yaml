description: >-
  The actual-deflection feedback freezes (the last message republished) for 5 s from t = 3 s,
  while the surfaces move for the 10 deg / 130 ft step.  Detected (frozen_feedback): the
  estimator uses the actuator model of its own commands, as for missing feedback.
duration_s: 150
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}
faults:
  - {t_s: 3, kind: freeze, topic: surfaces/actual, duration_s: 5}

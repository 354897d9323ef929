description: >-
  The actual-deflection feedback carries NaN on every surface for 5 s from t = 20 s
  during the step response: the estimator uses the actuator model of its own
  commands meanwhile (fault reported); the surfaces themselves are unaffected.
duration_s: 300
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}
faults:
  - {t_s: 20, kind: nan, topic: surfaces/actual, field: all, duration_s: 5}

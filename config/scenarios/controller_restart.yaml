description: >-
  The controller is killed at t = 40 s in the middle of the turn ramp and
  restarted 2 s later; it receives the current orders again (transient-local),
  re-initializes its estimator from the measurements and carries on.
duration_s: 300
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 30.0, over_s: 100}
  - {t_s: 0, depth_ft: 100.0}
faults:
  - {t_s: 40, kind: kill, node: controller, restart_after_s: 2}

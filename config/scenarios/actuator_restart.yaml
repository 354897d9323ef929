description: >-
  The actuator is killed at t = 30 s during the step response and restarted 3 s later:
  the surfaces stay where they are meanwhile (so the last actual deflections the
  controller received stay true), the controller reports the surfaces not following
  their commands after 2 s, and the restarted actuator carries on from the present
  deflections.
duration_s: 300
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}
faults:
  - {t_s: 30, kind: kill, node: actuator, restart_after_s: 3}

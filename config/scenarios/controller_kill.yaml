description: >-
  The controller is killed for good (SIGKILL) at t = 20 s during the 10 deg / 30 ft step
  response.  Lockstep: the plant holds the clock at 20 s while the runner kills it and tells the
  actuator, which steps every period from 20 s with the safe state (the trim the controller sent
  with its last command); the run completes.  Two runs give identical vehicle states (issue 11).
duration_s: 60
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}
faults:
  - {t_s: 20, kind: kill, node: controller}

description: >-
  The recorder is killed with SIGKILL at t = 100 s (ROS runner only; lockstep: while the plant
  holds the clock there).  The bag must be readable, and hold every message sent more than
  flush_interval_s (0.5 s of wall time) plus one flush-timer period (0.25 s) before the kill;
  the rest of the graph completes the run.
duration_s: 200
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}
faults:
  - {t_s: 100, kind: kill, node: recorder}

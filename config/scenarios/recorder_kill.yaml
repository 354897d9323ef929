description: >-
  The recorder is killed with SIGKILL at t = 100 s (ROS runner only): the bag
  must be readable up to at most 1 s before the kill.
duration_s: 200
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}
faults:
  - {t_s: 100, kind: kill, node: recorder}

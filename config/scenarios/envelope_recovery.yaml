description: >-
  The sternplane jams at 10 deg dive for 15 s from t = 20 s at 20 kt, holding 300 ft with the
  order envelope's deepest depth at 320 ft: the boat dives through 340 ft (320 + the 20 ft
  allowed overshoot), the envelope recovery takes over (alarm; sternplane and fairwater rise
  at the rate limit, heading held) once the plane is free, and hands back when the boat is
  within 320 ft.
duration_s: 200
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 300.0}
envelope: {min_depth_ft: 0, max_depth_ft: 320}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 300.0}
faults:
  - {t_s: 20, kind: jam, surface: sternplane, angle_deg: 10.0, duration_s: 15}

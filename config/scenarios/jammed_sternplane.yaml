description: >-
  Sternplane jammed at 10 deg dive at t = 20 s at 20 kt during a course change
  (a casualty the thesis mentions, section 2.3.4).  The autopilot reports that
  the sternplane does not follow its command; heading control continues.
duration_s: 120
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 300.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 300.0}
faults:
  - {t_s: 20, kind: jam, surface: sternplane, angle_deg: 10.0}

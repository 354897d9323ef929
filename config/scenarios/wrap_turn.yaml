description: >-
  Heading order across north: from 350 deg, order 10 deg as a ramp at 0.3 deg/s.
  The autopilot turns 20 deg to starboard through 0/360, not 340 deg to port.
duration_s: 200
speed_kt: 20
initial: {heading_deg: 350.0, depth_ft: 100.0}
orders:
  - {t_s: 0, depth_ft: 100.0}
  - {t_s: 0, heading_deg: 10.0, rate_deg_s: 0.3}

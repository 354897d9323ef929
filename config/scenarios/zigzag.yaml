description: >-
  Heading zig-zag at 20 kt (issue 10): orders alternating +20 and -20 deg about the base
  heading every 90 s for 4 cycles, depth held; each change within the 5 deg overshoot limit.
duration_s: 900
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 200.0}
orders:
  - {t_s: 0, depth_ft: 200.0}
  - {t_s: 0, heading_deg: 20.0}
  - {t_s: 90, heading_deg: -20.0}
  - {t_s: 180, heading_deg: 20.0}
  - {t_s: 270, heading_deg: -20.0}
  - {t_s: 360, heading_deg: 20.0}
  - {t_s: 450, heading_deg: -20.0}
  - {t_s: 540, heading_deg: 20.0}
  - {t_s: 630, heading_deg: -20.0}
  - {t_s: 720, heading_deg: 0.0}

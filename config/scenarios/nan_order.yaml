description: >-
  Bad orders during a held course and depth: NaN heading, infinite depth, a depth
  outside the envelope, a ramp with rate 0 and an unknown frame.  Each is rejected
  with a reason; the previous valid order (10 deg, 130 ft) stays in force.
duration_s: 300
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}
faults:
  - {t_s: 100, kind: order, order: {heading_deg: .nan}}
  - {t_s: 110, kind: order, order: {depth_ft: .inf}}
  - {t_s: 120, kind: order, order: {depth_ft: 5000.0}}
  - {t_s: 130, kind: order, order: {heading_deg: 40.0, rate_deg_s: 0.0}}
  - {t_s: 140, kind: order, order: {depth_ft: 200.0, frame_id: base_link}}

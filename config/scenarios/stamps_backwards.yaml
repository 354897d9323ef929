description: >-
  The measurement stamps jump 1 s back for 10 s from t = 30 s of the 10 deg / 130 ft step
  response (out-of-order samples).  Gated (stamp_backwards) until they pass the last accepted
  stamp again: safe hold, then the delayed samples are used (age 1 s, inside the 2 s timeout).
duration_s: 150
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}
faults:
  - {t_s: 30, kind: stamp, topic: measurement, value: -1.0, duration_s: 10}

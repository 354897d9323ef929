description: >-
  The depth reading drifts at +0.2 ft/s from t = 100 s for 100 s while the boat holds 100 ft
  (a drifting sensor).  Found by the drift test on the MBC's innovation in steady flight
  (innovation_drift, at 108 s; docs/safety.md): latched alarm, mode sensor_fault, tracking
  continues on the reading, so the boat still follows it (17 ft shallow at 200 s).  When the
  drift ends the reading jumps back 20 ft: gated (depth_jump).
duration_s: 250
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 0.0}
  - {t_s: 0, depth_ft: 100.0}
faults:
  - {t_s: 100, kind: drift, topic: measurement, field: depth, value: 0.2, duration_s: 100}

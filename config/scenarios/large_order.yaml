description: >-
  90 deg course change and 300 ft depth change ordered as simultaneous steps
  (issue 6: with the rate and travel limits active, the estimator must see the
  actual deflections so the order completes without wind-up overshoot).
duration_s: 900
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 90.0}
  - {t_s: 0, depth_ft: 400.0}

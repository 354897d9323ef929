description: >-
  Simultaneous 10 deg heading and 30 ft depth steps from straight, level trim
  (Milliken 1984 sections 4.7.2 and 4.7.4, Figure 4.13: at 20 kt the nonlinear
  run settles within 10% in 71 s (heading) and 78 s (depth); Table 3.2 allows 200 s).
  500 s: the Table 3.2 time at the slowest speed (400 s at 5 kt) plus 100 s, so that the
  3 % error at the spec time can be judged at every speed (issue 10).
duration_s: 500
speed_kt: 20
initial: {heading_deg: 0.0, depth_ft: 100.0}
orders:
  - {t_s: 0, heading_deg: 10.0}
  - {t_s: 0, depth_ft: 130.0}

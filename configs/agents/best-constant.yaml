# Tuned parameters of the `best-constant` agent (the best constant (look-ahead, speed) under the field conditions).
# Written by: python -m baselines.tune best-constant --jobs 2 --no-progress
# Date: 2026-12-15T11:33:30+00:00  (git 247438061d42aad480533b0b962098a620ea7a76, 100 val scenarios, realism field, 119 s with --jobs 2)
# Selection: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates on the val episodes; the first grid point wins exact ties).
agent: best-constant
params: {lookahead_wb: 1.0, speed_ratio: 0.96}
tuning:
  split: val
  split_hash: 4d8eddb20443b71a2027f5dedfd0e338ade5c9760c9e326cab5ba07ea3016398
  episodes: 100
  realism: field
  vehicle: df2204
  rule: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates
    on the val episodes; the first grid point wins exact ties)
  note: the best constant (look-ahead, speed) under the field conditions
  command: python -m baselines.tune best-constant --jobs 2 --no-progress
  date: '2026-12-15T11:33:30+00:00'
  git_commit: 247438061d42aad480533b0b962098a620ea7a76
  wall_time_s: 118.5
  jobs: 2
  grid:
    lookahead_wb: [0.4, 0.5, 0.6, 0.75, 1.0]
    speed_ratio: [0.96, 1.0]
  fixed: {}
  best:
    params: {lookahead_wb: 1.0, speed_ratio: 0.96}
    n: 100
    collisions: 0
    successes: 100
    detour_lateral_rmse_iqm_cm: 10.1579
    lateral_rmse_iqm_cm: 9.2517
    lateral_max_iqm_cm: 19.2236
    mean_speed_mps: 1.0276
  scores:
  - params: {lookahead_wb: 0.4, speed_ratio: 0.96}
    n: 100
    collisions: 23
    successes: 54
    detour_lateral_rmse_iqm_cm: 23.3023
    lateral_rmse_iqm_cm: 26.0066
    lateral_max_iqm_cm: 75.5673
    mean_speed_mps: 1.0281
  - params: {lookahead_wb: 0.4, speed_ratio: 1.0}
    n: 100
    collisions: 27
    successes: 48
    detour_lateral_rmse_iqm_cm: 30.7431
    lateral_rmse_iqm_cm: 33.1118
    lateral_max_iqm_cm: 103.0958
    mean_speed_mps: 1.0698
  - params: {lookahead_wb: 0.5, speed_ratio: 0.96}
    n: 100
    collisions: 12
    successes: 75
    detour_lateral_rmse_iqm_cm: 6.8891
    lateral_rmse_iqm_cm: 7.4233
    lateral_max_iqm_cm: 16.2128
    mean_speed_mps: 1.0278
  - params: {lookahead_wb: 0.5, speed_ratio: 1.0}
    n: 100
    collisions: 13
    successes: 73
    detour_lateral_rmse_iqm_cm: 9.2528
    lateral_rmse_iqm_cm: 11.2232
    lateral_max_iqm_cm: 27.4175
    mean_speed_mps: 1.0698
  - params: {lookahead_wb: 0.6, speed_ratio: 0.96}
    n: 100
    collisions: 4
    successes: 91
    detour_lateral_rmse_iqm_cm: 6.3514
    lateral_rmse_iqm_cm: 6.0819
    lateral_max_iqm_cm: 11.4329
    mean_speed_mps: 1.0277
  - params: {lookahead_wb: 0.6, speed_ratio: 1.0}
    n: 100
    collisions: 5
    successes: 91
    detour_lateral_rmse_iqm_cm: 6.551
    lateral_rmse_iqm_cm: 6.191
    lateral_max_iqm_cm: 11.9464
    mean_speed_mps: 1.0698
  - params: {lookahead_wb: 0.75, speed_ratio: 0.96}
    n: 100
    collisions: 2
    successes: 98
    detour_lateral_rmse_iqm_cm: 7.3914
    lateral_rmse_iqm_cm: 6.9129
    lateral_max_iqm_cm: 13.5332
    mean_speed_mps: 1.0276
  - params: {lookahead_wb: 0.75, speed_ratio: 1.0}
    n: 100
    collisions: 2
    successes: 97
    detour_lateral_rmse_iqm_cm: 7.6648
    lateral_rmse_iqm_cm: 7.1059
    lateral_max_iqm_cm: 13.9276
    mean_speed_mps: 1.0698
  - params: {lookahead_wb: 1.0, speed_ratio: 0.96}
    n: 100
    collisions: 0
    successes: 100
    detour_lateral_rmse_iqm_cm: 10.1579
    lateral_rmse_iqm_cm: 9.2517
    lateral_max_iqm_cm: 19.2236
    mean_speed_mps: 1.0276
  - params: {lookahead_wb: 1.0, speed_ratio: 1.0}
    n: 100
    collisions: 0
    successes: 100
    detour_lateral_rmse_iqm_cm: 10.2152
    lateral_rmse_iqm_cm: 9.315
    lateral_max_iqm_cm: 18.9869
    mean_speed_mps: 1.0698

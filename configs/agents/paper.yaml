# Tuned parameters of the `paper` agent (the paper gives no look-ahead: the fixed look-ahead that is best on val under the default (field) conditions at the scenario's nominal speed (the ideal-realism optimum is degenerate: always the shortest look-ahead allowed, which diverges under lag and dead time)).
# Written by: python -m baselines.tune paper --jobs 2 --no-progress
# Date: 2026-12-15T11:34:41+00:00  (git 247438061d42aad480533b0b962098a620ea7a76, 100 val scenarios, realism field, 64 s with --jobs 2)
# Selection: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates on the val episodes; the first grid point wins exact ties).
agent: paper
params: {speed_ratio: 1.0, lookahead_wb: 1.0}
tuning:
  split: val
  split_hash: 4d8eddb20443b71a2027f5dedfd0e338ade5c9760c9e326cab5ba07ea3016398
  episodes: 100
  realism: field
  vehicle: df2204
  rule: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates
    on the val episodes; the first grid point wins exact ties)
  note: 'the paper gives no look-ahead: the fixed look-ahead that is best on val under the default (field)
    conditions at the scenario''s nominal speed (the ideal-realism optimum is degenerate: always the shortest
    look-ahead allowed, which diverges under lag and dead time)'
  command: python -m baselines.tune paper --jobs 2 --no-progress
  date: '2026-12-15T11:34:41+00:00'
  git_commit: 247438061d42aad480533b0b962098a620ea7a76
  wall_time_s: 63.8
  jobs: 2
  grid:
    lookahead_wb: [0.4, 0.5, 0.6, 0.75, 1.0, 1.5]
  fixed: {speed_ratio: 1.0}
  best:
    params: {speed_ratio: 1.0, lookahead_wb: 1.0}
    n: 100
    collisions: 0
    successes: 100
    detour_lateral_rmse_iqm_cm: 10.2152
    lateral_rmse_iqm_cm: 9.315
    lateral_max_iqm_cm: 18.9869
    mean_speed_mps: 1.0698
  scores:
  - params: {speed_ratio: 1.0, lookahead_wb: 0.4}
    n: 100
    collisions: 27
    successes: 48
    detour_lateral_rmse_iqm_cm: 30.7431
    lateral_rmse_iqm_cm: 33.1118
    lateral_max_iqm_cm: 103.0958
    mean_speed_mps: 1.0698
  - params: {speed_ratio: 1.0, lookahead_wb: 0.5}
    n: 100
    collisions: 13
    successes: 73
    detour_lateral_rmse_iqm_cm: 9.2528
    lateral_rmse_iqm_cm: 11.2232
    lateral_max_iqm_cm: 27.4175
    mean_speed_mps: 1.0698
  - params: {speed_ratio: 1.0, lookahead_wb: 0.6}
    n: 100
    collisions: 5
    successes: 91
    detour_lateral_rmse_iqm_cm: 6.551
    lateral_rmse_iqm_cm: 6.191
    lateral_max_iqm_cm: 11.9464
    mean_speed_mps: 1.0698
  - params: {speed_ratio: 1.0, lookahead_wb: 0.75}
    n: 100
    collisions: 2
    successes: 97
    detour_lateral_rmse_iqm_cm: 7.6648
    lateral_rmse_iqm_cm: 7.1059
    lateral_max_iqm_cm: 13.9276
    mean_speed_mps: 1.0698
  - params: {speed_ratio: 1.0, lookahead_wb: 1.0}
    n: 100
    collisions: 0
    successes: 100
    detour_lateral_rmse_iqm_cm: 10.2152
    lateral_rmse_iqm_cm: 9.315
    lateral_max_iqm_cm: 18.9869
    mean_speed_mps: 1.0698
  - params: {speed_ratio: 1.0, lookahead_wb: 1.5}
    n: 100
    collisions: 5
    successes: 95
    detour_lateral_rmse_iqm_cm: 21.7425
    lateral_rmse_iqm_cm: 17.3157
    lateral_max_iqm_cm: 42.739
    mean_speed_mps: 1.0698

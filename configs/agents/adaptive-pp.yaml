# Tuned parameters of the `adaptive-pp` agent (L_d = clamp(v t_la, L_min, L_max) with v the sensed speed).
# Written by: python -m baselines.tune adaptive-pp --jobs 2 --no-progress
# Date: 2026-12-15T11:36:50+00:00  (git 26289eed90139c91d3faf938b4df0a2d604c4627, 100 val scenarios, realism field, 129 s with --jobs 2)
# Selection: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates on the val episodes; the first grid point wins exact ties).
agent: adaptive-pp
params: {l_max_wb: 2.0, t_la_s: 1.5, l_min_wb: 0.5, speed_ratio: 1.0}
tuning:
  split: val
  split_hash: 4d8eddb20443b71a2027f5dedfd0e338ade5c9760c9e326cab5ba07ea3016398
  episodes: 100
  realism: field
  vehicle: df2204
  rule: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates
    on the val episodes; the first grid point wins exact ties)
  note: L_d = clamp(v t_la, L_min, L_max) with v the sensed speed
  command: python -m baselines.tune adaptive-pp --jobs 2 --no-progress
  date: '2026-12-15T11:36:50+00:00'
  git_commit: 26289eed90139c91d3faf938b4df0a2d604c4627
  wall_time_s: 128.6
  jobs: 2
  grid:
    t_la_s: [0.5, 1.0, 1.5]
    l_min_wb: [0.3, 0.5]
    speed_ratio: [0.96, 1.0]
  fixed: {l_max_wb: 2.0}
  best:
    params: {l_max_wb: 2.0, t_la_s: 1.5, l_min_wb: 0.5, speed_ratio: 1.0}
    n: 100
    collisions: 4
    successes: 93
    detour_lateral_rmse_iqm_cm: 6.3925
    lateral_rmse_iqm_cm: 6.1474
    lateral_max_iqm_cm: 11.6665
    mean_speed_mps: 1.0698
  scores:
  - params: {l_max_wb: 2.0, t_la_s: 0.5, l_min_wb: 0.3, speed_ratio: 0.96}
    n: 100
    collisions: 32
    successes: 23
    detour_lateral_rmse_iqm_cm: 70.6338
    lateral_rmse_iqm_cm: 74.8754
    lateral_max_iqm_cm: 227.7358
    mean_speed_mps: 1.0286
  - params: {l_max_wb: 2.0, t_la_s: 0.5, l_min_wb: 0.3, speed_ratio: 1.0}
    n: 100
    collisions: 35
    successes: 21
    detour_lateral_rmse_iqm_cm: 84.4245
    lateral_rmse_iqm_cm: 79.7829
    lateral_max_iqm_cm: 238.4645
    mean_speed_mps: 1.0698
  - params: {l_max_wb: 2.0, t_la_s: 0.5, l_min_wb: 0.5, speed_ratio: 0.96}
    n: 100
    collisions: 12
    successes: 75
    detour_lateral_rmse_iqm_cm: 6.8891
    lateral_rmse_iqm_cm: 7.4233
    lateral_max_iqm_cm: 16.2128
    mean_speed_mps: 1.0278
  - params: {l_max_wb: 2.0, t_la_s: 0.5, l_min_wb: 0.5, speed_ratio: 1.0}
    n: 100
    collisions: 13
    successes: 73
    detour_lateral_rmse_iqm_cm: 9.2528
    lateral_rmse_iqm_cm: 11.2232
    lateral_max_iqm_cm: 27.4175
    mean_speed_mps: 1.0698
  - params: {l_max_wb: 2.0, t_la_s: 1.0, l_min_wb: 0.3, speed_ratio: 0.96}
    n: 100
    collisions: 31
    successes: 36
    detour_lateral_rmse_iqm_cm: 50.4884
    lateral_rmse_iqm_cm: 56.4633
    lateral_max_iqm_cm: 180.2149
    mean_speed_mps: 1.0281
  - params: {l_max_wb: 2.0, t_la_s: 1.0, l_min_wb: 0.3, speed_ratio: 1.0}
    n: 100
    collisions: 35
    successes: 35
    detour_lateral_rmse_iqm_cm: 56.8717
    lateral_rmse_iqm_cm: 58.0754
    lateral_max_iqm_cm: 177.2115
    mean_speed_mps: 1.0698
  - params: {l_max_wb: 2.0, t_la_s: 1.0, l_min_wb: 0.5, speed_ratio: 0.96}
    n: 100
    collisions: 12
    successes: 75
    detour_lateral_rmse_iqm_cm: 6.8891
    lateral_rmse_iqm_cm: 7.4233
    lateral_max_iqm_cm: 16.2128
    mean_speed_mps: 1.0278
  - params: {l_max_wb: 2.0, t_la_s: 1.0, l_min_wb: 0.5, speed_ratio: 1.0}
    n: 100
    collisions: 13
    successes: 73
    detour_lateral_rmse_iqm_cm: 9.2528
    lateral_rmse_iqm_cm: 11.2232
    lateral_max_iqm_cm: 27.4175
    mean_speed_mps: 1.0698
  - params: {l_max_wb: 2.0, t_la_s: 1.5, l_min_wb: 0.3, speed_ratio: 0.96}
    n: 100
    collisions: 8
    successes: 89
    detour_lateral_rmse_iqm_cm: 5.8075
    lateral_rmse_iqm_cm: 5.6353
    lateral_max_iqm_cm: 11.1484
    mean_speed_mps: 1.0277
  - params: {l_max_wb: 2.0, t_la_s: 1.5, l_min_wb: 0.3, speed_ratio: 1.0}
    n: 100
    collisions: 8
    successes: 90
    detour_lateral_rmse_iqm_cm: 6.3648
    lateral_rmse_iqm_cm: 6.0285
    lateral_max_iqm_cm: 11.8409
    mean_speed_mps: 1.0698
  - params: {l_max_wb: 2.0, t_la_s: 1.5, l_min_wb: 0.5, speed_ratio: 0.96}
    n: 100
    collisions: 5
    successes: 93
    detour_lateral_rmse_iqm_cm: 6.0028
    lateral_rmse_iqm_cm: 5.7973
    lateral_max_iqm_cm: 10.9694
    mean_speed_mps: 1.0277
  - params: {l_max_wb: 2.0, t_la_s: 1.5, l_min_wb: 0.5, speed_ratio: 1.0}
    n: 100
    collisions: 4
    successes: 93
    detour_lateral_rmse_iqm_cm: 6.3925
    lateral_rmse_iqm_cm: 6.1474
    lateral_max_iqm_cm: 11.6665
    mean_speed_mps: 1.0698

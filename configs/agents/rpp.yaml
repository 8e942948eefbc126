# Tuned parameters of the `rpp` agent (look-ahead schedule from adaptive-pp; regulation tuned on top).
# Written by: python -m baselines.tune rpp --jobs 2 --no-progress --overwrite
# Date: 2026-12-15T11:53:31+00:00  (git 64e63e6520fd18b3b7117356bc216acd31544735, 100 val scenarios, realism field, 700 s with --jobs 2)
# Selection: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates on the val episodes; the first grid point wins exact ties).
agent: rpp
params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.1, r_reg_rmin: 2.0, obstacle_min_ratio: 0.85}
tuning:
  split: val
  split_hash: 4d8eddb20443b71a2027f5dedfd0e338ade5c9760c9e326cab5ba07ea3016398
  episodes: 100
  realism: field
  vehicle: df2204
  rule: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates
    on the val episodes; the first grid point wins exact ties)
  note: look-ahead schedule from adaptive-pp; regulation tuned on top
  command: python -m baselines.tune rpp --jobs 2 --no-progress --overwrite
  date: '2026-12-15T11:53:31+00:00'
  git_commit: 64e63e6520fd18b3b7117356bc216acd31544735
  wall_time_s: 700.1
  jobs: 2
  grid:
    speed_ratio: [1.0, 1.05, 1.1]
    r_reg_rmin: [2.0, 3.0]
    obstacle_min_ratio: [0.85, 1.0]
  fixed: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0}
  best:
    params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.1, r_reg_rmin: 2.0, obstacle_min_ratio: 0.85}
    n: 100
    collisions: 1
    successes: 96
    detour_lateral_rmse_iqm_cm: 6.2655
    lateral_rmse_iqm_cm: 6.3626
    lateral_max_iqm_cm: 12.017
    mean_speed_mps: 1.0734
  scores:
  - params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.0, r_reg_rmin: 2.0, obstacle_min_ratio: 0.85}
    n: 100
    collisions: 1
    successes: 37
    detour_lateral_rmse_iqm_cm: 5.9228
    lateral_rmse_iqm_cm: 5.9656
    lateral_max_iqm_cm: 11.2876
    mean_speed_mps: 1.0068
  - params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.0, r_reg_rmin: 2.0, obstacle_min_ratio: 1.0}
    n: 100
    collisions: 1
    successes: 52
    detour_lateral_rmse_iqm_cm: 5.9724
    lateral_rmse_iqm_cm: 5.9962
    lateral_max_iqm_cm: 11.4119
    mean_speed_mps: 1.0129
  - params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.0, r_reg_rmin: 3.0, obstacle_min_ratio: 0.85}
    n: 100
    collisions: 1
    successes: 24
    detour_lateral_rmse_iqm_cm: 5.8291
    lateral_rmse_iqm_cm: 5.903
    lateral_max_iqm_cm: 11.089
    mean_speed_mps: 0.9979
  - params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.0, r_reg_rmin: 3.0, obstacle_min_ratio: 1.0}
    n: 100
    collisions: 1
    successes: 32
    detour_lateral_rmse_iqm_cm: 5.8403
    lateral_rmse_iqm_cm: 5.9206
    lateral_max_iqm_cm: 11.1447
    mean_speed_mps: 1.0013
  - params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.05, r_reg_rmin: 2.0, obstacle_min_ratio: 0.85}
    n: 100
    collisions: 1
    successes: 84
    detour_lateral_rmse_iqm_cm: 6.0602
    lateral_rmse_iqm_cm: 6.1474
    lateral_max_iqm_cm: 11.7165
    mean_speed_mps: 1.0403
  - params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.05, r_reg_rmin: 2.0, obstacle_min_ratio: 1.0}
    n: 100
    collisions: 1
    successes: 87
    detour_lateral_rmse_iqm_cm: 6.1252
    lateral_rmse_iqm_cm: 6.1889
    lateral_max_iqm_cm: 11.782
    mean_speed_mps: 1.0463
  - params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.05, r_reg_rmin: 3.0, obstacle_min_ratio: 0.85}
    n: 100
    collisions: 1
    successes: 67
    detour_lateral_rmse_iqm_cm: 5.8907
    lateral_rmse_iqm_cm: 6.0428
    lateral_max_iqm_cm: 11.4723
    mean_speed_mps: 1.0267
  - params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.05, r_reg_rmin: 3.0, obstacle_min_ratio: 1.0}
    n: 100
    collisions: 1
    successes: 70
    detour_lateral_rmse_iqm_cm: 5.9275
    lateral_rmse_iqm_cm: 6.068
    lateral_max_iqm_cm: 11.5649
    mean_speed_mps: 1.0301
  - params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.1, r_reg_rmin: 2.0, obstacle_min_ratio: 0.85}
    n: 100
    collisions: 1
    successes: 96
    detour_lateral_rmse_iqm_cm: 6.2655
    lateral_rmse_iqm_cm: 6.3626
    lateral_max_iqm_cm: 12.017
    mean_speed_mps: 1.0734
  - params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.1, r_reg_rmin: 2.0, obstacle_min_ratio: 1.0}
    n: 100
    collisions: 1
    successes: 96
    detour_lateral_rmse_iqm_cm: 6.325
    lateral_rmse_iqm_cm: 6.4046
    lateral_max_iqm_cm: 12.1188
    mean_speed_mps: 1.0795
  - params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.1, r_reg_rmin: 3.0, obstacle_min_ratio: 0.85}
    n: 100
    collisions: 1
    successes: 86
    detour_lateral_rmse_iqm_cm: 6.0405
    lateral_rmse_iqm_cm: 6.2226
    lateral_max_iqm_cm: 11.8271
    mean_speed_mps: 1.0546
  - params: {t_la_s: 2.0, l_min_wb: 0.5, l_max_wb: 2.0, speed_ratio: 1.1, r_reg_rmin: 3.0, obstacle_min_ratio: 1.0}
    n: 100
    collisions: 1
    successes: 89
    detour_lateral_rmse_iqm_cm: 6.0674
    lateral_rmse_iqm_cm: 6.2532
    lateral_max_iqm_cm: 11.9423
    mean_speed_mps: 1.0579

# Tuned parameters of the `adaptive-pp` agent (L_d = clamp(v t_la, L_min, L_max) with v the sensed speed).
# Written by: python -m baselines.tune adaptive-pp --jobs 2 --no-progress --overwrite
# Date: 2026-12-15T11:41:49+00:00  (git 64e63e6520fd18b3b7117356bc216acd31544735, 100 val scenarios, realism field, 147 s with --jobs 2)
# Selection: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates on the val episodes; the first grid point wins exact ties).
agent: adaptive-pp
params: {l_max_wb: 2.0, t_la_s: 2.0, l_min_wb: 0.5, speed_ratio: 0.96}
tuning:
  split: val
  split_hash: 4d8eddb20443b71a2027f5dedfd0e338ade5c9760c9e326cab5ba07ea3016398
  episodes: 100
  realism: field
  vehicle: df2204
  rule: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates
    on the val episodes; the first grid point wins exact ties)
  note: L_d = clamp(v t_la, L_min, L_max) with v the sensed speed
  command: python -m baselines.tune adaptive-pp --jobs 2 --no-progress --overwrite
  date: '2026-12-15T11:41:49+00:00'
  git_commit: 64e63e6520fd18b3b7117356bc216acd31544735
  wall_time_s: 147.1
  jobs: 2
  grid:
    t_la_s: [2.0, 2.5, 3.0]
    l_min_wb: [0.5, 0.75]
    speed_ratio: [0.96, 1.0]
  fixed: {l_max_wb: 2.0}
  best:
    params: {l_max_wb: 2.0, t_la_s: 2.0, l_min_wb: 0.5, speed_ratio: 0.96}
    n: 100
    collisions: 1
    successes: 99
    detour_lateral_rmse_iqm_cm: 6.4163
    lateral_rmse_iqm_cm: 6.1624
    lateral_max_iqm_cm: 11.7481
    mean_speed_mps: 1.0276
  scores:
  - params: {l_max_wb: 2.0, t_la_s: 2.0, l_min_wb: 0.5, speed_ratio: 0.96}
    n: 100
    collisions: 1
    successes: 99
    detour_lateral_rmse_iqm_cm: 6.4163
    lateral_rmse_iqm_cm: 6.1624
    lateral_max_iqm_cm: 11.7481
    mean_speed_mps: 1.0276
  - params: {l_max_wb: 2.0, t_la_s: 2.0, l_min_wb: 0.5, speed_ratio: 1.0}
    n: 100
    collisions: 1
    successes: 99
    detour_lateral_rmse_iqm_cm: 6.8124
    lateral_rmse_iqm_cm: 6.4303
    lateral_max_iqm_cm: 12.4496
    mean_speed_mps: 1.0698
  - params: {l_max_wb: 2.0, t_la_s: 2.0, l_min_wb: 0.75, speed_ratio: 0.96}
    n: 100
    collisions: 1
    successes: 99
    detour_lateral_rmse_iqm_cm: 7.5223
    lateral_rmse_iqm_cm: 7.155
    lateral_max_iqm_cm: 13.7965
    mean_speed_mps: 1.0276
  - params: {l_max_wb: 2.0, t_la_s: 2.0, l_min_wb: 0.75, speed_ratio: 1.0}
    n: 100
    collisions: 1
    successes: 99
    detour_lateral_rmse_iqm_cm: 7.8677
    lateral_rmse_iqm_cm: 7.3868
    lateral_max_iqm_cm: 14.3193
    mean_speed_mps: 1.0698
  - params: {l_max_wb: 2.0, t_la_s: 2.5, l_min_wb: 0.5, speed_ratio: 0.96}
    n: 100
    collisions: 1
    successes: 99
    detour_lateral_rmse_iqm_cm: 7.8802
    lateral_rmse_iqm_cm: 7.4427
    lateral_max_iqm_cm: 14.1775
    mean_speed_mps: 1.0276
  - params: {l_max_wb: 2.0, t_la_s: 2.5, l_min_wb: 0.5, speed_ratio: 1.0}
    n: 100
    collisions: 1
    successes: 99
    detour_lateral_rmse_iqm_cm: 8.4092
    lateral_rmse_iqm_cm: 7.8195
    lateral_max_iqm_cm: 14.9997
    mean_speed_mps: 1.0698
  - params: {l_max_wb: 2.0, t_la_s: 2.5, l_min_wb: 0.75, speed_ratio: 0.96}
    n: 100
    collisions: 1
    successes: 99
    detour_lateral_rmse_iqm_cm: 8.5623
    lateral_rmse_iqm_cm: 8.0324
    lateral_max_iqm_cm: 15.2885
    mean_speed_mps: 1.0276
  - params: {l_max_wb: 2.0, t_la_s: 2.5, l_min_wb: 0.75, speed_ratio: 1.0}
    n: 100
    collisions: 1
    successes: 99
    detour_lateral_rmse_iqm_cm: 9.0113
    lateral_rmse_iqm_cm: 8.3338
    lateral_max_iqm_cm: 15.9349
    mean_speed_mps: 1.0698
  - params: {l_max_wb: 2.0, t_la_s: 3.0, l_min_wb: 0.5, speed_ratio: 0.96}
    n: 100
    collisions: 1
    successes: 99
    detour_lateral_rmse_iqm_cm: 10.4654
    lateral_rmse_iqm_cm: 9.3067
    lateral_max_iqm_cm: 18.7473
    mean_speed_mps: 1.0276
  - params: {l_max_wb: 2.0, t_la_s: 3.0, l_min_wb: 0.5, speed_ratio: 1.0}
    n: 100
    collisions: 1
    successes: 99
    detour_lateral_rmse_iqm_cm: 11.2283
    lateral_rmse_iqm_cm: 9.8591
    lateral_max_iqm_cm: 19.9961
    mean_speed_mps: 1.0698
  - params: {l_max_wb: 2.0, t_la_s: 3.0, l_min_wb: 0.75, speed_ratio: 0.96}
    n: 100
    collisions: 1
    successes: 99
    detour_lateral_rmse_iqm_cm: 10.7543
    lateral_rmse_iqm_cm: 9.5512
    lateral_max_iqm_cm: 19.0966
    mean_speed_mps: 1.0276
  - params: {l_max_wb: 2.0, t_la_s: 3.0, l_min_wb: 0.75, speed_ratio: 1.0}
    n: 100
    collisions: 1
    successes: 99
    detour_lateral_rmse_iqm_cm: 11.4212
    lateral_rmse_iqm_cm: 10.0308
    lateral_max_iqm_cm: 20.2288
    mean_speed_mps: 1.0698

# Tuned parameters of the `pp-dc` agent (pure pursuit on the pose predicted over the nominal (identified) dead time and steering lag).
# Written by: python -m baselines.tune pp-dc --episodes 40 --jobs 2 --no-progress --overwrite
# Date: 2026-12-15T11:55:51+00:00  (git 64e63e6520fd18b3b7117356bc216acd31544735, 40 val scenarios, realism field, 133 s with --jobs 2)
# Selection: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates on the val episodes; the first grid point wins exact ties).
agent: pp-dc
params: {use_filter: false, filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0, lookahead_wb: 0.25,
  speed_ratio: 0.96}
tuning:
  split: val
  split_hash: aa25d16bb072f29c81d78f832a8dfdc0b6e0676f8afce58ec28b97ad56eb9162
  episodes: 40
  realism: field
  vehicle: df2204
  rule: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates
    on the val episodes; the first grid point wins exact ties)
  note: pure pursuit on the pose predicted over the nominal (identified) dead time and steering lag
  command: python -m baselines.tune pp-dc --episodes 40 --jobs 2 --no-progress --overwrite
  date: '2026-12-15T11:55:51+00:00'
  git_commit: 64e63e6520fd18b3b7117356bc216acd31544735
  wall_time_s: 132.8
  jobs: 2
  grid:
    lookahead_wb: [0.25, 0.3]
    speed_ratio: [0.96, 1.0]
  fixed: {use_filter: false, filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0}
  best:
    params: {use_filter: false, filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0, lookahead_wb: 0.25,
      speed_ratio: 0.96}
    n: 40
    collisions: 0
    successes: 40
    detour_lateral_rmse_iqm_cm: 3.8373
    lateral_rmse_iqm_cm: 3.8975
    lateral_max_iqm_cm: 7.2661
    mean_speed_mps: 1.0006
  scores:
  - params: {use_filter: false, filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0, lookahead_wb: 0.25,
      speed_ratio: 0.96}
    n: 40
    collisions: 0
    successes: 40
    detour_lateral_rmse_iqm_cm: 3.8373
    lateral_rmse_iqm_cm: 3.8975
    lateral_max_iqm_cm: 7.2661
    mean_speed_mps: 1.0006
  - params: {use_filter: false, filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0, lookahead_wb: 0.25,
      speed_ratio: 1.0}
    n: 40
    collisions: 0
    successes: 40
    detour_lateral_rmse_iqm_cm: 3.9044
    lateral_rmse_iqm_cm: 3.9225
    lateral_max_iqm_cm: 7.3862
    mean_speed_mps: 1.0418
  - params: {use_filter: false, filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0, lookahead_wb: 0.3,
      speed_ratio: 0.96}
    n: 40
    collisions: 0
    successes: 40
    detour_lateral_rmse_iqm_cm: 4.1622
    lateral_rmse_iqm_cm: 4.1765
    lateral_max_iqm_cm: 7.587
    mean_speed_mps: 1.0006
  - params: {use_filter: false, filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0, lookahead_wb: 0.3,
      speed_ratio: 1.0}
    n: 40
    collisions: 0
    successes: 40
    detour_lateral_rmse_iqm_cm: 4.2169
    lateral_rmse_iqm_cm: 4.2435
    lateral_max_iqm_cm: 7.8925
    mean_speed_mps: 1.0418

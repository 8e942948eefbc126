# Tuned parameters of the `stanley` agent (Stanley in the steering action mode).
# Written by: python -m baselines.tune stanley --episodes 40 --jobs 2 --no-progress --overwrite
# Date: 2026-12-15T11:57:54+00:00  (git de6aedada9241c9ea5959253f1d53825a3c43efc, 40 val scenarios, realism field, 46 s with --jobs 2)
# Selection: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates on the val episodes; the first grid point wins exact ties).
agent: stanley
params: {softening_mps: 0.5, gain: 0.1, speed_ratio: 0.96}
tuning:
  split: val
  split_hash: aa25d16bb072f29c81d78f832a8dfdc0b6e0676f8afce58ec28b97ad56eb9162
  episodes: 40
  realism: field
  vehicle: df2204
  rule: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates
    on the val episodes; the first grid point wins exact ties)
  note: Stanley in the steering action mode
  command: python -m baselines.tune stanley --episodes 40 --jobs 2 --no-progress --overwrite
  date: '2026-12-15T11:57:54+00:00'
  git_commit: de6aedada9241c9ea5959253f1d53825a3c43efc
  wall_time_s: 46.0
  jobs: 2
  grid:
    gain: [0.1, 0.25, 0.5]
    speed_ratio: [0.96, 1.0]
  fixed: {softening_mps: 0.5}
  best:
    params: {softening_mps: 0.5, gain: 0.1, speed_ratio: 0.96}
    n: 40
    collisions: 2
    successes: 38
    detour_lateral_rmse_iqm_cm: 38.7247
    lateral_rmse_iqm_cm: 35.2817
    lateral_max_iqm_cm: 67.4016
    mean_speed_mps: 1.0006
  scores:
  - params: {softening_mps: 0.5, gain: 0.1, speed_ratio: 0.96}
    n: 40
    collisions: 2
    successes: 38
    detour_lateral_rmse_iqm_cm: 38.7247
    lateral_rmse_iqm_cm: 35.2817
    lateral_max_iqm_cm: 67.4016
    mean_speed_mps: 1.0006
  - params: {softening_mps: 0.5, gain: 0.1, speed_ratio: 1.0}
    n: 40
    collisions: 2
    successes: 38
    detour_lateral_rmse_iqm_cm: 38.9481
    lateral_rmse_iqm_cm: 35.5965
    lateral_max_iqm_cm: 67.5299
    mean_speed_mps: 1.0418
  - params: {softening_mps: 0.5, gain: 0.25, speed_ratio: 0.96}
    n: 40
    collisions: 3
    successes: 37
    detour_lateral_rmse_iqm_cm: 29.696
    lateral_rmse_iqm_cm: 24.5901
    lateral_max_iqm_cm: 55.1305
    mean_speed_mps: 1.0006
  - params: {softening_mps: 0.5, gain: 0.25, speed_ratio: 1.0}
    n: 40
    collisions: 3
    successes: 37
    detour_lateral_rmse_iqm_cm: 29.6379
    lateral_rmse_iqm_cm: 24.5471
    lateral_max_iqm_cm: 55.2096
    mean_speed_mps: 1.0418
  - params: {softening_mps: 0.5, gain: 0.5, speed_ratio: 0.96}
    n: 40
    collisions: 3
    successes: 37
    detour_lateral_rmse_iqm_cm: 29.4267
    lateral_rmse_iqm_cm: 22.7185
    lateral_max_iqm_cm: 55.2936
    mean_speed_mps: 1.0006
  - params: {softening_mps: 0.5, gain: 0.5, speed_ratio: 1.0}
    n: 40
    collisions: 3
    successes: 37
    detour_lateral_rmse_iqm_cm: 29.3862
    lateral_rmse_iqm_cm: 22.6618
    lateral_max_iqm_cm: 55.2226
    mean_speed_mps: 1.0418

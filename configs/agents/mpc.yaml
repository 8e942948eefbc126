# Tuned parameters of the `mpc` agent (Kalman filter + steering-chain identification + Smith predictor + linear MPC (OSQP); mpc-truth (the privileged bound) reads the same parameters).
# Written by: python -m baselines.tune mpc --episodes 40 --jobs 2 --no-progress --overwrite
# Date: 2026-12-15T11:57:07+00:00  (git de6aedada9241c9ea5959253f1d53825a3c43efc, 40 val scenarios, realism field, 75 s with --jobs 2)
# Selection: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates on the val episodes; the first grid point wins exact ties).
agent: mpc
params: {q_e: 10000.0, q_psi: 1000.0, r_u: 10.0, terminal: 10.0, horizon_steps: 30, rate_margin: 1.0,
  filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0, r_du: 500.0, speed_ratio: 1.0}
tuning:
  split: val
  split_hash: aa25d16bb072f29c81d78f832a8dfdc0b6e0676f8afce58ec28b97ad56eb9162
  episodes: 40
  realism: field
  vehicle: df2204
  rule: fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM (point estimates
    on the val episodes; the first grid point wins exact ties)
  note: Kalman filter + steering-chain identification + Smith predictor + linear MPC (OSQP); mpc-truth
    (the privileged bound) reads the same parameters
  command: python -m baselines.tune mpc --episodes 40 --jobs 2 --no-progress --overwrite
  date: '2026-12-15T11:57:07+00:00'
  git_commit: de6aedada9241c9ea5959253f1d53825a3c43efc
  wall_time_s: 75.4
  jobs: 2
  grid:
    r_du: [500.0, 2000.0]
    speed_ratio: [0.96, 1.0]
  fixed: {q_e: 10000.0, q_psi: 1000.0, r_u: 10.0, terminal: 10.0, horizon_steps: 30, rate_margin: 1.0,
    filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0}
  best:
    params: {q_e: 10000.0, q_psi: 1000.0, r_u: 10.0, terminal: 10.0, horizon_steps: 30, rate_margin: 1.0,
      filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0, r_du: 500.0, speed_ratio: 1.0}
    n: 40
    collisions: 0
    successes: 40
    detour_lateral_rmse_iqm_cm: 1.6204
    lateral_rmse_iqm_cm: 1.8001
    lateral_max_iqm_cm: 4.7145
    mean_speed_mps: 1.0418
  scores:
  - params: {q_e: 10000.0, q_psi: 1000.0, r_u: 10.0, terminal: 10.0, horizon_steps: 30, rate_margin: 1.0,
      filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0, r_du: 500.0, speed_ratio: 0.96}
    n: 40
    collisions: 0
    successes: 40
    detour_lateral_rmse_iqm_cm: 1.6315
    lateral_rmse_iqm_cm: 1.7913
    lateral_max_iqm_cm: 4.6824
    mean_speed_mps: 1.0006
  - params: {q_e: 10000.0, q_psi: 1000.0, r_u: 10.0, terminal: 10.0, horizon_steps: 30, rate_margin: 1.0,
      filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0, r_du: 500.0, speed_ratio: 1.0}
    n: 40
    collisions: 0
    successes: 40
    detour_lateral_rmse_iqm_cm: 1.6204
    lateral_rmse_iqm_cm: 1.8001
    lateral_max_iqm_cm: 4.7145
    mean_speed_mps: 1.0418
  - params: {q_e: 10000.0, q_psi: 1000.0, r_u: 10.0, terminal: 10.0, horizon_steps: 30, rate_margin: 1.0,
      filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0, r_du: 2000.0, speed_ratio: 0.96}
    n: 40
    collisions: 0
    successes: 40
    detour_lateral_rmse_iqm_cm: 1.6845
    lateral_rmse_iqm_cm: 1.8644
    lateral_max_iqm_cm: 4.8378
    mean_speed_mps: 1.0006
  - params: {q_e: 10000.0, q_psi: 1000.0, r_u: 10.0, terminal: 10.0, horizon_steps: 30, rate_margin: 1.0,
      filter_meas_sigma_m: 0.004, identify: true, reidentify_s: 1.0, r_du: 2000.0, speed_ratio: 1.0}
    n: 40
    collisions: 0
    successes: 40
    detour_lateral_rmse_iqm_cm: 1.6655
    lateral_rmse_iqm_cm: 1.8776
    lateral_max_iqm_cm: 4.9145
    mean_speed_mps: 1.0418

# Fitted look-ahead rule of `chain-pp` / `chain-pp-truth` (baselines/agents/chain.py).
# Written by: python -m baselines.chain_rule /work/runs5/oracle-val100 --overwrite
# Date: 2026-12-21T21:19:49+00:00  (git a2cd0f9def9d1a912d7cb61fa40da430ab4e4c8b, 100 val oracle labels, realism field; R^2 of log L unclamped / clamped 0.838 / 0.854, cross-validated 0.820 / 0.839)
agent: chain-pp
params:
  intercept: -2.5358323607453106
  coef: {dead_time_s: 1.9245702002861291, steer_tau_s: 0.8872596655911248, steer_rate_max_rps: -0.17625917237707311,
    nominal_speed_mps: 0.8831806238424701}
  l_min_wb: 0.3
  l_max_wb: 1.5
  speed_ratio: 0.96
fitting:
  rule: L / wheelbase = clamp(exp(intercept + coef . x), l_min_wb, l_max_wb), x = ['dead_time_s', 'steer_tau_s',
    'steer_rate_max_rps', 'nominal_speed_mps']
  target: log(the per-scenario best constant look-ahead in hindsight, oracle.json)
  features: 'the scenario''s TRUE steering chain and its nominal speed (deployed: chain-pp feeds the identified
    chain, chain-pp-truth the true one)'
  split: val
  split_hash: e52459efe457eb65e14f2a2b390f87e45103675fc4fd09b2d0064640961432ae
  realism: field
  vehicle: df2204
  n_scenarios: 100
  oracle_command: python -m baselines.oracle --split val --episodes 100 --speeds 0.96 --jobs 1 --out /work/runs5/oracle-val100
    --no-progress
  oracle_git_commit: 756712c3244732f1ccc96c1260f43f17fead3f5e
  oracle_grid:
    lookahead_wb: [0.3, 0.4, 0.5, 0.6, 0.75, 1.0, 1.5]
    speed_ratio: [0.96]
  feature_mean: {dead_time_s: 0.24380000000000002, steer_tau_s: 0.5264128844460974, steer_rate_max_rps: 0.42806048743828534,
    nominal_speed_mps: 1.069829458749103}
  feature_std: {dead_time_s: 0.09181263529602011, steer_tau_s: 0.16758973633879234, steer_rate_max_rps: 0.09852067151780333,
    nominal_speed_mps: 0.26406412132227414}
  r2_log_lookahead: 0.837766899100937
  residual_std_log_lookahead: 0.14184773932494296
  cv_r2_log_lookahead: 0.8201199920589523
  cv_residual_std_log_lookahead: 0.14933514305260437
  r2_note: 'r2_log_lookahead / cv_r2_log_lookahead: against the unclamped linear form a + b . x; the *_clamped
    ones: against the deployed rule (clamped to [l_min_wb, l_max_wb]); labels at the grid''s edges are
    censored (the best may lie beyond)'
  r2_log_lookahead_clamped: 0.8542576787775384
  cv_r2_log_lookahead_clamped: 0.8389619596335781
  predictions_below_l_min: 8
  predictions_above_l_max: 0
  cv_predictions_below_l_min: 8
  cv_predictions_above_l_max: 0
  labels_at_l_min: 18
  labels_at_l_max: 1
  command: python -m baselines.chain_rule /work/runs5/oracle-val100 --overwrite
  date: '2026-12-21T21:19:49+00:00'
  git_commit: a2cd0f9def9d1a912d7cb61fa40da430ab4e4c8b
  git_dirty: false
cross_fit:
  rule: fold j = the scenarios with index % 5 == j; fold j's fit saw every other scenario
  n_folds: 5
  folds:
  - intercept: -2.5992278218087748
    coef: {dead_time_s: 1.858193421299432, steer_tau_s: 0.9444347149754885, steer_rate_max_rps: -0.26480413604777814,
      nominal_speed_mps: 0.9685644653767089}
  - intercept: -2.5299736706694897
    coef: {dead_time_s: 1.8705932611185656, steer_tau_s: 0.8899615326893331, steer_rate_max_rps: -0.07408535409559124,
      nominal_speed_mps: 0.8435992094239653}
  - intercept: -2.5455756437506647
    coef: {dead_time_s: 2.0287720388060166, steer_tau_s: 0.876280953043606, steer_rate_max_rps: -0.24210272959844112,
      nominal_speed_mps: 0.9018085326189085}
  - intercept: -2.4418609285996613
    coef: {dead_time_s: 1.9069673368868807, steer_tau_s: 0.8466371379816108, steer_rate_max_rps: -0.17568521108005283,
      nominal_speed_mps: 0.8188243820274971}
  - intercept: -2.5546049410425438
    coef: {dead_time_s: 1.9269364193771814, steer_tau_s: 0.8870867294312984, steer_rate_max_rps: -0.14790344093122976,
      nominal_speed_mps: 0.8909020959737723}

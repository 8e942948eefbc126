# Parameters of the `pp-dc` agent (pure pursuit from the pose predicted over the dead time and the
# steering lag of the replica chain, nominal until the steering-chain identification knows better).
# Chosen by hand on val 0-39 under the drawn field conditions (tractor_gym.conditions, issue 15) with
# benchmarks/bench_mpc.py; rule as baselines.tune (fewest collisions, then most successes, then the
# lowest detour-window lateral-RMSE IQM) among the look-aheads that also stay stable at the corners
# of the condition distribution (tests/test_model_based.py: dead time 0.4 s with lag 0.2 or 0.8 s,
# rate 0.25 rad/s): 0.15 and 0.2 L are better on these 40 scenarios but diverge at dead time 0.4 s
# with a 0.2 s lag (0.8 m RMS on the sine test). Not yet written by baselines.tune.
agent: pp-dc
params: {lookahead_wb: 0.25, speed_ratio: 1.0, use_filter: false, filter_meas_sigma_m: 0.004,
         identify: true, reidentify_s: 1.0}
tuning:
  split: val
  indices: [0, 40]
  conditions: field (draw_conditions per scenario over the realistic preset; nominal speed drawn)
  command: >-
    PYTHONPATH=. python benchmarks/bench_mpc.py --conditions field --agents pp-dc@l10,...
    --params '{"pp-dc@l10": {"lookahead_wb": 0.1}, ...}'
  date: '2026-12-15'
  scores:  # detour-window lateral RMSE IQM (cm), collisions, successes of 40
  - {lookahead_wb: 0.1, iqm_cm: 3.221, collisions: 0, successes: 36}
  - {lookahead_wb: 0.15, iqm_cm: 3.415, collisions: 0, successes: 40}
  - {lookahead_wb: 0.2, iqm_cm: 3.739, collisions: 0, successes: 40}
  - {lookahead_wb: 0.25, iqm_cm: 4.118, collisions: 0, successes: 40}
  - {lookahead_wb: 0.4, iqm_cm: 5.368, collisions: 0, successes: 40}
  - {lookahead_wb: 0.6, iqm_cm: 7.642, collisions: 0, successes: 40}
  - {lookahead_wb: 0.25, use_filter: true, iqm_cm: 1.671, collisions: 0, successes: 40}
  - {lookahead_wb: 0.4, use_filter: true, iqm_cm: 2.093, collisions: 1, successes: 39}
  - {lookahead_wb: 0.6, use_filter: true, iqm_cm: 3.818, collisions: 1, successes: 39}
  note: >-
    use_filter (the Kalman filter's position and course instead of the sensed pose) is kept off:
    pp-dc is the prediction-only tracker of issue 15; with the filter it reaches the MPC's level
    (1.67 cm at 0.25 L), which is worth a row of its own if the leaderboard wants one.

# Parameters of the `mpc` agent (Kalman filter on position / course offset / GNSS drift, steering-
# chain identification, Smith predictor, linear MPC on OSQP); `mpc-truth` (the privileged bound) reads
# the same parameters. Weights per m^2 (q_e) and rad^2 (q_psi, r_u, r_du); horizon in 0.1 s steps.
# Chosen by hand on val 0-39 under the drawn field conditions with benchmarks/bench_mpc.py; rule as
# baselines.tune: fewest collisions, then most successes, then the lowest detour-window lateral-RMSE
# IQM. Not yet written by baselines.tune (the lead wires it in).
agent: mpc
params: {speed_ratio: 1.0, q_e: 10000.0, q_psi: 1000.0, r_u: 10.0, r_du: 500.0, terminal: 10.0,
         horizon_steps: 30, rate_margin: 1.0, filter_meas_sigma_m: 0.004, identify: true,
         reidentify_s: 1.0}
tuning:
  split: val
  indices: [0, 40]
  conditions: field (draw_conditions per scenario over the realistic preset; nominal speed drawn)
  command: >-
    PYTHONPATH=. python benchmarks/bench_mpc.py --conditions field --agents mpc,mpc@rdu500,...
    --params '{"mpc@rdu500": {"r_du": 500}, ...}'
  date: '2026-12-15'
  scores:  # IQM (cm), collisions, successes of 40, OSQP steps not "solved" (of ~35k)
  - {r_du: 2000.0, iqm_cm: 1.681, collisions: 1, successes: 39, solver_failures: 10}
  - {r_du: 500.0, iqm_cm: 1.603, collisions: 0, successes: 40, solver_failures: 26}
  - {q_e: 30000.0, r_du: 500.0, iqm_cm: 1.570, collisions: 0, successes: 40, solver_failures: 101}
  - {q_e: 30000.0, eps: 1.0e-3, iqm_cm: 1.629, collisions: 0, successes: 40, solver_failures: 51}
  - {q_psi: 10000.0, eps: 1.0e-3, iqm_cm: 1.637, collisions: 0, successes: 40, solver_failures: 17}
  - {horizon_steps: 20, eps: 1.0e-3, iqm_cm: 1.699, collisions: 1, successes: 39, solver_failures: 4}
  note: >-
    q_e 3e4 with r_du 500 is 2 % better but its QP hits OSQP's iteration cap four times as often
    (under rate-limit saturation); r_du 500 is the choice.

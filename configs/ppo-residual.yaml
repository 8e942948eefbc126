# A learned residual on the `mpc` agent's steering (`steering` mode through baselines.agents.interface's
# interface): the policy adds residual_scale x a (a in [-1, 1], normalised steering units) to
# mpc's command, sees mpc's command, 8 steps of history and the estimates (filtered slip, the
# identified steering chain), and starts as mpc itself (init_zero). The recipe of the shipped
# `ppo-mpc-residual` row (models/ppo-mpc-residual/TractorAvoid-v0/seed0-2; docs/ppo.md).
# Full run (one seed, 400k steps: 23-47 min wall at 143-290 fps with mpc in the loop on a shared
# core, 12 min of CPU for seed 2; it resumes):
#   nice -n 19 python -m baselines.train_ppo --config configs/ppo-residual.yaml --seed 0 --out runs/ppo-residual/seed0 --no-progress
# Screen:  ... --timesteps 90000 --set eval.freq=90000
# Compare: python -m baselines.learned screen runs/ppo-residual/seed0 mpc --indices 0-39
TractorAvoid-v0:
  n_timesteps: 400000
  policy: MlpPolicy
  n_envs: 4
  vec_env: dummy           # scalar: the mpc residual solves an OSQP problem per sub-env (no batched path)
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_config:
    split: train
    action_type: steering
    realism: field
    reward: {lateral_scale_m: 0.02}
  interface: {history: 8, residual: mpc, residual_scale: 0.05, estimates: true}
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.1
  target_kl: 0.015
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -1.0
  init_zero: true
  eval:
    split: val
    freq: 100000            # 10 episodes with mpc in the loop take 20-75 s: 5-10 % of the time
    n_episodes: 10
  checkpoint_freq: 100000

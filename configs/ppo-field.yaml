# PPO over pure pursuit's look-ahead and the target speed (`pursuit` mode) under the env's default
# `field` conditions (per-scenario dead time, lag, rate limit, slip, RTK and working speed), with a
# memory of the last 8 control steps (0.8 s: longer than the longest dead time, 0.4 s) of the
# lateral/heading error, the steering angle and command and the previous action, so the policy can
# see how the steering follows its command (delay, lag, rate limit) and a persistent offset (slip).
# Settings: the best one-seed screen so far (docs/ppo.md, "Under field conditions": gSDE, speed
# 0.95-1.05 x nominal, 160k steps: -3.2 % detour RMSE IQM vs the best constant on val 0-39).
# Full run (one seed, ~12-45 min on one shared core at 300-1,150 fps; it resumes):
#   nice -n 19 python -m baselines.train_ppo --config configs/ppo-field.yaml --seed 0 --out runs/ppo-field/seed0 --no-progress
# Screen:  ... --timesteps 160000 --set eval.freq=160000
# Compare: python -m baselines.learned screen runs/ppo-field/seed0 constant:0.75,0.95 --indices 0-39
TractorAvoid-v0:
  n_timesteps: 800000
  policy: MlpPolicy
  n_envs: 4
  vec_env: batched
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_config:
    split: train
    action_type: pursuit
    realism: field
    # speed never below 0.95 x nominal (the success rule: commanding exactly 0.95 gives 0.950-0.951)
    # and at most 1.05 x: with 1.35 the time term of the reward bought speed with accuracy
    action: {lookahead_wheelbases: [0.3, 1.5], speed_nominal_ratio: [0.95, 1.05]}
    reward: {lateral_scale_m: 0.02}
  interface: {history: 8}
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: 1.0e-4
  clip_range: 0.1
  target_kl: 0.015
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  # state-dependent exploration (gSDE): the noise is a function of the state, redrawn every 8
  # steps (0.8 s), so exploration is a smooth change of (L_d, v) rather than white noise into the loop
  use_sde: true
  sde_sample_freq: 8
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -3.5
  # best single constant under field conditions (val 0-39 screen: 0.75 L at 0.95 v)
  init_action: {lookahead_wb: 0.75, speed_ratio: 0.95}
  eval:
    split: val
    freq: 200000            # 20 episodes (~18k steps, 10-50 s) per 200k steps: 3-8 % of the time
    n_episodes: 20
  checkpoint_freq: 100000

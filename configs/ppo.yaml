# PPO hyperparameters, keyed by env id (rl-baselines3-zoo style): the default of
# `python -m baselines.train_ppo`, the recipe of the shipped `ppo` row (models/ppo/TractorAvoid-v0/
# seed0-2; docs/ppo.md), equal to configs/ppo-adaptive.yaml (tests/test_ppo.py) and to the rl-zoo3
# route's configs/zoo/ppo.yml (tests/test_zoo.py). The first release's `realistic` recipe is
# configs/ppo-realistic.yaml.
#
# PPO over pure pursuit's look-ahead distance and target speed (`pursuit` mode) on the `train`
# split under the env's default `field` conditions, as a learned correction of the tuned
# velocity-scaled rule (`adaptive-pp`, configs/agents/adaptive-pp.yaml: L_d = clamp(2.0 s x v,
# 0.5 L, 2.0 L) at 0.96 v): the policy adds residual_scale x a (a in [-1, 1]^2, normalised action
# units) to adaptive-pp's look-ahead and speed, sees their values, 8 steps of history and starts
# as adaptive-pp itself (init_zero).
#   python -m baselines.train_ppo --seed 0 --out runs/ppo/seed0 --no-progress
#   python -m baselines.train_ppo --seeds 0-2 --out runs/ppo/TractorAvoid-v0 --no-progress
# One seed: 500k steps, 21-24 min wall at 340-390 fps beside three other runs, 7 min of CPU; it resumes.
TractorAvoid-v0:
  n_timesteps: 500000
  policy: MlpPolicy
  n_envs: 4
  vec_env: batched         # the native vector env and the batched interface (baselines/training/envs.py)
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_config:
    split: train
    action_type: pursuit
    realism: field
    # speed never below 0.95 x nominal (the success rule: commanding exactly 0.95 gives 0.950-0.951)
    # and at most 1.05 x: with 1.35 the time term of the reward bought speed with accuracy
    action: {lookahead_wheelbases: [0.3, 1.5], speed_nominal_ratio: [0.95, 1.05]}
    reward: {lateral_scale_m: 0.02}
  # detour_weight: a training-only reward term, w (detour RMSE / 2 cm)^2 per episode (the ranking
  # metric; the env's lateral term is the mean |e| over the whole track)
  interface: {history: 8, residual: adaptive-pp, residual_scale: 0.5, detour_weight: 0.3}
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  # a look-ahead change shows in the error within ~5 s: gamma 0.98 (horizon ~50 steps) and
  # lambda 0.9 cut the variance that whole-episode returns (~900 steps) carry across scenarios
  gamma: 0.98
  gae_lambda: 0.9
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
  init_zero: true
  eval:
    split: val
    freq: 200000            # 20 episodes (~18k steps, 10-50 s) per 200k steps: 3-8 % of the time
    n_episodes: 20
  checkpoint_freq: 100000

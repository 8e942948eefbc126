# ppo-truth (issue 22, item 1): the `ppo` recipe's policy (a residual on adaptive-pp's look-ahead
# and speed, configs/ppo.yaml) that ALSO observes the episode's true conditions (slip bias and
# walk, dead time, steering lag and rate limit, GNSS noise and drift), each normalised over its
# stated field range (interface.truth; baselines/agents/interface.py). What knowing the
# conditions buys: a privileged bound like mpc-truth. Its LearnedAgent is marked privileged (the
# evaluator feeds it the truth; the leaderboard shows it as a bound, never ranked). Not a row of
# the shipped leaderboard.
# Large-batch PPO on the batched env (128 envs x 32 steps; docs/ppo.md), as the other issue-22 screens:
#   nice -n 5 python -m baselines.train_ppo --config configs/ppo-truth.yaml --seed 0 --out runs/ppo-truth/seed0 --no-progress
#   python -m baselines.learned screen runs/ppo-truth/seed0 adaptive-pp rpp --indices 0-39 --out runs/screen-truth.json
TractorAvoid-v0:
  n_timesteps: 2000000
  policy: MlpPolicy
  n_envs: 128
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
  # truth: all -> the policy observes the true conditions (a privileged bound)
  interface: {history: 8, residual: adaptive-pp, residual_scale: 0.5, detour_weight: 0.3, truth: all}
  # the large-batch setting (docs/ppo.md "Large batches"): 128 envs x 32 steps = 4096 per
  # rollout, 4 epochs of 1024-sample minibatches (16 gradient steps per rollout), lr 3e-4
  n_steps: 32
  batch_size: 1024
  n_epochs: 4
  # a look-ahead change shows in the error within ~5 s: gamma 0.98 (horizon ~50 steps) and
  # lambda 0.9 cut the variance that whole-episode returns (~900 steps) carry across scenarios
  gamma: 0.98
  gae_lambda: 0.9
  learning_rate: 3.0e-4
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
    freq: 500000            # 20 episodes (~18k steps, 10-50 s) per 500k steps
    n_episodes: 20
  checkpoint_freq: 500000

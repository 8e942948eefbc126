# ppo-asym (issue 22, item 2): asymmetric actor-critic. The actor sees what `ppo`'s policy sees
# (configs/ppo.yaml's interface); the value function also sees the true conditions
# (interface.truth_input: critic -> a Dict observation {"actor", "critic"}; policy AsymPolicy,
# baselines/training/asym.py: the actor reads only "actor"). The safe files hold the actor alone,
# so the evaluated agent is an ordinary (unprivileged) one.
# Large-batch PPO on the batched env (128 envs x 32 steps; docs/ppo.md), as the other issue-22 screens:
#   nice -n 5 python -m baselines.train_ppo --config configs/ppo-asym.yaml --seed 0 --out runs/ppo-asym/seed0 --no-progress
#   python -m baselines.learned screen runs/ppo-asym/seed0 adaptive-pp rpp --indices 0-39 --out runs/screen-asym.json
TractorAvoid-v0:
  n_timesteps: 2000000
  policy: AsymPolicy       # baselines/training/asym.py: the actor reads obs["actor"] only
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
  # the critic (only) observes the true conditions
  interface: {history: 8, residual: adaptive-pp, residual_scale: 0.5, detour_weight: 0.3, truth: all, truth_input: critic}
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

# The first release's PPO recipe (docs/ppo.md, History): PPO chooses pure pursuit's look-ahead
# distance and the target speed at every control step (the env's `pursuit` action mode), on the
# `train` split under one fixed set of conditions, `realistic`. No longer the default (that is
# configs/ppo.yaml, the shipped `ppo` row's recipe under `field`); kept for the History section and
# as the plain-env reference of the throughput benchmark (benchmarks/bench_ppo.py, beside CartPole).
#   python -m baselines.train_ppo --config configs/ppo-realistic.yaml --seed 0 --out runs/ppo-realistic/seed0
TractorAvoid-v0:
  n_timesteps: 150000
  policy: MlpPolicy
  n_envs: 4
  vec_env: batched          # batched (native vector env) | dummy | subproc (baselines/training/envs.py)
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
  env_config:
    split: train
    action_type: pursuit
    realism: realistic
    # The policy's interface (the leaderboard evaluates the model with the same ranges): look-ahead
    # 0.25-1.25 wheelbases and 0.6-1.4 x nominal speed, the region where tracking is decided (the
    # env's full range reaches 0.2-4 L and 0.3-2 x, mostly divergent or corner-cutting).
    action: {lookahead_wheelbases: [0.25, 1.25], speed_nominal_ratio: [0.6, 1.4]}
    # Training reward only (metrics do not depend on it): 1 cm of mean |e| costs 0.5 per episode.
    reward: {lateral_scale_m: 0.02}
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: 1.0e-4
  clip_range: 0.1
  target_kl: 0.015         # stop an update early: near the stability edge a large step diverges
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    log_std_init: -3.0      # std 0.05 of the [-1, 1] action: wider exploration drifted off the stability edge (docs/ppo.md)
  # Start the policy mean at best-constant's tuned (look-ahead, speed) (configs/agents/
  # best-constant.yaml) so PPO learns to adapt from the best constant tracker (docs/ppo.md).
  init_action: {lookahead_wb: 0.4, speed_ratio: 0.85}
  eval:
    split: val
    freq: 25000             # total timesteps between evaluations
    n_episodes: 25          # the first 25 val scenarios, the same ones every time
  checkpoint_freq: 50000    # total timesteps between checkpoints (model + VecNormalize)

# Reference point for the training-throughput benchmark (same settings, CartPole).
CartPole-v1:
  n_timesteps: 100000
  policy: MlpPolicy
  n_envs: 4
  vec_env: dummy
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_config: {}
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
  eval: null
  checkpoint_freq: 0

# TD3 (a deterministic-policy method) over look-ahead and speed under field conditions, for
# comparison with PPO (configs/ppo-field.yaml): exploration is an explicit, small Gaussian noise on
# the deterministic action (action_noise_std, in [-1, 1] action units) instead of PPO's stochastic
# policy, whose noise is what pushed the loop over the stability edge (docs/ppo.md).
# Screen: python -m baselines.train_ppo --config configs/td3-field.yaml --seed 0 --out runs/td3-field/seed0
TractorAvoid-v0:
  algo: td3
  n_timesteps: 100000
  policy: MlpPolicy
  n_envs: 4
  vec_env: dummy           # scalar, as screen T7 ran (estimates had no batched path then)
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_config:
    split: train
    action_type: pursuit
    realism: field
    action: {lookahead_wheelbases: [0.3, 1.5], speed_nominal_ratio: [0.95, 1.35]}
    reward: {lateral_scale_m: 0.02}
  interface: {history: 8, estimates: true}
  learning_rate: 3.0e-4
  buffer_size: 200000
  learning_starts: 1000     # SB3 draws uniform random actions before this
  batch_size: 256
  tau: 0.005
  gamma: 0.995
  train_freq: 1             # every vector step (4 transitions) ...
  gradient_steps: 1         # ... one gradient step
  policy_delay: 2
  target_policy_noise: 0.05
  target_noise_clip: 0.1
  action_noise_std: 0.1
  policy_kwargs:
    net_arch: {pi: [64, 64], qf: [64, 64]}
  init_action: {lookahead_wb: 0.75, speed_ratio: 0.95}
  eval:
    split: val
    freq: 100000
    n_episodes: 20
  checkpoint_freq: 50000

env_id: TractorAvoid-v0
seed: 0
hyperparams:
  n_timesteps: 500000
  policy: MlpPolicy
  n_envs: 4
  vec_env: dummy
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
  env_config:
    split: train
    action_type: pursuit
    realism: field
    action:
      lookahead_wheelbases:
      - 0.3
      - 1.5
      speed_nominal_ratio:
      - 0.95
      - 1.05
    reward:
      lateral_scale_m: 0.02
  interface:
    history: 8
    residual: adaptive-pp
    residual_scale: 0.5
    detour_weight: 0.3
    residual_params:
      t_la_s: 2.0
      l_min_wb: 0.5
      l_max_wb: 2.0
      speed_ratio: 0.96
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.9
  learning_rate: 0.0001
  clip_range: 0.1
  target_kl: 0.015
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: true
  sde_sample_freq: 8
  policy_kwargs:
    net_arch:
      pi:
      - 64
      - 64
      vf:
      - 64
      - 64
    log_std_init: -3.5
  init_zero: true
  eval:
    split: val
    freq: 200000
    n_episodes: 20
  checkpoint_freq: 100000
args:
- --config
- configs/ppo-adaptive.yaml
- --seed
- '0'
- --out
- runs/ppo-adaptive/seed0
- --no-progress
algo: ppo
command: python -m baselines.train_ppo --config configs/ppo-adaptive.yaml --seed 0
  --out runs/ppo-adaptive/seed0 --no-progress
device: cpu
threads: 1

env_id: TractorAvoid-v0
seed: 1
hyperparams:
  n_timesteps: 400000
  policy: MlpPolicy
  n_envs: 4
  vec_env: dummy
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
  env_config:
    split: train
    action_type: steering
    realism: field
    reward:
      lateral_scale_m: 0.02
  interface:
    history: 8
    residual: mpc
    residual_scale: 0.05
    estimates: true
    residual_params:
      q_e: 10000.0
      q_psi: 1000.0
      r_u: 10.0
      r_du: 500.0
      terminal: 10.0
      horizon_steps: 30
      rate_margin: 1.0
      speed_ratio: 1.0
      filter_meas_sigma_m: 0.004
      identify: true
      reidentify_s: 1.0
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.1
  target_kl: 0.015
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
      pi:
      - 64
      - 64
      vf:
      - 64
      - 64
    log_std_init: -1.0
  init_zero: true
  eval:
    split: val
    freq: 100000
    n_episodes: 10
  checkpoint_freq: 100000
args:
- --config
- configs/ppo-residual.yaml
- --seed
- '1'
- --out
- runs/ppo-residual/seed1
- --no-progress
algo: ppo
command: python -m baselines.train_ppo --config configs/ppo-residual.yaml --seed 1
  --out runs/ppo-residual/seed1 --no-progress
device: cpu
threads: 1

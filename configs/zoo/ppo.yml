# rl-zoo3 (rl-baselines3-zoo) PPO hyperparameters for tractor-gym, keyed by env id like the zoo's
# own hyperparams/ppo.yml. The same agent as `python -m baselines.train_ppo` (configs/ppo.yaml,
# tests/test_zoo.py keeps the two in step): PPO chooses pure pursuit's look-ahead distance and the
# target speed at every control step, on the `train` split under `realistic`.
#
#   pip install -c constraints.txt -e ".[zoo]"
#   python -m rl_zoo3.train --algo ppo --env TractorAvoid-v0 --gym-packages tractor_gym \
#       -conf tractor_gym.configs.zoo.ppo --seed 0 -f logs       # or -conf configs/zoo/ppo.yml
#   python -m rl_zoo3.enjoy --algo ppo --env TractorAvoid-v0 --gym-packages tractor_gym \
#       -f logs --no-render --deterministic -n 5000
#
# Not in the zoo route: baselines.train_ppo's `init_action` (the policy mean starts at
# best-constant's look-ahead and speed) and its fixed val-scenario evaluation. rl-zoo3 evaluates
# on an env made with the same env_kwargs, i.e. on `train` scenarios drawn from its seed (a
# `train` reset accepts any seed).
TractorAvoid-v0:
  n_timesteps: 150000
  policy: MlpPolicy
  n_envs: 4
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
  env_kwargs:
    config:
      split: train
      action_type: pursuit
      realism: realistic
      # the policy's interface: look-ahead 0.25-1.25 wheelbases, 0.6-1.4 x nominal speed
      action: {lookahead_wheelbases: [0.25, 1.25], speed_nominal_ratio: [0.6, 1.4]}
      # training reward only (the metrics do not depend on it)
      reward: {lateral_scale_m: 0.02}
  monitor_kwargs: "dict(info_keywords=('is_success',))"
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
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-3.0)"

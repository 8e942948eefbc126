# rl-zoo3 (rl-baselines3-zoo) PPO hyperparameters for tractor-gym, keyed by env id like the zoo's
# own hyperparams/ppo.yml. The same agent as `python -m baselines.train_ppo` (configs/ppo.yaml, the
# shipped `ppo` row's recipe; tests/test_zoo.py keeps the two in step): PPO corrects the tuned
# velocity-scaled pursuit rule `adaptive-pp`'s look-ahead and speed at every control step, on the
# `train` split under the env's default `field` conditions, through the learned interface (8 steps
# of history, the base's command in the observation, the detour term of the reward), which
# rl-zoo3 applies as its `env_wrapper` (baselines/training/zoo.py).
#
#   pip install -c constraints.txt -e ".[zoo]"
#   python -m rl_zoo3.train --algo ppo --env TractorAvoid-v0 --gym-packages tractor_gym \
#       -conf tractor_gym.configs.zoo.ppo --seed 0 -f logs       # or -conf configs/zoo/ppo.yml
#   python -m rl_zoo3.enjoy --algo ppo --env TractorAvoid-v0 --gym-packages tractor_gym \
#       -f logs --no-render --deterministic -n 5000
#
# train_ppo's `init_zero` (the policy starts as adaptive-pp itself: its mean head scaled down
# 100x) is the `callback`. Not in the zoo route: train_ppo's batched training envs (rl-zoo3 steps N
# scalar envs in a DummyVecEnv: the same observations, actions and rewards) and its fixed
# val-scenario evaluation. rl-zoo3 evaluates on an env made with the same env_kwargs, i.e. on `train` scenarios
# drawn from its seed (a `train` reset accepts any seed).
TractorAvoid-v0:
  n_timesteps: 500000
  policy: MlpPolicy
  n_envs: 4
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
  env_kwargs:
    config:
      split: train
      action_type: pursuit
      realism: field
      # speed 0.95-1.05 x nominal (the success rule needs 0.95), look-ahead 0.3-1.5 wheelbases
      action: {lookahead_wheelbases: [0.3, 1.5], speed_nominal_ratio: [0.95, 1.05]}
      # training reward only (the metrics do not depend on it)
      reward: {lateral_scale_m: 0.02}
  # configs/ppo.yaml's `interface:` block as the wrapper's keyword arguments
  env_wrapper:
    - baselines.training.zoo.ZooInterfaceWrapper:
        history: 8
        residual: adaptive-pp
        residual_scale: 0.5
        detour_weight: 0.3
  # train_ppo's `init_zero: true`
  callback: baselines.training.zoo.InitZeroCallback
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.9
  learning_rate: 1.0e-4
  clip_range: 0.1
  target_kl: 0.015
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: true
  sde_sample_freq: 8
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-3.5)"

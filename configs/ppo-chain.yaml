# PPO residual on `chain-pp` (issue 22 screen, docs/ppo.md "A PPO residual on chain-pp"): NOT the
# shipped `ppo` recipe (configs/ppo.yaml), which it copies but for the `interface:` line:
#   - residual: chain-pp (configs/agents/chain-pp.yaml: pure pursuit, L / wheelbase =
#     clamp(exp(a + b . x), 0.3, 1.5) of the steering chain identified online, at 0.96 x nominal)
#     instead of adaptive-pp; the policy adds 0.5 x a to its normalised look-ahead and speed and
#     starts as chain-pp itself (init_zero);
#   - estimates: true: the policy also sees the course offset and the identified dead time, lag
#     and rate limit (baselines.agents.interface_spec.Estimates, from sensed data only);
#   - paired_baseline: true: the training reward relative to chain-pp driven alone on the same
#     scenario with the same noise draw (the lever that moved S5 below its base, docs/ppo.md).
# Everything else (PPO, gSDE, budget, evaluation) is configs/ppo.yaml's. Batched env.
#   python -m baselines.train_ppo --config configs/ppo-chain.yaml --seed 0 --out runs/ppo-chain/seed0 --no-progress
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
  # CHANGED: residual chain-pp (not adaptive-pp), estimates (the identifier's chain and the
  # course offset: what chain-pp's look-ahead is a function of), paired_baseline (the reward
  # relative to chain-pp driving alone on the same scenario and noise draw)
  interface: {history: 8, residual: chain-pp, residual_scale: 0.5, detour_weight: 0.3,
              estimates: true, paired_baseline: true}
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

"""Training (floor 8, above :mod:`baselines.evaluation`): PPO (and SAC / TD3) training of the
learned rows, its progress output, the screening command and the learned rows' report and
figures. The learned interface and the safe model format, which training shares with the
learned agents, live below both in :mod:`baselines.agents` (``interface``, ``sb3_io``).

Imports: :mod:`baselines.agents`, :mod:`baselines.evaluation` (run directories, the Ray
backend, records and statistics for the report) and ``tractor_gym``; never
:mod:`baselines.paper`. Modules, bottom to top (the contract is ``[tool.importlinter]`` in
pyproject.toml, checked by tests/test_architecture.py):

- :mod:`~baselines.training.config` (hyperparameter files, ``--seeds``, ``--set``, curriculum)
  and :mod:`~baselines.training.progress` (progress lines; imports ``stable_baselines3``);
- :mod:`~baselines.training.sb3_vecenv` (SB3's ``VecEnv`` over a Gymnasium ``VectorEnv``,
  such as the natively batched TractorAvoid-v0; imports only ``tractor_gym`` and SB3) and
  :mod:`~baselines.training.policy_init` (where a new policy's mean starts);
- :mod:`~baselines.training.envs` (the training VecEnv, through the learned interface) and
  :mod:`~baselines.training.zoo` (the rl-zoo3 route: the interface as its ``env_wrapper``, the
  start at the base as its ``callback``, a zoo run gathered for ``sb3:DIR``);
- :mod:`~baselines.training.callbacks` and :mod:`~baselines.training.curves`;
- the commands: :mod:`~baselines.training.train_ppo`, :mod:`~baselines.training.screen`
  (``python -m baselines.learned``), :mod:`~baselines.training.ppo_report` (with
  :mod:`~baselines.training.ppo_report_md`), :mod:`~baselines.training.learned_figures`.
"""

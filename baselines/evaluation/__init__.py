"""Evaluation (floor 7, above :mod:`baselines.agents`): episodes, workers, run directories,
records, ranking, statistics, reports, plots, and the commands built on them (the leaderboard,
the oracle, the tuner) with the Ray backend.

Imports: :mod:`baselines.agents` and ``tractor_gym`` (never :mod:`baselines.training` or
:mod:`baselines.paper`, which sit above it). Modules, bottom to top (the contract is
``[tool.importlinter]`` in pyproject.toml, checked by tests/test_architecture.py):

- :mod:`~baselines.evaluation.rundir` (locks, claims, the CLIs' exit codes),
  :mod:`~baselines.evaluation.stats` (bootstrap, IQM, intervals),
  :mod:`~baselines.evaluation.breakdown` (field-condition levels): independent of each other;
- :mod:`~baselines.evaluation.episodes`: one episode of one agent and its record;
- :mod:`~baselines.evaluation.workers`: workers, the process pool, :func:`evaluate`;
- :mod:`~baselines.evaluation.records` (the per-episode files) and
  :mod:`~baselines.evaluation.distributed` (the Ray backend of the workers, also used by
  training for seeds);
- :mod:`~baselines.evaluation.ranking` (the ranking rule, ``summary.json``), then
  :mod:`~baselines.evaluation.report` and :mod:`~baselines.evaluation.plots`;
- the commands: :mod:`~baselines.evaluation.leaderboard`, :mod:`~baselines.evaluation.oracle`,
  :mod:`~baselines.evaluation.tune`.
"""

"""The paper reproduction (floor 8, above :mod:`baselines.evaluation`, independent of
:mod:`baselines.training`): ``python -m baselines.reproduce_paper``.

Imports: :mod:`baselines.agents`, :mod:`baselines.evaluation` and ``tractor_gym``. Modules,
bottom to top: :mod:`~baselines.paper.settings` (the paper's settings and values),
:mod:`~baselines.paper.study` (variants, episodes, aggregation), :mod:`~baselines.paper.tables`
and :mod:`~baselines.paper.figures`, :mod:`~baselines.paper.reproduce_paper` (the command).
"""

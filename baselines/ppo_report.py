"""``python -m baselines.ppo_report``: the entry module of :mod:`baselines.training.ppo_report` (the command's
documented name; the code lives in its package)."""

import sys

from baselines.training.ppo_report import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())

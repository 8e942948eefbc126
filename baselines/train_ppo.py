"""``python -m baselines.train_ppo``: the entry module of :mod:`baselines.training.train_ppo` (the command's
documented name; the code lives in its package)."""

import sys

from baselines.training.train_ppo import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())

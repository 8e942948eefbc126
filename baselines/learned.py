"""``python -m baselines.learned``: the entry module of :mod:`baselines.training.screen` (the command's
documented name; the code lives in its package)."""

import sys

from baselines.training.screen import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())

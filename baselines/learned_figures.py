"""``python -m baselines.learned_figures``: the entry module of :mod:`baselines.training.learned_figures` (the command's
documented name; the code lives in its package)."""

import sys

from baselines.training.learned_figures import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())

"""``python -m baselines.tune``: the entry module of :mod:`baselines.evaluation.tune` (the command's
documented name; the code lives in its package)."""

import sys

from baselines.evaluation.tune import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())

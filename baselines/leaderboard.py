"""``python -m baselines.leaderboard``: the entry module of :mod:`baselines.evaluation.leaderboard` (the command's
documented name; the code lives in its package)."""

import sys

from baselines.evaluation.leaderboard import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())

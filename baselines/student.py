"""``python -m baselines.student``: the entry module of :mod:`baselines.training.student` (the command's
documented name; the code lives in its package)."""

import sys

from baselines.training.student import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())

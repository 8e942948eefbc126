"""``python -m baselines.oracle``: the entry module of :mod:`baselines.evaluation.oracle` (the command's
documented name; the code lives in its package)."""

import sys

from baselines.evaluation.oracle import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())

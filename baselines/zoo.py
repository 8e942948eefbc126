"""``python -m baselines.zoo``: the entry module of :mod:`baselines.training.zoo` (the command's
documented name; the code lives in its package)."""

import sys

from baselines.training.zoo import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())

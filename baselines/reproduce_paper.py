"""``python -m baselines.reproduce_paper``: the entry module of :mod:`baselines.paper.reproduce_paper` (the command's
documented name; the code lives in its package)."""

import sys

from baselines.paper.reproduce_paper import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())

"""``python -m baselines.sb3_io``: the entry module of :mod:`baselines.agents.sb3_io` (the command's
documented name; the code lives in its package)."""

import sys

from baselines.agents.sb3_io import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())

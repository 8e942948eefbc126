"""``python -m baselines.chain_rule``: the entry module of :mod:`baselines.evaluation.chain_rule` (the
command's documented name; the code lives in its package)."""

import sys

from baselines.evaluation.chain_rule import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())

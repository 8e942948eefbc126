"""py_hypot's arithmetic, run as plain Python, against the running interpreter's ``math.hypot``.

    NUMBA_DISABLE_JIT=1 PYTHONPATH=. python benchmarks/check_py_hypot.py [--n 100000] [--seed 0]

The cross-version check of docs/env.md ("Compiled kernels"): run it under each CPython (3.11,
3.12, 3.13, ...) with numpy and numba installed. With ``NUMBA_DISABLE_JIT=1`` the kernels are
their Python source, so :func:`tractor_gym.kernels.py_hypot` is the transcribed arithmetic itself
(float64 operations, ``math.sqrt``, ``frexp``, ``ldexp``), with the subnormal branch that
``kernels._PY_LT_312`` picks for this interpreter. Inputs: ``--n`` random pairs per magnitude
(1e-310 to 1e300, ratios 1e-9 to 1e3, so subnormal maxima included) and every pair of special
values. Prints the counts, how many subnormal-maximum pairs the two branches (3.11's, 3.12's)
would give differently (the pairs that check the pick), and exits 1 on any mismatch.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

from tractor_gym import kernels

SCALES = (1e-310, 1e-300, 1e-8, 1.0, 7.0, 1e6, 1e300)
SPECIALS = (0.0, -0.0, 5e-324, 2.2250738585072014e-308, 1e308, math.inf, -math.inf, math.nan)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=100_000, help="random pairs per magnitude")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.n < 1:
        ap.error(f"--n must be >= 1, got {args.n}")
    plain = os.environ.get("NUMBA_DISABLE_JIT") == "1"
    hypot = kernels.py_hypot
    rng = np.random.default_rng(args.seed)
    checked = mismatches = branch_pairs = 0
    for scale in SCALES:
        xs = (rng.standard_normal(args.n) * scale).tolist()
        ys = (rng.standard_normal(args.n) * scale
              * rng.choice([1e-9, 1e-3, 1.0, 1e3], args.n)).tolist()
        for x, y in zip(xs, ys, strict=True):
            want = math.hypot(x, y)
            if hypot(x, y) != want:
                mismatches += 1
                if mismatches <= 5:
                    print(f"MISMATCH hypot({x!r}, {y!r}): py_hypot {hypot(x, y)!r}, math {want!r}")
            checked += 1
            if plain and max(abs(x), abs(y)) < 2.2250738585072014e-308 and want != 0.0:
                pick = kernels._PY_LT_312
                kernels._PY_LT_312 = not pick  # the other interpreter's branch
                branch_pairs += hypot(x, y) != want
                kernels._PY_LT_312 = pick
    for x in SPECIALS:
        for y in SPECIALS:
            got, want = hypot(x, y), math.hypot(x, y)
            if not (got == want or (math.isnan(got) and math.isnan(want))):
                mismatches += 1
                print(f"MISMATCH hypot({x!r}, {y!r}): py_hypot {got!r}, math {want!r}")
            checked += 1
    print(f"CPython {sys.version.split()[0]}, py_hypot {'plain Python' if plain else 'compiled'}"
          f" (subnormal branch of {'3.11' if kernels._PY_LT_312 else '3.12+'}): {checked} inputs,"
          f" {mismatches} differ from math.hypot")
    if plain:
        print(f"  {branch_pairs} subnormal-maximum pairs where the other branch would differ")
    else:
        print("  (set NUMBA_DISABLE_JIT=1 to run the arithmetic as plain Python)")
    return 1 if mismatches else 0


if __name__ == "__main__":
    sys.exit(main())

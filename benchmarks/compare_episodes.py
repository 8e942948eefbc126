"""Whole episodes of TractorAvoid-v0 recorded on one tree and compared with another's.

The check behind "episodes bit-equal to commit X" (the compiled kernels, issue 21): record the
same seeded episodes on both trees, then compare every step's observation, reward, flags and
step-info values and the episode metrics.

    git archive fbaf4cd | tar -x -C /tmp/base
    (cd /tmp/base && PYTHONPATH=. python /path/to/benchmarks/compare_episodes.py record /tmp/a.pkl 80)
    PYTHONPATH=. python benchmarks/compare_episodes.py record /tmp/b.pkl 80
    python benchmarks/compare_episodes.py compare /tmp/a.pkl /tmp/b.pkl

``record OUT N``: N episodes (N/2 per cell, indices 0-19 of ``test``) for every cell of
realism (field, realistic, ideal) x action type (pursuit, steering) x off-path limit (the default
and 50 m, so that episodes reach collisions and boundary ends), with seeded random actions around
a random constant; ``compare A B`` prints the episode and step counts, how many collided or ended
at the boundary, and the largest difference per step and in the metrics (exit 1 when they differ).
The files are pickles: compare only files you recorded yourself.
"""

from __future__ import annotations

import argparse
import math
import pickle
import sys
from typing import Any

import numpy as np

from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

CELLS = [
    (realism, action_type, wide)
    for realism in ("field", "realistic", "ideal")
    for action_type in ("pursuit", "steering")
    for wide in (False, True)
]


def record(n_episodes: int) -> dict[tuple, Any]:
    """The step rows and episode metrics of ``n_episodes`` // 2 episodes per cell."""
    recs: dict[tuple, Any] = {}
    for realism, action_type, wide in CELLS:
        cfg: dict[str, Any] = {"split": "test", "realism": realism, "action_type": action_type}
        if wide:
            cfg["max_lateral_error_m"] = 50.0
        env = TractorAvoidEnv(config=cfg, plan_store=False)
        for ep in range(n_episodes // 2):
            rng = np.random.default_rng(1000 * ep + 7)
            obs, info = env.reset(seed=ep, options={"index": ep % 20})
            base = rng.uniform(-0.5, 0.5, 2)
            noise = (0.0, 0.3, 1.0)[ep % 3]
            rows = [obs.astype(np.float64)]
            while True:
                a = np.clip(base + noise * rng.standard_normal(2), -1, 1).astype(np.float32)
                obs, r, te, tr, info = env.step(a)
                vals: list[float] = []
                for k, v in info.items():
                    if k != "episode_metrics":
                        vals.extend(np.atleast_1d(np.asarray(v, dtype=np.float64)).tolist())
                rows.append(np.concatenate([obs.astype(np.float64), [r, te, tr], vals]))
                if te or tr:
                    break
            recs[(realism, action_type, wide, ep)] = (rows, info["episode_metrics"])
        env.close()
    return recs


def compare(a: dict[tuple, Any], b: dict[tuple, Any]) -> tuple[float, float, str]:
    """(largest per-step difference, largest metric difference, a summary line)."""
    if a.keys() != b.keys():
        raise ValueError("the two recordings hold different episodes")
    step_diff = metric_diff = 0.0
    n_steps = collided = boundary = 0
    for key in a:
        (ra, ma), (rb, mb) = a[key], b[key]
        if len(ra) != len(rb) or ma.keys() != mb.keys():
            return math.inf, math.inf, f"episode {key}: different lengths or metric keys"
        for x, y in zip(ra, rb):
            if x.shape != y.shape:
                return math.inf, math.inf, f"episode {key}: different step rows"
            if x.size:
                step_diff = max(step_diff, float(np.max(np.abs(x - y))))
        n_steps += len(ra)
        for name, va in ma.items():
            vb = mb[name]
            if isinstance(va, (float, int)) and not isinstance(va, bool):
                if not (math.isnan(va) and math.isnan(vb)):
                    metric_diff = max(metric_diff, abs(va - vb))
            elif isinstance(va, str) or isinstance(va, bool):
                metric_diff = max(metric_diff, 0.0 if va == vb else math.inf)
            elif not np.array_equal(np.asarray(va), np.asarray(vb)):
                metric_diff = math.inf
        collided += bool(ma.get("collisions", 0))
        boundary += ma.get("termination") == "boundary"
    line = (
        f"episodes {len(a)}, steps {n_steps}, collided {collided}, boundary ends {boundary}; "
        f"max |difference| per step {step_diff:.3g}, in the metrics {metric_diff:.3g}"
    )
    return step_diff, metric_diff, line


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="record episodes of this tree")
    r.add_argument("out")
    r.add_argument("episodes", type=int, help="episodes per cell x 2 (e.g. 80: 40 per cell)")
    c = sub.add_parser("compare", help="compare two recordings")
    c.add_argument("a")
    c.add_argument("b")
    args = p.parse_args(argv)
    if args.cmd == "record":
        if args.episodes < 2:
            p.error(f"episodes must be >= 2, got {args.episodes}")
        with open(args.out, "wb") as f:
            pickle.dump(record(args.episodes), f)
        return 0
    with open(args.a, "rb") as fa, open(args.b, "rb") as fb:
        step_diff, metric_diff, line = compare(pickle.load(fa), pickle.load(fb))
    print(line)
    return 0 if step_diff == 0.0 and metric_diff == 0.0 else 1


if __name__ == "__main__":
    sys.exit(main())

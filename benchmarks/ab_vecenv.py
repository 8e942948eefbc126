"""Batched-env steps/s of one tree, for A/B runs of two trees (issue 21): N=256 sub-envs on
`train` (pool 256, plans from a warm store), uniform random actions, autoresets included; CPU
time (``time.process_time``) of the best of 3 rounds of 300 steps after 200 warm-up steps.

    PYTHONPATH=. taskset -c 1 python benchmarks/ab_vecenv.py STORE_DIR     # this tree
    (cd /tmp/ref && PYTHONPATH=. taskset -c 1 python /path/to/benchmarks/ab_vecenv.py STORE_DIR)

Run the two trees alternately on one quiet machine and compare their figures (no anchor:
``bench_vecenv.py`` gives the ratios to CartPoleVectorEnv). Nothing is asserted.
"""

import sys
import time

import gymnasium as gym
import numpy as np

import tractor_gym  # noqa: F401  (registers TractorAvoid-v0)


def main(store: str) -> None:
    envs = gym.make_vec("TractorAvoid-v0", num_envs=256,
                        config={"split": "train", "train_pool_size": 256}, plan_store=store)
    rng = np.random.default_rng(0)
    envs.reset(seed=0)
    for _ in range(200):
        envs.step(rng.uniform(-1, 1, (256, 2)).astype(np.float32))
    best = 1e9
    for _ in range(3):
        t = time.process_time()
        for _ in range(300):
            envs.step(rng.uniform(-1, 1, (256, 2)).astype(np.float32))
        best = min(best, time.process_time() - t)
    print(f"{300 * 256 / best:.0f} steps/s")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: ab_vecenv.py STORE_DIR")
    main(sys.argv[1])

"""What a new process pays before TractorAvoid-v0 steps: numba compiling the kernels (a cold
cache) against loading them (a warm one), in fresh subprocesses, CPU time.

    PYTHONPATH=. python benchmarks/bench_cold_start.py

Each row is one subprocess with ``NUMBA_CACHE_DIR`` set to a new (cold) or the same (warm)
temporary folder: the import of ``tractor_gym``, the first reset (planning a `val` scenario
included) and the first step. A CartPole-v1 process is the anchor.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

CHILD = """
import time
t0 = time.process_time()
import gymnasium as gym
{imp}
t1 = time.process_time()
env = gym.make({env_id!r}{kw})
env.reset(seed=0{opts})
t2 = time.process_time()
env.step(env.action_space.sample())
t3 = time.process_time()
print(f"{{t1 - t0:.2f}} {{t2 - t1:.2f}} {{t3 - t2:.2f}}")
"""


def run(env_id: str, cache_dir: str) -> list[float]:
    tractor = env_id.startswith("TractorAvoid")
    code = CHILD.format(
        imp="import tractor_gym" if tractor else "",
        env_id=env_id,
        kw=', config={"split": "val"}' if tractor else "",
        opts=', options={"index": 0}' if tractor else "",
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return [float(x) for x in out.stdout.split()]


def main() -> int:
    print(f"{'process':<34} {'import s':>9} {'1st reset s':>12} {'1st step s':>11}")
    with tempfile.TemporaryDirectory() as cache:
        rows = [
            ("CartPole-v1", run("CartPole-v1", cache)),
            ("TractorAvoid-v0, cold numba cache", run("TractorAvoid-v0", cache)),
            ("TractorAvoid-v0, warm numba cache", run("TractorAvoid-v0", cache)),
        ]
    for name, (imp, reset, step) in rows:
        print(f"{name:<34} {imp:>9.2f} {reset:>12.2f} {step:>11.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Where a TractorAvoid-v0 step goes: cProfile shares of the scalar or the batched step (issue 21).

    PYTHONPATH=. python benchmarks/profile_step.py [--mode scalar|vec] [--n 256] [--store DIR]
        [--steps 30000]

``train`` (``train_pool_size`` 256, plans from the warm store ``--store``; filled first as
``bench_vecenv.py`` fills it), uniform random actions, resets (autoresets) included, after a
warm-up long enough to hold every pool scenario in memory. Prints the unprofiled CPU time per
(sub-env) step, then each part's share of the profiled step (cumulative time of the functions
named; cProfile inflates small Python functions, so read the shares, not the microseconds).
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import gymnasium as gym
import numpy as np

import tractor_gym  # noqa: F401  (registers TractorAvoid-v0)
from benchmarks.bench_vecenv import fill_store

#: (label, [(function name, file fragment), ...]) of the parts of a step
PARTS: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    ("compiled batched loop (step_kernel.batch_step)", (("batch_step", "step_kernel"),)),
    ("world pose after the exact distance (place_world)", (("place_world", "simulator"),)),
    ("compiled step, one call (step_kernel.env_step)", (("env_step", "step_kernel"),)),
    ("compiled step around a sweep (begin_step, end_step)",
     (("begin_step", "step_kernel"), ("end_step", "step_kernel"))),
    ("swept contact test (sweep: prefilter + pymunk)", (("sweep", "collision"),)),
    ("random numbers and coefficients (Tractor.prepare)", (("prepare", "vehicle"),)),
    ("recorder rows (series_buffer)", (("series_buffer", "metrics"),)),
    ("info dict (step_info)", (("step_info", "tractor_avoid"),)),
    ("action parse / map", (("parse_action", "actions"), ("map_unit", "actions"))),
    ("resets", (("reset", "tractor_avoid"),)),
    ("vector env: info columns", (("_columns", "vector"),)),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mode", choices=("scalar", "vec"), default="scalar")
    ap.add_argument("--n", type=int, default=256, help="sub-envs (--mode vec)")
    ap.add_argument("--store", required=True, help="plan store directory (filled first)")
    ap.add_argument("--steps", type=int, default=30000, help="(sub-env) steps profiled")
    args = ap.parse_args()
    pool = 256
    fill_store(args.store, pool)
    cfg = {"split": "train", "train_pool_size": pool, "plan_cache_size": pool}
    rng = np.random.default_rng(0)
    if args.mode == "vec":
        env = gym.make_vec("TractorAvoid-v0", num_envs=args.n, config=cfg, plan_store=args.store)
        acts = rng.uniform(-1, 1, (64, args.n, 2)).astype(np.float32)
        calls = max(1, args.steps // args.n)

        def run(k: int) -> None:
            for i in range(k):
                env.step(acts[i % 64])

        env.reset(seed=0)
        run(max(1, 400_000 // args.n))  # every pool scenario in the shared cache
        per = calls * args.n
    else:
        env = gym.make("TractorAvoid-v0", config=cfg, plan_store=args.store)
        acts = rng.uniform(-1, 1, (4096, 2)).astype(np.float32)
        calls = args.steps

        def run(k: int) -> None:
            for i in range(k):
                _, _, te, tr, _ = env.step(acts[i % 4096])
                if te or tr:
                    env.reset()

        env.reset(seed=0)
        run(150_000)  # every pool scenario in the cache
        per = calls
    t0 = time.process_time()
    run(calls)
    cpu = time.process_time() - t0
    prof = cProfile.Profile()
    prof.enable()
    run(calls)
    prof.disable()
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    total = sum(v[2] for v in stats.values())  # every function's own time: the profiled run

    def cum(name: str, frag: str) -> float:
        return sum(v[3] for k, v in stats.items() if k[2] == name and frag in k[0])

    print(f"{args.mode}{'' if args.mode == 'scalar' else f' N={args.n}'}: "
          f"{cpu / per * 1e6:.1f} us CPU per (sub-env) step unprofiled; shares of the profiled "
          "step:")
    shown = 0.0
    for label, funcs in PARTS:
        share = sum(cum(n, f) for n, f in funcs) / total
        if share > 0.0:
            shown += share
            print(f"  {label:48s} {100 * share:5.1f} %")
    print(f"  {'the rest (Python glue: step, advance, env_step, loops)':48s} "
          f"{100 * (1.0 - shown):5.1f} %")
    raw = getattr(env, "unwrapped", env)
    if args.mode == "vec":  # where the sub-env steps ran (TractorAvoidVectorEnv's counters)
        total_steps = raw.batched_steps + raw.python_steps
        print(f"  sub-env steps in the compiled loop {raw.batched_steps} "
              f"({100 * raw.batched_steps / total_steps:.1f} %), in Python {raw.python_steps}")


if __name__ == "__main__":
    main()

"""Batched-env benchmark (issue 21): TractorAvoid-v0 at RL scale beside its anchors, in one run.

    PYTHONPATH=. python benchmarks/bench_vecenv.py [--n 256] [--rounds 3] [--store DIR]
        [--pool 256] [--skip-memory]

Printed (CPU time, ``time.process_time``, of this process pinned to one core; best round):

* ``batched``: ``gym.make_vec("TractorAvoid-v0", num_envs=N)`` (the native vector env) with
  uniform random actions on ``train`` (``train_pool_size`` = ``--pool``, its plans in a warm plan
  store filled first), resets (autoresets) included, beside Gymnasium's ``CartPoleVectorEnv`` at
  the same N with random actions, interleaved in chunks; the issue's target is >= 0.25x (aim
  0.5x) the CartPole steps/s;
* ``native vs sync``: the native vector env beside ``vectorization_mode="sync"`` (Gymnasium's
  SyncVectorEnv over scalar envs, the old path) at the same N and actions;
* ``scalar``: ``gym.make("TractorAvoid-v0")`` on the same warm store, random actions, resets
  included, beside ``gym.make("CartPole-v1")`` (target >= 0.3x);
* ``memory``: resident set of a fresh process holding the batched env at N = 256 and 1024 after
  its first reset and 100 steps, minus the same process before building it;
* ``reset``: a cold ``train`` reset (a scenario never planned: planning included), a reset from
  the warm plan store (a fresh process-level cache: the record loaded from disk), and a reset of
  a scenario in the env's in-memory cache; medians.

Absolute figures depend on the machine and its load (the 2-core machine is shared): quote the
ratios. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import tractor_gym  # noqa: F401  (registers TractorAvoid-v0)

ROOT = Path(__file__).resolve().parent.parent
TARGET_BATCHED = 0.25
AIM_BATCHED = 0.5
TARGET_SCALAR = 0.3
_CHUNK_S = 0.5  # CPU seconds per interleaved chunk of each env


def pin_one_core() -> int:
    """Pin this process to one CPU (the last one it may use); returns it."""
    cpus = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpus[-1]})
    return cpus[-1]


def fill_store(store: str, pool: int) -> None:
    subprocess.run(
        [sys.executable, "-m", "tractor_gym.cli", "plans", "fill", "--split", "train",
         "--indices", f"0:{pool}", "--store", store, "--quiet", "--jobs", "2",
         "--config", json.dumps({"train_pool_size": pool})],
        check=True, cwd=ROOT,
    )


class Timed:
    """Steps an env (vector or scalar) with precomputed actions; CPU seconds and steps."""

    def __init__(self, env, actions: np.ndarray, per_step: int, scalar: bool) -> None:
        self.env, self.actions, self.per_step, self.scalar = env, actions, per_step, scalar
        self.cpu = 0.0
        self.steps = 0
        self.i = 0
        env.reset(seed=0)

    def chunk(self, seconds: float) -> None:
        env, acts = self.env, self.actions
        n = len(acts)
        t0 = time.process_time()
        k = 0
        while True:
            for _ in range(16):
                _, _, te, tr, _ = env.step(acts[self.i % n])
                self.i += 1
                k += 1
                if self.scalar and (te or tr):
                    env.reset()
            if time.process_time() - t0 >= seconds:
                break
        self.cpu += time.process_time() - t0
        self.steps += k * self.per_step

    @property
    def rate(self) -> float:
        return self.steps / self.cpu


def bench_pair(a: Timed, b: Timed, rounds: int) -> tuple[float, float]:
    """Best steps/s of each over ``rounds`` rounds of interleaved chunks."""
    best_a = best_b = 0.0
    for _ in range(rounds):
        for t in (a, b):
            t.cpu, t.steps = 0.0, 0
        for _ in range(3):
            a.chunk(_CHUNK_S)
            b.chunk(_CHUNK_S)
        best_a, best_b = max(best_a, a.rate), max(best_b, b.rate)
    return best_a, best_b


def batched(n: int, store: str, pool: int, rounds: int) -> dict:
    rng = np.random.default_rng(0)
    cfg = {"split": "train", "train_pool_size": pool, "plan_cache_size": max(256, pool)}
    ta = gym.make_vec("TractorAvoid-v0", num_envs=n, config=cfg, plan_store=store)
    cp = gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point")
    acts_t = rng.uniform(-1, 1, (64, n, 2)).astype(np.float32)
    acts_c = rng.integers(0, 2, (64, n))
    a = Timed(ta, acts_t, n, scalar=False)
    b = Timed(cp, acts_c, n, scalar=False)
    ra, rb = bench_pair(a, b, rounds)
    return {"tractor_steps_per_s": ra, "cartpole_vec_steps_per_s": rb, "ratio": ra / rb,
            "env_class": type(ta.unwrapped).__name__}


def native_vs_sync(n: int, store: str, pool: int, rounds: int) -> dict:
    """The native vector env beside Gymnasium's SyncVectorEnv over scalar envs (the old path,
    ``vectorization_mode="sync"``) at the same N, same actions."""
    rng = np.random.default_rng(2)
    cfg = {"split": "train", "train_pool_size": pool, "plan_cache_size": max(256, pool)}
    nat = gym.make_vec("TractorAvoid-v0", num_envs=n, config=cfg, plan_store=store)
    syn = gym.make_vec("TractorAvoid-v0", num_envs=n, vectorization_mode="sync", config=cfg,
                       plan_store=store)
    acts = rng.uniform(-1, 1, (64, n, 2)).astype(np.float32)
    ra, rb = bench_pair(Timed(nat, acts, n, False), Timed(syn, acts, n, False), rounds)
    return {"native_steps_per_s": ra, "sync_steps_per_s": rb, "ratio": ra / rb}


def scalar(store: str, pool: int, rounds: int) -> dict:
    rng = np.random.default_rng(1)
    cfg = {"split": "train", "train_pool_size": pool, "plan_cache_size": max(256, pool)}
    ta = gym.make("TractorAvoid-v0", config=cfg, plan_store=store)
    cp = gym.make("CartPole-v1")
    a = Timed(ta, rng.uniform(-1, 1, (4096, 2)).astype(np.float32), 1, scalar=True)
    b = Timed(cp, rng.integers(0, 2, 4096), 1, scalar=True)
    ra, rb = bench_pair(a, b, rounds)
    return {"tractor_steps_per_s": ra, "cartpole_steps_per_s": rb, "ratio": ra / rb}


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def memory_worker(n: int, store: str, pool: int) -> dict:
    before = _rss_mb()
    cfg = {"split": "train", "train_pool_size": pool}
    envs = gym.make_vec("TractorAvoid-v0", num_envs=n, config=cfg, plan_store=store)
    envs.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (n, 2)).astype(np.float32)
    for _ in range(100):
        envs.step(acts)
    after = _rss_mb()
    return {"n": n, "rss_mb": after - before, "per_sub_env_mb": (after - before) / n}


def memory(store: str, pool: int) -> list[dict]:
    out = []
    for n in (256, 1024):
        res = subprocess.run(
            [sys.executable, __file__, "--memory-worker", str(n), "--store", store,
             "--pool", str(pool)],
            check=True, capture_output=True, text=True, cwd=ROOT,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        out.append(json.loads(res.stdout.strip().splitlines()[-1]))
    return out


def resets(store: str, pool: int, n: int = 15) -> dict:
    from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

    def med(fn) -> float:
        times = []
        for i in range(n):
            t0 = time.process_time()
            fn(i)
            times.append(time.process_time() - t0)
        return statistics.median(times) * 1e3

    cold_env = TractorAvoidEnv(config={"split": "train"}, plan_store=False)
    cold = med(lambda i: cold_env.reset(options={"index": 10_000_000 + i}))
    cfg = {"split": "train", "train_pool_size": pool}

    def from_store(i: int) -> None:
        env = TractorAvoidEnv(config=cfg, plan_store=store)  # a new, empty in-memory cache
        t0 = time.process_time()
        env.reset(options={"index": i % pool})
        from_store.cpu.append(time.process_time() - t0)

    from_store.cpu = []  # type: ignore[attr-defined]
    for i in range(n):
        from_store(i)
    warm = statistics.median(from_store.cpu) * 1e3  # type: ignore[attr-defined]
    cached_env = TractorAvoidEnv(config=cfg, plan_store=store)
    for i in range(4):
        cached_env.reset(options={"index": i})
    cached = med(lambda i: cached_env.reset(options={"index": i % 4}))
    return {"cold_ms": cold, "warm_store_ms": warm, "in_memory_cache_ms": cached}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--store", default=None, help="plan store (default: a temporary one)")
    ap.add_argument("--pool", type=int, default=256, help="train_pool_size (default 256)")
    ap.add_argument("--skip-memory", action="store_true")
    ap.add_argument("--memory-worker", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.memory_worker is not None:
        print(json.dumps(memory_worker(args.memory_worker, args.store, args.pool)))
        return
    store = args.store or tempfile.mkdtemp(prefix="tractor-gym-plans-")
    t0 = time.time()
    fill_store(store, args.pool)
    print(f"plan store {store}: train 0:{args.pool} filled in {time.time() - t0:.1f} s wall")
    cpu = pin_one_core()
    print(f"measuring on CPU {cpu}; load average {os.getloadavg()[0]:.2f}")
    b = batched(args.n, store, args.pool, args.rounds)
    print(f"batched N={args.n} ({b['env_class']}): {b['tractor_steps_per_s']:,.0f} steps/s vs "
          f"CartPoleVectorEnv {b['cartpole_vec_steps_per_s']:,.0f} steps/s = "
          f"{b['ratio']:.4f}x (target >= {TARGET_BATCHED}x, aim {AIM_BATCHED}x: "
          f"{'met' if b['ratio'] >= TARGET_BATCHED else 'MISSED'})")
    v = native_vs_sync(args.n, store, args.pool, args.rounds)
    print(f"native vector env N={args.n}: {v['native_steps_per_s']:,.0f} steps/s vs SyncVectorEnv "
          f"(vectorization_mode='sync') {v['sync_steps_per_s']:,.0f} steps/s = {v['ratio']:.3f}x")
    s = scalar(store, args.pool, args.rounds)
    print(f"scalar: {s['tractor_steps_per_s']:,.0f} steps/s vs CartPole-v1 "
          f"{s['cartpole_steps_per_s']:,.0f} steps/s = {s['ratio']:.4f}x "
          f"(target >= {TARGET_SCALAR}x: {'met' if s['ratio'] >= TARGET_SCALAR else 'MISSED'})")
    r = resets(store, args.pool)
    print(f"reset (CPU median): cold (planning) {r['cold_ms']:.1f} ms, from the warm store "
          f"{r['warm_store_ms']:.1f} ms, in-memory cache {r['in_memory_cache_ms']:.1f} ms")
    if not args.skip_memory:
        for m in memory(store, args.pool):
            print(f"memory N={m['n']}: {m['rss_mb']:.0f} MB resident "
                  f"({m['per_sub_env_mb']:.2f} MB per sub-env)")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

"""Env benchmark: TractorAvoid-v0 step and train reset, side by side with a reference commit and
CartPole-v1 in the same run (issue 14).

    PYTHONPATH=. python benchmarks/bench_env.py [--ref f88180f] [--rounds 3] [--steps 20000]
        [--resets 40] [--profile]

``--ref`` (default: the merge base of HEAD and ``main``) is extracted with ``git archive`` into
a temporary directory; each round runs the same worker (this file, ``--worker``) once with
``PYTHONPATH`` = that tree and once with the current tree, in alternating order, so both see
the same machine load. Printed, per tree (best round: the least disturbed by other load):

* ``steps/s``: ``env.step`` only (resets off the clock), CPU time (``time.process_time``) and
  wall, via ``gym.make`` (the registry's wrappers included), as a ratio to CartPole-v1 stepped
  in the same worker, interleaved in chunks: ``paper`` (the shipped scenario, seeded random
  actions: the issue's row) and ``train`` (default config, a new scenario each episode, the
  constant pursuit action 0); and ``paper-unwrapped``, the definition of the issue's baseline
  figure (the old bench_env: ``env.unwrapped`` stepped, CartPole-v1 timed with
  ``action_space.sample()`` and its resets on the clock);
* ``train reset``: ``reset(seed=1000 + i)`` on ``train`` (a new scenario drawn and planned each
  time), CPU median, split into planning (``tractor_gym.planning.planner.plan``) and the rest
  (draw, conditions, collision world, paths, vehicle, observation, info); wall median too;
* the ratios new / ref with the issue's targets.

``--profile`` adds a cProfile (current tree) of ``--profile-steps`` steps on ``train`` and of
``--resets`` train resets. Absolute times depend on the machine and its load; quote the ratios.
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import collections
import cProfile
import io
import json
import pstats
import statistics
import sys
import tempfile
import time
from pathlib import Path

from reftree import default_ref, extract, run_worker  # benchmarks/ is on sys.path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
#: issue 14: train reset CPU median <= 0.3 x the reference; step-only steps/s >= 0.2 x CartPole
TARGET_RESET_RATIO = 0.3
TARGET_STEP_VS_CARTPOLE = 0.2
_CHUNK = 1000  # steps per interleaved chunk (TractorAvoid, then CartPole)
CASES = ("paper", "train", "paper-unwrapped")


# ----------------------------------------------------------------------------------------------
# worker: runs under PYTHONPATH=<tree>, uses only names present in the old and the new tree
# ----------------------------------------------------------------------------------------------
class _Stepper:
    """Steps one env in chunks, resets off the clock; accumulates CPU and wall seconds."""

    def __init__(self, env, actions, reset) -> None:
        self.env, self.actions, self.reset = env, actions, reset
        self.k = 0
        self.steps = 0
        self.cpu = self.wall = 0.0
        reset(env)

    def chunk(self, n: int) -> None:
        env, acts, m = self.env, self.actions, len(self.actions)
        done = 0
        while done < n:
            c0, t0 = time.process_time(), time.perf_counter()
            ended = False
            while done < n:
                _, _, te, tr, _ = env.step(acts[self.k % m])
                self.k += 1
                done += 1
                if te or tr:
                    ended = True
                    break
            self.cpu += time.process_time() - c0
            self.wall += time.perf_counter() - t0
            if ended:
                self.reset(env)
        self.steps += n


class _LegacyCart:
    """CartPole-v1 as the old bench_env timed it: action_space.sample() and resets on the clock."""

    def __init__(self, env) -> None:
        self.env = env
        env.action_space.seed(0)
        env.reset(seed=0)
        self.steps = 0
        self.cpu = self.wall = 0.0

    def chunk(self, n: int) -> None:
        env = self.env
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(n):
            _, _, te, tr, _ = env.step(env.action_space.sample())
            if te or tr:
                env.reset()
        self.cpu += time.process_time() - c0
        self.wall += time.perf_counter() - t0
        self.steps += n


def _steps_worker(steps: int) -> dict:
    import gymnasium as gym
    import numpy as np

    import tractor_gym  # noqa: F401  (registers TractorAvoid-v0)

    rng = np.random.default_rng(0)
    random_acts = list(rng.uniform(-1, 1, (4096, 2)).astype(np.float32))
    const_act = [np.zeros(2, dtype=np.float32)]
    episodes = iter(range(10**9))
    cases = {
        "paper": _Stepper(
            gym.make("TractorAvoid-v0"), random_acts,
            lambda e: e.reset(seed=0, options={"scenario": "paper"}),
        ),
        "train": _Stepper(
            gym.make("TractorAvoid-v0"), const_act,
            lambda e: e.reset(seed=2000 + next(episodes)),
        ),
    }
    # the definition of the baseline figure (the old bench_env): the unwrapped env on
    # 'paper', step only, against CartPole-v1 with resets and action sampling on the clock
    cases["paper-unwrapped"] = _Stepper(
        gym.make("TractorAvoid-v0").unwrapped, random_acts,
        lambda e: e.reset(seed=0, options={"scenario": "paper"}),
    )
    cart = gym.make("CartPole-v1")
    cart.action_space.seed(0)
    cart_acts = [cart.action_space.sample() for _ in range(4096)]
    carts = {name: _Stepper(cart, cart_acts, lambda e: e.reset(seed=0)) for name in cases}
    carts["paper-unwrapped"] = _LegacyCart(gym.make("CartPole-v1"))
    for name in cases:  # warm-up
        cases[name].chunk(200)
        carts[name].chunk(200)
    out = {}
    for name in cases:
        a, b = cases[name], carts[name]
        a.cpu = a.wall = b.cpu = b.wall = 0.0
        a.steps = b.steps = 0
        while a.steps < steps:
            a.chunk(_CHUNK)
            b.chunk(_CHUNK)
        out[name] = {
            "cpu_sps": a.steps / a.cpu, "wall_sps": a.steps / a.wall,
            "cart_cpu_sps": b.steps / b.cpu, "cart_wall_sps": b.steps / b.wall,
        }
    return out


def _reset_worker(resets: int) -> dict:
    import gymnasium as gym

    import tractor_gym  # noqa: F401
    import tractor_gym.planning.planner as planner_mod

    real_plan = planner_mod.plan
    plan_cpu = [0.0]

    def timed_plan(*args, **kwargs):
        c0 = time.process_time()
        try:
            return real_plan(*args, **kwargs)
        finally:
            plan_cpu[0] += time.process_time() - c0

    planner_mod.plan = timed_plan  # the env imports it from the module at each plan
    env = gym.make("TractorAvoid-v0", config={"split": "train"})
    env.reset(seed=0)  # warm-up (imports, first plan)
    cpu, wall, plan = [], [], []
    for i in range(resets):
        plan_cpu[0] = 0.0
        c0, t0 = time.process_time(), time.perf_counter()
        env.reset(seed=1000 + i)
        cpu.append(1e3 * (time.process_time() - c0))
        wall.append(1e3 * (time.perf_counter() - t0))
        plan.append(1e3 * plan_cpu[0])
    env.close()
    return {"cpu_ms": cpu, "wall_ms": wall, "plan_cpu_ms": plan}


def _run_worker(tree: Path, task: str, n: int) -> dict:
    return run_worker(__file__, tree, [task, "--n", str(n)])



def _profile(steps: int, resets: int) -> None:
    import gymnasium as gym
    import numpy as np

    import tractor_gym  # noqa: F401

    env = gym.make("TractorAvoid-v0")
    env.reset(seed=0)
    act = np.zeros(2, dtype=np.float32)
    prof = cProfile.Profile()
    prof.enable()
    for i in range(steps):
        _, _, te, tr, _ = env.step(act)
        if te or tr:
            prof.disable()
            env.reset(seed=2000 + i)
            prof.enable()
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(25)
    print(f"\ncProfile of {steps} steps on train, constant action (top 25 by own time):")
    print(buf.getvalue())
    prof = cProfile.Profile()
    prof.enable()
    for i in range(resets):
        env.reset(seed=1000 + i)
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("cumulative").print_stats(30)
    print(f"\ncProfile of {resets} train resets (top 30 by cumulative time):")
    print(buf.getvalue())


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--ref", default=None, help="older commit (default: merge base with main)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=20000, help="timed steps per case and round")
    ap.add_argument("--resets", type=int, default=40, help="train resets per round")
    ap.add_argument("--only", nargs="*", default=["steps", "reset"], choices=["steps", "reset"])
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--profile-steps", type=int, default=5000)
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--n", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--json", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        fn = {"steps": _steps_worker, "reset": _reset_worker}[args.worker]
        Path(args.json).write_text(json.dumps(fn(args.n)))
        return

    ref = args.ref or default_ref()
    res: dict[str, dict[str, list]] = {k: collections.defaultdict(list) for k in ("old", "new")}
    with tempfile.TemporaryDirectory() as tmp:
        sha = extract(ref, Path(tmp))
        trees = {"old": Path(tmp), "new": ROOT}
        for rnd in range(args.rounds):
            for name in ("old", "new") if rnd % 2 == 0 else ("new", "old"):
                if "steps" in args.only:
                    res[name]["steps"].append(_run_worker(trees[name], "steps", args.steps))
                if "reset" in args.only:
                    res[name]["reset"].append(_run_worker(trees[name], "reset", args.resets))
            print(f"round {rnd + 1}/{args.rounds} done", file=sys.stderr)

    print(f"\nenv benchmark: new = working tree, old = {ref[:12]} ({sha}); {args.rounds} "
          f"interleaved rounds (old/new alternating); best round kept per measure")
    summary: dict[str, dict[str, float]] = {"old": {}, "new": {}}
    if "steps" in args.only:
        print(f"\nstep only, {args.steps} steps per case and round, CartPole-v1 interleaved in "
              f"chunks of {_CHUNK} in the same process")
        print(f"{'case':<15} {'tree':<4} {'steps/s CPU':>12} {'CartPole CPU':>13} {'ratio':>7} "
              f"{'steps/s wall':>13} {'ratio wall':>11}")
        for case in CASES:
            for name in ("old", "new"):
                rows = [r[case] for r in res[name]["steps"]]
                best = max(rows, key=lambda r: r["cpu_sps"] / r["cart_cpu_sps"])
                ratio = best["cpu_sps"] / best["cart_cpu_sps"]
                wall = max(r["wall_sps"] / r["cart_wall_sps"] for r in rows)
                summary[name][f"{case} step ratio"] = ratio
                summary[name][f"{case} steps/s"] = best["cpu_sps"]
                print(f"{case:<15} {name:<4} {best['cpu_sps']:12.0f} {best['cart_cpu_sps']:13.0f} "
                      f"{ratio:7.3f} {best['wall_sps']:13.0f} {wall:11.3f}")
        for case in CASES:
            new = summary["new"][f"{case} step ratio"]
            print(f"{case}: step-only ratio to CartPole {new:.3f} (target >= "
                  f"{TARGET_STEP_VS_CARTPOLE}; ref {summary['old'][f'{case} step ratio']:.3f}); "
                  f"steps/s new / ref {new / summary['old'][f'{case} step ratio']:.2f}x")
    if "reset" in args.only:
        print(f"\ntrain reset (new scenario drawn and planned each time), {args.resets} seeds per "
              f"round, medians in ms")
        print(f"{'tree':<4} {'CPU':>8} {'planning':>9} {'rest':>8} {'wall':>8}")
        for name in ("old", "new"):
            rounds = res[name]["reset"]
            meds = [
                (statistics.median(r["cpu_ms"]), statistics.median(r["plan_cpu_ms"]),
                 statistics.median([c - p for c, p in zip(r["cpu_ms"], r["plan_cpu_ms"])]),
                 statistics.median(r["wall_ms"]))
                for r in rounds
            ]
            cpu, plan, rest, wall = min(meds)
            summary[name].update({"reset": cpu, "plan": plan, "rest": rest})
            print(f"{name:<4} {cpu:8.2f} {plan:9.2f} {rest:8.2f} {min(m[3] for m in meds):8.2f}")
        o, n = summary["old"], summary["new"]
        print(f"train reset CPU new / ref {n['reset'] / o['reset']:.3f} (target <= "
              f"{TARGET_RESET_RATIO}); planning {n['plan'] / o['plan']:.3f}x, rest "
              f"{n['rest'] / o['rest']:.3f}x; at the target the whole reset is "
              f"{TARGET_RESET_RATIO * o['reset']:.2f} ms: with the rest as now, planning would "
              f"have to reach {TARGET_RESET_RATIO * o['reset'] - n['rest']:.2f} ms "
              f"({(TARGET_RESET_RATIO * o['reset'] - n['rest']) / n['plan']:.2f}x of its time now)")
    if args.profile:
        _profile(args.profile_steps, args.resets)


if __name__ == "__main__":
    main()

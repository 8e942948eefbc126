"""Random-action fuzzing of TractorAvoid-v0.

``python -m tractor_gym.envs.fuzz --steps 1000000 --seed 0 [--split train] [--action-type both]``

Drives random actions (uniform in [-1, 1], the boundary values -1/0/+1, and out-of-range values
that must be clipped) over many scenarios, both action modes, both vehicles and realism
``ideal``/``realistic``/``field``. Asserts that nothing raises, that every observation is finite and inside
the observation space, and that rewards (and their named terms) are finite; prints steps/s and
counts of episodes and terminations.
"""

from __future__ import annotations

import argparse
import math
import time
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np

from tractor_gym import generator
from tractor_gym.envs.rewards import REWARD_TERMS

__all__ = ["fuzz", "main"]

VEHICLES = ("df2204", "mobile-platform")
REALISMS = ("ideal", "realistic", "field")


def _action(rng: np.random.Generator, held: np.ndarray) -> np.ndarray:
    u = rng.random()
    if u < 0.5:
        return rng.uniform(-1.0, 1.0, 2).astype(np.float32)
    if u < 0.7:
        return rng.choice(np.array([-1.0, 0.0, 1.0], dtype=np.float32), 2)
    if u < 0.8:
        return rng.uniform(-5.0, 5.0, 2).astype(np.float32)  # clipped by the env
    return held  # hold the previous action (lets episodes develop)


def fuzz(
    steps: int,
    seed: int = 0,
    split: str = "train",
    action_types: Sequence[str] = ("pursuit", "steering"),
    vehicles: Sequence[str] = VEHICLES,
    realisms: Sequence[str] = REALISMS,
    max_episode_steps: int = 600,
    progress: bool = False,
) -> dict[str, Any]:
    """Run ``steps`` random steps; returns counts (raises AssertionError on a violation)."""
    from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

    generator.split_size(split)  # validates
    rng = np.random.default_rng(seed)
    envs: dict[tuple[str, str, str], TractorAvoidEnv] = {}
    combos = [(a, v, r) for a in action_types for v in vehicles for r in realisms]
    counts: Counter[str] = Counter()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, unit="step", smoothing=0.05)
    t0 = time.perf_counter()
    done_steps = 0
    while done_steps < steps:
        combo = combos[int(rng.integers(len(combos)))]
        env = envs.get(combo)
        if env is None:
            a, v, r = combo
            env = envs[combo] = TractorAvoidEnv(
                config={"action_type": a, "vehicle": v, "realism": r, "split": split}
            )
        size = generator.split_size(split)
        reset_seed = int(rng.integers(0, size if size is not None else 2**31 - 1))
        obs, info = env.reset(seed=reset_seed)
        space = env.observation_space
        assert obs in space and np.all(np.isfinite(obs)), f"reset obs invalid: {obs}"
        counts["episodes"] += 1
        held = rng.uniform(-1.0, 1.0, 2).astype(np.float32)
        for _ in range(max_episode_steps):
            held = _action(rng, held)
            obs, reward, terminated, truncated, info = env.step(held)
            done_steps += 1
            assert isinstance(terminated, bool) and isinstance(truncated, bool)
            assert np.all(np.isfinite(obs)), f"non-finite observation {obs} ({combo})"
            assert obs in space, f"observation outside the space: {obs} ({combo})"
            assert math.isfinite(reward), f"non-finite reward {reward} ({combo})"
            for k in REWARD_TERMS:
                val = info[f"reward_{k}"]
                assert math.isfinite(val), f"non-finite reward term {k}={val} ({combo})"
            counts["collisions"] += int(info["collision"])
            counts["clipped"] += int(info["action_clipped"])
            if terminated or truncated:
                counts[f"end_{info['termination']}"] += 1
                break
            if done_steps >= steps:
                break
        else:
            counts["end_cut"] += 1
        if bar is not None:
            bar.update(min(done_steps, steps) - bar.n)
    if bar is not None:
        bar.close()
    elapsed = time.perf_counter() - t0
    counts["steps"] = done_steps
    for env in envs.values():
        env.close()
    return {"counts": dict(counts), "seconds": elapsed, "steps_per_s": done_steps / elapsed}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m tractor_gym.envs.fuzz",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--split", default="train", choices=list(generator.SPLITS))
    ap.add_argument("--action-type", default="both", choices=["both", "pursuit", "steering"])
    ap.add_argument("--max-episode-steps", type=int, default=600)
    args = ap.parse_args(argv)
    kinds = ("pursuit", "steering") if args.action_type == "both" else (args.action_type,)
    out = fuzz(
        args.steps,
        args.seed,
        args.split,
        kinds,
        max_episode_steps=args.max_episode_steps,
        progress=True,
    )
    print(
        f"OK: {out['counts']['steps']} steps in {out['seconds']:.1f} s "
        f"({out['steps_per_s']:.0f} steps/s, resets included)"
    )
    for k, v in sorted(out["counts"].items()):
        print(f"  {k}: {v}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

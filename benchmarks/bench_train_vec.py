"""Training-throughput benchmark (issue 21): SB3 PPO on the batched TractorAvoid-v0 beside the
same PPO settings on Gymnasium's ``CartPoleVectorEnv`` through the same adapter
(``baselines/training/sb3_vecenv.py``), and the shipped recipe's settings on scalar envs, in one run.

    PYTHONPATH=. python benchmarks/bench_train_vec.py [--n 256] [--n-steps 32]
        [--batch 8192] [--epochs 4] [--rollouts 3] [--store DIR] [--pool 256]

One core for the measured process (pinned; ``torch.set_num_threads(1)``). Rows, each PPO
``learn`` of ``--rollouts`` rollouts timed in CPU and wall seconds (model built off the clock;
VecNormalize on observations and rewards, MlpPolicy 64-64, as the shipped recipe):

* ``tractor batched``: ``make_sb3_vec_env(N)`` on ``train`` (``train_pool_size`` plans in a warm
  plan store), random-init policy, large batch (n_steps x N per rollout, ``--batch``,
  ``--epochs``);
* ``cartpole batched``: the same settings on ``CartPoleVectorEnv`` (N) made same-step (a
  finished sub-env is reset inside the step, as SB3 expects: :class:`SameStepCartPole`) behind
  the same adapter: the target is >= 0.7x its steps/s;
* ``tractor shipped``: the shipped ``configs/ppo.yaml`` settings for TractorAvoid-v0 (4 scalar
  envs in SB3's DummyVecEnv, n_steps 1024, batch 256, 10 epochs, its env config; without the
  learned interface of ``baselines.learned``, whose wrappers are scalar), the issue's "today":
  the target is >= 5x its steps/s.

Quote the ratios (the machine is shared). Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv
from gymnasium.vector import AutoresetMode

import tractor_gym

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from baselines.training.sb3_vecenv import Sb3VecEnv, make_sb3_vec_env  # noqa: E402

TARGET_VS_CARTPOLE = 0.7
TARGET_VS_SHIPPED = 5.0
#: the shipped recipe's TractorAvoid-v0 env config (configs/ppo.yaml)
SHIPPED_ENV = {
    "split": "train", "action_type": "pursuit", "realism": "realistic",
    "action": {"lookahead_wheelbases": [0.25, 1.25], "speed_nominal_ratio": [0.6, 1.4]},
    "reward": {"lateral_scale_m": 0.02},
}


class SameStepCartPole(CartPoleVectorEnv):
    """CartPoleVectorEnv whose finished sub-envs are reset in the same step (SB3's convention):
    ``info["final_obs"]`` holds their last observation (the anchor of the same adapter)."""

    metadata: ClassVar[dict] = {**CartPoleVectorEnv.metadata, "autoreset_mode": AutoresetMode.SAME_STEP}

    def step(self, action):
        self.prev_done[:] = False  # never the parent's NEXT_STEP reset
        obs, rew, term, trunc, _ = super().step(action)
        done = term | trunc
        info: dict = {}
        if done.any():
            final = np.full(self.num_envs, None, dtype=object)
            for k in np.flatnonzero(done):
                final[k] = obs[k].copy()
            self.state[:, done] = self.np_random.uniform(
                low=self.low, high=self.high, size=(4, int(done.sum()))
            )
            self.steps[done] = 0
            obs = self.state.T.astype(np.float32)
            info = {"final_obs": final, "_final_obs": done.copy(), "final_info": {}}
        self.prev_done[:] = False
        return obs, rew, term, trunc, info


def _pin() -> int:
    cpus = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpus[-1]})
    return cpus[-1]


def _ppo(venv, n_steps: int, batch: int, epochs: int, seed: int = 0):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0)
    return PPO(
        "MlpPolicy", venv, n_steps=n_steps, batch_size=batch, n_epochs=epochs, seed=seed,
        device="cpu", policy_kwargs={"net_arch": {"pi": [64, 64], "vf": [64, 64]}},
        learning_rate=1e-4, gamma=0.995, verbose=0,
    )


def _timed_learn(model, steps: int) -> dict:
    t_cpu, t_wall = time.process_time(), time.perf_counter()
    model.learn(total_timesteps=steps)
    cpu, wall = time.process_time() - t_cpu, time.perf_counter() - t_wall
    return {"steps": int(model.num_timesteps), "cpu_s": cpu, "wall_s": wall,
            "steps_per_cpu_s": model.num_timesteps / cpu}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--n-steps", type=int, default=32)
    ap.add_argument("--batch", type=int, default=8192)
    ap.add_argument("--epochs", type=int, default=4)
    ap.add_argument("--rollouts", type=int, default=3)
    ap.add_argument("--shipped-rollouts", type=int, default=2)
    ap.add_argument("--store", default=None)
    ap.add_argument("--pool", type=int, default=256)
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    store = args.store or tempfile.mkdtemp(prefix="tractor-gym-plans-")
    subprocess.run(
        [sys.executable, "-m", "tractor_gym.cli", "plans", "fill", "--split", "train",
         "--indices", f"0:{args.pool}", "--store", store, "--quiet", "--jobs", "2",
         "--config", json.dumps({"train_pool_size": args.pool})],
        check=True, cwd=ROOT,
    )
    cpu = _pin()
    print(f"measuring on CPU {cpu}, torch threads {torch.get_num_threads()}, load average "
          f"{os.getloadavg()[0]:.2f}; PPO n_steps {args.n_steps} x {args.n} envs, batch "
          f"{args.batch}, {args.epochs} epochs, {args.rollouts} rollouts")
    per = args.n_steps * args.n * args.rollouts
    rows = {}
    cfg = {"split": "train", "train_pool_size": args.pool, "plan_cache_size": args.pool}
    tv = make_sb3_vec_env(args.n, cfg, seed=0, plan_store=store)
    rows["tractor batched"] = _timed_learn(_ppo(tv, args.n_steps, args.batch, args.epochs), per)
    cv = Sb3VecEnv(SameStepCartPole(num_envs=args.n), info_keys=())
    cv.seed(0)
    rows["cartpole batched"] = _timed_learn(_ppo(cv, args.n_steps, args.batch, args.epochs), per)
    from stable_baselines3.common.env_util import make_vec_env

    shipped_cfg = {**SHIPPED_ENV, "train_pool_size": args.pool}
    sv = make_vec_env(tractor_gym.ENV_ID, n_envs=4, seed=0,
                      env_kwargs={"config": shipped_cfg, "plan_store": store})
    rows["tractor shipped"] = _timed_learn(
        _ppo(sv, 1024, 256, 10), 1024 * 4 * args.shipped_rollouts
    )
    for name, r in rows.items():
        print(f"{name:18s} {r['steps']:7d} steps  {r['cpu_s']:7.1f} s CPU  {r['wall_s']:7.1f} s "
              f"wall  {r['steps_per_cpu_s']:9,.0f} steps/CPU-s")
    a = rows["tractor batched"]["steps_per_cpu_s"]
    vs_c = a / rows["cartpole batched"]["steps_per_cpu_s"]
    vs_s = a / rows["tractor shipped"]["steps_per_cpu_s"]
    print(f"tractor batched / cartpole batched = {vs_c:.3f}x (target >= {TARGET_VS_CARTPOLE}x: "
          f"{'met' if vs_c >= TARGET_VS_CARTPOLE else 'MISSED'})")
    print(f"tractor batched / tractor shipped  = {vs_s:.2f}x (target >= {TARGET_VS_SHIPPED}x: "
          f"{'met' if vs_s >= TARGET_VS_SHIPPED else 'MISSED'})")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    gym.logger.min_level = 40  # no warnings on stdout
    main()

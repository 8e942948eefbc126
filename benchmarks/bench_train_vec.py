"""Training-throughput benchmark (issue 21): SB3 PPO with the shipped `ppo` recipe's learned
interface on the batched TractorAvoid-v0 (what ``train_ppo`` now trains on), beside the same PPO
settings on Gymnasium's ``CartPoleVectorEnv`` through the same adapter
(``baselines/training/sb3_vecenv.py``), and the recipe as ``train_ppo`` ran it before (scalar
envs in SB3's DummyVecEnv), in one run.

    PYTHONPATH=. python benchmarks/bench_train_vec.py [--n 256] [--n-steps 32]
        [--batch 8192] [--epochs 4] [--rollouts 3] [--store DIR] [--pool 256]
        [--recipe configs/ppo-adaptive.yaml]

One core for the measured process (pinned; ``torch.set_num_threads(1)``). Rows, each PPO
``learn`` of ``--rollouts`` rollouts timed in CPU and wall seconds, the steady state of a long run
(model built, first reset of the sub-envs and one rollout off the clock, printed apart;
VecNormalize on observations and rewards as the recipe; ``train_pool_size`` plans in a warm
plan store for every TractorAvoid row):

* ``ppo recipe batched``: ``baselines.training.envs.make_env`` as ``train_ppo`` builds it
  (``vec_env: batched``: the native vector env, the batched interface of
  ``configs/ppo-adaptive.yaml`` -- 8 steps of history, the adaptive-pp residual, the detour
  term --, the SB3 adapter, VecMonitor) with N envs and the recipe's PPO settings (gSDE, gamma,
  lambda, clip, target_kl, learning rate, 64-64 net, start at the base) but a large batch
  (``--n-steps`` x N per rollout, ``--batch``, ``--epochs``);
* ``cartpole batched``: the same PPO settings on ``CartPoleVectorEnv`` (N) made same-step (a
  finished sub-env is reset inside the step, as SB3 expects: :class:`SameStepCartPole`) behind
  the same adapter (gSDE and the start at the base dropped: CartPole's actions are discrete):
  the target is >= 0.7x its steps/s;
* ``ppo recipe before``: ``configs/ppo-adaptive.yaml`` exactly as ``train_ppo`` ran it before
  (``vec_env: dummy``: 4 scalar envs, each through the scalar interface and a Monitor, in a
  DummyVecEnv; n_steps 1024, batch 256, 10 epochs): the target is >= 5x its steps/s;
* ``raw batched``: the batched env without the interface (the recipe's env config and large-batch
  settings; the policy commands the look-ahead and speed itself, so it drives other episodes:
  not a measure of the interface's own cost, which a profile puts at ~2 % of the batched row).

``--recipe`` measures another recipe's interface the same way (e.g. ``configs/ppo-chain.yaml``:
the residual on ``chain-pp`` with the estimates and the paired replay of the base, whose first
replay of each pool scenario is inside the timed window when a sub-env first resets into it).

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

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from baselines.training.config import ENV_ID, load_hyperparams, ppo_kwargs  # noqa: E402
from baselines.training.envs import make_env  # noqa: E402
from baselines.training.sb3_vecenv import Sb3VecEnv  # noqa: E402
from baselines.training.train_ppo import init_policy_mean  # noqa: E402

TARGET_VS_CARTPOLE = 0.7
TARGET_VS_SHIPPED = 5.0
RECIPE = ROOT / "configs" / "ppo-adaptive.yaml"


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


def _recipe(path: Path) -> dict:
    return load_hyperparams(ENV_ID, path)


def _ppo(venv, hp: dict, seed: int = 0, discrete: bool = False):
    """The recipe's PPO (``hp``: its hyperparameters, maybe with a large batch) on ``venv``, as
    train_ppo builds it (VecNormalize, policy_kwargs, the start at the base)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    norm = hp["normalize"]
    venv = VecNormalize(venv, norm_obs=norm["norm_obs"], norm_reward=norm["norm_reward"],
                        clip_obs=norm["clip_obs"], gamma=hp["gamma"])
    kw = ppo_kwargs(hp)
    pk = dict(hp["policy_kwargs"])
    if discrete:  # gSDE and a Gaussian's std have no meaning for CartPole's discrete actions
        kw.pop("use_sde", None)
        kw.pop("sde_sample_freq", None)
        pk.pop("log_std_init", None)
    model = PPO(hp["policy"], venv, seed=seed, device="cpu", verbose=0, policy_kwargs=pk, **kw)
    if hp.get("init_zero") and not discrete:
        init_policy_mean(model, "zero", hp["env_config"])
    return model


def _timed_learn(model, steps: int, warmup: int) -> dict:
    """CPU and wall time of ``learn(steps)`` after an untimed ``learn(warmup)`` (the first
    reset of every sub-env -- N plan-store reads -- and one rollout, timed apart: ``warm_cpu_s``)."""
    t_cpu = time.process_time()
    model.learn(total_timesteps=warmup)
    warm = time.process_time() - t_cpu
    done = model.num_timesteps
    t_cpu, t_wall = time.process_time(), time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    cpu, wall = time.process_time() - t_cpu, time.perf_counter() - t_wall
    n = model.num_timesteps - done
    return {"steps": int(n), "cpu_s": cpu, "wall_s": wall, "steps_per_cpu_s": n / cpu,
            "warm_cpu_s": warm, "warm_steps": int(done)}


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
    ap.add_argument("--recipe", type=Path, default=RECIPE, help="hyperparameter YAML (default %(default)s)")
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
    os.environ["TRACTOR_GYM_PLAN_STORE"] = store  # every TractorAvoid row reads the warm store
    cpu = _pin()
    hp = _recipe(args.recipe)
    large = {**hp, "n_envs": args.n, "n_steps": args.n_steps, "batch_size": args.batch,
             "n_epochs": args.epochs}
    print(f"measuring on CPU {cpu}, torch threads {torch.get_num_threads()}, load average "
          f"{os.getloadavg()[0]:.2f}; recipe {args.recipe.name}; large batch: n_steps {args.n_steps} "
          f"x {args.n} envs, batch {args.batch}, {args.epochs} epochs, {args.rollouts} rollouts")
    per = args.n_steps * args.n * args.rollouts
    cfg = {**hp["env_config"], "train_pool_size": args.pool, "plan_cache_size": args.pool}
    rows = {}
    tv = make_env(ENV_ID, args.n, 0, cfg, "batched", interface=hp["interface"])
    one = args.n_steps * args.n  # one rollout
    rows["ppo recipe batched"] = _timed_learn(_ppo(tv, large), per, one)
    cv = Sb3VecEnv(SameStepCartPole(num_envs=args.n), info_keys=())
    cv.seed(0)
    rows["cartpole batched"] = _timed_learn(_ppo(cv, large, discrete=True), per, one)
    sv = make_env(ENV_ID, hp["n_envs"], 0, cfg, "dummy", interface=hp["interface"])
    before = hp["n_steps"] * hp["n_envs"]
    rows["ppo recipe before"] = _timed_learn(_ppo(sv, hp), before * args.shipped_rollouts, before)
    rv = make_env(ENV_ID, args.n, 0, cfg, "batched")
    raw = {**large, "interface": None, "init_zero": False}
    rows["raw batched"] = _timed_learn(_ppo(rv, raw), per, one)
    for name, r in rows.items():
        print(f"{name:19s} {r['steps']:7d} steps  {r['cpu_s']:7.1f} s CPU  {r['wall_s']:7.1f} s "
              f"wall  {r['steps_per_cpu_s']:9,.0f} steps/CPU-s  (warm-up {r['warm_steps']} "
              f"steps, {r['warm_cpu_s']:.1f} s CPU, off the clock)")
    a = rows["ppo recipe batched"]["steps_per_cpu_s"]
    vs_c = a / rows["cartpole batched"]["steps_per_cpu_s"]
    vs_s = a / rows["ppo recipe before"]["steps_per_cpu_s"]
    vs_r = a / rows["raw batched"]["steps_per_cpu_s"]
    print(f"ppo recipe batched / cartpole batched  = {vs_c:.3f}x (target >= {TARGET_VS_CARTPOLE}x: "
          f"{'met' if vs_c >= TARGET_VS_CARTPOLE else 'MISSED'})")
    print(f"ppo recipe batched / ppo recipe before = {vs_s:.2f}x (target >= {TARGET_VS_SHIPPED}x: "
          f"{'met' if vs_s >= TARGET_VS_SHIPPED else 'MISSED'})")
    print(f"ppo recipe batched / raw batched       = {vs_r:.2f}x (other episodes: see the docstring)")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    gym.logger.min_level = 40  # no warnings on stdout
    main()

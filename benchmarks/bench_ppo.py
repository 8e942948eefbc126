"""PPO training throughput: TractorAvoid-v0 beside CartPole-v1, same settings, same run.

    python benchmarks/bench_ppo.py [--timesteps 8192] [--envs 1,2,4]
    python benchmarks/bench_ppo.py --configs configs/ppo-field.yaml,configs/ppo-residual.yaml --envs 4 --no-subproc

Frames per second of ``PPO.learn`` (rollouts + updates, the first release's hyperparameters,
``configs/ppo-realistic.yaml``: the env without the learned interface, the plain-env reference,
``device="cpu"``, ``torch.set_num_threads(1)``) with 1, 2 and 4 envs, in-process (DummyVecEnv) and
in subprocesses (SubprocVecEnv, forkserver). The target is TractorAvoid >= 0.5x CartPole's fps.
``--configs``: also each listed training config (its interface, e.g. history or an ``mpc``
residual, and its algorithm; ``configs/ppo.yaml`` is the default ``ppo`` recipe), beside the
plain-env reference in the same run.
Timings on a shared 2-core machine are noisy: read the ratios, measured side by side.
"""

from __future__ import annotations

import argparse
import time

import torch

from baselines.training.callbacks import make_env
from baselines.training.config import algo_class, load_hyperparams, ppo_kwargs
from tractor_gym import config_dir

#: the plain-env reference (TractorAvoid-v0 and CartPole-v1 with the same settings)
REFERENCE = str(config_dir() / "ppo-realistic.yaml")


def fps(env_id: str, n_envs: int, vec: str, timesteps: int, config: str = REFERENCE) -> float:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    hp = load_hyperparams(env_id, config)
    venv = make_env(env_id, n_envs, 0, hp.get("env_config"), vec, interface=hp.get("interface"))
    venv = VecNormalize(venv, gamma=hp["gamma"])
    kw = ppo_kwargs(hp)
    cls = algo_class(hp)
    if cls is PPO:
        kw["batch_size"] = min(kw["batch_size"], kw["n_steps"] * n_envs)
    pk = dict(hp.get("policy_kwargs") or {})
    if cls is not PPO:
        pk.pop("net_arch", None)
    model = cls("MlpPolicy", venv, seed=0, device="cpu", verbose=0, policy_kwargs=pk, **kw)
    model.learn(kw.get("n_steps", 256) * n_envs)  # warm-up: one rollout + update
    t0 = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    dt = time.perf_counter() - t0
    venv.close()
    return timesteps / dt


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--timesteps", type=int, default=8192)
    p.add_argument("--envs", default="1,2,4")
    p.add_argument("--no-subproc", action="store_true")
    p.add_argument("--configs", default="", help="training configs to time too (comma-separated)")
    args = p.parse_args()
    torch.set_num_threads(1)
    import tractor_gym  # noqa: F401

    rows = []
    vecs = ["dummy"] + ([] if args.no_subproc else ["subproc"])
    for vec in vecs:
        for n in (int(x) for x in args.envs.split(",")):
            f_cp = fps("CartPole-v1", n, vec, args.timesteps)
            f_tr = fps("TractorAvoid-v0", n, vec, args.timesteps)
            rows.append((vec, n, f_cp, f_tr, f_tr / f_cp))
            print(
                f"{vec:8s} n_envs={n}: CartPole {f_cp:7.0f} fps, TractorAvoid {f_tr:7.0f} fps,"
                f" ratio {f_tr / f_cp:.2f}",
                flush=True,
            )
    for cfg in [c for c in args.configs.split(",") if c]:
        for n in (int(x) for x in args.envs.split(",")):
            f_base = fps("TractorAvoid-v0", n, "dummy", args.timesteps)
            f_cfg = fps("TractorAvoid-v0", n, "dummy", args.timesteps, cfg)
            print(
                f"{cfg} n_envs={n}: {f_cfg:7.0f} fps beside configs/ppo-realistic.yaml {f_base:7.0f} fps,"
                f" ratio {f_cfg / f_base:.2f}",
                flush=True,
            )
    print("\n| vec env | n_envs | CartPole-v1 fps | TractorAvoid-v0 fps | ratio |")
    print("|---|---|---|---|---|")
    for vec, n, a, b, r in rows:
        print(f"| {vec} | {n} | {a:.0f} | {b:.0f} | {r:.2f} |")


if __name__ == "__main__":
    main()

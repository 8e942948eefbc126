"""Train the PPO agent that learns pure pursuit's look-ahead distance and the target speed.

rl-baselines3-zoo conventions: hyperparameters in ``configs/ppo.yaml`` keyed by env id; each run
directory holds ``model.zip`` (the best model on the ``val`` evaluation), ``vecnormalize.pkl`` (its
observation statistics), the same agent as ``agent.json`` + ``policy.npz`` + ``vecnormalize.npz``
(the safe format of :mod:`baselines.sb3_io`, what ``sb3:DIR`` loads), ``final_model.zip`` + ``final_vecnormalize.pkl``, ``config.yaml`` (the
exact hyperparameters and arguments), ``versions.json``, ``learning_curve.csv`` / ``.png``,
``evaluations.npz`` and ``checkpoints/`` (model + VecNormalize every ``checkpoint_freq`` steps).

Examples::

    python -m baselines.train_ppo --seed 0 --out runs/ppo/seed0
    python -m baselines.train_ppo --resume runs/ppo/seed0 --timesteps 400000   # continue to 400k
    python -m baselines.train_ppo --seeds 0-2 --out models/ppo/TractorAvoid-v0  # seed{N}/ each

Defaults: ``device="cpu"``, ``torch.set_num_threads(1)`` (2-13x faster on a shared 2-core box).
"""

from __future__ import annotations

import argparse
import copy
import csv
import io
import json
import os
import platform
import re
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from baselines.rundir import RunDirError, claim, cli
from tractor_gym.utils import atomic_write_bytes, atomic_write_text, git_commit

ENV_ID = "TractorAvoid-v0"
FULL_ENV_ID = "tractor_gym:TractorAvoid-v0"

__all__ = ["load_hyperparams", "main", "make_env", "parse_seeds", "train"]


# ---------------------------------------------------------------------------------------- config
def _config_path() -> Path:
    from tractor_gym._resources import config_dir

    return config_dir() / "ppo.yaml"


def load_hyperparams(env_id: str = ENV_ID, path: str | Path | None = None) -> dict[str, Any]:
    """Hyperparameters of ``env_id`` from ``configs/ppo.yaml`` (or ``path``)."""
    path = Path(path) if path is not None else _config_path()
    data = yaml.safe_load(path.read_text())
    if env_id not in data:
        raise ValueError(f"{path}: no hyperparameters for env id {env_id!r} (has {sorted(data)})")
    return copy.deepcopy(data[env_id])


def parse_seeds(spec: str) -> list[int]:
    """``"0-4"`` -> [0, 1, 2, 3, 4]; ``"0,3,7"`` -> [0, 3, 7]."""
    seeds: list[int] = []
    for part in spec.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)-(\d+)", part)
        if m:
            a, b = int(m.group(1)), int(m.group(2))
            if b < a:
                raise ValueError(f"--seeds range {part!r} is empty")
            seeds.extend(range(a, b + 1))
        elif part.isdigit():
            seeds.append(int(part))
        else:
            raise ValueError(f"--seeds must look like '0-4' or '0,3,7', got {spec!r}")
    return seeds


PPO_KEYS = (
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "learning_rate",
    "clip_range",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
    "target_kl",
)


def ppo_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    """The PPO constructor arguments among the hyperparameters."""
    return {k: hp[k] for k in PPO_KEYS if k in hp}


def _gym_id(env_id: str) -> str:
    return FULL_ENV_ID if env_id == ENV_ID else env_id


def make_env(
    env_id: str,
    n_envs: int,
    seed: int,
    env_config: dict[str, Any] | None,
    vec_env: str = "dummy",
    monitor_dir: str | None = None,
):
    """A monitored SB3 VecEnv of ``n_envs`` copies (``tractor_gym:`` ids import the package in
    subprocess workers, so ``SubprocVecEnv`` with forkserver/spawn works)."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    kwargs = {"config": dict(env_config)} if env_config else {}
    cls = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv}.get(vec_env)
    if cls is None:
        raise ValueError(f"vec_env must be 'dummy' or 'subproc', got {vec_env!r}")
    vkw = {"start_method": "forkserver"} if cls is SubprocVecEnv else None
    monitor_kwargs = {"info_keywords": ("is_success",)} if env_id == ENV_ID else None
    return make_vec_env(
        _gym_id(env_id),
        n_envs=n_envs,
        seed=seed,
        env_kwargs=kwargs,
        vec_env_cls=cls,
        vec_env_kwargs=vkw,
        monitor_dir=monitor_dir,
        monitor_kwargs=monitor_kwargs,
    )


def _versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    import tractor_gym

    commit = git_commit()
    return {
        "python": platform.python_version(),
        "tractor_gym": tractor_gym.__version__,
        "git_commit": commit,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "platform": platform.platform(),
    }


def _atomic_copy(src: Path, dst: Path) -> None:
    atomic_write_bytes(dst, Path(src).read_bytes())


# ------------------------------------------------------------------------------------- callbacks
def _callbacks(hp: dict, env_id: str, out: Path, seed: int, n_envs: int, env_config: dict):
    from stable_baselines3.common.callbacks import (
        BaseCallback,
        CallbackList,
        CheckpointCallback,
        EvalCallback,
    )
    from stable_baselines3.common.vec_env import VecNormalize

    class SaveVecNormalizeOnBest(BaseCallback):
        """Save the VecNormalize statistics that belong to the best model."""

        def _on_step(self) -> bool:
            venv = self.model.get_vec_normalize_env()
            if venv is not None:
                tmp = out / ".vecnormalize_best.pkl.tmp"
                venv.save(str(tmp))
                os.replace(tmp, out / "vecnormalize_best.pkl")
            return True

    class FixedScenarioEvalCallback(EvalCallback):
        """EvalCallback that evaluates on the SAME val scenarios (indices 0..n-1) every time.

        The explicit form: ``set_options({"index": 0})`` applies to the reset that SB3's
        ``evaluate_policy`` starts with (scenario 0); its later resets carry no seed, so the env
        moves to the next index (1, 2, ...). Without it each evaluation would see different
        scenarios and "best" would be noise."""

        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.set_options({"index": 0})
            return super()._on_step()

    cbs = []
    ckpt_freq = int(hp.get("checkpoint_freq") or 0)
    if ckpt_freq > 0:
        cbs.append(
            CheckpointCallback(
                save_freq=max(1, ckpt_freq // n_envs),
                save_path=str(out / "checkpoints"),
                name_prefix="ppo",
                save_vecnormalize=True,
            )
        )
    ev = hp.get("eval")
    eval_env = None
    if ev:
        eval_config = dict(env_config, split=ev.get("split", "val"))
        eval_env = make_env(env_id, 1, seed + 10_000, eval_config, "dummy")
        norm = hp.get("normalize") or {}
        if norm:
            eval_env = VecNormalize(
                eval_env,
                training=False,
                norm_obs=norm.get("norm_obs", True),
                norm_reward=False,
                clip_obs=norm.get("clip_obs", 10.0),
            )
        cbs.append(
            FixedScenarioEvalCallback(
                eval_env,
                n_eval_episodes=int(ev.get("n_episodes", 25)),
                eval_freq=max(1, int(ev.get("freq", 25_000)) // n_envs),
                log_path=str(out),
                best_model_save_path=str(out),
                deterministic=True,
                callback_on_new_best=SaveVecNormalizeOnBest(),
                verbose=0,
            )
        )
    return CallbackList(cbs), eval_env


# ------------------------------------------------------------------------------------ training
def train(
    seed: int = 0,
    out: str | Path = "runs/ppo/seed0",
    timesteps: int | None = None,
    n_envs: int | None = None,
    env_id: str = ENV_ID,
    resume: bool = False,
    tensorboard: bool = False,
    progress_bar: bool = True,
    device: str = "cpu",
    threads: int = 1,
    config_path: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    argv: Sequence[str] | None = None,
    overwrite: bool = False,
) -> Path:
    """Train (or resume) one PPO run; returns the run directory. ``out`` is locked while the
    run trains (:mod:`baselines.rundir`); a directory that already holds a run
    (``config.yaml``) needs ``resume`` or ``overwrite`` (its outputs are removed first)."""
    cmd = "python -m baselines.train_ppo " + " ".join(argv or [])
    with claim(
        out,
        marker=RUN_MARKERS,
        overwrite=overwrite,
        resume=resume,
        command=cmd.strip(),
        what="PPO run",
        clear=RUN_FILES,
    ) as run_dir:
        if overwrite:
            for sub in ("checkpoints", "monitor", "tb"):
                shutil.rmtree(run_dir / sub, ignore_errors=True)
        return _train(
            seed, run_dir, timesteps, n_envs, env_id, resume, tensorboard, progress_bar, device,
            threads, config_path, overrides, argv,
        )  # fmt: skip


#: The file that marks a PPO run directory, and what ``overwrite`` removes (with the
#: checkpoints/, monitor/ and tb/ folders).
RUN_MARKERS = ("config.yaml",)
RUN_FILES = (
    "config.yaml",
    "versions.json",
    "train_stats.json",
    "model.zip",
    "vecnormalize.pkl",
    "final_model.zip",
    "final_vecnormalize.pkl",
    "best_model.zip",
    "vecnormalize_best.pkl",
    "evaluations.npz",
    "learning_curve.csv",
    "learning_curve.png",
)


def _train(
    seed: int,
    out: str | Path,
    timesteps: int | None,
    n_envs: int | None,
    env_id: str,
    resume: bool,
    tensorboard: bool,
    progress_bar: bool,
    device: str,
    threads: int,
    config_path: str | Path | None,
    overrides: dict[str, Any] | None,
    argv: Sequence[str] | None,
) -> Path:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    import tractor_gym  # noqa: F401  (registers the env)

    torch.set_num_threads(threads)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    if resume:
        saved = yaml.safe_load((out / "config.yaml").read_text())
        hp = saved["hyperparams"]
        env_id = saved["env_id"]
        seed = saved["seed"]
        if n_envs is not None and n_envs != hp["n_envs"]:
            raise ValueError(f"--n-envs {n_envs} differs from the run's {hp['n_envs']}")
    else:
        hp = load_hyperparams(env_id, config_path)
        for k, v in (overrides or {}).items():
            hp[k] = v
        if n_envs is not None:
            hp["n_envs"] = int(n_envs)
    if timesteps is not None:
        hp["n_timesteps"] = int(timesteps)
    total = int(hp["n_timesteps"])
    n = int(hp["n_envs"])
    env_config = dict(hp.get("env_config") or {})

    set_random_seed(seed)
    venv = make_env(
        env_id, n, seed, env_config, hp.get("vec_env", "dummy"), monitor_dir=str(out / "monitor")
    )
    norm = hp.get("normalize") or {}
    algo_kwargs = ppo_kwargs(hp)
    tb = str(out / "tb") if tensorboard else None

    if resume:
        ckpt_model, ckpt_norm = _latest_checkpoint(out)
        if norm:
            venv = VecNormalize.load(str(ckpt_norm), venv)
            venv.training = True
        model = PPO.load(str(ckpt_model), env=venv, device=device, tensorboard_log=tb)
        done = int(model.num_timesteps)
        print(f"resuming {out} from {ckpt_model.name} at {done} timesteps -> {total}")
    else:
        if norm:
            venv = VecNormalize(
                venv,
                norm_obs=norm.get("norm_obs", True),
                norm_reward=norm.get("norm_reward", True),
                clip_obs=norm.get("clip_obs", 10.0),
                gamma=hp.get("gamma", 0.99),
            )
        model = PPO(
            hp.get("policy", "MlpPolicy"),
            venv,
            seed=seed,
            device=device,
            verbose=0,
            tensorboard_log=tb,
            policy_kwargs=copy.deepcopy(hp.get("policy_kwargs") or {}),
            **algo_kwargs,
        )
        if hp.get("init_action"):
            init_policy_mean(model, hp["init_action"], env_config)
        done = 0
    record = {
        "env_id": env_id,
        "seed": seed,
        "hyperparams": hp,
        "args": list(argv) if argv is not None else sys.argv[1:],
        "command": "python -m baselines.train_ppo "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "device": device,
        "threads": threads,
    }
    atomic_write_text(out / "config.yaml", yaml.safe_dump(record, sort_keys=False))
    atomic_write_text(out / "versions.json", json.dumps(_versions(), indent=2) + "\n")

    callbacks, eval_env = _callbacks(hp, env_id, out, seed, n, env_config)
    if not progress_bar:  # --no-progress: progress lines at intervals instead of the bar
        from baselines.progress import with_progress_lines

        callbacks = with_progress_lines(callbacks, total_timesteps=total)
    t0 = time.perf_counter()
    remaining = max(0, total - done)
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=callbacks,
            reset_num_timesteps=not resume,
            progress_bar=progress_bar,
            tb_log_name="ppo",
        )
    wall = time.perf_counter() - t0

    model.save(str(out / "final_model"))
    if norm:
        venv.save(str(out / "final_vecnormalize.pkl"))
    # model.zip + vecnormalize.pkl: the best model on val (or the final one without evaluation)
    if (out / "best_model.zip").exists() and (out / "vecnormalize_best.pkl").exists():
        _atomic_copy(out / "best_model.zip", out / "model.zip")
        _atomic_copy(out / "vecnormalize_best.pkl", out / "vecnormalize.pkl")
    else:
        _atomic_copy(out / "final_model.zip", out / "model.zip")
        if norm:
            _atomic_copy(out / "final_vecnormalize.pkl", out / "vecnormalize.pkl")
    # the same agent in the safe format (agent.json, policy.npz, vecnormalize.npz): sb3:DIR loads it
    # without unpickling anything (we wrote these pickles ourselves, so reading them is safe)
    from baselines import sb3_io

    sb3_io.convert_legacy(out, n_check=0)
    fps = remaining / wall if wall > 0 else float("nan")
    stats = {"timesteps": int(model.num_timesteps), "wall_s": round(wall, 1), "fps": round(fps, 1)}
    prev = {}
    if (out / "train_stats.json").exists():
        prev = json.loads((out / "train_stats.json").read_text())
    stats["wall_s_total"] = round(prev.get("wall_s_total", 0.0) + wall, 1)
    atomic_write_text(out / "train_stats.json", json.dumps(stats, indent=2) + "\n")
    write_learning_curve(out)
    venv.close()
    if eval_env is not None:
        eval_env.close()
    print(f"{out}: {stats['timesteps']} timesteps in {wall:.0f} s ({fps:.0f} fps)")
    return out


def init_policy_mean(model: Any, init: dict[str, float], env_config: dict[str, Any]) -> None:
    """Start the Gaussian policy's mean at a given (look-ahead, speed) for every observation.

    ``init`` = ``{"lookahead_wb": L_d / wheelbase, "speed_ratio": v / nominal}`` is mapped into
    the normalised action with the env's action ranges (``env_config["action"]`` over the env's
    defaults); the policy head's weights are scaled down 100x and its bias set to that action, so
    training starts from that constant tracker (e.g. the tuned best-constant) and learns to adapt
    from there instead of from the middle of the action box.
    """
    import torch

    from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

    acfg = dict(TractorAvoidEnv.default_config()["action"])
    acfg.update((env_config or {}).get("action") or {})
    lo_l, hi_l = acfg["lookahead_wheelbases"]
    lo_v, hi_v = acfg["speed_nominal_ratio"]
    target = []
    for name, (lo, hi) in (("lookahead_wb", (lo_l, hi_l)), ("speed_ratio", (lo_v, hi_v))):
        v = float(init[name])
        if not lo <= v <= hi:
            raise ValueError(f"init_action.{name} = {v} lies outside the action range [{lo}, {hi}]")
        target.append(2.0 * (v - lo) / (hi - lo) - 1.0)
    head = model.policy.action_net
    with torch.no_grad():
        head.weight.mul_(0.01)
        head.bias.copy_(torch.as_tensor(target, dtype=head.bias.dtype))


def _latest_checkpoint(out: Path) -> tuple[Path, Path]:
    """The newest checkpoint (model, vecnormalize) in ``out/checkpoints``, else the final model."""
    ck = out / "checkpoints"
    best: tuple[int, Path, Path] | None = None
    if ck.is_dir():
        for p in ck.glob("ppo_*_steps.zip"):
            m = re.fullmatch(r"ppo_(\d+)_steps\.zip", p.name)
            if not m:
                continue
            steps = int(m.group(1))
            vn = ck / f"ppo_vecnormalize_{steps}_steps.pkl"
            if vn.exists() and (best is None or steps > best[0]):
                best = (steps, p, vn)
    if (out / "final_model.zip").exists():
        from stable_baselines3 import PPO

        final_steps = PPO.load(str(out / "final_model.zip"), device="cpu").num_timesteps
        if best is None or final_steps >= best[0]:
            return out / "final_model.zip", out / "final_vecnormalize.pkl"
    if best is None:
        raise ValueError(f"--resume {out}: no checkpoint or final model to resume from")
    return best[1], best[2]


def write_learning_curve(out: Path) -> None:
    """learning_curve.csv and .png from the monitor files and evaluations.npz."""
    rows: list[tuple[int, str, float, float]] = []
    mon = out / "monitor"
    # Training episodes (Monitor CSVs: r, l, t per episode and env; order by wall time t)
    episodes: list[tuple[float, float, float]] = []
    if mon.is_dir():
        for f in sorted(mon.glob("*.monitor.csv")):
            with f.open() as fh:
                fh.readline()  # JSON header
                for r in csv.DictReader(fh):
                    episodes.append((float(r["t"]), float(r["r"]), float(r["l"])))
    episodes.sort()
    steps = np.cumsum([e[2] for e in episodes]) if episodes else np.array([])
    for (_, r, _), st in zip(episodes, steps, strict=True):
        rows.append((int(st), "train_episode_reward", r, float("nan")))
    ev = out / "evaluations.npz"
    if ev.exists():
        d = np.load(ev)
        succ = d["successes"] if "successes" in d.files else None
        for i, t in enumerate(d["timesteps"]):
            res = np.asarray(d["results"][i], float)
            rows.append((int(t), "eval_mean_reward", float(res.mean()), float(res.std())))
            if succ is not None:
                rows.append((int(t), "eval_success_rate", float(np.mean(succ[i])), float("nan")))
    rows.sort(key=lambda r: (r[0], r[1]))
    lines = ["timesteps,series,value,std"] + [f"{a},{b},{c:.6g},{d:.6g}" for a, b, c, d in rows]
    atomic_write_text(out / "learning_curve.csv", "\n".join(lines) + "\n")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(7, 4))
    tr = [(a, c) for a, b, c, _ in rows if b == "train_episode_reward"]
    if tr:
        x, y = np.array(tr).T
        k = max(1, len(y) // 50)
        ys = np.convolve(y, np.ones(k) / k, mode="valid")
        ax.plot(x[k - 1 :], ys, color="0.6", label=f"train episode reward (mean of {k})")
    evr = [(a, c, d) for a, b, c, d in rows if b == "eval_mean_reward"]
    if evr:
        x, y, s = np.array(evr).T
        ax.errorbar(x, y, yerr=s, fmt="o-", color="C0", label="val evaluation (mean +- sd)")
    ax.set_xlabel("timesteps")
    ax.set_ylabel("episode reward")
    ax.set_title(f"PPO learning curve: {out}")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="lower right")
    sr = [(a, c) for a, b, c, _ in rows if b == "eval_success_rate"]
    if sr:
        ax2 = ax.twinx()
        x, y = np.array(sr).T
        ax2.plot(x, y, "s--", color="C2", label="val success rate")
        ax2.set_ylim(-0.02, 1.02)
        ax2.set_ylabel("val success rate", color="C2")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, dpi=110, format="png")
    plt.close(fig)
    atomic_write_bytes(out / "learning_curve.png", buf.getvalue())


def summarize_seeds(root: Path, seeds: Sequence[int]) -> dict[str, Any]:
    """A summary across seed runs (final val evaluation, timesteps, wall time)."""
    per_seed = {}
    for s in seeds:
        d = root / f"seed{s}"
        info: dict[str, Any] = {}
        if (d / "train_stats.json").exists():
            info.update(json.loads((d / "train_stats.json").read_text()))
        if (d / "evaluations.npz").exists():
            ev = np.load(d / "evaluations.npz")
            means = [float(np.mean(r)) for r in ev["results"]]
            info["best_val_reward"] = max(means)
            info["last_val_reward"] = means[-1]
            if "successes" in ev.files:
                info["best_val_success"] = float(max(np.mean(x) for x in ev["successes"]))
        per_seed[f"seed{s}"] = info
    vals = [v["best_val_reward"] for v in per_seed.values() if "best_val_reward" in v]
    summary = {
        "seeds": list(seeds),
        "runs": per_seed,
        "best_val_reward_mean": float(np.mean(vals)) if vals else None,
        "best_val_reward_sd": float(np.std(vals, ddof=1)) if len(vals) > 1 else None,
    }
    atomic_write_text(root / "seeds_summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


# ------------------------------------------------------------------------------------------ CLI
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m baselines.train_ppo",
        description="Train PPO to choose pure pursuit's look-ahead and the target speed.",
    )
    p.add_argument("--env-id", default=ENV_ID, help="env id (key of configs/ppo.yaml)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--seeds", help="several runs, e.g. '0-2': OUT/seed{N} each")
    p.add_argument("--timesteps", type=int, help="total timesteps (default: the YAML's)")
    p.add_argument("--n-envs", type=int, help="parallel envs (default: the YAML's)")
    p.add_argument("--out", help="run directory (default runs/ppo/<env>/seed<N>)")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing run in OUT (without it an existing run is an error)",
    )
    p.add_argument("--tensorboard", action="store_true", help="log to OUT/tb")
    p.add_argument("--config", help="hyperparameter YAML (default configs/ppo.yaml)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument(
        "--backend",
        choices=["local", "ray"],
        default="local",
        help="with --seeds: run seeds one after another, or as Ray tasks",
    )
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar: print progress lines (timesteps, fps, evaluations) instead",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    argv_list = list(argv) if argv is not None else sys.argv[1:]
    common = dict(
        timesteps=args.timesteps,
        n_envs=args.n_envs,
        env_id=args.env_id,
        tensorboard=args.tensorboard,
        progress_bar=not args.no_progress,
        device=args.device,
        threads=args.threads,
        config_path=args.config,
        argv=argv_list,
    )
    where: dict[str, Any] = {}

    def body() -> int:
        if args.resume:
            where["out"] = args.resume
            if not (Path(args.resume) / "config.yaml").is_file():
                raise RunDirError(f"--resume {args.resume}: no PPO run there (no config.yaml)")
            train(out=args.resume, resume=True, **common)
            return 0
        common["overwrite"] = args.overwrite
        if args.seeds:
            seeds = parse_seeds(args.seeds)
            root = Path(args.out or f"runs/ppo/{args.env_id}")
            where["out"] = root
            held = [root / f"seed{s}" for s in seeds if (root / f"seed{s}/config.yaml").is_file()]
            if held and not args.overwrite:  # fail before any seed trains
                raise RunDirError(
                    f"{', '.join(map(str, held))} already hold PPO runs: pass --overwrite to "
                    "replace them, --resume DIR to continue one, or choose another --out"
                )
            if args.backend == "ray":
                from baselines.distributed import train_seeds_ray

                train_seeds_ray(seeds, root, common, train)
            else:
                for s in seeds:
                    train(seed=s, out=root / f"seed{s}", **common)
            print(json.dumps(summarize_seeds(root, seeds), indent=2))
            return 0
        out = args.out or f"runs/ppo/{args.env_id}/seed{args.seed}"
        where["out"] = out
        train(seed=args.seed, out=out, **common)
        return 0

    return cli("train_ppo", body, lambda: where.get("out"))


if __name__ == "__main__":
    sys.exit(main())

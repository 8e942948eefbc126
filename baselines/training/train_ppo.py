"""Train the PPO agent that learns pure pursuit's look-ahead distance and the target speed.

rl-baselines3-zoo conventions: hyperparameters in ``configs/ppo.yaml`` keyed by env id; each run
directory holds ``model.zip`` (the best model on the ``val`` evaluation), ``vecnormalize.pkl`` (its
observation statistics), the same agent as ``agent.json`` + ``policy.npz`` + ``vecnormalize.npz``
(the safe format of :mod:`baselines.agents.sb3_io`, what ``sb3:DIR`` loads), ``final_model.zip`` + ``final_vecnormalize.pkl``, ``config.yaml`` (the
exact hyperparameters and arguments), ``versions.json``, ``learning_curve.csv`` / ``.png``,
``evaluations.npz`` and ``checkpoints/`` (model + VecNormalize every ``checkpoint_freq`` steps).

Examples::

    python -m baselines.train_ppo --seed 0 --out runs/ppo/seed0
    python -m baselines.train_ppo --resume runs/ppo/seed0 --timesteps 400000   # continue to 400k
    python -m baselines.train_ppo --seeds 0-2 --out models/ppo/TractorAvoid-v0  # seed{N}/ each

Defaults: ``device="cpu"``, ``torch.set_num_threads(1)`` (2-13x faster on a shared 2-core box).

Floor 6.11 of :mod:`baselines.training` (the command ``python -m baselines.train_ppo``, entry
module ``baselines/train_ppo.py``). Imports: :mod:`baselines.agents`, the run directories and the
Ray backend of :mod:`baselines.evaluation`, the modules of :mod:`baselines.training` below it and
``tractor_gym``; ``torch`` and ``stable_baselines3`` inside functions (optional heavy
dependencies).
"""

from __future__ import annotations

import argparse
import copy
import json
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

import baselines.agents.sb3_io as sb3_io
import tractor_gym
from baselines.agents.interface import InterfaceSpec
from baselines.agents.registry import make_agent
from baselines.evaluation.distributed import train_seeds_ray
from baselines.evaluation.rundir import RunDirError, claim, cli
from baselines.training.callbacks import make_callbacks
from baselines.training.config import (
    ENV_ID,
    algo_class,
    algo_name,
    check_hyperparams,
    curriculum_stages,
    load_hyperparams,
    parse_overrides,
    parse_seeds,
    ppo_kwargs,
    read_run_config,
)
from baselines.training.curves import summarize_seeds, write_learning_curve
from baselines.training.envs import make_env, scalar_reason
from baselines.training.policy_init import init_policy_mean
from tractor_gym.utils import atomic_write_bytes, atomic_write_text, git_commit, git_dirty, to_plain

__all__ = ["init_policy_mean", "load_hyperparams", "main", "make_env", "parse_seeds", "train"]


def _versions() -> dict[str, str | bool | None]:
    import gymnasium
    import stable_baselines3  # optional heavy dependencies (the rl extra)
    import torch

    commit = git_commit()
    return {
        "python": platform.python_version(),
        "tractor_gym": tractor_gym.__version__,
        "git_commit": commit,
        "git_dirty": git_dirty(),
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "platform": platform.platform(),
    }


def _atomic_copy(src: Path, dst: Path) -> None:
    atomic_write_bytes(dst, Path(src).read_bytes())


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
    recorded: dict[str, Any] | None = None,
) -> Path:
    """Train (or resume) one run (PPO, SAC or TD3: ``algo``); returns the run directory.
    ``recorded``: the hyperparameters of an earlier run's config.yaml, used as they are. ``out`` is locked while the
    run trains (:mod:`baselines.evaluation.rundir`); a directory that already holds a run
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
            threads, config_path, overrides, argv, recorded,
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
    recorded: dict[str, Any] | None,
) -> Path:
    import torch  # optional heavy dependency (the rl extra)
    from stable_baselines3.common.utils import set_random_seed

    torch.set_num_threads(threads)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    hp, env_id, seed = _run_hyperparams(
        out, resume, seed, env_id, n_envs, timesteps, config_path, overrides, recorded
    )
    total = int(hp["n_timesteps"])
    n = int(hp["n_envs"])
    env_config = dict(hp.get("env_config") or {})

    set_random_seed(seed)
    venv = make_env(
        env_id,
        n,
        seed,
        env_config,
        hp.get("vec_env", "batched"),
        monitor_dir=str(out / "monitor"),
        interface=hp.get("interface"),
    )
    tb = str(out / "tb") if tensorboard else None
    model, venv, done = _build_model(hp, venv, out, seed, device, tb, resume, env_config)
    record = {
        "env_id": env_id,
        "seed": seed,
        "hyperparams": hp,
        "args": list(argv) if argv is not None else sys.argv[1:],
        "algo": algo_name(hp),
        "command": "python -m baselines.train_ppo "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "device": device,
        "threads": threads,
        "env_path": _env_path(hp, env_id),
    }
    # to_plain: fresh containers, so that YAML writes no anchors/aliases (which the bounded
    # reader of a resume refuses)
    atomic_write_text(out / "config.yaml", yaml.safe_dump(to_plain(record), sort_keys=False))
    atomic_write_text(out / "versions.json", json.dumps(_versions(), indent=2) + "\n")

    callbacks, eval_env, eval_cb = make_callbacks(hp, env_id, out, seed, n, env_config)
    if not progress_bar:  # --no-progress: progress lines at intervals instead of the bar
        # progress imports stable_baselines3 (heavy) at module level: here, not at start-up
        from baselines.training.progress import with_progress_lines

        callbacks = with_progress_lines(callbacks, total_timesteps=total)
    t0, c0 = time.perf_counter(), time.process_time()
    remaining = max(0, total - done)
    first = True
    for end, stage_config in curriculum_stages(hp, env_config, total):
        if model.num_timesteps >= end:
            continue
        if stage_config != getattr(venv, "_stage_config", env_config):
            venv = _swap_env(model, venv, env_id, n, seed, stage_config, hp, out)
        model.learn(
            total_timesteps=end - model.num_timesteps,
            callback=callbacks,
            reset_num_timesteps=first and not resume,
            progress_bar=progress_bar,
            tb_log_name="ppo",
        )
        first = False
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0

    _save_outputs(model, venv, out, bool(hp.get("normalize")))
    fps = remaining / wall if wall > 0 else float("nan")
    stats = {"timesteps": int(model.num_timesteps), "wall_s": round(wall, 1), "fps": round(fps, 1)}
    stats["cpu_s"] = round(cpu, 1)  # this process's CPU time: the budget on a shared machine
    eval_s = eval_cb.eval_wall_s if eval_cb is not None else 0.0
    stats["eval_wall_s"] = round(float(eval_s), 1)
    stats["eval_share"] = round(float(eval_s) / wall, 3) if wall > 0 else None
    prev = {}
    if (out / "train_stats.json").exists():
        prev = json.loads((out / "train_stats.json").read_text())
    stats["wall_s_total"] = round(prev.get("wall_s_total", 0.0) + wall, 1)
    stats["cpu_s_total"] = round(prev.get("cpu_s_total", 0.0) + cpu, 1)
    atomic_write_text(out / "train_stats.json", json.dumps(stats, indent=2) + "\n")
    write_learning_curve(out)
    venv.close()
    if eval_env is not None:
        eval_env.close()
    print(f"{out}: {stats['timesteps']} timesteps in {wall:.0f} s ({fps:.0f} fps)")
    return out


def _env_path(hp: dict[str, Any], env_id: str) -> str:
    """How the training envs step (printed, and recorded in config.yaml): ``batched`` (the
    native vector env and the batched interface) or the scalar ``dummy`` / ``subproc`` path, with
    the reason where ``vec_env: batched`` falls back to it (baselines/training/envs.py)."""
    vec = hp.get("vec_env", "batched")
    why = scalar_reason(env_id, hp.get("interface")) if vec == "batched" else None
    path = f"dummy (the scalar path: {why})" if why else vec
    print(f"training envs: {int(hp['n_envs'])} x {env_id}, {path}")
    return path


def _run_hyperparams(
    out: Path,
    resume: bool,
    seed: int,
    env_id: str,
    n_envs: int | None,
    timesteps: int | None,
    config_path: str | Path | None,
    overrides: dict[str, Any] | None,
    recorded: dict[str, Any] | None,
) -> tuple[dict[str, Any], str, int]:
    """The run's hyperparameters, env id and seed: the saved run's (``resume``), else the
    recorded ones or the YAML's with ``overrides``; then ``timesteps`` and the residual base's
    parameters recorded."""
    if resume:
        saved = read_run_config(out / "config.yaml", "--resume")
        hp = saved["hyperparams"]
        env_id = saved["env_id"]
        seed = saved["seed"]
        if n_envs is not None and n_envs != hp["n_envs"]:
            raise ValueError(f"--n-envs {n_envs} differs from the run's {hp['n_envs']}")
    else:
        hp = copy.deepcopy(recorded) if recorded is not None else load_hyperparams(env_id, config_path)
        for k, v in (overrides or {}).items():
            hp[k] = v
        if n_envs is not None:
            hp["n_envs"] = n_envs
    if timesteps is not None:
        hp["n_timesteps"] = timesteps
    check_hyperparams(hp)
    iface = hp.get("interface")
    if iface and iface.get("residual") and iface.get("residual_params") is None:
        # record the base agent's parameters: a later retuning of configs/agents/ must not
        # change what this run's policy corrects (LearnedAgent rebuilds the base from these)
        hp["interface"] = {**iface, "residual_params": make_agent(iface["residual"]).params()}
    return hp, env_id, seed


def _build_model(
    hp: dict[str, Any],
    venv: Any,
    out: Path,
    seed: int,
    device: str,
    tb: str | None,
    resume: bool,
    env_config: dict[str, Any],
) -> tuple[Any, Any, int]:
    """(model, venv, timesteps done): the latest checkpoint (``resume``) or a new model on
    ``venv`` (normalised when the run says so), its policy mean initialised as asked."""
    from stable_baselines3 import PPO  # optional heavy dependency (the rl extra)
    from stable_baselines3.common.vec_env import VecNormalize

    algo_cls = algo_class(hp)
    norm = hp.get("normalize") or {}
    algo_kwargs = ppo_kwargs(hp)
    if resume:
        ckpt_model, ckpt_norm = _latest_checkpoint(out)
        if norm:
            venv = VecNormalize.load(str(ckpt_norm), venv)
            venv.training = True
        model = algo_cls.load(str(ckpt_model), env=venv, device=device, tensorboard_log=tb)
        if algo_cls is not PPO and (ckpt_model.parent / "replay_buffer.pkl").exists():
            model.load_replay_buffer(str(ckpt_model.parent / "replay_buffer.pkl"))
        done = int(model.num_timesteps)
        print(f"resuming {out} from {ckpt_model.name} at {done} timesteps -> {int(hp['n_timesteps'])}")
        return model, venv, done
    if norm:
        venv = VecNormalize(
            venv,
            norm_obs=norm.get("norm_obs", True),
            norm_reward=norm.get("norm_reward", True),
            clip_obs=norm.get("clip_obs", 10.0),
            gamma=hp.get("gamma", 0.99),
        )
    policy_kwargs = copy.deepcopy(hp.get("policy_kwargs") or {})
    if algo_cls is not PPO and isinstance(policy_kwargs.get("net_arch"), dict):
        na = policy_kwargs["net_arch"]  # SB3 off-policy: pi / qf (a PPO-style vf is the qf)
        qf = na.get("qf", na.get("vf", [64, 64]))
        policy_kwargs["net_arch"] = {"pi": na.get("pi", [64, 64]), "qf": qf}
    if algo_name(hp) == "td3" and hp.get("action_noise_std"):
        from stable_baselines3.common.noise import NormalActionNoise

        dim = venv.action_space.shape[0]
        algo_kwargs["action_noise"] = NormalActionNoise(
            np.zeros(dim), float(hp["action_noise_std"]) * np.ones(dim)
        )
    if algo_name(hp) == "td3":
        policy_kwargs.pop("log_std_init", None)  # a deterministic actor has no std
    model = algo_cls(
        _policy(hp, venv),
        venv,
        seed=seed,
        device=device,
        verbose=0,
        tensorboard_log=tb,
        policy_kwargs=policy_kwargs,
        **algo_kwargs,
    )
    if hp.get("init_action"):
        init_policy_mean(model, hp["init_action"], env_config)
    if hp.get("init_zero"):  # a residual starts as its base agent
        init_policy_mean(model, "zero", env_config)
    return model, venv, 0


def _policy(hp: dict[str, Any], venv: Any) -> Any:
    """The run's policy: SB3's name (``MlpPolicy``), or ``AsymPolicy`` (the asymmetric
    actor-critic of :mod:`baselines.training.asym`, which an interface with ``truth_input:
    critic`` needs: with any other policy its actor would read the critic's inputs)."""
    name = hp.get("policy", "MlpPolicy")
    asym = InterfaceSpec.from_config(hp.get("interface")).asymmetric
    if name == "AsymPolicy":
        if not asym:
            raise ValueError("policy AsymPolicy needs an interface with truth and truth_input: critic")
        # asym imports SB3 and torch at module level (heavy): here, not at start-up
        from baselines.training.asym import AsymActorCriticPolicy

        return AsymActorCriticPolicy
    if asym:
        raise ValueError(
            f"interface.truth_input critic needs policy: AsymPolicy (got {name!r}: its actor "
            "would read the critic's privileged inputs)"
        )
    return name


def _save_outputs(model: Any, venv: Any, out: Path, norm: bool) -> None:
    """final_model.zip (+ final_vecnormalize.pkl), model.zip + vecnormalize.pkl (the best on val,
    else the final) and the same agent in the safe format."""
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
    sb3_io.convert_legacy(out, n_check=0)


def _swap_env(model: Any, old: Any, env_id: str, n: int, seed: int, cfg: dict, hp: dict, out: Path):
    """A new training VecEnv for a curriculum stage, carrying the normalisation statistics."""
    from stable_baselines3.common.vec_env import VecNormalize

    venv = make_env(
        env_id,
        n,
        seed + model.num_timesteps,
        cfg,
        hp.get("vec_env", "batched"),
        monitor_dir=str(out / "monitor" / f"from{model.num_timesteps}"),
        interface=hp.get("interface"),
    )
    if isinstance(old, VecNormalize):
        venv = VecNormalize(
            venv, norm_obs=old.norm_obs, norm_reward=old.norm_reward, clip_obs=old.clip_obs,
            gamma=old.gamma,
        )
        venv.obs_rms, venv.ret_rms = old.obs_rms, old.ret_rms
    venv._stage_config = cfg
    model.set_env(venv)
    old.close()
    return venv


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
        import zipfile

        with zipfile.ZipFile(out / "final_model.zip") as z:
            final_steps = int(json.loads(z.read("data"))["num_timesteps"])
        if best is None or final_steps >= best[0]:
            return out / "final_model.zip", out / "final_vecnormalize.pkl"
    if best is None:
        raise ValueError(f"--resume {out}: no checkpoint or final model to resume from")
    return best[1], best[2]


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
    p.add_argument(
        "--from-run",
        metavar="CONFIG_YAML",
        help="retrain exactly the run a config.yaml records (its hyperparameters and seed)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a hyperparameter (dotted key, YAML value), e.g. policy_kwargs.log_std_init=-2",
    )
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
        if args.from_run:  # the recorded hyperparameters replace the YAML's entirely
            rec = read_run_config(args.from_run, "--from-run")
            out = args.out or f"runs/ppo/{rec['env_id']}/seed{rec['seed']}"
            where["out"] = out
            common["env_id"] = rec["env_id"]
            common["overwrite"] = args.overwrite
            train(seed=int(rec["seed"]), out=out, recorded=rec["hyperparams"], **common)
            return 0
        if args.set:
            hp0 = load_hyperparams(args.env_id, args.config)
            common["overrides"] = parse_overrides(args.set, hp0)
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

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
    "use_sde",
    "sde_sample_freq",
)
OFF_POLICY_KEYS = (
    "learning_rate",
    "buffer_size",
    "learning_starts",
    "batch_size",
    "tau",
    "gamma",
    "train_freq",
    "gradient_steps",
    "ent_coef",
    "target_entropy",
    "use_sde",
    "sde_sample_freq",
    "policy_delay",
    "target_policy_noise",
    "target_noise_clip",
)
ALGOS = ("ppo", "sac", "td3")


def ppo_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    """The constructor arguments of the run's algorithm (``algo``: ppo, sac, td3) among the
    hyperparameters (TD3's ``action_noise_std``, a Gaussian std in action units, becomes its
    ``action_noise``)."""
    algo = algo_name(hp)
    keys = PPO_KEYS if algo == "ppo" else OFF_POLICY_KEYS
    out = {k: hp[k] for k in keys if k in hp}
    if algo == "td3":
        out.pop("ent_coef", None)
        out.pop("target_entropy", None)
        out.pop("use_sde", None)
        out.pop("sde_sample_freq", None)
    else:
        out.pop("policy_delay", None)
        out.pop("target_policy_noise", None)
        out.pop("target_noise_clip", None)
    if "train_freq" in out and isinstance(out["train_freq"], list):
        out["train_freq"] = tuple(out["train_freq"])
    return out


def algo_name(hp: dict[str, Any]) -> str:
    """The run's algorithm (``hp["algo"]``, default ppo), checked."""
    algo = str(hp.get("algo", "ppo")).lower()
    if algo not in ALGOS:
        from tractor_gym.utils import did_you_mean

        raise ValueError(f"algo {algo!r} is not supported{did_you_mean(algo, ALGOS)}; valid: {ALGOS}")
    return algo


def algo_class(hp: dict[str, Any]) -> Any:
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo_name(hp)]


def _gym_id(env_id: str) -> str:
    return FULL_ENV_ID if env_id == ENV_ID else env_id


def make_env(
    env_id: str,
    n_envs: int,
    seed: int,
    env_config: dict[str, Any] | None,
    vec_env: str = "dummy",
    monitor_dir: str | None = None,
    interface: dict[str, Any] | None = None,
):
    """A monitored SB3 VecEnv of ``n_envs`` copies (``tractor_gym:`` ids import the package in
    subprocess workers, so ``SubprocVecEnv`` with forkserver/spawn works), each seen through the
    learned-agent ``interface`` (:mod:`baselines.learned`: history, residual, smoothing, decision
    rate, oscillation penalty) when one is given."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    kwargs = {"config": dict(env_config)} if env_config else {}
    cls = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv}.get(vec_env)
    if cls is None:
        raise ValueError(f"vec_env must be 'dummy' or 'subproc', got {vec_env!r}")
    vkw = {"start_method": "forkserver"} if cls is SubprocVecEnv else None
    monitor_kwargs = {"info_keywords": ("is_success",)} if env_id == ENV_ID else None
    wrapper = None
    if interface:
        from baselines.learned import InterfaceSpec, residual_action_type, wrap_env

        spec = InterfaceSpec.from_config(interface)  # bad keys fail here, not in a worker
        if spec.residual is not None:
            kwargs.setdefault("config", {})["action_type"] = residual_action_type(spec.residual)
        wrapper, wrapper_kwargs = wrap_env, {"spec": dict(interface)}
    return make_vec_env(
        _gym_id(env_id),
        n_envs=n_envs,
        seed=seed,
        env_kwargs=kwargs,
        vec_env_cls=cls,
        vec_env_kwargs=vkw,
        monitor_dir=monitor_dir,
        monitor_kwargs=monitor_kwargs,
        wrapper_class=wrapper,
        wrapper_kwargs=wrapper_kwargs if wrapper else None,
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

        eval_wall_s = 0.0  # wall time spent evaluating (train_stats.json: eval_share)
        detour_rmse_cm: tuple[tuple[float, ...], ...] = ()  # per evaluation, per episode

        def _log_success_callback(self, locals_: dict, globals_: dict) -> None:
            super()._log_success_callback(locals_, globals_)
            info = locals_["info"]
            if locals_["done"] and isinstance(info.get("episode_metrics"), dict):
                v = info["episode_metrics"].get("detour_lateral_rmse_cm")
                self._detour_buffer.append(float("nan") if v is None else float(v))

        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.set_options({"index": 0})
                self._detour_buffer: list[float] = []
                t0 = time.perf_counter()
                ok = super()._on_step()
                self.eval_wall_s += time.perf_counter() - t0
                if self.log_path is not None and self._detour_buffer:
                    # evaluations.npz as SB3 wrote it, plus the ranking metric per episode
                    self.detour_rmse_cm = (*self.detour_rmse_cm, tuple(self._detour_buffer))
                    with np.load(self.log_path + ".npz") as f:
                        arrays = {k: f[k] for k in f.files}
                    arrays["detour_lateral_rmse_cm"] = np.array(self.detour_rmse_cm)
                    np.savez(self.log_path, **arrays)
                return ok
            return super()._on_step()

    cbs = []
    eval_cb = None
    ckpt_freq = int(hp.get("checkpoint_freq") or 0)
    if ckpt_freq > 0:
        cbs.append(
            CheckpointCallback(
                save_freq=max(1, ckpt_freq // n_envs),
                save_path=str(out / "checkpoints"),
                name_prefix="ppo",
                save_vecnormalize=True,
                save_replay_buffer=False,
            )
        )
    ev = hp.get("eval")
    eval_env = None
    if ev:
        eval_config = dict(env_config, split=ev.get("split", "val"))
        eval_env = make_env(
            env_id, 1, seed + 10_000, eval_config, "dummy", interface=hp.get("interface")
        )
        norm = hp.get("normalize") or {}
        if norm:
            eval_env = VecNormalize(
                eval_env,
                training=False,
                norm_obs=norm.get("norm_obs", True),
                norm_reward=False,
                clip_obs=norm.get("clip_obs", 10.0),
            )
        eval_cb = FixedScenarioEvalCallback(
                eval_env,
                n_eval_episodes=int(ev.get("n_episodes", 25)),
                eval_freq=max(1, int(ev.get("freq", 25_000)) // n_envs),
                log_path=str(out),
                best_model_save_path=str(out),
                deterministic=True,
                callback_on_new_best=SaveVecNormalizeOnBest(),
                verbose=0,
            )
        prev = out / "evaluations.npz"
        if prev.is_file():  # a resumed run: keep the evaluations (and the best) made before
            with np.load(prev) as f:
                eval_cb.evaluations_timesteps = [int(t) for t in f["timesteps"]]
                eval_cb.evaluations_results = [list(r) for r in f["results"]]
                eval_cb.evaluations_length = [list(r) for r in f["ep_lengths"]]
                if "successes" in f.files:
                    eval_cb.evaluations_successes = [list(r) for r in f["successes"]]
                if "detour_lateral_rmse_cm" in f.files:
                    eval_cb.detour_rmse_cm = tuple(tuple(r) for r in f["detour_lateral_rmse_cm"])
                if len(f["results"]):
                    eval_cb.best_mean_reward = float(np.max(np.mean(f["results"], axis=1)))
        cbs.append(eval_cb)
    return CallbackList(cbs), eval_env, eval_cb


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
        hp = copy.deepcopy(recorded) if recorded is not None else load_hyperparams(env_id, config_path)
        for k, v in (overrides or {}).items():
            hp[k] = v
        if n_envs is not None:
            hp["n_envs"] = int(n_envs)
    if timesteps is not None:
        hp["n_timesteps"] = int(timesteps)
    iface = hp.get("interface")
    if iface and iface.get("residual") and iface.get("residual_params") is None:
        # record the base agent's parameters: a later retuning of configs/agents/ must not
        # change what this run's policy corrects (LearnedAgent rebuilds the base from these)
        from baselines.agents import make_agent

        hp["interface"] = {**iface, "residual_params": make_agent(iface["residual"]).params()}
    total = int(hp["n_timesteps"])
    n = int(hp["n_envs"])
    env_config = dict(hp.get("env_config") or {})

    set_random_seed(seed)
    algo_cls = algo_class(hp)
    venv = make_env(
        env_id,
        n,
        seed,
        env_config,
        hp.get("vec_env", "dummy"),
        monitor_dir=str(out / "monitor"),
        interface=hp.get("interface"),
    )
    norm = hp.get("normalize") or {}
    algo_kwargs = ppo_kwargs(hp)
    tb = str(out / "tb") if tensorboard else None

    if resume:
        ckpt_model, ckpt_norm = _latest_checkpoint(out)
        if norm:
            venv = VecNormalize.load(str(ckpt_norm), venv)
            venv.training = True
        model = algo_cls.load(str(ckpt_model), env=venv, device=device, tensorboard_log=tb)
        if algo_cls is not PPO and (ckpt_model.parent / "replay_buffer.pkl").exists():
            model.load_replay_buffer(str(ckpt_model.parent / "replay_buffer.pkl"))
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
            hp.get("policy", "MlpPolicy"),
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
        done = 0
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
    }
    atomic_write_text(out / "config.yaml", yaml.safe_dump(record, sort_keys=False))
    atomic_write_text(out / "versions.json", json.dumps(_versions(), indent=2) + "\n")

    callbacks, eval_env, eval_cb = _callbacks(hp, env_id, out, seed, n, env_config)
    if not progress_bar:  # --no-progress: progress lines at intervals instead of the bar
        from baselines.progress import with_progress_lines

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


def curriculum_stages(
    hp: dict[str, Any], env_config: dict[str, Any], total: int
) -> list[tuple[int, dict[str, Any]]]:
    """The run's stages as (end timestep, env config): ``curriculum`` is a list of
    ``{until: timesteps, env_config: overrides}`` (e.g. ``realism: ideal`` first, or a slower
    speed range), applied over the run's ``env_config`` in order; after the last ``until`` the run's
    own ``env_config`` holds until ``total``. No curriculum: one stage."""
    stages: list[tuple[int, dict[str, Any]]] = []
    prev = 0
    for i, st in enumerate(hp.get("curriculum") or []):
        until = int(st.get("until", 0))
        if until <= prev:
            raise ValueError(f"curriculum[{i}].until must increase, got {until} after {prev}")
        unknown = set(st) - {"until", "env_config"}
        if unknown:
            raise ValueError(f"curriculum[{i}]: unknown keys {sorted(unknown)}")
        cfg = copy.deepcopy(env_config)
        for k, v in (st.get("env_config") or {}).items():
            if isinstance(v, dict) and isinstance(cfg.get(k), dict):
                cfg[k] = {**cfg[k], **v}
            else:
                cfg[k] = v
        stages.append((min(until, total), cfg))
        prev = until
    stages.append((total, env_config))
    return stages


def _swap_env(model: Any, old: Any, env_id: str, n: int, seed: int, cfg: dict, hp: dict, out: Path):
    """A new training VecEnv for a curriculum stage, carrying the normalisation statistics."""
    from stable_baselines3.common.vec_env import VecNormalize

    venv = make_env(
        env_id,
        n,
        seed + model.num_timesteps,
        cfg,
        hp.get("vec_env", "dummy"),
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


def init_policy_mean(
    model: Any, init: dict[str, float] | str, env_config: dict[str, Any]
) -> None:
    """Start the Gaussian policy's mean at a given (look-ahead, speed) for every observation.

    ``init`` = ``{"lookahead_wb": L_d / wheelbase, "speed_ratio": v / nominal}`` is mapped into
    the normalised action with the env's action ranges (``env_config["action"]`` over the env's
    defaults); the policy head's weights are scaled down 100x and its bias set to that action, so
    training starts from that constant tracker (e.g. the tuned best-constant) and learns to adapt
    from there instead of from the middle of the action box.
    """
    import torch

    from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

    head = _policy_head(model)
    if init == "zero":  # the middle of the action box: a residual's "add nothing"
        with torch.no_grad():
            head.weight.mul_(0.01)
            head.bias.zero_()
        return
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
    if getattr(model, "actor", None) is not None and hasattr(model.actor, "mu"):
        target = [float(np.arctanh(np.clip(t, -0.999, 0.999))) for t in target]  # SAC/TD3 squash
    with torch.no_grad():
        head.weight.mul_(0.01)
        head.bias.copy_(torch.as_tensor(target, dtype=head.bias.dtype))
    if getattr(model, "actor_target", None) is not None:
        model.actor_target.load_state_dict(model.actor.state_dict())


def _policy_head(model: Any) -> Any:
    """The last linear layer of the policy's mean: PPO's ``action_net``, SAC's ``actor.mu``,
    TD3's last layer of ``actor.mu``."""
    import torch

    if hasattr(model.policy, "action_net"):
        return model.policy.action_net
    mu = model.actor.mu
    if isinstance(mu, torch.nn.Linear):
        return mu
    return [m for m in mu if isinstance(m, torch.nn.Linear)][-1]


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


def write_learning_curve(out: Path) -> None:
    """learning_curve.csv and .png from the monitor files and evaluations.npz."""
    rows: list[tuple[int, str, float, float]] = []
    mon = out / "monitor"
    # Training episodes (Monitor CSVs: r, l, t per episode and env; order by wall time t)
    # (curriculum stages write theirs to monitor/from<timesteps>/: ordered by stage, then time)
    episodes: list[tuple[int, float, float, float]] = []
    if mon.is_dir():
        for f in sorted(mon.rglob("*.monitor.csv")):
            stage = f.parent.name
            order = int(stage[4:]) if stage.startswith("from") and stage[4:].isdigit() else 0
            with f.open() as fh:
                fh.readline()  # JSON header
                for r in csv.DictReader(fh):
                    episodes.append((order, float(r["t"]), float(r["r"]), float(r["l"])))
    episodes.sort()
    steps = np.cumsum([e[3] for e in episodes]) if episodes else np.array([])
    for (_, _, r, _), st in zip(episodes, steps, strict=True):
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


def parse_overrides(items: Sequence[str], hp: dict[str, Any] | None = None) -> dict[str, Any]:
    """``["a.b=1", "c=[1, 2]"]`` applied to a copy of ``hp`` ({} if None): the top-level keys
    changed, as a mapping for :func:`train`'s ``overrides``."""
    hp = copy.deepcopy(hp or {})
    touched = []
    for item in items:
        key, sep, val = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set needs KEY=VALUE, got {item!r}")
        parts = key.split(".")
        node = hp
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ValueError(f"--set {item!r}: {p!r} is not a mapping")
        node[parts[-1]] = yaml.safe_load(val)
        touched.append(parts[0])
    return {k: hp[k] for k in touched}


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
            rec = yaml.safe_load(Path(args.from_run).read_text())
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

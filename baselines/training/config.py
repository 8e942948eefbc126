"""Training configuration (floor 8, the bottom of :mod:`baselines.training`): the
hyperparameter files (``configs/ppo.yaml`` keyed by env id), the algorithm's constructor
arguments, ``--seeds`` / ``--set`` parsing and the curriculum's stages.

Imports: ``tractor_gym`` only; ``stable_baselines3`` inside :func:`algo_class` (an optional heavy
dependency).
"""

from __future__ import annotations

import copy
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tractor_gym import config_dir
from tractor_gym.limits import parse_yaml, read_yaml_file
from tractor_gym.utils import did_you_mean

__all__ = [
    "ALGOS",
    "ENV_ID",
    "FULL_ENV_ID",
    "algo_class",
    "algo_name",
    "check_hyperparams",
    "curriculum_stages",
    "load_hyperparams",
    "parse_overrides",
    "parse_seeds",
    "ppo_kwargs",
    "read_run_config",
]

ENV_ID = "TractorAvoid-v0"
FULL_ENV_ID = "tractor_gym:TractorAvoid-v0"


def _config_path() -> Path:
    return config_dir() / "ppo.yaml"


def load_hyperparams(env_id: str = ENV_ID, path: str | Path | None = None) -> dict[str, Any]:
    """Hyperparameters of ``env_id`` from ``configs/ppo.yaml`` (or ``path``)."""
    path = Path(path) if path is not None else _config_path()
    data = read_yaml_file(path, "--config", mapping=True)
    if env_id not in data:
        raise ValueError(f"{path}: no hyperparameters for env id {env_id!r} (has {sorted(data)})")
    return copy.deepcopy(data[env_id])


#: Hyperparameters that must be integers >= 1 (a bad one is exit 2 before anything is built).
POSITIVE_INT_KEYS = ("n_envs", "n_timesteps", "n_steps", "batch_size", "n_epochs")


def check_hyperparams(hp: Any, where: str = "hyperparams") -> dict[str, Any]:
    """``hp`` as a mapping whose counts (:data:`POSITIVE_INT_KEYS`, where present) are
    integers >= 1 and whose ``env_config`` / ``policy_kwargs`` are mappings; a ValueError
    naming the field otherwise."""
    if not isinstance(hp, dict):
        raise ValueError(f"{where} must be a mapping, got {type(hp).__name__}")
    for key in POSITIVE_INT_KEYS:
        if key in hp:
            v = hp[key]
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{where}.{key} must be an integer >= 1, got {v!r}")
    for key in ("env_config", "policy_kwargs", "interface"):
        if hp.get(key) is not None and not isinstance(hp[key], dict):
            raise ValueError(f"{where}.{key} must be a mapping, got {hp[key]!r}")
    return hp


def read_run_config(path: str | Path, flag: str) -> dict[str, Any]:
    """A trained run's ``config.yaml`` (bounded read): ``env_id``, ``seed`` and
    ``hyperparams`` checked; a ValueError naming ``flag`` and the field for a file that is not
    a run's."""
    rec = read_yaml_file(path, flag, mapping=True)
    for key, kind in (("env_id", str), ("seed", int), ("hyperparams", dict)):
        v = rec.get(key)
        if isinstance(v, bool) or not isinstance(v, kind):
            raise ValueError(
                f"{flag} {str(path)!r}: not a training run's config.yaml ({key} must be a "
                f"{kind.__name__}, got {type(v).__name__})"
            )
    check_hyperparams(rec["hyperparams"], f"{flag} hyperparams")
    return rec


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
        raise ValueError(f"algo {algo!r} is not supported{did_you_mean(algo, ALGOS)}; valid: {ALGOS}")
    return algo


def algo_class(hp: dict[str, Any]) -> Any:
    import stable_baselines3 as sb3  # optional heavy dependency (the rl extra)

    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo_name(hp)]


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
        node[parts[-1]] = parse_yaml(val, f"--set {key}")
        touched.append(parts[0])
    return {k: hp[k] for k in touched}

"""Safe save and load of Stable-Baselines3 agents (floor 6): no code runs from a model directory.

SB3's own files execute code when loaded: ``vecnormalize.pkl`` is a pickle, and ``model.zip``'s
``data`` entry holds cloudpickled items (the policy class, the spaces, the schedules). A model
directory from someone else is therefore a program. This module stores what an agent needs to
*act* in formats that hold only numbers and text:

- ``agent.json``: format tag, algorithm, policy class (a name from :data:`POLICY_CLASSES`), the
  policy's constructor arguments (plain JSON; activation and optimiser classes as names from
  :data:`SAFE_CLASSES`), the observation and action spaces, and the VecNormalize settings
  (``norm_obs``, ``norm_reward``, ``clip_obs``, ``clip_reward``, ``gamma``, ``epsilon``);
- ``policy.npz``: the policy's ``state_dict`` (one array per tensor, ``param/<name>``) and the
  spaces' bounds (``space/observation/low`` ...);
- ``vecnormalize.npz`` (when observations are normalised): ``obs_mean``, ``obs_var``,
  ``obs_count``, ``ret_mean``, ``ret_var``, ``ret_count``.

They are read within the input limits of :mod:`tractor_gym.limits` only (``agent.json`` with the
bounded JSON reader, each ``.npz`` with :func:`tractor_gym.limits.read_npz`: capped on disk and
in memory, every array's header checked before it is allocated, never a pickle); the declared
architecture (``net_arch``, the spaces) is checked against the stored weights' shapes before a
single layer is built; then the policy network is rebuilt from the whitelisted class and its
arguments, and the arrays are copied into it. Fingerprints hash the files in 1 MiB pieces.

A *legacy* directory (``model.zip`` + ``vecnormalize.pkl``, as SB3 writes them) is loaded only
with ``trust_pickles=True`` (``--trust-pickles`` on the CLIs): that **runs code** from the
directory. Convert a directory you trust once::

    python -m baselines.sb3_io convert DIR [--check-out DIR/safe_load_check.npz]

which loads it the legacy way, writes the safe files next to it, and checks that both loads give
identical actions on a few hundred observations (from env rollouts plus random draws). Of an
asymmetric actor-critic (a Dict observation) only the actor is stored, over ``obs["actor"]``;
the check also proves that the critic's inputs move no action.

Used by training (which writes the safe files) and by the learned agents (which read them), so it
lives below both. Imports: :mod:`baselines.agents.interface` (the rollouts of ``convert``) and
``tractor_gym``; ``torch``, ``stable_baselines3`` and ``gymnasium`` inside functions (optional
heavy dependencies, imported when a model is saved, loaded or converted).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import tractor_gym  # noqa: F401 - registers the env
from baselines.agents.interface import InterfaceSpec, residual_action_type, wrap_env
from tractor_gym.limits import LIMITS, LimitError, read_json_file, read_npz
from tractor_gym.utils import atomic_write_text, file_sha256

__all__ = [
    "FORMAT",
    "POLICY_CLASSES",
    "SAFE_CLASSES",
    "SafePolicy",
    "check_architecture",
    "convert_legacy",
    "fingerprint",
    "is_legacy_dir",
    "is_model_dir",
    "is_safe_dir",
    "load_legacy",
    "load_predictor",
    "load_safe",
    "read_safe",
    "save_safe",
]

FORMAT = "tractor-gym-sb3-safe"
FORMAT_VERSION = 1
AGENT_JSON = "agent.json"
POLICY_NPZ = "policy.npz"
VECNORM_NPZ = "vecnormalize.npz"
LEGACY_FILES = ("model.zip", "vecnormalize.pkl")

# policy classes the safe loader rebuilds (import path); nothing else is ever imported
POLICY_CLASSES: dict[str, str] = {
    "ActorCriticPolicy": "stable_baselines3.common.policies:ActorCriticPolicy",
    "SACPolicy": "stable_baselines3.sac.policies:SACPolicy",
    "TD3Policy": "stable_baselines3.td3.policies:TD3Policy",
}
# classes that may appear as constructor arguments (activation, optimiser, features extractor)
SAFE_CLASSES: dict[str, str] = {
    **{
        f"torch.nn.{n}": f"torch.nn:{n}"
        for n in ("ReLU", "Tanh", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid", "Identity")
    },
    "torch.optim.Adam": "torch.optim:Adam",
    "torch.optim.AdamW": "torch.optim:AdamW",
    "torch.optim.RMSprop": "torch.optim:RMSprop",
    "torch.optim.SGD": "torch.optim:SGD",
    "FlattenExtractor": "stable_baselines3.common.torch_layers:FlattenExtractor",
}
_SKIP_ARGS = ("lr_schedule", "observation_space", "action_space")


def _import(path: str) -> Any:
    import importlib

    mod, _, attr = path.partition(":")
    return getattr(importlib.import_module(mod), attr)


def _class_name(cls: Any) -> str:
    for name, path in {**SAFE_CLASSES, **POLICY_CLASSES}.items():
        if _import(path) is cls:
            return name
    raise ValueError(
        f"sb3_io: {cls!r} is not a class the safe format can name "
        f"(allowed: {sorted(SAFE_CLASSES)}); export such a policy in a format you trust"
    )


# ------------------------------------------------------------------------------------- spaces
def _space_spec(space: Any, key: str, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    from gymnasium import spaces

    if isinstance(space, spaces.Box):
        arrays[f"space/{key}/low"] = np.asarray(space.low)
        arrays[f"space/{key}/high"] = np.asarray(space.high)
        return {"type": "Box", "shape": list(space.shape), "dtype": str(space.dtype)}
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    raise ValueError(f"sb3_io: {key} space {space!r} is not supported (Box or Discrete)")


def _space_from(spec: Mapping[str, Any], key: str, arrays: Mapping[str, np.ndarray]) -> Any:
    from gymnasium import spaces

    kind = spec.get("type")
    if kind == "Box":
        dtype = np.dtype(str(spec["dtype"]))
        if dtype.kind not in "fiu":
            raise ValueError(f"sb3_io: {key} space dtype {dtype} is not numeric")
        low, high = arrays[f"space/{key}/low"], arrays[f"space/{key}/high"]
        shape = tuple(int(n) for n in spec["shape"])
        if low.shape != shape or high.shape != shape:
            raise ValueError(f"sb3_io: {key} space bounds {low.shape} do not match shape {shape}")
        return spaces.Box(low=low.astype(dtype), high=high.astype(dtype), dtype=dtype)
    if kind == "Discrete":
        return spaces.Discrete(int(spec["n"]), start=int(spec.get("start", 0)))
    raise ValueError(f"sb3_io: unknown {key} space type {kind!r}")


# --------------------------------------------------------------------------------- constructor
def _plain_arg(value: Any, where: str) -> Any:
    """A constructor argument as JSON (classes as ``{"class": name}``)."""
    if isinstance(value, type):
        return {"class": _class_name(value)}
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"sb3_io: {where} is not finite: {value!r}")
        return value
    if isinstance(value, Mapping):
        return {str(k): _plain_arg(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain_arg(v, f"{where}[{i}]") for i, v in enumerate(value)]
    raise ValueError(f"sb3_io: policy argument {where} = {value!r} cannot be stored safely")


def _arg_from(value: Any, where: str) -> Any:
    if isinstance(value, Mapping):
        if set(value) == {"class"}:
            name = value["class"]
            if name not in SAFE_CLASSES:
                raise ValueError(f"sb3_io: {where} names class {name!r}, not in the allow-list")
            return _import(SAFE_CLASSES[name])
        return {k: _arg_from(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, list):
        return [_arg_from(v, f"{where}[{i}]") for i, v in enumerate(value)]
    return value


# ---------------------------------------------------------------------------------------- save
def save_safe(
    policy: Any,
    out: str | Path,
    *,
    algo: str = "PPO",
    vecnormalize: Any = None,
    source: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``agent.json``, ``policy.npz`` (and ``vecnormalize.npz``) for an SB3 ``policy``
    (``model.policy``) and optionally its ``VecNormalize`` (statistics and settings). Returns
    the ``agent.json`` path. Raises ValueError for a policy the safe format cannot describe."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    obs_rms = getattr(vecnormalize, "obs_rms", None)
    if callable(getattr(policy, "actor_policy", None)):  # an asymmetric actor-critic: its actor
        # alone, a plain policy over obs["actor"] with its statistics (baselines.training.asym)
        policy = policy.actor_policy()
        source = {**dict(source or {}), "exported": "the actor of an asymmetric actor-critic (obs['actor'])"}
        if isinstance(obs_rms, Mapping):
            obs_rms = obs_rms["actor"]
    policy_name = _class_name(type(policy))
    if policy_name not in POLICY_CLASSES:
        raise ValueError(f"sb3_io: policy class {type(policy).__name__} is not supported")
    arrays: dict[str, np.ndarray] = {}
    params = policy._get_constructor_parameters()
    kwargs = {k: _plain_arg(v, f"policy.{k}") for k, v in params.items() if k not in _SKIP_ARGS}
    for name, tensor in policy.state_dict().items():
        arrays[f"param/{name}"] = tensor.detach().cpu().numpy()
    meta: dict[str, Any] = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "algo": str(algo).upper(),
        "policy_class": policy_name,
        "policy_kwargs": kwargs,
        "observation_space": _space_spec(params["observation_space"], "observation", arrays),
        "action_space": _space_spec(params["action_space"], "action", arrays),
        "normalize": None,
        "source": dict(source or {}),
    }
    _save_npz(out / POLICY_NPZ, arrays)
    if vecnormalize is not None:
        vn = vecnormalize
        if isinstance(obs_rms, Mapping):
            raise ValueError("sb3_io: dict observation statistics are not supported")
        meta["normalize"] = {
            "norm_obs": bool(vn.norm_obs),
            "norm_reward": bool(vn.norm_reward),
            "clip_obs": float(vn.clip_obs),
            "clip_reward": float(vn.clip_reward),
            "gamma": float(vn.gamma),
            "epsilon": float(vn.epsilon),
        }
        _save_npz(
            out / VECNORM_NPZ,
            {
                "obs_mean": np.asarray(obs_rms.mean, dtype=np.float64),
                "obs_var": np.asarray(obs_rms.var, dtype=np.float64),
                "obs_count": np.asarray(obs_rms.count, dtype=np.float64),
                "ret_mean": np.asarray(vn.ret_rms.mean, dtype=np.float64),
                "ret_var": np.asarray(vn.ret_rms.var, dtype=np.float64),
                "ret_count": np.asarray(vn.ret_rms.count, dtype=np.float64),
            },
        )
    elif (out / VECNORM_NPZ).exists():
        (out / VECNORM_NPZ).unlink()
    path = out / AGENT_JSON
    atomic_write_text(path, json.dumps(meta, indent=2, sort_keys=True) + "\n")
    path.chmod(0o644)
    return path


def _save_npz(path: Path, arrays: Mapping[str, np.ndarray]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("wb") as fh:
        np.savez(fh, **arrays)
    tmp.replace(path)


# ---------------------------------------------------------------------------------------- load
def is_safe_dir(path: str | Path) -> bool:
    return (Path(path) / AGENT_JSON).is_file() and (Path(path) / POLICY_NPZ).is_file()


def is_legacy_dir(path: str | Path) -> bool:
    return (Path(path) / "model.zip").is_file()


def is_model_dir(path: str | Path) -> bool:
    """A directory holding an SB3 agent in either format."""
    return is_safe_dir(path) or is_legacy_dir(path)


def fingerprint(path: str | Path) -> str:
    """12 hex digits of the SHA-256 of the files the agent is loaded from (safe files when
    present, else ``model.zip``), hashed in pieces; a file past its input limit (``agent.json``
    over ``max_file_bytes``, an ``.npz`` over ``max_npz_bytes``) is refused before it is read."""
    path = Path(path)
    names = (AGENT_JSON, POLICY_NPZ, VECNORM_NPZ) if is_safe_dir(path) else LEGACY_FILES[:1]
    h = hashlib.sha256()
    for name in names:
        p = path / name
        if p.is_file():
            size = p.stat().st_size
            cap, limit = (
                (LIMITS.max_file_bytes, "max_file_bytes")
                if name == AGENT_JSON
                else (LIMITS.max_npz_bytes, "max_npz_bytes")
            )
            if name in (AGENT_JSON, POLICY_NPZ, VECNORM_NPZ) and size > cap:
                raise LimitError(f"sb3 agent {str(path)!r}: {name} has {size} bytes", limit)
            h.update(name.encode() + b"\0")
            file_sha256(p, h)
    return h.hexdigest()[:12]


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    return read_npz(path, f"sb3 agent {path.name}")


def _layer_sizes(value: Any, where: str) -> list[int]:
    if not isinstance(value, (list, tuple)):
        raise ValueError(f"sb3 agent: {where} must be a list of layer sizes, got {value!r}")
    out = []
    for i, n in enumerate(value):
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"sb3 agent: {where}[{i}] must be an integer >= 1, got {n!r}")
        out.append(n)
    return out


def check_architecture(
    meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray], where: str
) -> None:
    """The declared ``policy_kwargs.net_arch`` against the stored weights, before anything is
    built (a 1 KB ``agent.json`` may declare layers of 20000 units): each hidden layer of an
    ``ActorCriticPolicy`` must match the shape of its stored weight; for every class, the
    parameters the declared chains need at the least (input x units per layer, from the stored
    observation bounds) must not exceed the parameters ``policy.npz`` stores. ValueError naming
    the field otherwise."""
    kwargs = meta.get("policy_kwargs") or {}
    if not isinstance(kwargs, Mapping):
        raise ValueError(f"{where}: agent.json policy_kwargs must be a mapping, got {kwargs!r}")
    arch = kwargs.get("net_arch")
    chains: dict[str, list[int]] = {}
    if isinstance(arch, Mapping):
        for k, v in arch.items():
            chains[str(k)] = _layer_sizes(v, f"policy_kwargs.net_arch.{k}")
    elif arch is not None:  # one list: the same layers for every network
        sizes = _layer_sizes(arch, "policy_kwargs.net_arch")
        chains = {"pi": sizes, "vf": sizes}
    low = arrays.get("space/observation/low")
    in_dim = int(low.size) if low is not None else 1
    act = meta.get("action_space") or {}
    a_low = arrays.get("space/action/low")
    if isinstance(act, Mapping) and act.get("type") == "Discrete":
        n_act = act.get("n")
        if isinstance(n_act, bool) or not isinstance(n_act, int) or n_act < 1:
            raise ValueError(f"{where}: agent.json action_space.n must be an integer >= 1")
    else:
        n_act = int(a_low.size) if a_low is not None else 1
    stored = sum(int(v.size) for k, v in arrays.items() if k.startswith("param/"))
    need = 0
    for name, sizes in chains.items():
        prev = in_dim
        for i, n in enumerate(sizes):
            need += prev * n + n
            if meta.get("policy_class") == "ActorCriticPolicy" and name in ("pi", "vf"):
                net = "policy_net" if name == "pi" else "value_net"
                w = arrays.get(f"param/mlp_extractor.{net}.{2 * i}.weight")
                if w is None or tuple(w.shape) != (n, prev):
                    got = "missing" if w is None else f"shape {tuple(w.shape)}"
                    raise ValueError(
                        f"{where}: agent.json policy_kwargs.net_arch"
                        f"{f'.{name}' if isinstance(arch, Mapping) else ''}[{i}] = {n} does not "
                        f"match policy.npz param/mlp_extractor.{net}.{2 * i}.weight ({got}, "
                        f"expected {(n, prev)})"
                    )
            prev = n
        if name == "pi":
            need += prev * n_act  # the action layer on top of the chain
    if not chains:
        need += in_dim * n_act
    if need > stored:
        raise ValueError(
            f"{where}: agent.json policy_kwargs.net_arch declares at least {need} parameters, "
            f"policy.npz stores {stored}"
        )


class SafePolicy:
    """A rebuilt SB3 policy and its observation normalisation: ``predict(obs)`` gives the
    deterministic action for one observation, as ``model.predict(vecnorm.normalize_obs(obs),
    deterministic=True)`` does."""

    def __init__(self, policy: Any, norm: Mapping[str, Any] | None, stats: Mapping | None):
        self.policy = policy
        self.norm_obs = bool(norm and norm["norm_obs"])
        if self.norm_obs:
            assert norm is not None and stats is not None
            self.obs_mean = np.asarray(stats["obs_mean"], dtype=np.float64)
            self.obs_var = np.asarray(stats["obs_var"], dtype=np.float64)
            self.clip_obs = float(norm["clip_obs"])
            self.epsilon = float(norm["epsilon"])

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float32)
        if not self.norm_obs:
            return o
        z = (o - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def predict(self, obs: np.ndarray) -> np.ndarray:
        action, _ = self.policy.predict(self.normalize(obs), deterministic=True)
        return np.asarray(action, dtype=np.float32)


def _check_class_names(value: Any, where: str) -> None:
    """Every ``{"class": name}`` in the constructor arguments names an allowed class (checked
    without importing anything)."""
    stack = [(value, where)]
    while stack:
        v, w = stack.pop()
        if isinstance(v, Mapping):
            if set(v) == {"class"} and v["class"] not in SAFE_CLASSES:
                raise ValueError(f"sb3_io: {w} names class {v['class']!r}, not in the allow-list")
            stack.extend((x, f"{w}.{k}") for k, x in v.items())
        elif isinstance(v, list):
            stack.extend((x, f"{w}[{i}]") for i, x in enumerate(v))


def read_safe(path: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray], Any, Any, Any]:
    """Read and check a safe-format directory without building anything (no torch): the
    format, the policy class, the declared architecture against the stored weights, the spaces,
    the constructor arguments' classes and the normalisation statistics' shapes. Returns
    ``(meta, arrays, observation space, action space, normalisation statistics or None)``; a
    ValueError naming the file and the field otherwise."""
    path = Path(path)
    where = f"sb3 agent {str(path)!r}"
    try:
        meta = read_json_file(path / AGENT_JSON, "sb3 agent file", mapping=True)
    except OSError as exc:
        raise ValueError(f"{where}: cannot read {AGENT_JSON}: {exc}") from exc
    if meta.get("format") != FORMAT:
        raise ValueError(f"{where}: {AGENT_JSON} is not a {FORMAT!r} file")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{where}: format_version {meta.get('format_version')!r} "
            f"(this version reads {FORMAT_VERSION})"
        )
    cls_name = meta.get("policy_class")
    if cls_name not in POLICY_CLASSES:
        raise ValueError(f"{where}: policy_class {cls_name!r} not in {sorted(POLICY_CLASSES)}")
    arrays = _load_npz(path / POLICY_NPZ)
    check_architecture(meta, arrays, where)
    try:
        obs_space = _space_from(meta["observation_space"], "observation", arrays)
        act_space = _space_from(meta["action_space"], "action", arrays)
    except (KeyError, TypeError, AttributeError) as exc:
        raise ValueError(
            f"{where}: {AGENT_JSON} spaces: missing or invalid field {type(exc).__name__}: {exc}"
        ) from None
    _check_class_names(meta.get("policy_kwargs") or {}, "policy_kwargs")
    norm = meta.get("normalize")
    if norm is not None and not isinstance(norm, Mapping):
        raise ValueError(f"{where}: {AGENT_JSON} normalize must be a mapping or null")
    stats = _load_npz(path / VECNORM_NPZ) if norm else None
    if norm and norm.get("norm_obs"):
        assert stats is not None
        for key in ("obs_mean", "obs_var"):
            if key not in stats or stats[key].shape != obs_space.shape:
                got = stats[key].shape if key in stats else "missing"
                raise ValueError(
                    f"{where}: {VECNORM_NPZ} {key} has shape {got}, observation space "
                    f"{obs_space.shape}"
                )
    return meta, arrays, obs_space, act_space, stats


def load_safe(path: str | Path) -> SafePolicy:
    """Load a safe-format directory (no pickle is read; only whitelisted classes are built):
    :func:`read_safe`, then the policy is built and the weights copied in."""
    import torch

    path = Path(path)
    meta, arrays, obs_space, act_space, stats = read_safe(path)
    kwargs = _arg_from(dict(meta.get("policy_kwargs") or {}), "policy_kwargs")
    policy = _import(POLICY_CLASSES[meta["policy_class"]])(
        obs_space, act_space, lambda _progress: 0.0, **kwargs
    )
    state = {
        k[len("param/") :]: torch.as_tensor(v) for k, v in arrays.items() if k.startswith("param/")
    }
    try:
        policy.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise ValueError(f"sb3 agent {str(path)!r}: {POLICY_NPZ} does not fit: {exc}") from exc
    policy.set_training_mode(False)
    return SafePolicy(policy, meta.get("normalize"), stats)


class LegacyPolicy:
    """``model.zip`` + ``vecnormalize.pkl`` loaded through SB3 and pickle (runs code)."""

    def __init__(self, model: Any, vecnorm: Any, trained_norm_reward: bool = False):
        self.model = model
        self.vecnorm = vecnorm
        self.trained_norm_reward = trained_norm_reward  # as saved (acting never uses it)

    def normalize(self, obs: np.ndarray | Mapping[str, np.ndarray]) -> Any:
        if isinstance(obs, Mapping):  # a Dict observation (asymmetric actor-critic)
            o = {k: np.asarray(v, dtype=np.float32) for k, v in obs.items()}
            z = o if self.vecnorm is None else self.vecnorm.normalize_obs(o)
            return {k: np.asarray(v, dtype=np.float32) for k, v in z.items()}
        o = np.asarray(obs, dtype=np.float32)
        if self.vecnorm is None:
            return o
        return np.asarray(self.vecnorm.normalize_obs(o), dtype=np.float32)

    def predict(self, obs: np.ndarray | Mapping[str, np.ndarray]) -> np.ndarray:
        action, _ = self.model.predict(self.normalize(obs), deterministic=True)
        return np.asarray(action, dtype=np.float32)


def load_legacy(path: str | Path, algo: str = "PPO") -> LegacyPolicy:
    """Load ``model.zip`` and ``vecnormalize.pkl`` the way SB3 does. This UNPICKLES files from
    ``path`` and so runs any code they hold: only for directories you trust."""
    import pickle

    import stable_baselines3

    path = Path(path)
    cls = getattr(stable_baselines3, str(algo).upper())
    model = cls.load(str(path / "model.zip"), device="cpu")
    vecnorm = None
    trained_norm_reward = False
    vn_path = path / "vecnormalize.pkl"
    if vn_path.is_file():
        with vn_path.open("rb") as fh:
            vecnorm = pickle.load(fh)  # trusted by the caller (see the docstring)
        trained_norm_reward = bool(vecnorm.norm_reward)
        vecnorm.training = False
        vecnorm.norm_reward = False
    return LegacyPolicy(model, vecnorm, trained_norm_reward)


def untrusted_message(path: str | Path) -> str:
    return (
        f"sb3 agent {str(path)!r} holds only SB3's pickled files (model.zip, vecnormalize.pkl), "
        "which run code when loaded. If you trust the directory, convert it once with "
        f"'python -m baselines.sb3_io convert {path}' or pass --trust-pickles "
        "(trust_pickles=True), which runs code from it"
    )


def load_predictor(path: str | Path, algo: str = "PPO", *, trust_pickles: bool = False):
    """The object an agent acts through (``predict(obs) -> action``): the safe files when
    present; else, only with ``trust_pickles``, the legacy pickles."""
    path = Path(path)
    if is_safe_dir(path):
        return load_safe(path)
    if not is_legacy_dir(path):
        raise ValueError(f"sb3 agent {str(path)!r}: no {AGENT_JSON} + {POLICY_NPZ} or model.zip")
    if not trust_pickles:
        raise ValueError(untrusted_message(path))
    return load_legacy(path, algo)


# ------------------------------------------------------------------------------------ convert
def check_observations(
    env_config: Mapping[str, Any],
    legacy: LegacyPolicy,
    n: int = 300,
    seed: int = 0,
    interface: Mapping[str, Any] | None = None,
) -> np.ndarray | list[dict[str, np.ndarray]]:
    """About ``n`` observations to compare two loads on: two thirds from the legacy agent's own
    rollouts on ``val`` scenarios (seen through the run's learned-agent ``interface`` when it
    has one), the rest drawn around (and beyond, to exercise clipping) the normalisation
    statistics. An (N, M) array, or for a Dict observation a list of N dicts."""
    import gymnasium as gym

    cfg = {k: v for k, v in env_config.items() if k != "split"}
    if interface:
        base = InterfaceSpec.from_config(interface).residual
        if base is not None:
            cfg["action_type"] = residual_action_type(base)
    env = gym.make("TractorAvoid-v0", config={**cfg, "split": "val"})
    if interface:
        env = wrap_env(env, interface)
    obs_list: list[np.ndarray] = []
    n_roll = (2 * n) // 3
    episode = 0
    while len(obs_list) < n_roll:
        obs, _ = env.reset(seed=episode)
        episode += 1
        for _step in range(80):
            is_dict = isinstance(obs, Mapping)
            obs_list.append({k: np.asarray(v, np.float32) for k, v in obs.items()} if is_dict
                            else np.asarray(obs, dtype=np.float32))
            obs, _r, term, trunc, _i = env.step(legacy.predict(obs))
            if term or trunc or len(obs_list) >= n_roll:
                break
    env.close()
    rng = np.random.default_rng(seed)
    if isinstance(obs_list[0], Mapping):
        m = n - len(obs_list)
        draws = {k: _draws(legacy, k, v.shape, m, rng) for k, v in obs_list[0].items()}
        return obs_list + [{k: v[i] for k, v in draws.items()} for i in range(m)]
    dim = obs_list[0].shape
    if legacy.vecnorm is not None:
        mean = np.asarray(legacy.vecnorm.obs_rms.mean)
        sd = np.sqrt(np.asarray(legacy.vecnorm.obs_rms.var))
    else:
        mean, sd = np.zeros(dim), np.ones(dim)
    extra = mean + sd * rng.normal(size=(n - len(obs_list), *dim)) * 3.0
    return np.concatenate([np.stack(obs_list), extra.astype(np.float32)]).astype(np.float32)


def _draws(legacy: LegacyPolicy, key: str, dim: tuple, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` draws of Dict observation ``key`` around (and beyond) its normalisation statistics."""
    rms = None if legacy.vecnorm is None else legacy.vecnorm.obs_rms.get(key)
    mean, var = (0.0, 1.0) if rms is None else (np.asarray(rms.mean), np.asarray(rms.var))
    return (mean + np.sqrt(var) * rng.normal(size=(n, *dim)) * 3.0).astype(np.float32)


def convert_legacy(
    path: str | Path, check_out: str | Path | None = None, n_check: int = 300
) -> dict[str, Any]:
    """Convert a trusted legacy directory to the safe format in place (the legacy files are
    kept; delete them yourself) and prove the two loads act identically on ``n_check``
    observations (0: no check). Returns the check's numbers; raises RuntimeError when any action
    differs. UNPICKLES files from ``path``."""
    import yaml

    path = Path(path)
    cfg_path = path / "config.yaml"
    cfg = yaml.safe_load(cfg_path.read_text()) if cfg_path.is_file() else {}
    hp = (cfg or {}).get("hyperparams") or {}
    algo = str((cfg or {}).get("algo") or hp.get("algo") or "PPO").upper()
    legacy = load_legacy(path, algo)
    src = {
        "converted_from": "model.zip + vecnormalize.pkl",
        "model_zip_sha256": hashlib.sha256((path / "model.zip").read_bytes()).hexdigest(),
        "num_timesteps": int(getattr(legacy.model, "num_timesteps", 0)),
    }
    if legacy.vecnorm is not None:
        legacy.vecnorm.norm_reward = legacy.trained_norm_reward  # record the training setting
    save_safe(legacy.model.policy, path, algo=algo, vecnormalize=legacy.vecnorm, source=src)
    if legacy.vecnorm is not None:
        legacy.vecnorm.norm_reward = False
    safe = load_safe(path)
    if n_check <= 0:
        return {"dir": str(path), "n_observations": 0}
    obs = check_observations(
        hp.get("env_config") or {}, legacy, n_check, interface=hp.get("interface")
    )
    n_critic = None
    if isinstance(obs, list):  # Dict observations: the safe agent acts on obs["actor"] alone
        a_legacy = np.stack([legacy.predict(o) for o in obs])
        a_safe = np.stack([safe.predict(o["actor"]) for o in obs])
        # an asymmetric actor must not read the critic's inputs: drawn anew, the same actions
        other = _draws(legacy, "critic", obs[0]["critic"].shape, len(obs), np.random.default_rng(1))
        moved = np.stack([legacy.predict({**o, "critic": other[i]}) for i, o in enumerate(obs)])
        n_critic = int(np.sum(np.any(moved != a_legacy, axis=1)))
        obs = np.stack([o["actor"] for o in obs])
    else:
        a_legacy = np.stack([legacy.predict(o) for o in obs])
        a_safe = np.stack([safe.predict(o) for o in obs])
    n_diff = int(np.sum(np.any(a_legacy != a_safe, axis=tuple(range(1, a_legacy.ndim)))))
    result = {
        "dir": str(path),
        "n_observations": len(obs),
        "n_actions_differing": n_diff,
        "max_abs_action_diff": float(np.max(np.abs(a_legacy - a_safe))),
    }
    result.update({} if n_critic is None else {"n_actions_moved_by_critic_inputs": n_critic})
    if n_diff or n_critic:
        raise RuntimeError(f"sb3_io: converted agent differs from the legacy load: {result}")
    if check_out is not None:
        _save_npz(Path(check_out), {"obs": obs, "actions": a_legacy})
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m baselines.sb3_io",
        description="Convert a trusted SB3 model directory (model.zip + vecnormalize.pkl) to the "
        "safe format (agent.json, policy.npz, vecnormalize.npz). Loading the legacy files RUNS "
        "CODE from them: convert only directories you trust.",
    )
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("convert", help="convert DIR in place and check the actions agree")
    c.add_argument("dirs", nargs="+", metavar="DIR")
    c.add_argument("--observations", type=int, default=300, help="check size (default 300)")
    c.add_argument(
        "--keep-check",
        action="store_true",
        help="write DIR/safe_load_check.npz (observations and the legacy actions)",
    )
    args = p.parse_args(argv)
    for d in args.dirs:
        out = Path(d) / "safe_load_check.npz" if args.keep_check else None
        try:
            res = convert_legacy(d, out, args.observations)
        except RuntimeError as exc:  # the two loads disagree
            print(f"error: {exc}", file=sys.stderr)
            return 1
        except (ValueError, OSError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

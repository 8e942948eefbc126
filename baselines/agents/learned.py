"""Learned agents (floor 6): trained run directories as leaderboard agents.

- ``sb3:DIR``: a saved Stable-Baselines3 model in the safe format of
  :mod:`baselines.agents.sb3_io` (``agent.json``, ``policy.npz``, ``vecnormalize.npz``: no code
  runs from DIR); SB3's pickled ``model.zip`` + ``vecnormalize.pkl`` only with
  ``trust_pickles=True`` (runs code from DIR): :class:`SB3Agent`.
- a run whose ``config.yaml`` holds an ``interface:`` (history, residual, ...):
  :class:`LearnedAgent`, which meets the policy's inputs through the same
  :class:`baselines.agents.interface.Interface` as training did.
- the learned rows of the leaderboard (:data:`LEARNED_ROWS`): one agent per shipped seed
  (:func:`ppo_members`).

Imports: :mod:`baselines.agents.base`, :mod:`~baselines.agents.interface`,
:mod:`~baselines.agents.sb3_io`, ``tractor_gym``; ``torch`` inside the loaders only (an optional
heavy dependency, imported when a model is first loaded).
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import baselines.agents.sb3_io as sb3_io
from baselines.agents.base import Agent
from baselines.agents.interface import (
    Interface,
    InterfaceSpec,
    residual_action_type,
    residual_base,
)
from baselines.agents.interface_spec import Estimates
from baselines.agents.student import (
    StudentWindow,
    is_student_dir,
    load_student,
    student_fingerprint,
)
from tractor_gym.envs.config import default_config
from tractor_gym.envs.observation import OBSERVATION_FIELDS, observation_fields
from tractor_gym.limits import read_yaml_file

__all__ = [
    "LEARNED_ROWS",
    "PPO_MODELS_DIR",
    "LearnedAgent",
    "SB3Agent",
    "StudentAgent",
    "load_model_dir",
    "ppo_members",
    "resolve_models_dir",
]

PPO_MODELS_DIR = Path("models/ppo/TractorAvoid-v0")
# learned rows of the leaderboard: name -> the folder of its shipped seeds (seed*/)
LEARNED_ROWS: dict[str, Path] = {
    "ppo": PPO_MODELS_DIR,
    "ppo-mpc-residual": Path("models/ppo-mpc-residual/TractorAvoid-v0"),
}


class SB3Agent(Agent):
    """A saved Stable-Baselines3 model: the safe files of :mod:`baselines.agents.sb3_io`, or (only with
    ``trust_pickles=True``, which runs code from DIR) ``DIR/model.zip`` + ``vecnormalize.pkl``.

    Deterministic actions; observations normalised with the saved VecNormalize statistics
    (``training=False``, ``norm_reward=False``); ``device="cpu"``, ``torch.set_num_threads(1)``.
    The environment overrides the model was trained with are read from ``DIR/config.yaml``
    (``hyperparams.env_config``, as ``baselines.train_ppo`` writes it; ``split`` is ignored) or
    ``DIR/env_config.yaml``. The model is loaded lazily and dropped when pickled.
    """

    uses_map = False

    def __init__(
        self,
        path: str | Path,
        name: str | None = None,
        member: str = "",
        trust_pickles: bool = False,
    ):
        self.path = Path(path)
        self.trust_pickles = bool(trust_pickles)
        if not sb3_io.is_model_dir(self.path):
            raise ValueError(f"sb3 agent: no agent.json + policy.npz or model.zip in {self.path}")
        if not (sb3_io.is_safe_dir(self.path) or self.trust_pickles):
            raise ValueError(sb3_io.untrusted_message(self.path))
        self.name = name or f"sb3:{self.path.name}"
        self.member = member
        self.env_config = self._read_env_config()
        self.algo = self._read_algo()
        self._model: Any = None
        self.version = self._fingerprint()
        if sb3_io.is_safe_dir(self.path):  # a bad file is the user's input: found here, exit 2
            sb3_io.read_safe(self.path)

    def _read_env_config(self) -> dict[str, Any]:
        for fname in ("config.yaml", "env_config.yaml"):
            p = self.path / fname
            if p.exists():  # (a FIFO or a directory there is refused by the reader)
                data = read_yaml_file(p, "sb3 agent file", mapping=True)
                if fname == "config.yaml":
                    data = _section(_section(data, "hyperparams", p), "env_config", p)
                cfg = _section({"env_config": data}, "env_config", p)  # a mapping, or an error
                return {k: v for k, v in cfg.items() if k != "split"}
        return {}

    def _read_algo(self) -> str:
        p = self.path / "config.yaml"
        if p.is_file():
            data = read_yaml_file(p, "sb3 agent file", mapping=True)
            algo = data.get("algo") or _section(data, "hyperparams", p).get("algo")
            if algo:
                return str(algo).upper()
        return "PPO"

    def _fingerprint(self) -> str:
        return sb3_io.fingerprint(self.path)

    def _load(self) -> None:
        import torch  # optional heavy dependency: only when a model is loaded

        torch.set_num_threads(1)
        self._model = sb3_io.load_predictor(
            self.path, self.algo, trust_pickles=self.trust_pickles
        )

    def prepare(self) -> None:
        if self._model is None:
            self._load()

    def reset(self, info: dict) -> None:
        self.prepare()

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        if self._model is None:
            self._load()
        return self._model.predict(obs)

    def params(self) -> dict[str, Any]:
        return {"path": str(self.path), "algo": self.algo, "model_sha256_12": self.version}

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_model"] = None
        return state


def _section(data: Mapping[str, Any], key: str, path: Path) -> dict[str, Any]:
    """``data[key]`` as a mapping (missing or null: empty); a ValueError naming the file and
    the key for anything else."""
    val = data.get(key)
    if val is None:
        return {}
    if not isinstance(val, Mapping):
        raise ValueError(f"{path}: {key} must be a mapping, got {type(val).__name__}")
    return dict(val)


def resolve_models_dir(root: str | Path = PPO_MODELS_DIR) -> Path:
    """A relative ``root`` is looked up in the working directory, then in the checkout that
    holds this package (where the shipped models live)."""
    root = Path(root)
    if root.is_absolute() or root.is_dir():
        return root
    repo = Path(__file__).resolve().parents[2] / root  # baselines/agents/learned.py -> the checkout
    return repo if repo.is_dir() else root


def _has_interface(path: Path) -> bool:
    p = path / "config.yaml"
    if not p.is_file():
        return False
    hp = _section(read_yaml_file(p, "sb3 agent file", mapping=True), "hyperparams", p)
    return bool(hp.get("interface"))


def load_model_dir(
    path: str | Path, name: str | None = None, member: str = "", trust_pickles: bool = False
) -> Agent:
    """The agent of a trained run directory: a :class:`LearnedAgent` when its
    ``config.yaml`` holds an ``interface:`` (history, residual, ...: the policy must meet the
    inputs it was trained on; safe format only), else an :class:`SB3Agent`."""
    path = Path(path)
    if is_student_dir(path):
        return StudentAgent(path, name=name or f"sb3:{path.name}", member=member)
    if _has_interface(path):
        return LearnedAgent(path, name=name or f"sb3:{path.name}", member=member)
    return SB3Agent(path, name=name, member=member, trust_pickles=trust_pickles)


def ppo_members(
    root: str | Path = PPO_MODELS_DIR, trust_pickles: bool = False, name: str = "ppo"
) -> list[Agent]:
    """One agent (:func:`load_model_dir`) per ``root/seed*/`` that holds a model, named ``name``."""
    root = resolve_models_dir(root)
    if not root.is_dir():
        return []
    dirs = sorted(
        (d for d in root.glob("seed*") if sb3_io.is_model_dir(d)),
        key=lambda d: (len(d.name), d.name),
    )
    return [load_model_dir(d, name=name, member=d.name, trust_pickles=trust_pickles) for d in dirs]


class LearnedAgent(Agent):
    """A trained run directory (safe format, :mod:`baselines.agents.sb3_io`) with its ``interface:``
    (read from ``config.yaml``) as a leaderboard agent: the evaluator's per-step ``act`` calls
    run the same :class:`Interface` as training did.

    An interface whose policy observes the true conditions (``truth``, ``truth_input: actor``:
    ``ppo-truth``) makes the agent ``privileged``: the evaluator feeds it the truth and the
    leaderboard shows it as a bound, never ranked. An asymmetric one (``truth_input: critic``)
    is not: the safe files hold the actor alone, and its interface builds the actor's
    observation only (``actor_only``), from what every agent sees."""

    def __init__(self, path: str | Path, name: str | None = None, member: str = ""):
        self.path = Path(path)
        if not sb3_io.is_safe_dir(self.path):
            raise ValueError(f"learned agent: no agent.json + policy.npz in {self.path}")
        sb3_io.read_safe(self.path)  # a bad file is the user's input: found here, exit 2
        cfg = read_yaml_file(self.path / "config.yaml", "learned agent file", mapping=True)
        hp = cfg.get("hyperparams") or {}
        if not isinstance(hp, Mapping):
            raise ValueError(f"{self.path / 'config.yaml'}: hyperparams must be a mapping")
        self.spec = InterfaceSpec.from_config(hp.get("interface"))
        self.env_config = {k: v for k, v in (hp.get("env_config") or {}).items() if k != "split"}
        if self.spec.residual is not None:
            self.env_config["action_type"] = residual_action_type(self.spec.residual)
        self.uses_map = self.spec.residual is not None and bool(
            getattr(residual_base(self.spec.residual, self.spec.residual_params), "uses_map", False)
        )
        self.algo = str(hp.get("algo", "ppo")).upper()
        #: a bound fed the truth (is_privileged reads the instance): only when the actor reads it
        self.privileged = self.spec.privileged  # type: ignore[misc]
        self.name = name or f"learned:{self.path.name}"
        self.member = member
        self.version = sb3_io.fingerprint(self.path)
        self._model: Any = None
        self._iface: Interface | None = None

    def prepare(self) -> None:
        import torch  # optional heavy dependency: only when a model is loaded

        if self._model is None:
            torch.set_num_threads(1)
            self._model = sb3_io.load_predictor(self.path, self.algo)

    def reset(self, info: dict) -> None:
        self.prepare()
        self._reset_info = info
        self._iface = None

    @property
    def interface(self) -> Interface | None:
        """The episode's :class:`Interface` (None before the first ``act``)."""
        return self._iface

    def _new_interface(self) -> Interface:
        return Interface(self.spec, self._names, actor_only=True)

    def _actor_input(self, pobs: Any, first: bool) -> Any:
        """The policy's input from the interface's observation (here: itself)."""
        return pobs

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        if self._iface is None:  # the first step: obs and info are the reset's
            self._iface = self._new_interface()
            pobs = self._actor_input(self._iface.reset(obs, self._reset_info), first=True)
        else:
            pobs = self._actor_input(self._iface.observe(obs, info), first=False)
        if self._iface.decides():
            self._u = self._model.predict(pobs)
        return self._iface.env_action(self._u)

    @property
    def _names(self) -> list[str]:
        obs_cfg = self.env_config.get("observation")
        if not obs_cfg:
            return list(OBSERVATION_FIELDS)
        full = dict(default_config()["observation"])
        full.update(obs_cfg)
        return observation_fields(full)[0]

    def params(self) -> dict[str, Any]:
        return {"path": str(self.path), "algo": self.algo, **dataclasses.asdict(self.spec)}

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_model"] = None
        state["_iface"] = None
        return state


class StudentAgent(LearnedAgent):
    """A truth-fed teacher (``ppo-truth``: its run's safe files and ``config.yaml``) deployed
    with a student (``student.json`` + ``student.npz`` beside them,
    :mod:`baselines.agents.student`): the teacher's actor fed the student's estimate of the true
    conditions, made from the actor's own past observations. Not privileged: the evaluator
    strips the truth from its info, and its interface never reads the truth
    (``read_truth=False``; the truth columns are the student's)."""

    privileged = False

    def __init__(self, path: str | Path, name: str | None = None, member: str = ""):
        super().__init__(path, name=name or f"student:{Path(path).name}", member=member)
        self.privileged = False  # type: ignore[misc]
        if not self.spec.privileged:
            raise ValueError(
                f"student agent {str(self.path)!r}: the teacher's interface has no truth for the "
                "actor (interface.truth with truth_input: actor)"
            )
        self.student = load_student(self.path)
        n_obs = int(sb3_io.read_safe(self.path)[0]["observation_space"]["shape"][0])
        if self.student.part_dim != n_obs - len(self.spec.truth):
            raise ValueError(
                f"student agent {str(self.path)!r}: the student reads actor parts of "
                f"{self.student.part_dim} values, the teacher's are {n_obs - len(self.spec.truth)}"
            )
        if tuple(self.student.names) != tuple(self.spec.truth):
            raise ValueError(
                f"student agent {str(self.path)!r}: the student estimates {list(self.student.names)}, "
                f"the teacher reads {list(self.spec.truth)}"
            )
        h = student_fingerprint(self.path, hashlib.sha256(self.version.encode()))
        self.version = h.hexdigest()[:12]  # the teacher's files and the student's (in pieces)
        self._k = len(self.spec.truth)
        self._window: StudentWindow | None = None
        self._est: Estimates | None = None
        self._info: dict = {}
        #: the latest estimate fed to the actor (K,) (for tests and inspection)
        self.estimate: np.ndarray | None = None

    def _new_interface(self) -> Interface:
        return Interface(self.spec, self._names, actor_only=True, read_truth=False)

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        self._info = info  # the step's info, for the estimator (see _actor_input)
        return super().act(obs, info)

    def _actor_input(self, pobs: Any, first: bool) -> Any:
        part = np.asarray(pobs, np.float32)[: -self._k]
        s = self.student
        est = None
        if s.estimates:  # from sensed data only (the info an unprivileged agent gets)
            if first or self._est is None:
                self._est = Estimates()
                self._est.reset(self._reset_info)
            else:
                self._est.step(self._info)
            est = self._est.features()[None]
        frame = s.frame(part[None], est)
        if first or self._window is None:
            self._window = StudentWindow(1, s.input_dim, s.window, s.stride)
            self._window.reset_rows(np.array([0]), frame)
        else:
            self._window.push(frame)
        self.estimate = self.student.predict(self._window.features())[0]
        return np.concatenate([part, self.estimate]).astype(np.float32)

    def params(self) -> dict[str, Any]:
        s = self.student
        return {**super().params(), "student": {"window": s.window, "stride": s.stride}}

    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        state["_window"] = None
        state["_est"] = None
        return state

"""Agents for the leaderboard (floor 6): the interface, the classical trackers, learned models.

An agent sees what a tractor's controller would see: the observation and the ``info`` dict of
the environment with every ``true_*`` key (and ``episode_metrics``) removed by the evaluator.

Interface (:class:`Agent`)::

    name: str            # row name on the leaderboard
    version: str         # bump when the behaviour changes
    uses_map: bool       # reads the scenario or the reference from info
    env_config: dict     # environment overrides it needs, e.g. {"action_type": "steering"}
    reset(info) -> None  # reset info (true_* stripped)
    act(obs, info) -> np.ndarray   # info: last step's info (at the first step the reset info)

Built-in agents (parameters in ``configs/agents/<name>.yaml``, written by ``baselines.tune``):

- ``paper``: the paper's pipeline: min-snap reference, pure pursuit with a fixed look-ahead, the
  scenario's nominal speed (look-ahead: the fixed value best on ``val`` under ``realistic``).
- ``best-constant``: the best constant (look-ahead, speed) on ``val`` under ``realistic``.
- ``adaptive-pp``: velocity-scaled look-ahead ``L_d = clamp(v t_la, L_min, L_max)``.
- ``rpp``: regulated pure pursuit (Macenski et al. 2023, Nav2).
- ``stanley``: the Stanley controller through the ``steering`` action mode.
- ``sb3:DIR``: a saved Stable-Baselines3 model in the safe format of :mod:`baselines.sb3_io`
  (``agent.json``, ``policy.npz``, ``vecnormalize.npz``: no code runs from DIR); SB3's pickled
  ``model.zip`` + ``vecnormalize.pkl`` only with ``trust_pickles=True`` (runs code from DIR).
- ``module:Class``: an importable class (not any callable) with ``name``, ``reset(info)`` and
  ``act(obs, info)``, built without arguments (importing the module runs its code: the plugin
  interface).

Lengths in the YAML files are multiples of the wheelbase (``*_wb``) or of the minimum turning
radius (``*_rmin``) and speeds multiples of the nominal speed (``*_ratio``), so the parameters
carry over to the other vehicle preset; time constants are in seconds.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import yaml

from tractor_gym.control import pure_pursuit, stanley
from tractor_gym.envs.tractor_avoid import ActionMapper
from tractor_gym.geometry import ReferencePath
from tractor_gym.utils import did_you_mean

__all__ = [
    "BUILTIN_AGENTS",
    "LEARNED_ROWS",
    "PPO_MODELS_DIR",
    "AdaptivePursuitAgent",
    "Agent",
    "ConstantPursuitAgent",
    "RegulatedPursuitAgent",
    "SB3Agent",
    "StanleyAgent",
    "action_mapper_from",
    "agent_config_path",
    "load_agent_params",
    "load_model_dir",
    "make_agent",
    "ppo_members",
    "resolve_models_dir",
]

PPO_MODELS_DIR = Path("models/ppo/TractorAvoid-v0")
# learned rows of the leaderboard: name -> the folder of its shipped seeds (seed*/)
LEARNED_ROWS: dict[str, Path] = {
    "ppo": PPO_MODELS_DIR,
    "ppo-mpc-residual": Path("models/ppo-mpc-residual/TractorAvoid-v0"),
}


# ------------------------------------------------------------------------------------- helpers
def action_mapper_from(info: Mapping[str, Any]) -> ActionMapper:
    """The env's action mapping, rebuilt from the reset info's ``action_ranges``."""
    if "action_ranges" not in info:
        raise ValueError("reset info has no 'action_ranges'")
    return ActionMapper.from_ranges(info["action_ranges"])


def _pose(info: Mapping[str, Any]) -> tuple[float, float, float]:
    p = info["sensed_pose"]
    return float(p[0]), float(p[1]), float(p[2])


def _reference(info: Mapping[str, Any]) -> ReferencePath:
    ref = info["reference"]
    if isinstance(ref, ReferencePath):
        return ref
    return ReferencePath.from_dict(ref)


def agent_config_path(name: str) -> Path:
    from tractor_gym._resources import config_dir

    return config_dir() / "agents" / f"{name}.yaml"


def load_agent_params(name: str, defaults: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` of ``configs/agents/<name>.yaml`` over ``defaults`` (unknown keys raise)."""
    out = dict(defaults)
    path = agent_config_path(name)
    if path.is_file():
        data = yaml.safe_load(path.read_text()) or {}
        params = data.get("params") or {}
        for key, val in params.items():
            if key not in defaults:
                hint = did_you_mean(key, defaults)
                raise ValueError(f"{path}: unknown parameter {key!r}{hint}")
            out[key] = val
    return out


# ------------------------------------------------------------------------------------ interface
class Agent:
    """Base class of leaderboard agents (see the module docstring for the contract).

    Subclasses set ``name``, ``version``, ``uses_map`` and ``env_config`` and implement ``act``.
    Agents must be picklable (the evaluator ships them to worker processes).
    """

    name: str = "agent"
    version: str = "1"
    uses_map: bool = False
    env_config: ClassVar[dict[str, Any]] = {}
    member: str = ""  # e.g. "seed0" for one training seed of a learned agent's row
    #: ``True`` only for a bound fed the truth (``mpc-truth``): the evaluator then passes the
    #: ``true_*`` info keys, and the leaderboard shows the row below the ranked agents, unranked.
    privileged: ClassVar[bool] = False

    def reset(self, info: dict) -> None:  # pragma: no cover - trivial
        """Called with the reset info (``true_*`` stripped unless ``privileged``) before the
        first ``act``."""

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        raise NotImplementedError

    def params(self) -> dict[str, Any]:
        """The agent's parameters (recorded with every episode)."""
        return {}

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, params={self.params()})"


class _PursuitBase(Agent):
    """Shared state of the agents that drive the ``pursuit`` action mode."""

    env_config: ClassVar[dict[str, Any]] = {"action_type": "pursuit"}

    def reset(self, info: dict) -> None:
        self.codec = action_mapper_from(info)
        self.wheelbase = float(info["wheelbase_m"])
        self.nominal = float(info["nominal_speed_mps"])
        self.max_steer = float(info["max_steer_rad"])


class ConstantPursuitAgent(_PursuitBase):
    """Pure pursuit with a constant look-ahead ``lookahead_wb`` x wheelbase and a constant target
    speed ``speed_ratio`` x the scenario's nominal speed (``paper``, ``best-constant``)."""

    def __init__(self, lookahead_wb: float = 1.5, speed_ratio: float = 1.0, name: str = "constant"):
        self.lookahead_wb = float(lookahead_wb)
        self.speed_ratio = float(speed_ratio)
        self.name = name
        if not (self.lookahead_wb > 0 and self.speed_ratio > 0):
            raise ValueError(
                f"lookahead_wb and speed_ratio must be > 0, got {lookahead_wb}, {speed_ratio}"
            )

    def reset(self, info: dict) -> None:
        super().reset(info)
        self._action = self.codec.to_action(
            self.lookahead_wb * self.wheelbase, self.speed_ratio * self.nominal
        )

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return self._action.copy()

    def params(self) -> dict[str, Any]:
        return {"lookahead_wb": self.lookahead_wb, "speed_ratio": self.speed_ratio}


class AdaptivePursuitAgent(_PursuitBase):
    """Velocity-scaled look-ahead: ``L_d = clamp(v t_la, L_min, L_max)`` with ``v`` the sensed
    speed; constant target speed ``speed_ratio`` x nominal."""

    name = "adaptive-pp"

    def __init__(
        self,
        t_la_s: float = 2.0,
        l_min_wb: float = 1.0,
        l_max_wb: float = 3.0,
        speed_ratio: float = 1.0,
    ):
        self.t_la_s = float(t_la_s)
        self.l_min_wb = float(l_min_wb)
        self.l_max_wb = float(l_max_wb)
        self.speed_ratio = float(speed_ratio)
        if not 0 < self.l_min_wb <= self.l_max_wb:
            raise ValueError(f"need 0 < l_min_wb <= l_max_wb, got {l_min_wb}, {l_max_wb}")

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        v = float(info.get("speed_mps", 0.0) or 0.0)
        lo, hi = self.l_min_wb * self.wheelbase, self.l_max_wb * self.wheelbase
        ld = min(max(v * self.t_la_s, lo), hi)
        return self.codec.to_action(ld, self.speed_ratio * self.nominal)

    def params(self) -> dict[str, Any]:
        return {
            "t_la_s": self.t_la_s,
            "l_min_wb": self.l_min_wb,
            "l_max_wb": self.l_max_wb,
            "speed_ratio": self.speed_ratio,
        }


class RegulatedPursuitAgent(_PursuitBase):
    """Regulated pure pursuit (Macenski, Singh, Martin, Gines 2023; Nav2's controller).

    Look-ahead: velocity-scaled, ``clamp(v t_la, L_min, L_max)``. Speed (target ``v_max =
    speed_ratio`` x nominal) is the minimum of:

    - curvature regulation ``v_max min(1, R / R_reg)``, ``R = 1 / max |kappa|`` of the reference
      over ``[s, s + L_d + preview]`` (around and just beyond the look-ahead point);
    - obstacle proximity: ``v_max (a + (1 - a) min(1, d / d_prox))``, ``d`` the clearance of the
      body and implement rectangles from the nearest obstacle's enclosing (inner OFC) circle;
    - goal approach: ``v_max min(1, remaining / d_goal)``;

    floored at ``min_speed_ratio`` x nominal, and finally a forward collision check: the arc at
    the commanded pure-pursuit curvature is rolled out for ``horizon_s`` (at least ``min_check_m``)
    and the footprint checked against the enclosing circles; on a predicted hit within the
    horizon the speed drops to ``creep_ratio`` x nominal, and to 0 if the hit is closer than
    ``stop_m``.
    """

    name = "rpp"
    uses_map = True

    def __init__(
        self,
        speed_ratio: float = 1.1,
        t_la_s: float = 2.0,
        l_min_wb: float = 1.0,
        l_max_wb: float = 3.0,
        r_reg_rmin: float = 2.0,
        preview_s: float = 1.0,
        obstacle_dist_wb: float = 1.0,
        obstacle_min_ratio: float = 0.8,
        goal_dist_wb: float = 1.0,
        min_speed_ratio: float = 0.85,
        horizon_s: float = 1.0,
        min_check_m: float = 2.0,
        creep_ratio: float = 0.5,
        stop_m: float = 0.5,
    ):
        self.speed_ratio = float(speed_ratio)
        self.t_la_s = float(t_la_s)
        self.l_min_wb = float(l_min_wb)
        self.l_max_wb = float(l_max_wb)
        self.r_reg_rmin = float(r_reg_rmin)
        self.preview_s = float(preview_s)
        self.obstacle_dist_wb = float(obstacle_dist_wb)
        self.obstacle_min_ratio = float(obstacle_min_ratio)
        self.goal_dist_wb = float(goal_dist_wb)
        self.min_speed_ratio = float(min_speed_ratio)
        self.horizon_s = float(horizon_s)
        self.min_check_m = float(min_check_m)
        self.creep_ratio = float(creep_ratio)
        self.stop_m = float(stop_m)

    def params(self) -> dict[str, Any]:
        keys = (
            "speed_ratio",
            "t_la_s",
            "l_min_wb",
            "l_max_wb",
            "r_reg_rmin",
            "preview_s",
            "obstacle_dist_wb",
            "obstacle_min_ratio",
            "goal_dist_wb",
            "min_speed_ratio",
            "horizon_s",
            "min_check_m",
            "creep_ratio",
            "stop_m",
        )
        return {k: getattr(self, k) for k in keys}

    def reset(self, info: dict) -> None:
        super().reset(info)
        from tractor_gym.vehicle import load_vehicle

        self.path = _reference(info)
        self.r_min = self.wheelbase / math.tan(self.max_steer)
        scen = info["scenario"]
        params = load_vehicle(scen.vehicle)[0]
        body = params.body.polygon()
        impl = params.implement.polygon(float(scen.work_width))
        # footprint rectangles in the rear-axle frame: (x0, x1, half_width)
        self.rects = np.array(
            [
                [body[:, 0].min(), body[:, 0].max(), body[:, 1].max()],
                [impl[:, 0].min(), impl[:, 0].max(), impl[:, 1].max()],
            ]
        )
        circles = [o.enclosing_circle for o in scen.obstacles]
        self.centres = np.array([c.center for c in circles], dtype=float).reshape(-1, 2)
        self.radii = np.array([c.radius for c in circles], dtype=float)
        self._s_hint: float | None = None
        self._k_abs = np.abs(self.path.curvature)

    # --- geometry helpers
    def _clearance(self, px: np.ndarray, py: np.ndarray, ph: np.ndarray) -> np.ndarray:
        """Clearance (m) of the footprint at poses (P,) from every circle: (P, n_obs)."""
        if self.radii.size == 0:
            return np.full((px.size, 0), np.inf)
        dx = self.centres[None, :, 0] - px[:, None]
        dy = self.centres[None, :, 1] - py[:, None]
        c, s = np.cos(ph)[:, None], np.sin(ph)[:, None]
        lx = c * dx + s * dy
        ly = -s * dx + c * dy
        best = np.full(lx.shape, np.inf)
        for x0, x1, hw in self.rects:
            ex = np.maximum(np.maximum(x0 - lx, lx - x1), 0.0)
            ey = np.maximum(np.abs(ly) - hw, 0.0)
            best = np.minimum(best, np.hypot(ex, ey))
        return best - self.radii[None, :]

    def _max_curvature(self, s0: float, s1: float) -> float:
        i0 = int(np.searchsorted(self.path.s, s0))
        i1 = int(np.searchsorted(self.path.s, s1, side="right"))
        if i1 <= i0:
            return float(self._k_abs[min(i0, len(self._k_abs) - 1)])
        return float(self._k_abs[i0:i1].max())

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        x, y, h = _pose(info)
        v_now = float(info.get("speed_mps", 0.0) or 0.0)
        wb = self.wheelbase
        ld = min(max(v_now * self.t_la_s, self.l_min_wb * wb), self.l_max_wb * wb)
        cmd = pure_pursuit(self.path, x, y, h, ld, wb, self.max_steer, s_hint=self._s_hint)
        self._s_hint = cmd.s
        v_max = self.speed_ratio * self.nominal
        v_floor = self.min_speed_ratio * self.nominal
        # curvature regulation
        k = self._max_curvature(cmd.s, cmd.s + ld + self.preview_s * v_max)
        v_curv = (
            v_max if k <= 1e-9 else v_max * min(1.0, (1.0 / k) / (self.r_reg_rmin * self.r_min))
        )
        # obstacle proximity
        v_obs = v_max
        if self.radii.size:
            d = float(self._clearance(np.array([x]), np.array([y]), np.array([h])).min())
            d_prox = self.obstacle_dist_wb * wb
            a = self.obstacle_min_ratio
            v_obs = v_max * (a + (1.0 - a) * min(1.0, max(d, 0.0) / d_prox))
        # goal approach
        remaining = self.path.length - cmd.s
        d_goal = self.goal_dist_wb * wb
        v_goal = v_max * min(1.0, max(remaining, 0.0) / d_goal) if d_goal > 0 else v_max
        v = max(min(v_curv, v_obs, v_goal), v_floor)
        # forward collision check along the commanded arc
        if self.radii.size:
            hit = self._predicted_hit_m(x, y, h, cmd.steer_rad, v)
            if hit is not None:
                v = 0.0 if hit < self.stop_m else min(v, self.creep_ratio * self.nominal)
        return self.codec.to_action(ld, v)

    def _predicted_hit_m(
        self, x: float, y: float, h: float, steer: float, v: float
    ) -> float | None:
        """Distance along the commanded arc to the first pose whose footprint overlaps an
        obstacle circle (None if clear over the horizon)."""
        dist = max(v * self.horizon_s, self.min_check_m)
        n = max(2, math.ceil(dist / 0.25))
        sarc = np.linspace(0.0, dist, n + 1)[1:]
        kappa = math.tan(steer) / self.wheelbase
        if abs(kappa) < 1e-9:
            px = x + sarc * math.cos(h)
            py = y + sarc * math.sin(h)
            ph = np.full(sarc.shape, h)
        else:
            ph = h + kappa * sarc
            px = x + (np.sin(ph) - math.sin(h)) / kappa
            py = y - (np.cos(ph) - math.cos(h)) / kappa
        clear = self._clearance(px, py, ph).min(axis=1)
        bad = np.flatnonzero(clear < 0.0)
        return float(sarc[bad[0]]) if bad.size else None


class StanleyAgent(Agent):
    """Stanley (Hoffmann et al. 2007) on the reference, through the ``steering`` action mode:
    ``delta = heading error + atan(k e / (v + v_soft))`` (``tractor_gym.control.stanley``), at the
    scenario's nominal speed x ``speed_ratio``."""

    name = "stanley"
    uses_map = True
    env_config: ClassVar[dict[str, Any]] = {"action_type": "steering"}

    def __init__(self, gain: float = 1.0, softening_mps: float = 0.5, speed_ratio: float = 1.0):
        self.gain = float(gain)
        self.softening_mps = float(softening_mps)
        self.speed_ratio = float(speed_ratio)

    def params(self) -> dict[str, Any]:
        return {
            "gain": self.gain,
            "softening_mps": self.softening_mps,
            "speed_ratio": self.speed_ratio,
        }

    def reset(self, info: dict) -> None:
        self.codec = action_mapper_from(info)
        self.path = _reference(info)
        self.wheelbase = float(info["wheelbase_m"])
        self.max_steer = float(info["max_steer_rad"])
        self.speed = self.speed_ratio * float(info["nominal_speed_mps"])
        self._s_hint: float | None = None

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        x, y, h = _pose(info)
        v = float(info.get("speed_mps", 0.0) or 0.0)
        delta, s = stanley(
            self.path,
            x,
            y,
            h,
            v,
            self.wheelbase,
            self.max_steer,
            gain=self.gain,
            softening_mps=self.softening_mps,
            s_hint=self._s_hint,
        )
        self._s_hint = s
        return self.codec.to_action(delta, self.speed)


# ----------------------------------------------------------------------------------- learned
class SB3Agent(Agent):
    """A saved Stable-Baselines3 model: the safe files of :mod:`baselines.sb3_io`, or (only with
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
        from baselines import sb3_io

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

    def _read_env_config(self) -> dict[str, Any]:
        for fname in ("config.yaml", "env_config.yaml"):
            p = self.path / fname
            if p.is_file():
                data = yaml.safe_load(p.read_text()) or {}
                if fname == "config.yaml":
                    data = (data.get("hyperparams") or {}).get("env_config") or {}
                cfg = {k: v for k, v in dict(data).items() if k != "split"}
                return cfg
        return {}

    def _read_algo(self) -> str:
        p = self.path / "config.yaml"
        if p.is_file():
            data = yaml.safe_load(p.read_text()) or {}
            algo = data.get("algo") or (data.get("hyperparams") or {}).get("algo")
            if algo:
                return str(algo).upper()
        return "PPO"

    def _fingerprint(self) -> str:
        from baselines import sb3_io

        return sb3_io.fingerprint(self.path)

    def _load(self) -> None:
        import torch

        from baselines import sb3_io

        torch.set_num_threads(1)
        self._model = sb3_io.load_predictor(
            self.path, self.algo, trust_pickles=self.trust_pickles
        )

    def reset(self, info: dict) -> None:
        if self._model is None:
            self._load()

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


def resolve_models_dir(root: str | Path = PPO_MODELS_DIR) -> Path:
    """A relative ``root`` is looked up in the working directory, then in the checkout that
    holds this package (where the shipped models live)."""
    root = Path(root)
    if root.is_absolute() or root.is_dir():
        return root
    repo = Path(__file__).resolve().parent.parent / root
    return repo if repo.is_dir() else root


def _has_interface(path: Path) -> bool:
    p = path / "config.yaml"
    if not p.is_file():
        return False
    hp = (yaml.safe_load(p.read_text()) or {}).get("hyperparams") or {}
    return bool(hp.get("interface"))


def load_model_dir(
    path: str | Path, name: str | None = None, member: str = "", trust_pickles: bool = False
) -> Agent:
    """The agent of a trained run directory: a :class:`baselines.learned.LearnedAgent` when its
    ``config.yaml`` holds an ``interface:`` (history, residual, ...: the policy must meet the
    inputs it was trained on; safe format only), else an :class:`SB3Agent`."""
    path = Path(path)
    if _has_interface(path):
        from baselines.learned import LearnedAgent  # baselines.learned imports this module

        return LearnedAgent(path, name=name or f"sb3:{path.name}", member=member)
    return SB3Agent(path, name=name, member=member, trust_pickles=trust_pickles)


def ppo_members(
    root: str | Path = PPO_MODELS_DIR, trust_pickles: bool = False, name: str = "ppo"
) -> list[Agent]:
    """One agent (:func:`load_model_dir`) per ``root/seed*/`` that holds a model, named ``name``."""
    from baselines import sb3_io

    root = resolve_models_dir(root)
    if not root.is_dir():
        return []
    dirs = sorted(
        (d for d in root.glob("seed*") if sb3_io.is_model_dir(d)),
        key=lambda d: (len(d.name), d.name),
    )
    return [load_model_dir(d, name=name, member=d.name, trust_pickles=trust_pickles) for d in dirs]


# ------------------------------------------------------------------------------------ factory
_DEFAULTS: dict[str, dict[str, Any]] = {
    "paper": {"lookahead_wb": 1.5, "speed_ratio": 1.0},
    "best-constant": {"lookahead_wb": 1.5, "speed_ratio": 1.0},
    "adaptive-pp": {"t_la_s": 2.0, "l_min_wb": 1.0, "l_max_wb": 3.0, "speed_ratio": 1.0},
    "rpp": {
        "speed_ratio": 1.1,
        "t_la_s": 2.0,
        "l_min_wb": 1.0,
        "l_max_wb": 3.0,
        "r_reg_rmin": 2.0,
        "preview_s": 1.0,
        "obstacle_dist_wb": 1.0,
        "obstacle_min_ratio": 0.8,
        "goal_dist_wb": 1.0,
        "min_speed_ratio": 0.85,
        "horizon_s": 1.0,
        "min_check_m": 2.0,
        "creep_ratio": 0.5,
        "stop_m": 0.5,
    },
    "stanley": {"gain": 1.0, "softening_mps": 0.5, "speed_ratio": 1.0},
}
BUILTIN_AGENTS = (
    "paper",
    "best-constant",
    "adaptive-pp",
    "rpp",
    "stanley",
    "pp-dc",
    "mpc",
    "mpc-truth",  # privileged: the bound row, shown below the ranked agents, never ranked
    "ppo",
    "ppo-mpc-residual",
)


def builtin_defaults(name: str) -> dict[str, Any]:
    return copy.deepcopy(_DEFAULTS[name])


def build_builtin(name: str, params: Mapping[str, Any]) -> Agent:
    """A built-in classical agent with explicit parameters (used by the tuner)."""
    p = {**_DEFAULTS[name], **params}
    if name in ("paper", "best-constant"):
        agent: Agent = ConstantPursuitAgent(p["lookahead_wb"], p["speed_ratio"], name=name)
    elif name == "adaptive-pp":
        agent = AdaptivePursuitAgent(**p)
    elif name == "rpp":
        agent = RegulatedPursuitAgent(**p)
    elif name == "stanley":
        agent = StanleyAgent(**p)
    else:
        raise ValueError(f"no built-in classical agent {name!r}")
    return agent


def make_agent(spec: str | Agent, trust_pickles: bool = False) -> Agent:
    """An agent from a spec: a built-in name (``paper``, ``best-constant``, ``adaptive-pp``,
    ``rpp``, ``stanley``), ``sb3:DIR`` (pickled legacy files only with ``trust_pickles``) or
    ``module:Class`` (an agent class, see :mod:`baselines.plugins`). An :class:`Agent` instance
    is returned as is. ``ppo`` is several agents (one per seed): use :func:`ppo_members`."""
    if isinstance(spec, Agent):
        return spec
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"agent spec must be a non-empty string, got {spec!r}")
    if spec in _DEFAULTS:
        return build_builtin(spec, load_agent_params(spec, _DEFAULTS[spec]))
    if spec in ("pp-dc", "mpc", "mpc-truth"):  # baselines.model_based imports this module
        from baselines.model_based import make_model_based

        return make_model_based(spec)
    if spec in LEARNED_ROWS:
        raise ValueError(
            f"{spec!r} stands for every seed in {LEARNED_ROWS[spec]}: use "
            "baselines.agents.ppo_members() or 'sb3:DIR' for one model"
        )
    if spec.startswith("sb3:"):
        return load_model_dir(spec[4:], trust_pickles=trust_pickles)
    if ":" in spec:
        from baselines.plugins import load_plugin_agent

        return load_plugin_agent(spec)
    hint = did_you_mean(spec, BUILTIN_AGENTS)
    raise ValueError(
        f"unknown agent {spec!r}{hint}; valid: {', '.join(BUILTIN_AGENTS)}, 'sb3:DIR' or "
        "'module:Class'"
    )

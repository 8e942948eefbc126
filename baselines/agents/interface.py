"""The learned agents' interface to TractorAvoid-v0 (floor 6): memory, residuals, smoothing.

One description of what a learned policy sees and commands (:class:`InterfaceSpec`, the
``interface:`` block of a training config), one runtime object that applies it
(:class:`Interface`), used the same way by training (:class:`InterfaceWrapper`, a Gymnasium
wrapper around the env) and by evaluation (:class:`LearnedAgent`, a leaderboard agent built from a
run directory), so the policy meets the same inputs in both. A wrapper for now: the env's own
action modes are not changed (``tractor_gym/envs`` belongs to another floor and engineer).

- ``history``: the last ``history`` control steps of a few observation fields (default the
  lateral and heading error, the steering angle and command and the previous action) appended to
  the observation. Dead time, steering lag and rate limit show in how the steering angle follows
  the command; slip shows as a lateral error that persists while the steering is straight; a
  single observation shows neither.
- ``residual``: the policy adds a correction to a classical agent's command. On a steering
  agent (``mpc``, ``pp-dc``: :mod:`baselines.model_based`, the env's ``steering`` mode) the
  policy's action is one number in [-1, 1] added to the steering, the speed is the base's; on a
  pursuit agent (``adaptive-pp``, ``best-constant``, ``rpp``, ``paper``: the tuned agents of
  :mod:`baselines.agents`, the ``pursuit`` mode) it is two numbers added to the base's
  look-ahead and speed. The residual is ``residual_scale`` x the action, in the env's
  normalised action units; the base command is part of the policy's observation.
- ``estimates``: the state of an estimator appended (:class:`Estimates`): the Kalman filter's
  course offset (slip, :class:`tractor_gym.estimation.CourseFilter`, the filter of ``mpc``) and
  the steering chain's dead time, lag and rate limit identified from the sensed steering angle
  (:class:`tractor_gym.estimation.SteeringIdentifier`), from sensed data and the nominal data
  sheet only. Slip wanders over seconds (a 0.8 s frame stack cannot tell it from noise); a
  filter integrates it.
- ``smoothing``: exponential smoothing of the policy's action, ``a = s a_prev + (1 - s) u``.
- ``repeat``: each decision is held for ``repeat`` control steps (a lower decision rate).
- ``oscillation_penalty``: training reward only: ``- w max(0, -d_t d_{t-1})`` with ``d`` the
  change of the normalised steering command: it costs only when the command's rate reverses
  sign, i.e. at the onset of an oscillation, not steady steering.
- ``detour_weight``: training reward only: ``- w (e / 0.02 m)^2 ds / W`` per step inside the
  scenario's detour windows (``e`` the true lateral error, ``ds`` the step's progress, ``W`` the
  windows' total length): an episode inside the windows costs ``w (RMSE / 2 cm)^2``, the square
  of the leaderboard's ranking metric, which the env's own lateral term (mean ``|e|`` over the
  whole track) weighs little.

Screen a run on ``val`` against the classical agents::

    python -m baselines.learned screen runs/ppo-field/seed0 --indices 0-39
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from baselines.agents import Agent, make_agent

__all__ = [
    "HISTORY_FIELDS",
    "Interface",
    "InterfaceSpec",
    "InterfaceWrapper",
    "LearnedAgent",
    "residual_action_type",
    "residual_base",
    "screen",
    "wrap_env",
]

HISTORY_FIELDS: tuple[str, ...] = (
    "lateral_error",
    "heading_error",
    "steer",
    "steer_cmd",
    "last_action_0",
    "last_action_1",
)
STEERING_BASES = ("mpc", "pp-dc")
PURSUIT_BASES = ("adaptive-pp", "best-constant", "rpp", "paper")
RESIDUAL_BASES = STEERING_BASES + PURSUIT_BASES


def residual_base(name: str, params: Mapping[str, Any] | None = None) -> Agent:
    """The base agent of a residual: with ``params`` (what a run recorded at training) exactly
    that agent, else the agent as tuned now (``configs/agents/<name>.yaml``)."""
    if params is None:
        return make_agent(name)
    if name in STEERING_BASES:
        from baselines.model_based import make_model_based

        return make_model_based(name, **dict(params))
    from baselines.agents import build_builtin

    return build_builtin(name, dict(params))


def residual_action_type(base: str | None) -> str | None:
    """The env action mode a residual on ``base`` drives (None: no residual)."""
    if base is None:
        return None
    return "steering" if base in STEERING_BASES else "pursuit"


@dataclasses.dataclass(frozen=True)
class InterfaceSpec:
    """What a learned policy sees and commands on top of the env (see the module docstring)."""

    history: int = 0
    history_fields: tuple[str, ...] = HISTORY_FIELDS
    residual: str | None = None
    residual_scale: float = 0.1
    residual_params: Mapping[str, Any] | None = None  # the base's parameters (None: its tuned YAML)
    estimates: bool = False
    smoothing: float = 0.0
    repeat: int = 1
    oscillation_penalty: float = 0.0
    detour_weight: float = 0.0

    def __post_init__(self) -> None:
        if int(self.history) < 0:
            raise ValueError(f"interface.history must be >= 0, got {self.history!r}")
        if self.residual is not None and self.residual not in RESIDUAL_BASES:
            from tractor_gym.utils import did_you_mean

            raise ValueError(
                f"interface.residual {self.residual!r} is not a residual base"
                f"{did_you_mean(str(self.residual), RESIDUAL_BASES)}; valid: {RESIDUAL_BASES}"
            )
        if self.residual_params is not None and self.residual is None:
            raise ValueError("interface.residual_params needs interface.residual")
        if not 0.0 < float(self.residual_scale) <= 2.0:
            raise ValueError(f"interface.residual_scale must lie in (0, 2], got {self.residual_scale!r}")
        if not 0.0 <= float(self.smoothing) < 1.0:
            raise ValueError(f"interface.smoothing must lie in [0, 1), got {self.smoothing!r}")
        if int(self.repeat) < 1:
            raise ValueError(f"interface.repeat must be >= 1, got {self.repeat!r}")
        if not 0.0 <= float(self.detour_weight) <= 100.0:
            raise ValueError(f"interface.detour_weight must lie in [0, 100], got {self.detour_weight!r}")
        if float(self.oscillation_penalty) < 0:
            raise ValueError(
                f"interface.oscillation_penalty must be >= 0, got {self.oscillation_penalty!r}"
            )

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None) -> InterfaceSpec:
        """From a config's ``interface:`` mapping (None or {} = the env as it is)."""
        cfg = dict(cfg or {})
        names = [f.name for f in dataclasses.fields(cls)]
        for k in cfg:
            if k not in names:
                from tractor_gym.utils import did_you_mean

                raise ValueError(f"unknown interface key {k!r}{did_you_mean(k, names)}; valid: {names}")
        if "history_fields" in cfg:
            cfg["history_fields"] = tuple(cfg["history_fields"])
        if cfg.get("residual_params") is not None:
            cfg["residual_params"] = dict(cfg["residual_params"])
        return cls(**cfg)

    @property
    def trivial(self) -> bool:
        """True when the interface changes nothing (the env's own observation and action)."""
        return (
            self.history == 0
            and self.residual is None
            and not self.estimates
            and self.smoothing == 0.0
            and self.repeat == 1
            and self.oscillation_penalty == 0.0
            and self.detour_weight == 0.0
        )


class Estimates:
    """Slip and steering-chain estimates from sensed data (picklable): :meth:`reset` with the
    reset info, :meth:`step` with each step's info (``sensed_pose``, ``speed_mps``,
    ``steer_rad``, ``steer_cmd_rad``, ``t_s``); :meth:`features` = (course offset / 0.1 rad,
    dead time / 0.5 s, lag / 1 s, rate limit / 1 rad/s), clipped to [-1, 1]."""

    N = 4
    REIDENTIFY_STEPS = 10

    def reset(self, info: Mapping[str, Any]) -> None:
        from baselines.model_based import nominal_parameters
        from tractor_gym.estimation import CourseFilter, FilterParams, SteeringIdentifier

        model, fp = nominal_parameters(info)
        fp = FilterParams(
            walk_sigma_rad=fp.walk_sigma_rad,
            gnss_sigma_m=fp.gnss_sigma_m,
            gnss_tau_s=fp.gnss_tau_s,
            meas_sigma_m=0.004,
        )
        x, y, h = (float(v) for v in info["sensed_pose"])
        steer = float(info.get("steer_rad", 0.0))
        self.kf = CourseFilter(model.wheelbase_m, fp)
        self.kf.reset(x, y, h, float(info.get("speed_mps", info["nominal_speed_mps"])), steer)
        self.ident = SteeringIdentifier(
            (model.dead_time_s, model.steer_tau_s, model.steer_rate_max_rps),
            model.physics_dt_s,
            model.control_dt_s,
        )
        self.ident.reset(steer)
        self.chain = (model.dead_time_s, model.steer_tau_s, model.steer_rate_max_rps)
        self.t = 0.0
        self.k = 0

    def step(self, info: Mapping[str, Any]) -> None:
        t = float(info["t_s"])
        x, y, _ = (float(v) for v in info["sensed_pose"])
        steer = float(info["steer_rad"])
        self.kf.step(t - self.t, float(info["speed_mps"]), steer, x, y)
        self.t = t
        self.ident.push(float(info["steer_cmd_rad"]))
        self.ident.observe(steer)
        self.k += 1
        if self.k % self.REIDENTIFY_STEPS == 0:
            self.chain = self.ident.best()

    def features(self) -> np.ndarray:
        d, tau, rate = self.chain
        f = np.array([self.kf.course_offset_rad / 0.1, d / 0.5, tau / 1.0, rate / 1.0])
        return np.clip(f, -1.0, 1.0).astype(np.float32)


class Interface:
    """The runtime of one :class:`InterfaceSpec` for one env (picklable).

    Call order per episode: ``reset(obs, info)`` -> policy obs; then per control step
    ``decides()`` (whether the policy acts now), ``env_action(u)`` (the env's action from the
    policy's held action ``u``), the env step, ``observe(obs, info, done)`` -> policy obs.
    ``info`` is what an agent may see (``baselines.evaluate.agent_info``)."""

    def __init__(self, spec: InterfaceSpec, obs_names: Sequence[str]):
        self.spec = spec
        names = list(obs_names)
        missing = [f for f in spec.history_fields if f not in names]
        if missing:
            raise ValueError(f"interface.history_fields {missing} are not observation fields")
        self._hist_idx = np.array([names.index(f) for f in spec.history_fields], dtype=int)
        self._steer_cmd_idx = names.index("steer_cmd")
        self.base: Agent | None = None
        if spec.residual is not None:
            self.base = residual_base(spec.residual, spec.residual_params)
        self._n_base = 0 if spec.residual is None else (
            1 if residual_action_type(spec.residual) == "steering" else 2
        )
        self._n_obs = len(names)
        self.est = Estimates() if spec.estimates else None

    # ---------------------------------------------------------------------------- spaces
    def observation_space(self, space: gym.spaces.Box) -> gym.spaces.Box:
        low, high = [space.low], [space.high]
        if self.spec.history:
            low += [np.tile(space.low[self._hist_idx], self.spec.history)]
            high += [np.tile(space.high[self._hist_idx], self.spec.history)]
        if self.est is not None:
            low += [-np.ones(Estimates.N, np.float32)]
            high += [np.ones(Estimates.N, np.float32)]
        if self.base is not None:
            low += [-np.ones(self._n_base, np.float32)]
            high += [np.ones(self._n_base, np.float32)]
        return gym.spaces.Box(np.concatenate(low), np.concatenate(high), dtype=np.float32)

    def action_space(self, space: gym.spaces.Box) -> gym.spaces.Box:
        if self.base is not None:
            return gym.spaces.Box(-1.0, 1.0, (self._n_base,), dtype=np.float32)
        return space

    # --------------------------------------------------------------------------- episode
    def reset(self, obs: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        obs = np.asarray(obs, np.float32)
        self._hist = np.tile(obs[self._hist_idx], (max(self.spec.history, 1), 1))
        self._k = 0
        self._a: np.ndarray | None = None
        self._u: np.ndarray | None = None
        self._d_prev = 0.0
        self._cmd_prev = float(obs[self._steer_cmd_idx])
        if self.est is not None:
            self.est.reset(info)
        if self.base is not None:
            self.base.reset(dict(info))
            self._base_action = np.asarray(self.base.act(obs, dict(info)), np.float32)
        return self._policy_obs(obs)

    @property
    def base_action(self) -> np.ndarray | None:
        """The residual base's action for the current control step (None: no residual)."""
        return None if self.base is None else self._base_action.copy()

    def decides(self) -> bool:
        return self._k % self.spec.repeat == 0

    def env_action(self, u: np.ndarray) -> np.ndarray:
        """The env's action for this control step from the policy's action ``u`` (held over
        ``repeat`` steps by the caller)."""
        u = np.clip(np.asarray(u, np.float32).reshape(-1), -1.0, 1.0)
        s = self.spec.smoothing
        a = u if (self._a is None or s == 0.0) else s * self._a + (1.0 - s) * u
        self._a = a
        self._k += 1
        if self.base is None:
            return a.astype(np.float32)
        act = self._base_action.copy()
        n = self._n_base
        act[:n] = np.clip(act[:n] + self.spec.residual_scale * a[:n], -1.0, 1.0)
        return act

    def observe(self, obs: np.ndarray, info: Mapping[str, Any], done: bool = False) -> np.ndarray:
        obs = np.asarray(obs, np.float32)
        if self.spec.history:
            self._hist = np.roll(self._hist, -1, axis=0)
            self._hist[-1] = self._last_obs[self._hist_idx]
        if self.est is not None and not done:
            self.est.step(info)
        if self.base is not None and not done:
            self._base_action = np.asarray(self.base.act(obs, dict(info)), np.float32)
        return self._policy_obs(obs)

    def penalty(self, obs: np.ndarray) -> float:
        """The oscillation-onset penalty of the step that led to ``obs`` (training only)."""
        cmd = float(obs[self._steer_cmd_idx])
        d = cmd - self._cmd_prev
        self._cmd_prev = cmd
        p = self.spec.oscillation_penalty * max(0.0, -d * self._d_prev)
        self._d_prev = d
        return p

    def _policy_obs(self, obs: np.ndarray) -> np.ndarray:
        self._last_obs = obs
        parts = [obs]
        if self.spec.history:
            parts.append(self._hist[-self.spec.history :].reshape(-1))
        if self.est is not None:
            parts.append(self.est.features())
        if self.base is not None:
            parts.append(self._base_action[: self._n_base])
        return np.concatenate(parts).astype(np.float32)


def _obs_names(env: Any) -> list[str]:
    from tractor_gym.envs.observation import observation_fields

    cfg = env.unwrapped.config["observation"]
    return observation_fields(cfg)[0]


class InterfaceWrapper(gym.Wrapper):
    """TractorAvoid-v0 seen through an :class:`InterfaceSpec` (training). One policy step is
    ``repeat`` control steps; the reward is their sum minus the oscillation penalty. The info is
    the env's (an agent-visible copy goes to the residual's base agent)."""

    def __init__(self, env: gym.Env, spec: InterfaceSpec | Mapping[str, Any]):
        super().__init__(env)
        self.interface_spec = spec if isinstance(spec, InterfaceSpec) else InterfaceSpec.from_config(spec)
        self.iface = Interface(self.interface_spec, _obs_names(env))
        self.observation_space = self.iface.observation_space(env.observation_space)
        self.action_space = self.iface.action_space(env.action_space)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        from baselines.evaluate import agent_info

        obs, info = self.env.reset(seed=seed, options=options)
        base = self.iface.base or Agent()
        env = self.env.unwrapped
        self._length_m = float(env.reference["s"][-1])
        self._windows = tuple(env.detour_windows)
        self._window_m = sum(b - a for a, b in self._windows)
        self._s_m = 0.0
        return self.iface.reset(obs, agent_info(info, base, self.env)), info

    def detour_cost(self, info: Mapping[str, Any]) -> float:
        """The detour-window term of one step (``detour_weight``, training only)."""
        s = float(info["progress"]) * self._length_m
        ds, self._s_m = s - self._s_m, s
        w = self.interface_spec.detour_weight
        if w == 0.0 or self._window_m <= 0.0 or not any(a <= s <= b for a, b in self._windows):
            return 0.0
        e = float(info["true_lateral_error"]) / 0.02
        return w * e * e * max(ds, 0.0) / self._window_m

    def step(self, action):
        from baselines.evaluate import strip_info

        total = 0.0
        for _ in range(self.interface_spec.repeat):
            obs, r, terminated, truncated, info = self.env.step(self.iface.env_action(action))
            total += float(r) - self.iface.penalty(obs) - self.detour_cost(info)
            done = terminated or truncated
            pobs = self.iface.observe(obs, strip_info(info), done)
            if done:
                break
        return pobs, total, terminated, truncated, info


def wrap_env(env: gym.Env, spec: Mapping[str, Any] | None) -> gym.Env:
    """``env`` through the interface ``spec`` (unchanged when it is trivial)."""
    s = InterfaceSpec.from_config(spec)
    return env if s.trivial else InterfaceWrapper(env, s)


class LearnedAgent(Agent):
    """A trained run directory (safe format, :mod:`baselines.sb3_io`) with its ``interface:``
    (read from ``config.yaml``) as a leaderboard agent: the evaluator's per-step ``act`` calls
    run the same :class:`Interface` as training did."""

    def __init__(self, path: str | Path, name: str | None = None, member: str = ""):
        from baselines import sb3_io

        self.path = Path(path)
        if not sb3_io.is_safe_dir(self.path):
            raise ValueError(f"learned agent: no agent.json + policy.npz in {self.path}")
        cfg = yaml.safe_load((self.path / "config.yaml").read_text()) or {}
        hp = cfg.get("hyperparams") or {}
        self.spec = InterfaceSpec.from_config(hp.get("interface"))
        self.env_config = {k: v for k, v in (hp.get("env_config") or {}).items() if k != "split"}
        if self.spec.residual is not None:
            self.env_config["action_type"] = residual_action_type(self.spec.residual)
        self.uses_map = self.spec.residual is not None and bool(
            getattr(residual_base(self.spec.residual, self.spec.residual_params), "uses_map", False)
        )
        self.algo = str(hp.get("algo", "ppo")).upper()
        self.name = name or f"learned:{self.path.name}"
        self.member = member
        self.version = sb3_io.fingerprint(self.path)
        self._model: Any = None
        self._iface: Interface | None = None

    def reset(self, info: dict) -> None:
        import torch

        from baselines import sb3_io

        if self._model is None:
            torch.set_num_threads(1)
            self._model = sb3_io.load_predictor(self.path, self.algo)
        self._reset_info = info
        self._iface = None

    @property
    def interface(self) -> Interface | None:
        """The episode's :class:`Interface` (None before the first ``act``)."""
        return self._iface

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        if self._iface is None:  # the first step: obs and info are the reset's
            self._iface = Interface(self.spec, self._names)
            pobs = self._iface.reset(obs, self._reset_info)
        else:
            pobs = self._iface.observe(obs, info)
        if self._iface.decides():
            self._u = self._model.predict(pobs)
        return self._iface.env_action(self._u)

    @property
    def _names(self) -> list[str]:
        from tractor_gym.envs.observation import OBSERVATION_FIELDS, observation_fields

        obs_cfg = self.env_config.get("observation")
        if not obs_cfg:
            return list(OBSERVATION_FIELDS)
        from tractor_gym.envs.config import default_config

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


# ----------------------------------------------------------------------------------- screen
def _summary(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    from baselines.stats import iqm

    m = [r["metrics"] for r in records]
    det = [float(x["detour_lateral_rmse_cm"]) for x in m]
    return {
        "n": len(m),
        "detour_rmse_iqm_cm": round(iqm([v for v in det if np.isfinite(v)]), 3),
        "collisions": int(sum(bool(x["collision"]) for x in m)),
        "successes": int(sum(bool(x["success"]) for x in m)),
        "speed_over_nominal": round(
            float(np.mean([x["mean_speed_mps"] / x["nominal_speed_mps"] for x in m])), 4
        ),
    }


def screen(
    agents: Mapping[str, Agent | str], indices: Sequence[int], split: str = "val", jobs: int = 1
) -> dict[str, dict[str, Any]]:
    """Evaluate ``agents`` (label -> agent or spec) on ``indices`` of ``split`` under the env's
    default (field) conditions; per label the IQM of the detour-window lateral RMSE, collisions,
    successes, mean speed / nominal, and the per-scenario RMSE (for paired comparisons)."""
    from baselines.evaluate import evaluate

    out = {}
    for label, ag in agents.items():
        recs = evaluate(ag, split=split, indices=indices, realism="field", jobs=jobs, progress=False)
        s = _summary(recs)
        s["per_scenario_cm"] = [
            round(float(r["metrics"]["detour_lateral_rmse_cm"]), 3) for r in recs
        ]
        out[label] = s
    return out


def compare(reference: str, others: Sequence[str]) -> dict[str, Any]:
    """Paired bootstrap of the detour-RMSE IQM difference (other minus reference, cm) over the
    same scenarios, from ``screen --out`` files; each argument is ``LABEL@FILE``."""
    from baselines.stats import paired_bootstrap_diff

    def load(spec: str) -> dict[str, Any]:
        label, _, path = spec.partition("@")
        data = json.loads(Path(path).read_text())
        if label not in data:
            raise ValueError(f"{path} has no agent {label!r} (has {sorted(data)})")
        return data[label]

    ref = load(reference)
    out = {}
    for spec in others:
        o = load(spec)
        d = paired_bootstrap_diff(o["per_scenario_cm"], ref["per_scenario_cm"], stat="iqm")
        out[spec] = {
            "iqm_cm": o["detour_rmse_iqm_cm"],
            "reference_iqm_cm": ref["detour_rmse_iqm_cm"],
            "diff_cm": round(float(d["diff"]), 3),
            "ci95": [round(float(x), 3) for x in d["ci95"]],
            "ratio": round(o["detour_rmse_iqm_cm"] / ref["detour_rmse_iqm_cm"], 3),
            "collisions": [o["collisions"], ref["collisions"]],
            "successes": [o["successes"], ref["successes"]],
        }
    return out


def _agent_from(spec: str) -> Agent:
    from baselines.agents import ConstantPursuitAgent, make_agent

    if spec.startswith("constant:"):  # constant:L_wb,v_ratio
        lw, vr = (float(x) for x in spec.split(":", 1)[1].split(","))
        return ConstantPursuitAgent(lw, vr, name=f"constant-{lw:g}L-{vr:g}v")
    if Path(spec).is_dir():
        return LearnedAgent(spec)
    return make_agent(spec)


def main(argv: Sequence[str] | None = None) -> int:
    from baselines.train_ppo import parse_seeds

    p = argparse.ArgumentParser(prog="python -m baselines.learned")
    sub = p.add_subparsers(dest="cmd", required=True)
    sc = sub.add_parser("screen", help="evaluate run dirs / agents on val under field conditions")
    sc.add_argument("agents", nargs="+", help="run dirs, agent names or constant:L_wb,v_ratio")
    sc.add_argument("--indices", default="0-39")
    sc.add_argument("--split", default="val")
    sc.add_argument("--jobs", type=int, default=1)
    sc.add_argument("--out", help="write the summary JSON here")
    cp = sub.add_parser(
        "compare", help="paired IQM difference of screen results (JSON files from screen --out)"
    )
    cp.add_argument("reference", help="LABEL@FILE of the reference agent")
    cp.add_argument("others", nargs="+", help="LABEL@FILE of each agent to compare")
    args = p.parse_args(argv)
    if args.cmd == "compare":
        print(json.dumps(compare(args.reference, args.others), indent=1))
        return 0
    try:
        res = screen(
            {a: _agent_from(a) for a in args.agents},
            parse_seeds(args.indices),
            args.split,
            args.jobs,
        )
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for label, s in res.items():
        print(json.dumps({"agent": label, **{k: v for k, v in s.items() if k != "per_scenario_cm"}}))
    if args.out:
        from tractor_gym.utils import atomic_write_text

        atomic_write_text(Path(args.out), json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

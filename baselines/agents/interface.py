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
  agent (``mpc``, ``pp-dc``: :mod:`baselines.agents.model_based`, the env's ``steering`` mode) the
  policy's action is one number in [-1, 1] added to the steering, the speed is the base's; on a
  pursuit agent (``adaptive-pp``, ``best-constant``, ``rpp``, ``paper``: the tuned agents of
  :mod:`baselines.agents.pursuit`; ``chain-pp``: the look-ahead regressed on the identified
  steering chain, :mod:`baselines.agents.chain`, with its own :class:`Estimates`; the
  ``pursuit`` mode) it is two numbers added to the base's look-ahead and speed. The residual is ``residual_scale`` x the action, in the env's
  normalised action units; the base command is part of the policy's observation.
  ``residual_lookahead: lengthen``: a pursuit residual may only lengthen the base's look-ahead.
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
- ``truth``: the true conditions (``all`` or a list of :data:`TRUTH_FIELDS`: slip, dead time,
  lag, rate limit, GNSS noise), each normalised over its stated field range
  (``tractor_gym.conditions.DISTRIBUTIONS``: ``2 (v - low) / (high - low) - 1``, the signed slip
  bias over ``[-high, high]``; a value outside the range maps outside [-1, 1], never clipped),
  read from the env's info (``true_<name>``). ``truth_input`` says who sees them: ``actor``
  (appended to the policy's observation: a privileged bound, ``ppo-truth``, which the evaluator
  must feed the truth and never ranks) or ``critic`` (asymmetric actor-critic: the observation
  is a Dict ``{"actor": what every agent sees, "critic": the true conditions}``, the actor reads
  only ``"actor"``; evaluation builds the ``"actor"`` part alone, ``actor_only``).
- ``paired_baseline`` (training reward only; a pursuit residual): the reward relative to the
  base rule driven alone (a zero residual) on the same scenario with the same noise draw (a
  paired replay, :class:`BaseReplay`): step ``t`` earns ``r_t - b_t`` and the last step also
  ``- sum(b_{t'>T})``, so an episode's return is ``R - R_base``: what the policy adds over its
  base on that scenario, without the spread between scenarios. ``b`` is independent of the
  policy's actions, so the policy gradient stays unbiased.

It lives below both of its users, training (:mod:`baselines.training`) and the learned agents
(:mod:`baselines.agents.learned`). The spec and the per-step formulas live one floor below, in
:mod:`baselines.agents.interface_spec` (re-exported here). Imports: :mod:`baselines.agents.base`,
:mod:`~baselines.agents.interface_spec`, :mod:`~baselines.agents.pursuit`,
:mod:`~baselines.agents.model_based`, :mod:`~baselines.agents.chain` (the residual bases) and
``tractor_gym``.

Screen a run on ``val`` against the classical agents (:mod:`baselines.training.screen`)::

    python -m baselines.learned screen runs/ppo-field/seed0 --indices 0-39
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.agents.base import Agent, agent_info, load_agent_params, strip_info
from baselines.agents.chain import (
    CHAIN_AGENTS,
    CHAIN_FEATURES,
    ChainPursuitAgent,
    build_chain,
    lookahead_wb,
)
from baselines.agents.interface_spec import (
    HISTORY_FIELDS,
    NO_WINDOW,
    STEERING_BASES,
    TRUTH_FIELDS,
    Estimates,
    InterfaceSpec,
    detour_costs,
    env_actions,
    observation_dict,
    oscillation_penalties,
    paired_rewards,
    policy_observations,
    push_history,
    residual_action_type,
    truth_features,
    truth_values,
)
from baselines.agents.model_based import make_model_based
from baselines.agents.pursuit import PURSUIT_DEFAULTS, adaptive_lookahead_m, build_builtin
from tractor_gym.envs.actions import to_unit
from tractor_gym.envs.observation import observation_fields
from tractor_gym.utils import info_row

__all__ = [
    "BATCHED_BASES",
    "HISTORY_FIELDS",
    "TRUTH_FIELDS",
    "BaseReplay",
    "Interface",
    "InterfaceSpec",
    "InterfaceVectorEnv",
    "InterfaceWrapper",
    "batch_unsupported",
    "detour_costs",
    "env_actions",
    "observation_dict",
    "oscillation_penalties",
    "paired_rewards",
    "policy_observations",
    "push_history",
    "residual_action_type",
    "residual_base",
    "truth_features",
    "truth_values",
    "wrap_env",
]

_ONE_ROW = np.ones(1, bool)  # the scalar path's has_prev: its a_prev is None until it has one


def residual_base(name: str, params: Mapping[str, Any] | None = None) -> Agent:
    """The base agent of a residual: with ``params`` (what a run recorded at training) exactly
    that agent, else the agent as tuned now (``configs/agents/<name>.yaml``)."""
    if name in STEERING_BASES:
        return make_model_based(name, **dict(params or {}))
    if name in CHAIN_AGENTS:  # chain-pp: the fitted configs/agents/chain-pp.yaml unless recorded
        return build_chain(name, None if params is None else dict(params))
    if params is None:  # as make_agent(name) builds it: the tuned YAML over the defaults
        params = load_agent_params(name, PURSUIT_DEFAULTS[name])
    return build_builtin(name, dict(params))



class Interface:
    """The runtime of one :class:`InterfaceSpec` for one env (picklable).

    Call order per episode: ``reset(obs, info)`` -> policy obs; then per control step
    ``decides()`` (whether the policy acts now), ``env_action(u)`` (the env's action from the
    policy's held action ``u``), the env step, ``observe(obs, info, done)`` -> policy obs.
    ``info`` is what an agent may see (``baselines.agents.base.agent_info``)."""

    def __init__(
        self,
        spec: InterfaceSpec,
        obs_names: Sequence[str],
        actor_only: bool = False,
        read_truth: bool = True,
    ):
        self.spec = spec
        #: build the actor's observation only (an asymmetric interface at evaluation: no truth read)
        self.actor_only = bool(actor_only)
        #: False: never read the truth; a privileged spec's truth columns hold zeros, for the
        #: caller to fill with an estimate (a deployed student, baselines.agents.learned)
        self.read_truth = bool(read_truth)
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
        self._truth = np.zeros((1, len(spec.truth)), np.float32)

    # ---------------------------------------------------------------------------- spaces
    def observation_space(self, space: gym.spaces.Box) -> gym.spaces.Box | gym.spaces.Dict:
        """The policy's observation space: a Box, or for an asymmetric interface (not
        ``actor_only``) a Dict of the actor's Box and the critic's (the truth, unbounded: a value
        outside its field range maps outside [-1, 1])."""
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
        k = len(self.spec.truth)
        if self.spec.privileged:
            low += [np.full(k, -np.inf, np.float32)]
            high += [np.full(k, np.inf, np.float32)]
        actor = gym.spaces.Box(np.concatenate(low), np.concatenate(high), dtype=np.float32)
        if self.spec.asymmetric and not self.actor_only:
            critic = gym.spaces.Box(-np.inf, np.inf, (k,), dtype=np.float32)
            return gym.spaces.Dict({"actor": actor, "critic": critic})
        return actor

    def action_space(self, space: gym.spaces.Box) -> gym.spaces.Box:
        if self.base is not None:
            return gym.spaces.Box(-1.0, 1.0, (self._n_base,), dtype=np.float32)
        return space

    # --------------------------------------------------------------------------- episode
    def reset(
        self, obs: np.ndarray, info: Mapping[str, Any], truth_info: Mapping[str, Any] | None = None
    ) -> np.ndarray | dict[str, np.ndarray]:
        """The episode's first policy observation. ``truth_info`` (default ``info``): where an
        interface with ``truth`` reads the true conditions (training: the env's own info)."""
        obs = np.asarray(obs, np.float32)
        if self.spec.truth and self.read_truth and not (self.spec.asymmetric and self.actor_only):
            vals = truth_values(info if truth_info is None else truth_info, self.spec.truth)
            self._truth = truth_features(vals[None], self.spec.truth)
        # one row of the batched state (the functions above): history (1, H, F), the previous
        # smoothed action (1, A), the previous steering command and its change (1,) float64
        self._hist = np.tile(obs[self._hist_idx], (1, max(self.spec.history, 1), 1))
        self._k = 0
        self._a: np.ndarray | None = None
        self._u: np.ndarray | None = None
        self._d_prev = np.zeros(1)
        self._cmd_prev = np.array([float(obs[self._steer_cmd_idx])])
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
        base = None if self.base is None else self._base_action[None]
        self._a, act = env_actions(self.spec, u, self._a, _ONE_ROW, base, self._n_base)
        self._k += 1
        return act[0]

    def observe(
        self, obs: np.ndarray, info: Mapping[str, Any], done: bool = False
    ) -> np.ndarray | dict[str, np.ndarray]:
        obs = np.asarray(obs, np.float32)
        if self.spec.history:
            self._hist = push_history(self._hist, self._last_obs, self._hist_idx)
        if self.est is not None and not done:
            self.est.step(info)
        if self.base is not None and not done:
            self._base_action = np.asarray(self.base.act(obs, dict(info)), np.float32)
        return self._policy_obs(obs)

    def penalty(self, obs: np.ndarray) -> float:
        """The oscillation-onset penalty of the step that led to ``obs`` (training only)."""
        cmd = np.array([float(obs[self._steer_cmd_idx])])
        p, self._d_prev = oscillation_penalties(
            self.spec.oscillation_penalty, cmd, self._cmd_prev, self._d_prev
        )
        self._cmd_prev = cmd
        return float(p[0])

    def _policy_obs(self, obs: np.ndarray) -> np.ndarray | dict[str, np.ndarray]:
        self._last_obs = obs[None]
        extras = []
        if self.est is not None:
            extras.append(self.est.features()[None])
        if self.base is not None:
            extras.append(self._base_action[None, : self._n_base])
        if self.spec.privileged:
            extras.append(self._truth)
        flat = policy_observations(self._last_obs, self._hist, self.spec.history, extras)
        out = observation_dict(self.spec, flat, self._truth, self.actor_only)
        return {k: v[0] for k, v in out.items()} if isinstance(out, dict) else out[0]


def _obs_names(env: Any) -> list[str]:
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
        self._replay: BaseReplay | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        base = self.iface.base or Agent()
        env = self.env.unwrapped
        wins = tuple(env.detour_windows)
        # one row of InterfaceVectorEnv's detour state (detour_costs)
        self._length_m = np.array([float(env.reference["s"][-1])])
        self._windows = np.array(wins, dtype=np.float64).reshape(1, -1, 2)
        self._window_m = np.array([sum(b - a for a, b in wins)], dtype=np.float64)
        self._s_m = np.zeros(1)
        if self.interface_spec.paired_baseline:  # one row of InterfaceVectorEnv's paired state
            if self._replay is None:
                self._replay = BaseReplay(type(env), env.config, self.interface_spec)
            self._base_cum = [self._replay.rewards(info)]
            self._t = np.zeros(1, np.int64)
        return self.iface.reset(obs, agent_info(info, base, self.env), truth_info=info), info

    def detour_cost(self, info: Mapping[str, Any]) -> float:
        """The detour-window term of one step (``detour_weight``, training only)."""
        cost, self._s_m = detour_costs(
            self.interface_spec.detour_weight,
            np.array([float(info["progress"])]),
            self._length_m,
            self._s_m,
            np.array([float(info["true_lateral_error"])]),
            self._windows,
            self._window_m,
        )
        return float(cost[0])

    def step(self, action):
        s = self.interface_spec
        total = 0.0
        for _ in range(s.repeat):
            obs, r, terminated, truncated, info = self.env.step(self.iface.env_action(action))
            # as InterfaceVectorEnv.step: a term with weight 0 is skipped (x - 0.0 is x)
            pen = self.iface.penalty(obs) if s.oscillation_penalty else 0.0
            step_r = float(r) - pen - (self.detour_cost(info) if s.detour_weight else 0.0)
            done = terminated or truncated
            if s.paired_baseline:
                step_r = float(paired_rewards(np.array([step_r]), self._base_cum, self._t, np.array([done]))[0])
                self._t += 1
            total += step_r
            pobs = self.iface.observe(obs, strip_info(info), done)
            if done:
                break
        return pobs, total, terminated, truncated, info


def wrap_env(env: gym.Env, spec: Mapping[str, Any] | None) -> gym.Env:
    """``env`` through the interface ``spec`` (unchanged when it is trivial)."""
    s = InterfaceSpec.from_config(spec)
    return env if s.trivial else InterfaceWrapper(env, s)


class BaseReplay:
    """The paired replay of ``paired_baseline``: the residual base driving alone (a zero
    residual, through the same interface without the pairing) on the scenario a training episode
    drives, with the same noise draw (the env's noise stream is a function of the scenario's
    split and index): its per-step training rewards (the env's reward less the interface's
    training-only terms), for :func:`paired_rewards`. One scalar env of ``env_cls`` (the
    training env's class) and ``config`` (its config), episodes cached by (split, index)
    (``cache_size``)."""

    def __init__(
        self, env_cls: type, config: Mapping[str, Any], spec: InterfaceSpec, cache_size: int = 4096
    ):
        self.env_cls = env_cls
        self.config = dict(config)
        # the policy's inputs do not change a zero residual's rewards: no estimates to run
        self.spec = dataclasses.replace(
            spec, paired_baseline=False, truth=(), truth_input="actor", estimates=False
        )
        self.cache_size = int(cache_size)
        self._env: InterfaceWrapper | None = None
        self._cache: dict[tuple[str, int], np.ndarray] = {}

    def rewards(self, info: Mapping[str, Any]) -> np.ndarray:
        """(2, T + 1): the base's training rewards ``b`` on the scenario of reset ``info`` (its
        ``split`` and ``index``), padded with a 0, and their tail sums (:func:`paired_rewards`)."""
        split, index = str(info.get("split", "")), int(info.get("index", -1))
        if not split or index < 0:
            raise ValueError(
                "interface.paired_baseline replays generated scenarios (split/index); "
                f"this episode has split {split!r}, index {index}"
            )
        key = (split, index)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        if self._env is None:
            self._env = InterfaceWrapper(self.env_cls(config=self.config), self.spec)
        env = self._env
        env.reset(options={"split": split, "index": index})
        zero = np.zeros(env.action_space.shape, np.float32)
        rewards = []
        done = False
        while not done:
            _obs, r, terminated, truncated, _info = env.step(zero)
            rewards.append(float(r))
            done = terminated or truncated
        b = np.array([*rewards, 0.0])
        out = np.stack([b, np.cumsum(b[::-1])[::-1]])
        if len(self._cache) >= self.cache_size:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = out
        return out


# ------------------------------------------------------------------------- batched interface
#: residual bases :class:`InterfaceVectorEnv` runs (the per-step rule on arrays; ``chain-pp``:
#: one :class:`Estimates` with a row per sub-env stepped on the step's info columns, then the
#: rule on the rows' chains); the
#: others (``rpp``: a path search per step; ``mpc`` / ``pp-dc``: an OSQP solve or a filter per
#: step) train on the scalar path (``batch_unsupported``)
BATCHED_BASES = ("adaptive-pp", "best-constant", "paper", "chain-pp")


def batch_unsupported(spec: InterfaceSpec | Mapping[str, Any] | None) -> str | None:
    """Why ``spec`` cannot run batched over N sub-envs (:class:`InterfaceVectorEnv`), or None
    when it can. Not batched: a residual on ``mpc`` / ``pp-dc`` / ``rpp`` (per sub-env solvers
    and searches) and ``repeat`` > 1 (sub-envs would end inside a held decision at different
    control steps). ``estimates`` runs batched: one :class:`Estimates` with a row per sub-env,
    stepped on the step's info columns."""
    s = spec if isinstance(spec, InterfaceSpec) else InterfaceSpec.from_config(spec)
    if s.residual is not None and s.residual not in BATCHED_BASES:
        return f"interface.residual {s.residual!r} runs per sub-env (batched: {BATCHED_BASES})"
    if s.repeat != 1:
        return f"interface.repeat {s.repeat} > 1 holds decisions across sub-env episode ends"
    return None


class _BatchedBase:
    """A pursuit residual base (:data:`BATCHED_BASES`) for N sub-envs: each sub-env's agent is
    reset as the scalar interface resets it (its first action from its own ``act``), then every
    step's action comes from the same rule on arrays (adaptive-pp:
    :func:`~baselines.agents.pursuit.adaptive_lookahead_m`; chain-pp:
    :func:`~baselines.agents.chain.lookahead_wb` of each row's identified chain, the rows'
    :class:`Estimates` stepped once for all by the vector env; both through
    :func:`~tractor_gym.envs.actions.to_unit`), or keeps its reset action (the constant bases)."""

    def __init__(self, spec: InterfaceSpec, n: int):
        self.agents = [residual_base(spec.residual, spec.residual_params) for _ in range(n)]
        self.adaptive = spec.residual == "adaptive-pp"
        #: chain-pp: the look-ahead of each row's chain (:meth:`act`'s ``chains``)
        self.chain = all(type(a) is ChainPursuitAgent for a in self.agents)  # not its truth twin
        # per sub-env: look-ahead bounds (m), target speed (m/s), the action ranges
        self.lo_m, self.hi_m, self.speed_mps = np.zeros(n), np.zeros(n), np.zeros(n)
        self.ranges = np.zeros((n, 4))  # first_low, first_high, speed_low, speed_high
        self.t_la_s = np.array([getattr(a, "t_la_s", 0.0) for a in self.agents])
        # chain-pp, per sub-env: its rule (intercept, coef, bounds in wheelbases), wheelbase, speed
        self.intercept, self.coef = np.zeros(n), np.zeros((n, len(CHAIN_FEATURES)))
        self.l_lo_wb, self.l_hi_wb = np.zeros(n), np.zeros(n)
        self.wheelbase_m, self.nominal_mps = np.zeros(n), np.zeros(n)

    def reset_row(self, k: int, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        agent = self.agents[k]
        agent.reset(dict(info))
        if self.adaptive:
            wb = agent.wheelbase
            self.lo_m[k], self.hi_m[k] = agent.l_min_wb * wb, agent.l_max_wb * wb
            self.speed_mps[k] = agent.speed_ratio * agent.nominal
        if self.chain:
            rule = agent.active_rule
            self.intercept[k], self.coef[k] = rule.intercept, rule.coef
            self.l_lo_wb[k], self.l_hi_wb[k] = rule.l_min_wb, rule.l_max_wb
            self.wheelbase_m[k], self.nominal_mps[k] = agent.wheelbase_m, agent.nominal_speed_mps
            self.speed_mps[k] = agent.speed_ratio * agent.nominal_speed_mps
        if self.adaptive or self.chain:
            c = agent.codec
            self.ranges[k] = (c.first_low, c.first_high, c.speed_low_mps, c.speed_high_mps)
        return np.asarray(agent.act(obs, dict(info)), np.float32)

    def act(self, prev: np.ndarray, speed_mps: np.ndarray, rows: np.ndarray,
            chains: np.ndarray | None = None) -> None:
        """``prev[rows]`` <- the base action at the sensed speeds ``speed_mps`` (N,); chain-pp
        reads ``chains`` (N, 3), each sub-env's identified (dead time s, lag s, rate limit
        rad/s) after this step (what the scalar interface's base identifies from the step)."""
        if not (self.adaptive or self.chain) or not rows.any():
            return
        r = self.ranges[rows]
        if self.chain:
            if chains is None:
                raise ValueError("a chain-pp base needs each sub-env's identified chain of the step")
            x = np.concatenate([chains[rows], self.nominal_mps[rows, None]], axis=1)
            wb = lookahead_wb(self.intercept[rows], self.coef[rows], x, self.l_lo_wb[rows],
                              self.l_hi_wb[rows])
            ld = wb * self.wheelbase_m[rows]
        else:
            ld = adaptive_lookahead_m(speed_mps[rows], self.t_la_s[rows], self.lo_m[rows], self.hi_m[rows])
        a = np.stack(
            [to_unit(ld, r[:, 0], r[:, 1]), to_unit(self.speed_mps[rows], r[:, 2], r[:, 3])], axis=-1
        )
        prev[rows] = np.clip(a.astype(np.float32), -1.0, 1.0)


class InterfaceVectorEnv(gym.vector.VectorWrapper):
    """A same-step TractorAvoid-v0 vector env (``gym.make_vec(..., autoreset_mode="same_step")``)
    seen through an :class:`InterfaceSpec`, every sub-env as :class:`InterfaceWrapper` sees its
    scalar env: the same policy observations, env actions and rewards (tests/test_interface_vec.py),
    with the per-step work (history, smoothing, residual, oscillation and detour terms) done on
    (N, ...) arrays by the functions the scalar path calls on one row (:func:`env_actions`,
    :func:`oscillation_penalties`, :func:`detour_costs`, :func:`push_history`,
    :func:`policy_observations`). Resets (the base agent's reset, the detour windows) run per sub-env.

    A finished sub-env's policy observation goes to ``info["final_obs"]`` (what
    :class:`baselines.training.sb3_vecenv.Sb3VecEnv` hands SB3 as ``terminal_observation``); the
    returned observation is its next episode's first. ``info["final_info"]["env_return"]``: the
    finished episode's sum of the env's own rewards (before the interface's training-only
    terms; what SB3's ``Monitor`` inside the scalar wrapper records). Specs that :func:`batch_unsupported`
    rejects raise a ValueError (train them on the scalar path)."""

    def __init__(self, env: gym.vector.VectorEnv, spec: InterfaceSpec | Mapping[str, Any]):
        super().__init__(env)
        self.interface_spec = s = spec if isinstance(spec, InterfaceSpec) else InterfaceSpec.from_config(spec)
        why = batch_unsupported(s)
        if why is not None:
            raise ValueError(f"InterfaceVectorEnv: {why}; use the scalar InterfaceWrapper")
        mode = env.metadata.get("autoreset_mode")
        if mode != gym.vector.AutoresetMode.SAME_STEP:
            raise ValueError(f"InterfaceVectorEnv needs autoreset_mode SAME_STEP, got {mode!r}")
        self.subenvs = env.unwrapped.envs  # the scalar cores (reference, detour windows)
        names = list(env.unwrapped.observation_fields)
        one = Interface(s, names)  # the spaces and the field indices, as the scalar interface's
        self._hist_idx, self._steer_cmd_idx, self._n_base = one._hist_idx, one._steer_cmd_idx, one._n_base
        self.single_observation_space = one.observation_space(env.single_observation_space)
        self.single_action_space = one.action_space(env.single_action_space)
        n = self.num_envs
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, n)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, n)
        self.base = _BatchedBase(s, n) if s.residual is not None else None
        #: ``estimates`` or a chain-pp base: one estimator for all sub-envs (a row each), the
        #: features the policy sees (N, Estimates.N) and the chain the base's rule reads
        self._est = self.interface_spec.estimates
        chain_base = self.base is not None and self.base.chain
        self._bank = Estimates(n, course=self._est) if (self._est or chain_base) else None
        self._est_feat = np.zeros((n, Estimates.N), np.float32)
        self._agent = self.base.agents[0] if self.base is not None else Agent()
        n_obs, n_act = env.single_observation_space.shape[0], self.single_action_space.shape[0]
        self._hist = np.zeros((n, max(s.history, 1), len(self._hist_idx)), np.float32)
        self._last_obs = np.zeros((n, n_obs), np.float32)
        self._a = np.zeros((n, n_act), np.float32)
        self._has_a = np.zeros(n, bool)
        self._base_action = np.zeros((n, max(self._n_base, 1)), np.float32)
        self._cmd_prev, self._d_prev = np.zeros(n), np.zeros(n)
        self._length_m, self._window_m, self._s_m = np.zeros(n), np.zeros(n), np.zeros(n)
        self._windows = np.full((n, 0, 2), NO_WINDOW)
        self._env_return = np.zeros(n)  # the env's own reward summed over the episode so far
        self._train_return = np.zeros(n)  # the training reward (what PPO sees) summed
        self._truth = np.zeros((n, len(s.truth)), np.float32)
        sub = self.subenvs[0]
        self.replay = BaseReplay(type(sub), sub.config, s) if s.paired_baseline else None
        self._base_cum: list[np.ndarray] = [np.zeros((2, 1))] * n
        self._t = np.zeros(n, np.int64)

    # ------------------------------------------------------------------------------ reset
    def _reset_row(self, k: int, obs: np.ndarray, info: dict[str, Any]) -> None:
        """Sub-env ``k``'s interface state at its episode's start (InterfaceWrapper.reset and
        Interface.reset)."""
        sub = self.subenvs[k]
        self._length_m[k] = float(sub.reference["s"][-1])
        wins = tuple(sub.detour_windows)
        self._window_m[k] = sum(b - a for a, b in wins)
        self._s_m[k] = 0.0
        self._env_return[k] = 0.0
        self._train_return[k] = 0.0
        if self.interface_spec.truth:  # the env's own info row: the truth is there
            self._truth[k] = truth_features(truth_values(info, self.interface_spec.truth)[None], self.interface_spec.truth)[0]
        if self.replay is not None:
            self._base_cum[k] = self.replay.rewards(info)
            self._t[k] = 0
        if len(wins) > self._windows.shape[1]:
            grow = np.full((self.num_envs, len(wins) - self._windows.shape[1], 2), NO_WINDOW)
            self._windows = np.concatenate([self._windows, grow], axis=1)
        self._windows[k] = NO_WINDOW
        if wins:
            self._windows[k, : len(wins)] = wins
        self._hist[k] = obs[self._hist_idx]
        self._has_a[k] = False
        self._cmd_prev[k] = float(obs[self._steer_cmd_idx])
        self._d_prev[k] = 0.0
        if self.base is None and self._bank is None:
            return
        ainfo = agent_info(info, self._agent, sub)  # as InterfaceWrapper.reset hands the interface
        if self._bank is not None:
            self._bank.reset(ainfo, row=k)
            if self._est:
                self._est_feat[k] = self._bank.features(k)
        if self.base is not None:
            self._base_action[k] = self.base.reset_row(k, obs, ainfo)

    def _policy_obs(self, obs: np.ndarray) -> np.ndarray | dict[str, np.ndarray]:
        self._last_obs = obs
        extras = [self._est_feat] if self._est else []  # Interface._policy_obs's order
        if self.base is not None:
            extras.append(self._base_action[:, : self._n_base])
        if self.interface_spec.privileged:
            extras.append(self._truth)
        flat = policy_observations(obs, self._hist, self.interface_spec.history, extras)
        return observation_dict(self.interface_spec, flat, self._truth.copy(), actor_only=False)

    def reset(self, *, seed: Any = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        obs = np.asarray(obs, np.float32)
        for k in range(self.num_envs):
            self._reset_row(k, obs[k], info_row(info, k))
        return self._policy_obs(obs), info

    # ------------------------------------------------------------------------------- step
    def _env_actions(self, actions: np.ndarray) -> np.ndarray:
        base = None if self.base is None else self._base_action
        self._a, act = env_actions(self.interface_spec, actions, self._a, self._has_a, base, self._n_base)
        self._has_a[:] = True
        return act

    def _step_column(self, info: dict[str, Any], key: str, done: np.ndarray) -> np.ndarray:
        """Info column ``key`` of this step for every sub-env (a finished sub-env's from
        ``final_info``: the top level holds its next episode's reset info)."""
        col = np.array(info[key], dtype=np.float64)
        if done.any():
            col[done] = info["final_info"][key][done]
        return col

    def _step_estimates(self, info: dict[str, Any], rows: np.ndarray) -> None:
        """The estimator's step for the sub-envs ``rows`` (unfinished: the top level of ``info``
        is their step's), on their :data:`Estimates.STEP_KEYS` columns."""
        idx = np.flatnonzero(rows)
        self._bank.step_rows(idx, {key: np.asarray(info[key])[idx] for key in Estimates.STEP_KEYS})
        if self._est:
            self._est_feat[idx] = self._bank.features_rows(idx)

    def step(self, actions: Any):
        s = self.interface_spec
        obs, rewards, terminated, truncated, info = self.env.step(self._env_actions(actions))
        done = terminated | truncated
        step_obs = np.array(obs, np.float32)
        if done.any():
            final = info["final_obs"]
            for k in np.flatnonzero(done):
                step_obs[k] = final[k]
        total = np.asarray(rewards, np.float64).copy()
        self._env_return += total
        if s.oscillation_penalty:
            cmd = step_obs[:, self._steer_cmd_idx].astype(np.float64)
            pen, self._d_prev = oscillation_penalties(s.oscillation_penalty, cmd, self._cmd_prev, self._d_prev)
            self._cmd_prev = cmd
            total = total - pen
        if s.detour_weight:
            total = total - self._detour_cost(info, done)
        if self.replay is not None:
            total = paired_rewards(total, self._base_cum, self._t, done)
            self._t += 1
        self._train_return += total
        if s.history:  # the observation before this step's joins the history
            self._hist = push_history(self._hist, self._last_obs, self._hist_idx)
        if self._bank is not None:  # Interface.observe: the estimator steps unless the episode ended
            self._step_estimates(info, ~done)
        if self.base is not None:
            chains = None if self._bank is None else self._bank.chains
            self.base.act(self._base_action, self._step_column(info, "speed_mps", done), ~done, chains)
        pobs = self._policy_obs(step_obs)
        if done.any():
            ret = np.where(done, self._env_return, 0.0)
            train_ret = np.where(done, self._train_return, 0.0)
            base_ret = np.array([c[1, 0] for c in self._base_cum]) if self.replay is not None else None
            final = np.full(self.num_envs, None, dtype=object)
            for k in np.flatnonzero(done):
                k = int(k)
                final[k] = {n: v[k].copy() for n, v in pobs.items()} if isinstance(pobs, dict) else pobs[k].copy()
                self._reset_row(k, np.asarray(obs[k], np.float32), info_row(info, k))
            final_info = {**info["final_info"], "env_return": ret, "_env_return": done.copy(),
                          "train_return": train_ret, "_train_return": done.copy()}
            if base_ret is not None:
                final_info.update(base_return=np.where(done, base_ret, 0.0), _base_return=done.copy())
            info = {**info, "final_obs": final, "final_info": final_info}
            pobs = self._policy_obs(np.asarray(obs, np.float32))
        return pobs, total, terminated, truncated, info

    def _detour_cost(self, info: dict[str, Any], done: np.ndarray) -> np.ndarray:
        """The detour-window term of this step per sub-env (InterfaceWrapper.detour_cost)."""
        cost, self._s_m = detour_costs(
            self.interface_spec.detour_weight,
            self._step_column(info, "progress", done),
            self._length_m,
            self._s_m,
            self._step_column(info, "true_lateral_error", done),
            self._windows,
            self._window_m,
        )
        return cost

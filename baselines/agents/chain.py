"""``chain-pp``: pure pursuit whose look-ahead is a regression on the identified steering chain
(floor 6, above :mod:`baselines.agents.interface_spec`, whose :class:`Estimates` it drives, and
below :mod:`baselines.agents.interface`, whose residual base ``chain-pp`` can be:
``interface: {residual: chain-pp}``, configs/ppo-chain.yaml).

The rule (:class:`LookaheadRule`, the one place of the formula)::

    L / wheelbase = clamp(exp(a + b . x), l_min_wb, l_max_wb)
    x = (dead time s, steering lag s, steering rate limit rad/s, nominal speed m/s)

with ``a``, ``b`` fitted by least squares of log(the per-scenario best constant look-ahead) on
the scenario's true steering chain and nominal speed (``python -m baselines.chain_rule``, on the
``val`` oracle labels of ``python -m baselines.oracle``), at a constant target speed
``speed_ratio`` x nominal (the oracle's). Rows:

- ``chain-pp``: deployable: the chain is what :class:`Estimates` (``mpc``'s
  :class:`~tractor_gym.estimation.SteeringIdentifier` on the sensed steering angle and the
  commands sent) reports at each step; until it has told the candidates apart that is the
  vehicle's nominal chain, so the rule starts at the nominal chain;
- ``chain-pp-truth``: the same rule fed the episode's true chain (``privileged``: a bound, never
  ranked), which splits the gap to the oracle into the rule's share and the identifier's;
- :class:`CrossFittedChainAgent` / :class:`CrossFittedChainTruthAgent` (``--agents
  baselines.agents.chain:CrossFittedChainAgent``): the k-fold cross-validation rows of the
  ``val`` fit, scenario ``index`` scored with the coefficients fitted without the scenarios of its
  fold (``index % k``), read from the ``cross_fit`` block of ``configs/agents/chain-pp.yaml``.

Imports: :mod:`baselines.agents.base`, :mod:`baselines.agents.interface_spec` and
``tractor_gym``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from baselines.agents.base import Agent, action_mapper_from, agent_config_path, load_agent_params
from baselines.agents.interface_spec import Estimates
from tractor_gym.limits import read_yaml_file

__all__ = [
    "CHAIN_AGENTS",
    "CHAIN_DEFAULTS",
    "CHAIN_FEATURES",
    "ChainPursuitAgent",
    "ChainPursuitTruthAgent",
    "CrossFittedChainAgent",
    "CrossFittedChainTruthAgent",
    "LookaheadRule",
    "build_chain",
    "cross_fit_rules",
    "fitted_split",
    "log_lookahead_wb",
    "lookahead_wb",
]

#: the rule's inputs, in order (SI units in the names)
CHAIN_FEATURES: tuple[str, ...] = (
    "dead_time_s",
    "steer_tau_s",
    "steer_rate_max_rps",
    "nominal_speed_mps",
)
CONFIG_NAME = "chain-pp"  # the one YAML file both rows (and the cross-fitted rows) read


@dataclasses.dataclass(frozen=True)
class LookaheadRule:
    """``L / wheelbase = clamp(exp(intercept + coef . x), l_min_wb, l_max_wb)``, ``x`` the
    :data:`CHAIN_FEATURES` (``coef`` per feature, in 1 / the feature's unit)."""

    intercept: float
    coef: tuple[float, ...]
    l_min_wb: float = 0.3
    l_max_wb: float = 1.5

    def __post_init__(self) -> None:
        if not isinstance(self.intercept, int | float) or not math.isfinite(self.intercept):
            raise ValueError(f"chain rule intercept must be a finite number, got {self.intercept!r}")
        if len(self.coef) != len(CHAIN_FEATURES):
            raise ValueError(
                f"chain rule coef needs {len(CHAIN_FEATURES)} values {CHAIN_FEATURES}, got "
                f"{len(self.coef)}: {self.coef!r}"
            )
        for name, c in zip(CHAIN_FEATURES, self.coef):
            if not isinstance(c, int | float) or not math.isfinite(c):
                raise ValueError(f"chain rule coef.{name} must be a finite number, got {c!r}")
        if not (math.isfinite(self.l_min_wb) and math.isfinite(self.l_max_wb)):
            raise ValueError(f"l_min_wb, l_max_wb must be finite, got {self.l_min_wb}, {self.l_max_wb}")
        if not 0.0 < self.l_min_wb <= self.l_max_wb:
            raise ValueError(f"need 0 < l_min_wb <= l_max_wb, got {self.l_min_wb}, {self.l_max_wb}")

    @classmethod
    def from_params(cls, params: Mapping[str, Any], l_min_wb: float, l_max_wb: float) -> LookaheadRule:
        """From ``{"intercept": a, "coef": {feature: b}}`` (every feature named once)."""
        if not isinstance(params, Mapping):
            raise ValueError(f"chain rule must be a mapping with intercept and coef, got {params!r}")
        coef = params.get("coef")
        if not isinstance(coef, Mapping):
            raise ValueError(f"chain rule coef must be a mapping {CHAIN_FEATURES} -> number, got {coef!r}")
        extra = sorted(set(coef) - set(CHAIN_FEATURES))
        missing = [f for f in CHAIN_FEATURES if f not in coef]
        if extra or missing:
            raise ValueError(
                f"chain rule coef must name exactly {CHAIN_FEATURES}; unknown {extra}, missing {missing}"
            )
        return cls(
            _number(params.get("intercept"), "intercept"),
            tuple(_number(coef[f], f"coef.{f}") for f in CHAIN_FEATURES),
            _number(l_min_wb, "l_min_wb"),
            _number(l_max_wb, "l_max_wb"),
        )

    def log_lookahead_wb(self, features: Any) -> Any:
        """The unclamped ``a + b . x`` for features (..., 4) (the regression's prediction)."""
        return log_lookahead_wb(self.intercept, self.coef, features)

    def lookahead_wb(self, features: Any) -> Any:
        """The look-ahead in wheelbases for features (..., 4) (:data:`CHAIN_FEATURES`)."""
        return lookahead_wb(self.intercept, self.coef, features, self.l_min_wb, self.l_max_wb)

    def as_params(self) -> dict[str, Any]:
        return {"intercept": self.intercept, "coef": dict(zip(CHAIN_FEATURES, self.coef))}


def log_lookahead_wb(intercept: Any, coef: Any, features: Any) -> Any:
    """``a + b . x`` (the rule's formula, once) for features (..., 4), with ``intercept`` (...)
    and ``coef`` (..., 4) broadcast against them (one rule, or one per row of a batch). Each dot
    product is numpy's stacked ``matmul`` of a (1, 4) by a (4, 1), which gives every row the
    bits of a single rule's own dot: a batch of rows equals the rows one by one."""
    x = np.asarray(features, dtype=float)
    b = np.asarray(coef, dtype=float)
    shape = np.broadcast_shapes(x.shape, b.shape)
    dot = np.matmul(np.broadcast_to(x, shape)[..., None, :], np.broadcast_to(b, shape)[..., :, None])
    return intercept + dot[..., 0, 0]


def lookahead_wb(intercept: Any, coef: Any, features: Any, l_min_wb: Any, l_max_wb: Any) -> Any:
    """``clamp(exp(a + b . x), l_min_wb, l_max_wb)`` in wheelbases (see :func:`log_lookahead_wb`)."""
    return np.clip(np.exp(log_lookahead_wb(intercept, coef, features)), l_min_wb, l_max_wb)


def _number(v: Any, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
        raise ValueError(f"chain-pp {name} must be a finite number, got {v!r}")
    return float(v)


#: before a fit: a constant 0.6 wheelbases (the best single constant on val, DESIGN-NOTES 8)
CHAIN_DEFAULTS: dict[str, Any] = {
    "intercept": math.log(0.6),
    "coef": dict.fromkeys(CHAIN_FEATURES, 0.0),
    "l_min_wb": 0.3,
    "l_max_wb": 1.5,
    "speed_ratio": 0.96,
}


class ChainPursuitAgent(Agent):
    """``chain-pp`` (see the module docstring): the look-ahead from the identified chain."""

    name = "chain-pp"
    version = "1"
    uses_map = False
    env_config: ClassVar[dict[str, Any]] = {"action_type": "pursuit"}

    def __init__(
        self,
        intercept: float = CHAIN_DEFAULTS["intercept"],
        coef: Mapping[str, float] | None = None,
        l_min_wb: float = CHAIN_DEFAULTS["l_min_wb"],
        l_max_wb: float = CHAIN_DEFAULTS["l_max_wb"],
        speed_ratio: float = CHAIN_DEFAULTS["speed_ratio"],
        folds: Sequence[Mapping[str, Any]] = (),
    ):
        coef = dict(CHAIN_DEFAULTS["coef"]) if coef is None else coef
        self.rule = LookaheadRule.from_params({"intercept": intercept, "coef": coef}, l_min_wb, l_max_wb)
        self.speed_ratio = _number(speed_ratio, "speed_ratio")
        if not 0.0 < self.speed_ratio <= 2.0:
            raise ValueError(f"chain-pp speed_ratio must lie in (0, 2], got {speed_ratio!r}")
        #: cross-fitting: scenario ``index`` uses ``fold_rules[index % len(fold_rules)]``
        self.fold_rules = tuple(LookaheadRule.from_params(f, l_min_wb, l_max_wb) for f in folds)

    def params(self) -> dict[str, Any]:
        out = {
            **self.rule.as_params(),
            "l_min_wb": self.rule.l_min_wb,
            "l_max_wb": self.rule.l_max_wb,
            "speed_ratio": self.speed_ratio,
        }
        if self.fold_rules:
            out["folds"] = [r.as_params() for r in self.fold_rules]
        return out

    def _rule_for(self, info: Mapping[str, Any]) -> LookaheadRule:
        if not self.fold_rules:
            return self.rule
        index = int(info.get("index", -1))
        if index < 0:
            raise ValueError(f"{self.name}: a cross-fitted row needs the split's scenario index, got {index}")
        return self.fold_rules[index % len(self.fold_rules)]

    def reset(self, info: dict) -> None:
        self.codec = action_mapper_from(info)
        self.wheelbase_m = float(info["wheelbase_m"])
        self.nominal_speed_mps = float(info["nominal_speed_mps"])
        self.active_rule = self._rule_for(info)
        self.estimates = Estimates(course=False)  # the rule reads the chain only
        self.estimates.reset(info)
        self._at_reset = True  # the first act gets the reset info: not a step to identify on

    def chain(self) -> tuple[float, float, float]:
        """(dead time s, lag s, rate limit rad/s) the rule is fed now: the identifier's."""
        return self.estimates.chain

    def lookahead_m(self) -> float:
        x = (*self.chain(), self.nominal_speed_mps)
        return float(self.active_rule.lookahead_wb(x)) * self.wheelbase_m

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        if self._at_reset:
            self._at_reset = False
        else:
            self.estimates.step(info)
        return self.codec.to_action(self.lookahead_m(), self.speed_ratio * self.nominal_speed_mps)


class ChainPursuitTruthAgent(ChainPursuitAgent):
    """``chain-pp-truth``: the same rule fed the episode's true chain (a bound, never ranked)."""

    name = "chain-pp-truth"
    privileged: ClassVar[bool] = True

    def reset(self, info: dict) -> None:
        super().reset(info)
        true = info.get("true_conditions")
        if not isinstance(true, Mapping):
            raise ValueError(f"{self.name} is privileged: its reset info must hold 'true_conditions'")
        self._true_chain = tuple(float(true[k]) for k in CHAIN_FEATURES[:3])

    def chain(self) -> tuple[float, float, float]:
        return self._true_chain  # type: ignore[return-value]


def cross_fit_rules(name: str = CONFIG_NAME) -> list[dict[str, Any]]:
    """The per-fold coefficients (``cross_fit.folds``) of ``configs/agents/<name>.yaml``."""
    path = agent_config_path(name)
    if not path.is_file():
        raise ValueError(f"{path} does not exist: fit the rule first (python -m baselines.chain_rule)")
    data = read_yaml_file(path, "agent config", mapping=True)
    folds = (data.get("cross_fit") or {}).get("folds")
    if not isinstance(folds, list) or len(folds) < 2:
        raise ValueError(f"{path}: cross_fit.folds must list >= 2 fold fits, got {folds!r}")
    return folds


@dataclasses.dataclass(frozen=True)
class FittedSplit:
    """What the cross-fitted rows were fitted on (the YAML's ``fitting`` and ``cross_fit``)."""

    split: str
    split_hash: str
    vehicle: str
    realism: Any
    n_folds: int


def fitted_split(name: str = CONFIG_NAME) -> FittedSplit:
    """The split, split hash, vehicle, realism and fold count ``configs/agents/<name>.yaml``'s
    cross-fit was made on; a ValueError naming the field when one is missing or the fold count
    does not match the folds listed."""
    path = agent_config_path(name)
    folds = cross_fit_rules(name)
    data = read_yaml_file(path, "agent config", mapping=True)
    fit, cross = data.get("fitting") or {}, data.get("cross_fit") or {}
    n = cross.get("n_folds")
    if isinstance(n, bool) or not isinstance(n, int) or n != len(folds):
        raise ValueError(f"{path}: cross_fit.n_folds {n!r} does not match the {len(folds)} folds listed")
    for key in ("split", "split_hash"):
        if not isinstance(fit.get(key), str) or not fit.get(key):
            raise ValueError(f"{path}: fitting.{key} must name what the folds were fitted on, got {fit.get(key)!r}")
    return FittedSplit(fit["split"], fit["split_hash"], str(fit.get("vehicle") or "df2204"),
                       fit.get("realism", "field"), n)


_SPLIT_HASHES: dict[tuple, str] = {}  # (split, vehicle, realism, action type) -> hash, per process


def _check_fitted_split(agent: ChainPursuitAgent, fitted: FittedSplit, info: Mapping[str, Any]) -> None:
    """A cross-fitted row is cross-validation only on the split its folds were fitted on: the
    episode's split must be the fit's, and this code's hash of that split (the fit's vehicle and
    realism; computed once per process) the fit's ``split_hash``. Else a ValueError naming both.
    (The reset info does not say the run's realism: the hash checks the split's content.)"""
    split = str(info.get("split", ""))
    if split != fitted.split:
        raise ValueError(f"{agent.name}: its folds were fitted on split {fitted.split!r}, this "
                         f"episode is on split {split!r}; a cross-fitted row is CV only there")
    key = (fitted.split, fitted.vehicle, repr(fitted.realism), agent.env_config.get("action_type"))
    if key not in _SPLIT_HASHES:
        env = gym.make("TractorAvoid-v0", config={**agent.env_config, "split": fitted.split,
                                                  "vehicle": fitted.vehicle, "realism": fitted.realism})
        try:
            _SPLIT_HASHES[key] = env.unwrapped.split_hash(fitted.split)
        finally:
            env.close()
    if _SPLIT_HASHES[key] != fitted.split_hash:
        raise ValueError(f"{agent.name}: its folds were fitted on split {fitted.split!r} with hash "
                         f"{fitted.split_hash}, this code's split has hash {_SPLIT_HASHES[key]}")


class _CrossFitted:
    """The cross-validation rows: each scenario's fold fit, :func:`_check_fitted_split` at every
    reset (a mixin before a :class:`ChainPursuitAgent` class)."""

    def __init__(self) -> None:
        super().__init__(**load_agent_params(CONFIG_NAME, CHAIN_DEFAULTS), folds=cross_fit_rules())  # type: ignore[call-arg]
        self.fitted = fitted_split()

    def reset(self, info: dict) -> None:
        _check_fitted_split(self, self.fitted, info)
        super().reset(info)  # type: ignore[misc]


class CrossFittedChainAgent(_CrossFitted, ChainPursuitAgent):
    """``chain-pp-cv``: ``chain-pp`` with each scenario's fold fit (a cross-validation row)."""

    name = "chain-pp-cv"


class CrossFittedChainTruthAgent(_CrossFitted, ChainPursuitTruthAgent):
    """``chain-pp-truth-cv``: ``chain-pp-truth`` with each scenario's fold fit."""

    name = "chain-pp-truth-cv"


CHAIN_AGENTS: dict[str, type[ChainPursuitAgent]] = {
    "chain-pp": ChainPursuitAgent,
    "chain-pp-truth": ChainPursuitTruthAgent,
}


def build_chain(name: str, params: Mapping[str, Any] | None = None) -> ChainPursuitAgent:
    """``chain-pp`` or ``chain-pp-truth`` with ``params`` (default: the fitted YAML's)."""
    if name not in CHAIN_AGENTS:
        raise ValueError(f"no chain agent {name!r}; valid: {', '.join(CHAIN_AGENTS)}")
    if params is None:
        return CHAIN_AGENTS[name](**load_agent_params(CONFIG_NAME, CHAIN_DEFAULTS))
    unknown = sorted(set(params) - set(CHAIN_DEFAULTS))
    if unknown:
        raise ValueError(f"{name}: unknown parameter(s) {unknown}; valid: {sorted(CHAIN_DEFAULTS)}")
    p = {**CHAIN_DEFAULTS, **params}
    return CHAIN_AGENTS[name](**p)

"""The learned interface's description and its formulas (floor 6, below
:mod:`baselines.agents.interface`): :class:`InterfaceSpec` (the ``interface:`` block of a
training config; see :mod:`baselines.agents.interface` for what each key does), the per-step
math on (N, ...) arrays that the scalar and the batched interface both call (each formula once:
actions, the oscillation and detour terms, the history, the observation, the true conditions'
normalisation, the paired baseline's rewards) and the estimator features (:class:`Estimates`).

Imports: :mod:`baselines.agents.model_based` (the nominal parameters of the estimates) and
``tractor_gym``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from baselines.agents.model_based import nominal_parameters
from tractor_gym.conditions import DISTRIBUTIONS, REALISM_FIELDS
from tractor_gym.estimation import (
    CourseFilter,
    FilterParams,
    SteeringIdentifier,
    check_n_rows,
    row_index,
    row_selection,
)
from tractor_gym.utils import did_you_mean

__all__ = [
    "HISTORY_FIELDS",
    "NO_WINDOW",
    "PURSUIT_BASES",
    "RESIDUAL_BASES",
    "STEERING_BASES",
    "TRUTH_FIELDS",
    "TRUTH_INPUTS",
    "Estimates",
    "InterfaceSpec",
    "detour_costs",
    "env_actions",
    "observation_dict",
    "oscillation_penalties",
    "paired_rewards",
    "policy_observations",
    "push_history",
    "residual_action_type",
    "truth_features",
    "truth_values",
]

HISTORY_FIELDS: tuple[str, ...] = (
    "lateral_error",
    "heading_error",
    "steer",
    "steer_cmd",
    "last_action_0",
    "last_action_1",
)
#: the true conditions an interface may observe (``truth``): the env's ``true_<name>`` info keys
TRUTH_FIELDS: tuple[str, ...] = REALISM_FIELDS
TRUTH_INPUTS = ("actor", "critic")
RESIDUAL_LOOKAHEADS = ("both", "lengthen")
STEERING_BASES = ("mpc", "pp-dc")
#: ``chain-pp`` (baselines.agents.chain): the look-ahead regressed on the identified steering chain
PURSUIT_BASES = ("adaptive-pp", "best-constant", "rpp", "paper", "chain-pp")
RESIDUAL_BASES = STEERING_BASES + PURSUIT_BASES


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
    truth: tuple[str, ...] = ()
    truth_input: str = "actor"
    paired_baseline: bool = False
    #: a pursuit residual's look-ahead: ``both`` ways, or ``lengthen`` only (``max(0, .)``: the
    #: policy may lengthen its base's look-ahead, never shorten it below the base's)
    residual_lookahead: str = "both"

    def __post_init__(self) -> None:
        if int(self.history) < 0:
            raise ValueError(f"interface.history must be >= 0, got {self.history!r}")
        if self.residual is not None and self.residual not in RESIDUAL_BASES:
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
        for name in self.truth:
            if name not in TRUTH_FIELDS:
                raise ValueError(
                    f"interface.truth {name!r} is not a true condition"
                    f"{did_you_mean(str(name), TRUTH_FIELDS)}; valid: {TRUTH_FIELDS} or 'all'"
                )
        if len(set(self.truth)) != len(self.truth):
            raise ValueError(f"interface.truth names a condition twice: {list(self.truth)}")
        if self.truth_input not in TRUTH_INPUTS:
            raise ValueError(
                f"interface.truth_input must be one of {TRUTH_INPUTS}, got {self.truth_input!r}"
            )
        if self.residual_lookahead not in RESIDUAL_LOOKAHEADS:
            raise ValueError(
                f"interface.residual_lookahead must be one of {RESIDUAL_LOOKAHEADS}, got "
                f"{self.residual_lookahead!r}"
            )
        if self.residual_lookahead != "both" and residual_action_type(self.residual) != "pursuit":
            raise ValueError(
                "interface.residual_lookahead 'lengthen' needs a pursuit residual (interface.residual "
                f"one of {PURSUIT_BASES}), got residual {self.residual!r}"
            )
        if self.paired_baseline and int(self.repeat) != 1:
            raise ValueError("interface.paired_baseline pairs control steps: it needs repeat 1")
        if self.paired_baseline and residual_action_type(self.residual) != "pursuit":
            raise ValueError(
                "interface.paired_baseline needs a pursuit residual (interface.residual one of "
                f"{PURSUIT_BASES}), got residual {self.residual!r}"
            )

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None) -> InterfaceSpec:
        """From a config's ``interface:`` mapping (None or {} = the env as it is)."""
        cfg = dict(cfg or {})
        names = [f.name for f in dataclasses.fields(cls)]
        for k in cfg:
            if k not in names:
                raise ValueError(f"unknown interface key {k!r}{did_you_mean(k, names)}; valid: {names}")
        if "history_fields" in cfg:
            cfg["history_fields"] = tuple(cfg["history_fields"])
        if cfg.get("residual_params") is not None:
            cfg["residual_params"] = dict(cfg["residual_params"])
        if "truth" in cfg:
            t = cfg["truth"]
            if t == "all":
                t = TRUTH_FIELDS
            elif t is None or isinstance(t, str) or not isinstance(t, Sequence):
                raise ValueError(f"interface.truth must be 'all' or a list of names, got {t!r}")
            cfg["truth"] = tuple(str(n) for n in t)
        if "paired_baseline" in cfg and not isinstance(cfg["paired_baseline"], bool):
            raise ValueError(f"interface.paired_baseline must be true or false, got {cfg['paired_baseline']!r}")
        return cls(**cfg)

    @property
    def privileged(self) -> bool:
        """True when the policy itself observes the true conditions (a bound, never ranked)."""
        return bool(self.truth) and self.truth_input == "actor"

    @property
    def asymmetric(self) -> bool:
        """True when only the critic observes the true conditions (a Dict observation)."""
        return bool(self.truth) and self.truth_input == "critic"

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
            and not self.truth
            and not self.paired_baseline
        )


# --------------------------------------------------------------------- the interface's math
# Each formula once, on (N, ...) arrays: InterfaceVectorEnv calls them on its N sub-envs, the
# scalar Interface / InterfaceWrapper on one row, so both paths compute the same floats.

NO_WINDOW = (np.inf, -np.inf)  # the padding of a detour-window array: an interval nothing lies in


def env_actions(
    spec: InterfaceSpec,
    u: np.ndarray,
    a_prev: np.ndarray | None,
    has_prev: np.ndarray,
    base_action: np.ndarray | None,
    n_base: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The env's actions from the policy's actions ``u`` (N, A): ``u`` clipped to [-1, 1] and
    smoothed, ``a = s a_prev + (1 - s) u``, on the rows with a previous action (``has_prev``
    (N,) bool; ``a_prev`` (N, A) float32, None: no row has one); with a residual base
    (``base_action`` (N, B) float32, its first ``n_base`` columns moved) ``clip(base +
    residual_scale a, -1, 1)`` (``residual_lookahead: lengthen``: the look-ahead's residual
    ``max(0, residual_scale a_0)``). Returns (``a`` float32 (N, A), the env's actions float32)."""
    u = np.clip(np.asarray(u, np.float32).reshape(len(has_prev), -1), -1.0, 1.0)
    s = spec.smoothing
    if s == 0.0 or a_prev is None:
        a = u
    else:
        a = np.where(has_prev[:, None], s * a_prev + (1.0 - s) * u, u)
    if base_action is None:
        return a, a.astype(np.float32)
    act = base_action.copy()
    r = spec.residual_scale * a[:, :n_base]
    if spec.residual_lookahead == "lengthen":  # the look-ahead column: never below the base's
        r[:, 0] = np.maximum(r[:, 0], 0.0)
    act[:, :n_base] = np.clip(act[:, :n_base] + r, -1.0, 1.0)
    return a, act


def oscillation_penalties(
    weight: float, cmd: np.ndarray, cmd_prev: np.ndarray, d_prev: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The oscillation-onset penalty ``w max(0, -d_t d_{t-1})`` (N,) float64 of a step with
    normalised steering commands ``cmd`` (N,) float64 after ``cmd_prev``, and the command's
    change ``d`` (N,) (the next step's ``d_prev``)."""
    d = cmd - cmd_prev
    return weight * np.maximum(0.0, -d * d_prev), d


def detour_costs(
    weight: float,
    progress: np.ndarray,
    length_m: np.ndarray,
    s_prev_m: np.ndarray,
    lateral_error_m: np.ndarray,
    windows_m: np.ndarray,
    window_m: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The detour-window term ``w (e / 0.02 m)^2 max(ds, 0) / W`` (N,) float64 of one step, for
    arc lengths ``s = progress length_m`` inside a window (``windows_m`` (N, K, 2) start, end,
    padded with :data:`NO_WINDOW`), ``ds = s - s_prev_m``, ``e`` the true lateral error (m),
    ``W = window_m`` (N,) the windows' total length (0: no windows, no cost). Returns (cost,
    ``s`` (m): the next step's ``s_prev_m``)."""
    s = progress * length_m
    cost = np.zeros(len(s))
    if weight == 0.0:
        return cost, s
    inside = ((windows_m[:, :, 0] <= s[:, None]) & (s[:, None] <= windows_m[:, :, 1])).any(axis=1)
    e = lateral_error_m / 0.02
    step_m = np.maximum(s - s_prev_m, 0.0)
    np.divide(weight * e * e * step_m, window_m, out=cost, where=inside & (window_m > 0.0))
    return cost, s


def push_history(hist: np.ndarray, obs: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """The history (N, H, F) one control step on: the oldest row out, the fields ``idx`` of
    ``obs`` (N, n_obs) in as the newest."""
    out = np.empty_like(hist)  # np.roll(hist, -1, axis=1) with the newest row overwritten
    out[:, :-1] = hist[:, 1:]
    out[:, -1] = obs[:, idx]
    return out


def policy_observations(
    obs: np.ndarray, hist: np.ndarray, history: int, extras: Sequence[np.ndarray] = ()
) -> np.ndarray:
    """The policy's observations (N, M) float32: the env's ``obs`` (N, n_obs), the last
    ``history`` rows of ``hist`` (N, H, F) flattened (none for 0), then ``extras`` (each (N, k):
    estimates, the base action)."""
    parts = [obs]
    if history:
        parts.append(hist[:, -history:].reshape(len(obs), -1))
    parts.extend(extras)
    return np.concatenate(parts, axis=1, dtype=np.float32)


def truth_values(info: Mapping[str, Any], names: Sequence[str]) -> np.ndarray:
    """The true conditions ``names`` (K,) float64 from an info: ``info["true_conditions"]`` (what
    a privileged agent gets) or the env's flat ``true_<name>`` keys. A ValueError when they are
    missing: an interface with ``truth`` needs an info with the truth (a privileged agent)."""
    true = info.get("true_conditions")
    src = true if isinstance(true, Mapping) else {}
    out = np.empty(len(names))
    for i, name in enumerate(names):
        if name in src:
            out[i] = float(src[name])
        elif f"true_{name}" in info:
            out[i] = float(info[f"true_{name}"])
        else:
            raise ValueError(
                f"interface.truth reads the true condition {name!r} (info 'true_{name}'), which "
                "this info does not hold: only a privileged agent (a bound) is fed the truth"
            )
    return out


def _truth_ranges(names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) (K,) of each condition's stated field range (the signed slip: [-high, high])."""
    lo = np.array([-DISTRIBUTIONS[n].high if DISTRIBUTIONS[n].signed else DISTRIBUTIONS[n].low for n in names])
    hi = np.array([DISTRIBUTIONS[n].high for n in names])
    return lo, hi


def truth_features(values: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """True conditions ``values`` (N, K) normalised over their field ranges, float32 (N, K):
    ``2 (v - low) / (high - low) - 1`` (inside the range: [-1, 1]; outside it beyond, unclipped)."""
    lo, hi = _truth_ranges(names)
    v = np.asarray(values, np.float64).reshape(-1, len(names))
    return (2.0 * (v - lo) / (hi - lo) - 1.0).astype(np.float32)


def paired_rewards(
    rewards: np.ndarray, base: Sequence[np.ndarray], t: np.ndarray, done: np.ndarray
) -> np.ndarray:
    """Rewards (N,) relative to the base's on the same scenario (``paired_baseline``): sub-env
    k's step ``t[k]`` (0-based) earns ``r - b_t``, and its last step (``done``) ``r - sum(b_{t'
    >= t})``, with ``base[k]`` (2, T + 1) = (b padded with a 0, its tail sums ``sum(b_{t' >=
    t})``) the base's training rewards driving alone (:class:`BaseReplay`; past the base
    episode's end ``b`` is 0). The policy's return is then its return less the base's."""
    out = np.asarray(rewards, np.float64).copy()
    for k, bk in enumerate(base):
        i = min(int(t[k]), bk.shape[1] - 1)
        out[k] -= bk[1, i] if done[k] else bk[0, i]
    return out


def observation_dict(spec: InterfaceSpec, flat: np.ndarray, truth: np.ndarray, actor_only: bool):
    """The policy's observations from the flat part (N, M) and the normalised truth (N, K): the
    flat array (with the truth in its last K columns for a privileged interface), or for an
    asymmetric one ``{"actor": flat, "critic": truth}`` (``actor_only``: the flat array alone,
    what evaluation builds)."""
    if spec.asymmetric and not actor_only:
        return {"actor": flat, "critic": np.asarray(truth, np.float32)}
    return flat


class Estimates:
    """Slip and steering-chain estimates from sensed data (picklable), for ``n_rows`` sub-envs
    at once (the scalar use: ``n_rows = 1``, row 0): :meth:`reset` with a row's reset info,
    :meth:`step` with one step's info (row 0) or :meth:`step_rows` with the step's info columns
    of many rows (``sensed_pose``, ``speed_mps``, ``steer_rad``, ``steer_cmd_rad``, ``t_s``);
    :meth:`features` = (course offset / 0.1 rad, dead time / 0.5 s, lag / 1 s, rate limit / 1
    rad/s), clipped to [-1, 1]. One :class:`~tractor_gym.estimation.CourseFilter` and one
    :class:`~tractor_gym.estimation.SteeringIdentifier` hold all rows (built at the first reset:
    every row must share the vehicle's nominal data), so a row of a batch equals an estimator of
    its own bit for bit. ``course=False``: the steering chain only (no filter; what ``chain-pp``'s
    rule reads), and no :meth:`features`."""

    N = 4
    REIDENTIFY_STEPS = 10
    #: the info keys :meth:`step` reads (what a batched caller must hand each sub-env's estimator)
    STEP_KEYS: tuple[str, ...] = ("t_s", "sensed_pose", "speed_mps", "steer_rad", "steer_cmd_rad")

    def __init__(self, n_rows: int = 1, course: bool = True):
        self.n_rows = check_n_rows(n_rows, "Estimates")
        self.course = bool(course)
        self._key: tuple | None = None  # the nominal data the filter and identifier were built for
        self.kf: CourseFilter | None = None
        self.ident: SteeringIdentifier | None = None
        self.chains = np.zeros((n_rows, 3))  # per row (dead time s, lag s, rate limit rad/s)
        self.ts = np.zeros(n_rows)  # per row: the time of the last reading (s)
        self.ks = np.zeros(n_rows, dtype=np.int64)  # per row: steps since the reset

    def reset(self, info: Mapping[str, Any], row: int = 0) -> None:
        model, fp = nominal_parameters(info)
        fp = FilterParams(
            walk_sigma_rad=fp.walk_sigma_rad,
            gnss_sigma_m=fp.gnss_sigma_m,
            gnss_tau_s=fp.gnss_tau_s,
            meas_sigma_m=0.004,
        )
        nominal = (model.dead_time_s, model.steer_tau_s, model.steer_rate_max_rps)
        key = (model.wheelbase_m, fp, nominal, model.physics_dt_s, model.control_dt_s)
        if self._key is None or (self.n_rows == 1 and key != self._key):
            self.kf = CourseFilter(model.wheelbase_m, fp, n_rows=self.n_rows) if self.course else None
            self.ident = SteeringIdentifier(nominal, model.physics_dt_s, model.control_dt_s,
                                            n_rows=self.n_rows)
            self._key = key
        elif key != self._key:
            raise ValueError(
                f"Estimates row {row}: its nominal vehicle data {key} differ from the other rows' "
                f"{self._key} (one batch holds one vehicle)"
            )
        x, y, h = (float(v) for v in info["sensed_pose"])
        steer = float(info.get("steer_rad", 0.0))
        speed = float(info.get("speed_mps", info["nominal_speed_mps"]))
        if self.kf is not None:
            self.kf.reset(x, y, h, speed, steer, rows=[row])
        self.ident.reset(steer, rows=[row])
        self.chains[row] = nominal
        self.ts[row] = 0.0
        self.ks[row] = 0

    @property
    def chain(self) -> tuple[float, float, float]:
        """Row 0's (dead time s, lag s, rate limit rad/s)."""
        return tuple(float(v) for v in self.chains[0])  # type: ignore[return-value]

    @property
    def k(self) -> int:
        """Row 0's steps since its reset."""
        return int(self.ks[0])

    @property
    def t(self) -> float:
        """Row 0's time of the last reading (s)."""
        return float(self.ts[0])

    def step(self, info: Mapping[str, Any]) -> None:
        """The step of an estimator of one row (the scalar use) from the step's info."""
        if self.n_rows != 1:
            raise ValueError(f"Estimates.step steps one row; this one has {self.n_rows}: use step_rows")
        self.step_rows(None, {key: [info[key]] for key in self.STEP_KEYS})

    def step_rows(self, rows: Any, cols: Mapping[str, Any]) -> None:
        """A step of the rows ``rows`` (indices; ``None``: all) from the step's info columns
        ``cols`` (each key of :data:`STEP_KEYS` one value per row, in the order of ``rows``)."""
        if self.ident is None:
            raise ValueError("Estimates.step before any reset: reset each row with its reset info first")
        idx, sel = row_selection(rows, self.n_rows, "Estimates")
        if not idx.size:
            return
        c = {}  # every column read once and checked before any state changes
        for key in self.STEP_KEYS:
            v = np.asarray(cols[key], dtype=float)
            if v.size != idx.size * (3 if key == "sensed_pose" else 1) or not np.isfinite(v).all():
                raise ValueError(f"Estimates step {key} must be one finite value per row "
                                 f"({idx.size} rows), got {cols[key]!r:.120}")
            c[key] = v.reshape(idx.size, 3) if key == "sensed_pose" else v.reshape(idx.size)
        t = c["t_s"]
        if not (t > self.ts[sel]).all():
            raise ValueError(f"Estimates step t_s must come after each row's last reading "
                             f"({self.ts[sel].tolist()}), got {t.tolist()}")
        if self.kf is not None:
            pose = c["sensed_pose"]
            self.kf.step(t - self.ts[sel], c["speed_mps"], c["steer_rad"], pose[:, 0], pose[:, 1],
                         rows=rows)
        self.ts[sel] = t
        self.ident.push(c["steer_cmd_rad"], rows=rows)
        self.ident.observe(c["steer_rad"], rows=rows)
        self.ks[sel] += 1
        due = idx[self.ks[idx] % self.REIDENTIFY_STEPS == 0]
        if due.size:
            self.chains[due] = self.ident.best_rows(due)

    def features_rows(self, rows: Any = None) -> np.ndarray:
        """(len(rows), :data:`N`) float32 features of the rows (``None``: all)."""
        if self.kf is None:
            raise ValueError("Estimates built with course=False (the chain only) have no features")
        idx = row_index(rows, self.n_rows, "Estimates")
        ch = self.chains[idx]
        f = np.stack([self.kf.xs[idx, 2] / 0.1, ch[:, 0] / 0.5, ch[:, 1] / 1.0, ch[:, 2] / 1.0], axis=-1)
        return np.clip(f, -1.0, 1.0).astype(np.float32)

    def features(self, row: int = 0) -> np.ndarray:
        """(:data:`N`,) float32 features of row ``row``."""
        return self.features_rows([row])[0]

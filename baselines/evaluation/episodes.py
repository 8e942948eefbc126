"""One episode of one agent and its record (floor 7, the bottom of :mod:`baselines.evaluation`).

:func:`run_episode` is the one episode every evaluation runs (the leaderboard, ``tune``, the
oracle, the collision gallery, the paper reproduction, the learned-row figures); its workers and
process pool are :mod:`baselines.evaluation.workers`. The evaluator

- resets the environment with ``options={"index": index}`` (and ``seed=index``): scenario
  ``index`` of the split, with that scenario's conditions and slip and sensor noise (the env
  draws them from their own per-scenario streams), so every agent meets the same scenarios,
  conditions and noise (paired evaluation);
- strips every ``true_*`` key and ``episode_metrics`` from ``info`` before an agent sees it (it
  reads them itself, for the metrics and the trajectory plots), except for an agent whose class
  sets ``privileged = True`` (a bound such as ``mpc-truth``, never an agent to rank): it gets the
  full ``info`` but ``episode_metrics``, and its records say ``"privileged": true``;
- records the scenario's true field conditions (the episode metrics' flat ``true_*`` keys and
  ``nominal_speed_mps``, as ``FieldConditions.to_dict()``) with every episode
  (``true_conditions``), whatever the agent;
- times the agent's ``act`` calls (``compute_ms_per_step``) and the episode (``wall_time_s``):
  the only fields of a record that differ between two runs of the same agent.

Imports: :mod:`baselines.agents` and ``tractor_gym``.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.agents.base import Agent, agent_info, is_privileged, strip_info
from tractor_gym.conditions import FieldConditions
from tractor_gym.utils import canonical_json, to_plain

__all__ = [
    "ENV_ID",
    "TIMING_FIELDS",
    "EpisodeError",
    "agent_fingerprint",
    "agent_info",
    "config_hash",
    "effective_config",
    "episode_key",
    "episode_record",
    "error_record",
    "is_error",
    "is_privileged",
    "make_env",
    "plain",
    "resolved_config",
    "run_episode",
    "strip_info",
    "true_conditions_of",
]

ENV_ID = "tractor_gym:TractorAvoid-v0"
TIMING_FIELDS = ("compute_ms_per_step", "wall_time_s")


# --------------------------------------------------------------------------------------- utils
def episode_key(rec: Mapping[str, Any]) -> tuple[str, str, int]:
    """The identity of an episode record within one run: (agent, member, index)."""
    return (rec["agent"], rec.get("member", ""), int(rec["index"]))


def true_conditions_of(metrics: Mapping[str, Any]) -> dict[str, float] | None:
    """The episode's true conditions (``FieldConditions.to_dict()``) from the episode metrics'
    flat ``true_*`` keys and ``nominal_speed_mps``; None where the env gives none."""
    try:
        return FieldConditions.from_flat(metrics).to_dict()
    except ValueError:
        return None


def plain(obj: Any) -> Any:
    """JSON-ready copy of a record field: numpy to Python, NaN/inf floats to None
    (:func:`tractor_gym.utils.to_plain` with ``nonfinite="none"``)."""
    return to_plain(obj, nonfinite="none")


def config_hash(config: Mapping[str, Any]) -> str:
    """sha256 (hex) of the canonical JSON of an environment config."""
    return hashlib.sha256(canonical_json(config).encode()).hexdigest()


def effective_config(
    agent: Agent,
    split: str,
    vehicle: str,
    realism: Any,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The config passed to ``gym.make``: split, vehicle and realism, then the agent's
    ``env_config`` overrides, then ``extra``. The split and the realism are the run's: an agent's
    ``env_config`` cannot choose its conditions (a saved SB3 model's training config names the
    realism it was trained under; it is evaluated under the run's)."""
    cfg: dict[str, Any] = {"split": split, "vehicle": vehicle, "realism": realism}
    cfg.update(dict(getattr(agent, "env_config", {}) or {}))
    cfg["realism"] = realism
    cfg.update(dict(extra or {}))
    cfg["split"] = split
    return cfg


def resolved_config(env: Any, passed: Mapping[str, Any]) -> dict[str, Any]:
    """The env's own resolved config when it exposes one (``env.unwrapped.config``)."""
    resolved = getattr(env.unwrapped, "config", None)
    if isinstance(resolved, Mapping):
        try:
            canonical_json(resolved)
            return dict(resolved)
        except (TypeError, ValueError):
            pass
    return dict(passed)


def make_env(config: Mapping[str, Any]) -> Any:
    # The unwrapped env: its own time limit (time_limit_factor x nominal duration) ends every
    # episode with episode_metrics; the registry's TimeLimit backstop would cut long tracks.
    return gym.make(ENV_ID, config=dict(config), disable_env_checker=True).unwrapped


# ------------------------------------------------------------------------------------- episode
def agent_fingerprint(agent: Agent) -> str:
    """Short hash of an agent's name, version and parameters (a stale record is re-run)."""
    params = agent.params() if callable(getattr(agent, "params", None)) else {}
    payload = {"name": agent.name, "version": str(getattr(agent, "version", "")), "params": params}
    return hashlib.sha256(canonical_json(payload).encode()).hexdigest()[:16]


def _scene(info: Mapping[str, Any]) -> dict[str, Any]:
    """What the gallery needs to draw an episode: the reference (every 0.5 m), the track, the
    obstacles and the boundary (m)."""
    out: dict[str, Any] = {}
    ref = info.get("reference")
    if ref is not None:
        s = np.asarray(ref["s"], float)
        keep = np.unique(np.searchsorted(s, np.arange(0.0, s[-1] + 1e-9, 0.5)).clip(0, s.size - 1))
        out["reference"] = {
            "x": np.round(np.asarray(ref["x"], float)[keep], 3),
            "y": np.round(np.asarray(ref["y"], float)[keep], 3),
        }
    scen = info.get("scenario")
    if scen is not None:
        out["track"] = np.round(np.asarray(scen.track.points, float), 3)
        out["obstacles"] = [np.round(o.as_polygon(24), 3) for o in scen.obstacles]
        if scen.boundary is not None:
            out["boundary"] = np.round(np.asarray(scen.boundary, float), 3)
    return plain(out)


class EpisodeError(RuntimeError):
    """An episode that an agent broke: its ``reset`` or ``act`` raised, or ``env.step`` rejected
    the action it returned (NaN, None, wrong shape). The message names the agent, the scenario,
    the step and the cause."""

    def __init__(self, agent: Agent, index: int, phase: str, step: int, cause: BaseException):
        self.agent = str(getattr(agent, "name", agent))
        self.index = int(index)
        self.phase = phase
        what = {
            "reset": "reset() raised",
            "act": "act() raised",
            "step": "env.step rejected the action returned by act()",
        }[phase]
        super().__init__(
            f"agent {self.agent!r} on scenario index {self.index}, step {step}: {what}: "
            f"{type(cause).__name__}: {cause}"
        )


def run_episode(
    env: Any,
    agent: Agent,
    index: int,
    record_trajectory: bool = False,
    options: Mapping[str, Any] | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One episode: ``env.reset(seed=index, options={"index": index, **options})`` (a user
    ``options["scenario"]`` takes ``index`` as its noise seed only), then the agent acts on what
    :func:`agent_info` gives it until the episode ends.

    Returns ``(result, reset_meta)``: result holds the episode metrics, the step count, the
    agent's compute time and (with ``record_trajectory``) the trajectory of the true rear-axle
    pose and the scene; reset_meta the reset info's ``scenario_id``, ``strata``,
    ``plan_status``, ``reference`` and ``scenario``."""
    t_start = time.perf_counter()
    opts = dict(options or {})
    if "scenario" not in opts:
        opts.setdefault("index", int(index))  # explicit scenario selection
    obs, info = env.reset(seed=int(index), options=opts)
    a_info = agent_info(info, agent, env)
    full = {**info, **{k: a_info[k] for k in ("strata", "reference", "scenario") if k in a_info}}
    reset_meta = {
        "scenario_id": None if "scenario_id" not in full else str(full["scenario_id"]),
        "strata": full.get("strata"),
        "plan_status": None if "plan_status" not in full else str(full["plan_status"]),
        "reference": full.get("reference"),
        "scenario": full.get("scenario"),
    }
    scene = _scene(full) if record_trajectory else None
    try:
        agent.reset(a_info)
    except Exception as exc:
        raise EpisodeError(agent, index, "reset", 0, exc) from exc
    act_s = 0.0
    steps = 0
    xs: list[float] = []
    ys: list[float] = []
    while True:
        t0 = time.perf_counter()
        try:
            action = agent.act(obs, a_info)
        except Exception as exc:
            raise EpisodeError(agent, index, "act", steps, exc) from exc
        act_s += time.perf_counter() - t0
        try:
            obs, _reward, terminated, truncated, info = env.step(action)
        except Exception as exc:
            raise EpisodeError(agent, index, "step", steps, exc) from exc
        steps += 1
        if record_trajectory and "true_pose" in info:
            p = info["true_pose"]
            xs.append(round(float(p[0]), 3))
            ys.append(round(float(p[1]), 3))
        if terminated or truncated:
            break
        a_info = agent_info(info, agent)
    metrics = info.get("episode_metrics")
    if metrics is None:
        raise RuntimeError(
            f"episode {index}: the env gave no info['episode_metrics'] at the episode's end"
        )
    result: dict[str, Any] = {
        "metrics": dict(metrics),
        "steps": steps,
        "terminated": bool(terminated),
        "truncated": bool(truncated),
        "compute_ms_per_step": 1e3 * act_s / max(steps, 1),
        "wall_time_s": time.perf_counter() - t_start,
    }
    if record_trajectory:
        result["trajectory"] = {"x": xs, "y": ys}
        result["scene"] = scene
    return result, reset_meta


def error_record(meta: Mapping[str, Any], index: int, message: str, phase: str) -> dict[str, Any]:
    """The record of an episode that failed: the agent's constant fields, the scenario and
    ``error`` (``phase``: reset, act, step, episode, pickle or worker; ``message``). It has no
    ``metrics``; the summary lists its agent as failed (docs/leaderboard.md)."""
    rec: dict[str, Any] = dict(meta)
    rec["index"] = int(index)
    rec["scenario_id"] = f"{meta['split']}/{int(index)}"
    rec["error"] = {"phase": phase, "message": str(message)}
    return rec


def is_error(rec: Mapping[str, Any]) -> bool:
    """True for the record of a failed episode (:func:`error_record`)."""
    return rec.get("error") is not None


def episode_record(
    meta: Mapping[str, Any],
    index: int,
    result: Mapping[str, Any],
    reset_meta: Mapping[str, Any],
) -> dict[str, Any]:
    rec: dict[str, Any] = dict(meta)
    rec["index"] = int(index)
    rec["scenario_id"] = reset_meta.get("scenario_id") or f"{meta['split']}/{index}"
    rec["strata"] = plain(reset_meta.get("strata") or {})
    rec["plan_status"] = plain(reset_meta.get("plan_status"))
    tc = true_conditions_of(result["metrics"])
    if tc is not None:
        rec["true_conditions"] = tc
    rec["steps"] = int(result["steps"])
    rec["terminated"] = bool(result["terminated"])
    rec["truncated"] = bool(result["truncated"])
    metrics = {k: v for k, v in result["metrics"].items() if k != "trajectory"}
    rec["metrics"] = plain(metrics)
    rec["compute_ms_per_step"] = round(float(result["compute_ms_per_step"]), 6)
    rec["wall_time_s"] = round(float(result["wall_time_s"]), 6)
    if "trajectory" in result:
        rec["trajectory"] = plain(result["trajectory"])
        rec["scene"] = plain(result["scene"])
    return rec

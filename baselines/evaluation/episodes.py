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

**Time budgets** (:class:`Budget`; ``--step-budget`` / ``--episode-budget`` on the CLIs): an agent
call (``reset`` or one ``act``) may take at most :data:`STEP_BUDGET_S` seconds and the agent's
calls of one episode together :data:`EPISODE_BUDGET_S`. An agent over budget is stopped and its
episode recorded as failed with ``phase: "timeout"``; the run goes on. The stop is a
``SIGALRM`` raised inside the agent's code (a sleeping or looping agent returns at once); for an
agent stuck in C code or swallowing the exception, the runner's watchdog
(:mod:`baselines.evaluation.workers`) kills the worker :data:`HARD_KILL_GRACE_S` seconds after
the deadline it publishes (:func:`publish_deadlines`).

**Agent code that raises** ``SystemExit``, ``KeyboardInterrupt`` or any other exception gives
an error record: the agent's failure, not the run's. The user's own Ctrl-C (SIGINT delivered to
the runner, :func:`user_interrupts`) still stops the run.

Imports: :mod:`baselines.agents` and ``tractor_gym``.
"""

from __future__ import annotations

import contextlib
import hashlib
import signal
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.agents.base import Agent, agent_info, is_privileged, strip_info
from tractor_gym.conditions import FieldConditions
from tractor_gym.utils import canonical_json, to_plain

__all__ = [
    "ENV_ID",
    "EPISODE_BUDGET_S",
    "HARD_KILL_GRACE_S",
    "STEP_BUDGET_S",
    "TIMING_FIELDS",
    "AgentTimeout",
    "Budget",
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
    "publish_deadlines",
    "resolved_config",
    "run_episode",
    "strip_info",
    "true_conditions_of",
    "user_interrupted",
    "user_interrupts",
]

ENV_ID = "tractor_gym:TractorAvoid-v0"
TIMING_FIELDS = ("compute_ms_per_step", "wall_time_s")

#: Default budget of one agent call (``reset`` or one ``act``), s: the shipped agents take
#: < 0.1 s a step (the MPC ~20 ms), the paper planner's reset < 2 s.
STEP_BUDGET_S = 10.0
#: Default budget of an agent's calls over one episode, s (a 2000-step episode at 0.1 s a step
#: is 200 s).
EPISODE_BUDGET_S = 600.0
#: How long after a missed deadline the runner kills the worker of an agent that did not stop.
HARD_KILL_GRACE_S = 2.0


@dataclass(frozen=True)
class Budget:
    """Time budgets of an agent (s; None: no limit): ``step_s`` per call (``reset`` or one
    ``act``), ``episode_s`` for the calls of one episode together."""

    step_s: float | None = STEP_BUDGET_S
    episode_s: float | None = EPISODE_BUDGET_S

    def __post_init__(self) -> None:
        import math

        for name in ("step_s", "episode_s"):
            v = getattr(self, name)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and v > 0
            ):
                raise ValueError(
                    f"budget.{name} must be a number of seconds > 0 (or None: no limit), got {v!r}"
                )

    @property
    def active(self) -> bool:
        return self.step_s is not None or self.episode_s is not None

    @classmethod
    def from_cli(cls, step_s: float, episode_s: float) -> Budget:
        """From the CLI flags, where 0 means no limit."""
        for flag, v in (("--step-budget", step_s), ("--episode-budget", episode_s)):
            if not (v >= 0):
                raise ValueError(f"{flag} must be >= 0 seconds (0: no limit), got {v!r}")
        return cls(step_s or None, episode_s or None)


class AgentTimeout(BaseException):
    """Raised inside an agent's code when its budget runs out (a BaseException, so that an
    agent's ``except Exception`` does not swallow it)."""


_USER_SIGINT = threading.Event()


def user_interrupted() -> bool:
    """True once the user pressed Ctrl-C (SIGINT reached this process) during
    :func:`run_tasks`: a KeyboardInterrupt is then the user's, not an agent's."""
    return _USER_SIGINT.is_set()


@contextlib.contextmanager
def user_interrupts() -> Iterator[None]:
    """While running tasks in the main thread, a SIGINT marks :func:`user_interrupted` and
    raises KeyboardInterrupt as Python's default handler does."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _USER_SIGINT.clear()

    def handler(signum: int, frame: Any) -> None:
        _USER_SIGINT.set()
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main interpreter
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


# The deadline of the agent call in progress in this (worker) process, shared with the runner's
# watchdog: [pid, deadline (time.monotonic, system-wide on one host), index, agent key number].
_SLOT: dict[str, Any] = {}


def publish_deadlines(slots: Any, i: int) -> None:
    """In a worker process: publish the deadline of each agent call to ``slots[4 i + 1 ...]``
    (the runner's watchdog reads it)."""
    _SLOT.update(array=slots, i=int(i))


def _set_deadline(deadline: float, index: int = -1, key_no: int = -1) -> None:
    slot = _SLOT.get("array")
    if slot is not None:
        i = _SLOT["i"]
        slot[4 * i + 1] = deadline
        slot[4 * i + 2] = index
        slot[4 * i + 3] = key_no


def _on_alarm(signum: int, frame: Any) -> None:
    raise AgentTimeout


@contextlib.contextmanager
def _deadline(limit_s: float | None, index: int, key_no: int) -> Any:
    """Raise AgentTimeout inside the block after ``limit_s`` seconds (SIGALRM, main thread of
    a process that can have one) and publish the deadline to the runner's watchdog."""
    if limit_s is None:
        yield
        return
    use_alarm = hasattr(signal, "setitimer") and (
        threading.current_thread() is threading.main_thread()
    )
    _set_deadline(time.monotonic() + limit_s, index, key_no)
    previous = None
    if use_alarm:
        previous = signal.signal(signal.SIGALRM, _on_alarm)
        signal.setitimer(signal.ITIMER_REAL, max(limit_s, 1e-3))
    try:
        yield
    finally:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)
        _set_deadline(0.0)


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
            "timeout": "over its time budget",
        }[phase]
        super().__init__(
            f"agent {self.agent!r} on scenario index {self.index}, step {step}: {what}: "
            f"{type(cause).__name__}: {cause}"
        )


def _agent_failure(
    agent: Agent, index: int, phase: str, step: int, exc: BaseException
) -> EpisodeError:
    """The EpisodeError for what an agent's code raised; a KeyboardInterrupt of the user
    (:func:`user_interrupted`) is re-raised: it stops the run, not the episode."""
    if isinstance(exc, KeyboardInterrupt) and user_interrupted():
        raise exc
    return EpisodeError(agent, index, phase, step, exc)


class _Clock:
    """An episode's agent-time budget: the limit of the next call and the check after it."""

    def __init__(self, agent: Agent, index: int, budget: Budget | None, key_no: int):
        self.agent, self.index, self.key_no = agent, int(index), key_no
        self.budget = budget if budget is not None and budget.active else None
        self.used_s = 0.0
        self.last_s = 0.0  # the agent's own time in the last call (s), without the timer's cost

    def limit(self, per_call: bool = True) -> float | None:
        """Seconds the next call may take: the step budget (``per_call``) and what is left of
        the episode budget, the smaller; None: no limit."""
        b = self.budget
        if b is None:
            return None
        step_s = b.step_s if per_call else None
        left = None if b.episode_s is None else max(b.episode_s - self.used_s, 1e-3)
        return step_s if left is None else left if step_s is None else min(step_s, left)

    def call(self, fn: Callable[..., Any], *args: Any, phase: str, step: int,
             per_call: bool = True) -> Any:
        """``fn(*args)`` within the budget: EpisodeError (phase ``timeout``) when it ran out
        (stopped, or returned late), (phase ``phase``) when the agent's code raised.
        ``per_call=False``: the episode budget alone limits it (an agent's ``prepare``)."""
        limit = self.limit(per_call)
        t0 = time.perf_counter()
        try:
            with _deadline(limit, self.index, self.key_no):
                t_fn = time.perf_counter()
                out = fn(*args)
                self.last_s = time.perf_counter() - t_fn
        except AgentTimeout:
            raise self._timeout(step, time.perf_counter() - t0, per_call) from None
        except BaseException as exc:  # the agent's code: its failure (the user's Ctrl-C: ours)
            raise _agent_failure(self.agent, self.index, phase, step, exc) from exc
        dt = time.perf_counter() - t0
        self.used_s += dt
        if limit is not None and dt > limit:
            raise self._timeout(step, dt, per_call)
        return out

    def _timeout(self, step: int, dt: float, per_call: bool) -> EpisodeError:
        b = self.budget
        assert b is not None
        over_step = per_call and b.step_s is not None and dt >= b.step_s
        what = (
            f"one call took {dt:.2f} s > the step budget {b.step_s:g} s (--step-budget)"
            if over_step
            else f"its calls took {self.used_s + dt:.2f} s > the episode budget "
            f"{b.episode_s:g} s (--episode-budget)"
        )
        return EpisodeError(self.agent, self.index, "timeout", step, TimeoutError(what))


def run_episode(
    env: Any,
    agent: Agent,
    index: int,
    record_trajectory: bool = False,
    options: Mapping[str, Any] | None = None,
    budget: Budget | None = None,
    key_no: int = -1,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One episode: ``env.reset(seed=index, options={"index": index, **options})`` (a user
    ``options["scenario"]`` takes ``index`` as its noise seed only), then the agent acts on what
    :func:`agent_info` gives it until the episode ends. With ``budget`` the agent's calls are
    timed against it (:class:`Budget`; the agent's one-time ``prepare`` against the episode
    budget only); an agent over budget, or whose code raises anything
    (``SystemExit`` and ``KeyboardInterrupt`` included), raises :class:`EpisodeError`.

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
    clock = _Clock(agent, index, budget, key_no)
    # a one-time load (torch and a model: Agent.prepare; optional for a duck-typed plugin) is
    # limited by the episode budget, not the step budget
    prepare = getattr(agent, "prepare", None)
    if callable(prepare):
        clock.call(prepare, phase="reset", step=0, per_call=False)
    clock.call(agent.reset, a_info, phase="reset", step=0)
    act_s = 0.0
    steps = 0
    xs: list[float] = []
    ys: list[float] = []
    while True:
        action = clock.call(agent.act, obs, a_info, phase="act", step=steps)
        act_s += clock.last_s  # the agent's compute only, not the budget timer around it
        try:
            obs, _reward, terminated, truncated, info = env.step(action)
        except BaseException as exc:  # an action object's own code may raise anything
            raise _agent_failure(agent, index, "step", steps, exc) from exc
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
    ``error`` (``phase``: reset, act, step, timeout, episode, pickle or worker; ``message``).
    It has no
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

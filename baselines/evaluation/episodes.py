"""Evaluate agents on held-out scenarios: one record per episode (floor 6).

:func:`evaluate` runs one agent; :func:`run_tasks` runs many (agent, scenario) episodes over one
pool of worker processes. This module is the one evaluation path of ``baselines``:
:func:`run_episode` (one episode, what every caller runs), :class:`EpisodeWorker` (a worker's
agents and environments, shared by the local pool and the Ray backend), :func:`run_tasks` (the
leaderboard, ``tune``, the collision gallery) and :func:`parallel_map` (the one process pool,
also used by ``reproduce_paper``). The evaluator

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

Workers are started with the ``forkserver`` context (``spawn`` where there is none); each builds
its own environments and keeps ``torch`` to one thread.
"""

from __future__ import annotations

import contextlib
import hashlib
import multiprocessing as mp
import os
import pickle
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from baselines.agents import Agent, make_agent
from tractor_gym.utils import canonical_json, git_commit, to_plain

__all__ = [
    "ENV_ID",
    "TIMING_FIELDS",
    "EpisodeError",
    "EpisodeWorker",
    "EvalRun",
    "Task",
    "agent_info",
    "canonical_json",
    "check_jobs",
    "config_hash",
    "effective_config",
    "episode_key",
    "error_record",
    "evaluate",
    "git_commit",
    "is_error",
    "is_privileged",
    "limit_threads",
    "make_env",
    "parallel_map",
    "plain",
    "prepare_run",
    "run_episode",
    "run_tasks",
    "scenario_indices",
    "split_unpicklable",
    "strip_info",
    "true_conditions_of",
]

ENV_ID = "tractor_gym:TractorAvoid-v0"
TIMING_FIELDS = ("compute_ms_per_step", "wall_time_s")
_HIDDEN_KEYS = ("episode_metrics",)


# --------------------------------------------------------------------------------------- utils
def episode_key(rec: Mapping[str, Any]) -> tuple[str, str, int]:
    """The identity of an episode record within one run: (agent, member, index)."""
    return (rec["agent"], rec.get("member", ""), int(rec["index"]))


def strip_info(info: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``info`` without ``true_*`` keys and ``episode_metrics`` (also inside nested
    mappings): what an agent may see."""
    out: dict[str, Any] = {}
    for key, val in info.items():
        if str(key).startswith("true_") or key in _HIDDEN_KEYS:
            continue
        if isinstance(val, Mapping) and any(str(k).startswith("true_") for k in val):
            val = strip_info(val)
        out[key] = val
    return out


def is_privileged(agent: Any) -> bool:
    """Whether ``agent`` is a privileged bound: its class (or instance) sets ``privileged = True``
    explicitly (a truthy non-bool does not count)."""
    return getattr(agent, "privileged", False) is True


def agent_info(info: Mapping[str, Any], agent: Agent, env: Any = None) -> dict[str, Any]:
    """What ``agent`` receives of ``info``: :func:`strip_info` for a normal agent; the whole info
    but ``episode_metrics`` plus ``true_conditions`` (a mapping of the flat ``true_<condition>``
    keys) for an agent whose class says ``privileged = True`` (:func:`is_privileged`; a bound
    such as ``mpc-truth``, labelled as such).

    With ``env`` (at reset) the env's rich objects are added as agents have always received
    them: ``scenario``, ``reference``, ``detour_windows``, ``action_ranges``, ``strata``
    (``env.unwrapped.rich_info()``; the env's info itself holds only batchable values)."""
    if env is not None:
        rich = getattr(getattr(env, "unwrapped", env), "rich_info", None)
        if callable(rich):
            info = {**info, **rich()}
    if not is_privileged(agent):
        return strip_info(info)
    out = {k: v for k, v in info.items() if k not in _HIDDEN_KEYS}
    from tractor_gym.conditions import REALISM_FIELDS

    true = {k: float(info[f"true_{k}"]) for k in REALISM_FIELDS if f"true_{k}" in info}
    if true:
        out["true_conditions"] = true
    return out


def true_conditions_of(metrics: Mapping[str, Any]) -> dict[str, float] | None:
    """The episode's true conditions (``FieldConditions.to_dict()``) from the episode metrics'
    flat ``true_*`` keys and ``nominal_speed_mps``; None where the env gives none."""
    from tractor_gym.conditions import FieldConditions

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


def _resolved_config(env: Any, passed: Mapping[str, Any]) -> dict[str, Any]:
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
    import gymnasium as gym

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


# --------------------------------------------------------------------------------------- tasks
@dataclass
class Task:
    """One scenario to run for one or more agents (keys into the run's agents mapping); all the
    agents of a task run in the same worker, one after the other, so the scenario is planned
    once per worker and environment config. ``trajectory``: record the true trajectory."""

    index: int
    keys: tuple[str, ...]
    trajectory: bool = False


@dataclass
class EvalRun:
    """What every worker of one run needs (from :func:`prepare_run`): the agents by key, their
    environment configs and the constant fields of their records."""

    agents: dict[str, Agent]
    configs: dict[str, dict[str, Any]]
    meta: dict[str, dict[str, Any]] = field(default_factory=dict)  # per key: record fields


def limit_threads() -> None:
    """One BLAS/OpenMP (and torch) thread in this worker process: the workers share the CPUs."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("MKL_NUM_THREADS", "1")
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


class EpisodeWorker:
    """The state of one worker (a pool process, a Ray worker or this process): the run's agents
    and one environment per distinct config, built on first use."""

    def __init__(self, run: EvalRun):
        self.run = run
        self.envs: dict[str, Any] = {}

    def env_for(self, key: str) -> Any:
        cfg = self.run.configs[key]
        h = canonical_json(cfg)
        if h not in self.envs:
            self.envs[h] = make_env(cfg)
        return self.envs[h]

    def run_task(self, task: Task, emit: Callable[[dict[str, Any]], None]) -> int:
        """Run every agent of ``task``; each record goes to ``emit`` as soon as its episode
        ends. Returns the number of records."""
        for key in task.keys:
            try:
                env = self.env_for(key)
                result, reset_meta = run_episode(
                    env, self.run.agents[key], task.index, task.trajectory
                )
            except EpisodeError as exc:
                emit(error_record(self.run.meta[key], task.index, str(exc), exc.phase))
                continue
            except Exception as exc:  # any failure is the episode's record
                msg = (
                    f"agent {self.run.meta[key]['agent']!r} on scenario index {task.index}: "
                    f"{type(exc).__name__}: {exc}"
                )
                emit(error_record(self.run.meta[key], task.index, msg, "episode"))
                continue
            emit(_record(self.run.meta[key], task.index, result, reset_meta))
        return len(task.keys)

    def close(self) -> None:
        for env in self.envs.values():
            env.close()
        self.envs.clear()


_POOL: dict[str, Any] = {}  # in a pool process of run_tasks: its EpisodeWorker and record queue


def _init_pool_worker(payload: bytes, queue: Any) -> None:
    limit_threads()
    _POOL["worker"] = EpisodeWorker(pickle.loads(payload))
    _POOL["queue"] = queue


def _pool_task(task: Task) -> int:
    return _POOL["worker"].run_task(task, _POOL["queue"].put)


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


def _record(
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


def prepare_run(
    agents: Mapping[str, Agent],
    split: str,
    vehicle: str,
    realism: Any,
    env_extra: Mapping[str, Any] | None = None,
) -> EvalRun:
    """Configs and constant record fields of every agent key (builds one env per distinct
    config to read its resolved config and the split's content hash)."""
    import tractor_gym

    configs: dict[str, dict[str, Any]] = {}
    meta: dict[str, dict[str, Any]] = {}
    cache: dict[str, tuple[str, str, dict[str, Any]]] = {}
    commit = git_commit()
    for key, agent in agents.items():
        cfg = effective_config(agent, split, vehicle, realism, env_extra)
        configs[key] = cfg
        h = canonical_json(cfg)
        if h not in cache:
            env = make_env(cfg)
            try:
                resolved = _resolved_config(env, cfg)
                sh = env.unwrapped.split_hash(split)
            finally:
                env.close()
            cache[h] = (config_hash(resolved), str(sh), resolved)
        chash, shash, _ = cache[h]
        meta[key] = {
            "agent": agent.name,
            "member": str(getattr(agent, "member", "") or ""),
            "agent_version": str(getattr(agent, "version", "")),
            "agent_fingerprint": agent_fingerprint(agent),
            "agent_params": plain(agent.params() if hasattr(agent, "params") else {}),
            "uses_map": bool(getattr(agent, "uses_map", False)),
            "privileged": is_privileged(agent),
            "git_commit": commit,
            "tractor_gym_version": tractor_gym.__version__,
            "env_id": ENV_ID,
            "env_config": plain(cfg),
            "env_config_hash": chash,
            "split": split,
            "split_hash": shash,
            "vehicle": vehicle,
            "realism": plain(realism),
        }
    return EvalRun(dict(agents), configs, meta)


def _mp_context() -> Any:
    methods = mp.get_all_start_methods()
    if "forkserver" in methods:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["baselines.evaluate", "tractor_gym.envs.tractor_avoid"])
        return ctx
    return mp.get_context("spawn")


def check_jobs(jobs: int) -> int:
    """``jobs`` as a worker count: a ValueError for anything but an integer >= 1."""
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or int(jobs) < 1:
        raise ValueError(f"jobs must be an integer >= 1 (worker processes), got {jobs!r}")
    return int(jobs)


def parallel_map(
    fn: Callable[[Any], Any],
    items: Sequence[Any],
    jobs: int = 1,
    on_result: Callable[[Any], None] | None = None,
    *,
    initializer: Callable[..., None] = limit_threads,
    initargs: tuple = (),
) -> list[Any]:
    """``fn(item)`` for every item, in this process (``jobs == 1`` or one item) or over ``jobs``
    worker processes (``forkserver``, else ``spawn``; each runs ``initializer(*initargs)``
    first); ``on_result`` is called here with each result as it arrives. Returns the results in
    the order they finished. ``fn`` must be picklable (a module-level function). A worker that
    dies raises ``concurrent.futures.process.BrokenProcessPool`` here (never a hang)."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    results: list[Any] = []

    def done(res: Any) -> None:
        results.append(res)
        if on_result is not None:
            on_result(res)

    jobs = check_jobs(jobs)
    if jobs == 1 or len(items) <= 1:
        for item in items:
            done(fn(item))
        return results
    with ProcessPoolExecutor(
        min(jobs, len(items)), mp_context=_mp_context(), initializer=initializer, initargs=initargs
    ) as pool:
        pending = {pool.submit(fn, item) for item in items}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                done(fut.result())
    return results


def split_unpicklable(
    run: EvalRun, tasks: Sequence[Task]
) -> tuple[EvalRun, list[Task], list[dict[str, Any]]]:
    """The run without the agents that cannot be pickled (every worker, and with ``jobs == 1``
    every run, gets a pickled copy), the tasks without them, and an error record for each of
    their episodes."""
    bad: dict[str, str] = {}
    for key, agent in run.agents.items():
        try:
            pickle.loads(pickle.dumps(agent))
        except Exception as exc:  # any pickling failure is the agent's
            bad[key] = (
                f"agent {run.meta[key]['agent']!r} cannot be pickled (each worker, also with "
                f"jobs=1, runs a pickled copy): {type(exc).__name__}: {exc}"
            )
    if not bad:
        return run, list(tasks), []
    errors = [
        error_record(run.meta[k], t.index, bad[k], "pickle")
        for t in tasks
        for k in t.keys
        if k in bad
    ]
    keep = EvalRun(
        {k: a for k, a in run.agents.items() if k not in bad},
        {k: c for k, c in run.configs.items() if k not in bad},
        {k: m for k, m in run.meta.items() if k not in bad},
    )
    left = [
        Task(t.index, ks, t.trajectory)
        for t in tasks
        if (ks := tuple(k for k in t.keys if k not in bad))
    ]
    return keep, left, errors


#: How often a task whose worker died is run again (alone, in a fresh worker) before its
#: episode is recorded as failed.
WORKER_RETRIES = 1


def _pool_generation(
    payload: bytes, tasks: Sequence[Task], n_proc: int, got: Callable[[dict[str, Any]], None]
) -> list[Task]:
    """Run ``tasks`` over a fresh pool of ``n_proc`` workers, records to ``got``. Returns []
    when every task finished, else the tasks that were running when a worker died (the pool
    is then shut down; the caller re-runs what has no record: the suspects alone, the rest in
    the next pool)."""
    import queue as queue_mod
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    ctx = _mp_context()
    q = ctx.Queue()
    pool = ProcessPoolExecutor(
        n_proc, mp_context=ctx, initializer=_init_pool_worker, initargs=(payload, q)
    )
    futs = {pool.submit(_pool_task, t): t for t in tasks}
    broken: list[Task] = []
    expected = sum(len(t.keys) for t in tasks)
    n = 0

    def take(timeout: float) -> None:
        nonlocal n
        got(q.get(timeout=timeout))
        n += 1

    running: set[int] = set()  # ids of the tasks in the workers at the last look

    def is_broken(f: Any) -> bool:
        return f.done() and isinstance(f.exception(), BrokenProcessPool)

    try:
        while True:
            with contextlib.suppress(queue_mod.Empty):
                take(0.1)
            if any(is_broken(f) for f in futs):
                # a dead worker fails every pending task: the suspects are those that were
                # running (the others go back to the queue), else all of them
                lost = [(f, t) for f, t in futs.items() if not f.done() or is_broken(f)]
                broken = [t for f, t in lost if id(f) in running] or [t for _, t in lost]
                break
            if all(f.done() for f in futs):
                for f in futs:
                    if f.exception() is not None:
                        raise f.exception()
                break
            running = {id(f) for f in futs if f.running()}
        while n < expected:  # records already sent: drain them (a lost one is re-run)
            try:
                take(10.0 if not broken else 0.5)
            except queue_mod.Empty:
                break
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        q.close()
    return broken


def _run_pool(
    run: EvalRun, tasks: Sequence[Task], jobs: int, done: Callable[[dict[str, Any]], None]
) -> None:
    """Tasks over ``jobs`` workers; a dead worker (os._exit, a segfault, the OOM killer) is
    detected by the pool at once: the episodes it may have been running are re-run, one per
    fresh worker, and an episode whose worker dies again is recorded as failed."""
    payload = pickle.dumps(run)
    have: set[tuple[int, str]] = set()
    by_ident = {(m["agent"], m["member"]): k for k, m in run.meta.items()}

    def got(rec: dict[str, Any]) -> None:
        ident = (int(rec["index"]), by_ident[(rec["agent"], rec["member"])])
        if ident in have:
            return
        have.add(ident)
        done(rec)

    def missing(ts: Sequence[Task]) -> list[Task]:
        out = []
        for t in ts:
            ks = tuple(k for k in t.keys if (t.index, k) not in have)
            if ks:
                out.append(Task(t.index, ks, t.trajectory))
        return out

    todo = list(tasks)
    while todo:
        before = len(have)
        suspects = missing(_pool_generation(payload, todo, min(jobs, len(todo)), got))
        if not suspects and len(have) == before:
            suspects = missing(todo)  # no progress at all: run each alone (always ends)
        suspect_ids = {(t.index, k) for t in suspects for k in t.keys}
        for t in suspects:  # alone in a fresh worker each: an innocent neighbour just runs
            for k in t.keys:
                single = Task(t.index, (k,), t.trajectory)
                for _attempt in range(WORKER_RETRIES):
                    if not missing(_pool_generation(payload, [single], 1, got)):
                        break
                if (t.index, k) not in have:
                    msg = (
                        f"agent {run.meta[k]['agent']!r} on scenario index {t.index}: the worker "
                        f"process died (os._exit, a crash or the OOM killer) while running the "
                        f"episode, also when retried {WORKER_RETRIES}x alone in a fresh worker"
                    )
                    got(error_record(run.meta[k], t.index, msg, "worker"))
        todo = [
            Task(t.index, ks, t.trajectory)
            for t in missing(todo)
            if (ks := tuple(k for k in t.keys if (t.index, k) not in suspect_ids))
        ]


def run_tasks(
    run: EvalRun,
    tasks: Sequence[Task],
    jobs: int = 1,
    progress: bool = True,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    desc: str = "episodes",
) -> list[dict[str, Any]]:
    """Run ``tasks`` in this process (``jobs == 1``) or over ``jobs`` worker processes;
    ``on_record`` is called in this process with each record as soon as its episode ends
    (workers stream records through a queue, not task by task). Returns the records sorted by
    (agent, member, index), one per (task, agent key).

    A failing episode (the agent raises, returns an action the env rejects, cannot be pickled,
    or its worker process dies twice) gives an error record (:func:`error_record`) and the run
    goes on."""
    jobs = check_jobs(jobs)
    total = sum(len(t.keys) for t in tasks)
    records: list[dict[str, Any]] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, desc=desc, unit="ep", dynamic_ncols=True, file=sys.stderr)

    def done(rec: dict[str, Any]) -> None:
        records.append(rec)
        if on_record is not None:
            on_record(rec)
        if bar is not None:
            bar.update(1)
            m = rec.get("metrics") or {}
            status = "FAILED" if is_error(rec) else m.get("termination")
            bar.set_postfix_str(f"{rec['agent']} #{rec['index']} {status}")

    worker = None
    try:
        run, tasks, errors = split_unpicklable(run, tasks)
        for rec in errors:
            done(rec)
        if not tasks:
            pass
        elif jobs == 1:  # (with jobs >= 2 even one task runs in a worker: it may kill it)
            limit_threads()
            worker = EpisodeWorker(pickle.loads(pickle.dumps(run)))
            for t in tasks:
                worker.run_task(t, done)
        else:
            _run_pool(run, tasks, jobs, done)
    finally:
        if bar is not None:
            bar.close()
        if worker is not None:
            worker.close()
    records.sort(key=lambda r: (r["agent"], r["member"], r["index"]))
    return records


# ------------------------------------------------------------------------------------ evaluate
def evaluate(
    agent: Agent | str,
    split: str = "test",
    episodes: int | None = None,
    vehicle: str = "df2204",
    realism: Any = "field",
    indices: Iterable[int] | None = None,
    jobs: int = 1,
    progress: bool = True,
    *,
    env_config: Mapping[str, Any] | None = None,
    trajectories: Iterable[int] = (),
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict]:
    """Evaluate one agent (an :class:`Agent` or a spec for :func:`make_agent`) on scenarios of
    ``split``: ``indices`` if given, else the first ``episodes`` (default: all of the split).

    Returns one record per episode, sorted by index: agent name, member, version, fingerprint
    and parameters, git commit, tractor_gym version, env id, env config and its hash, split and
    its content hash, index, scenario_id, strata, plan status, ``metrics`` (every episode
    metric of the env), steps, ``compute_ms_per_step`` (the agent's ``act`` time) and
    ``wall_time_s``; with ``trajectories`` (indices) also the true trajectory and the scene.
    Deterministic: the same agent on the same scenarios gives the same records except the
    timing fields (:data:`TIMING_FIELDS`).
    """
    agent = make_agent(agent)
    idx = scenario_indices(split, episodes, indices)
    key = f"{agent.name}#{getattr(agent, 'member', '')}"
    run = prepare_run({key: agent}, split, vehicle, realism, env_config)
    traj = set(int(i) for i in trajectories)
    tasks = [Task(i, (key,), i in traj) for i in idx]
    return run_tasks(run, tasks, jobs, progress, on_record, desc=agent.name)


def scenario_indices(
    split: str, episodes: int | None = None, indices: Iterable[int] | None = None
) -> list[int]:
    """The scenario indices to run: ``indices`` if given, else the first ``episodes`` of
    ``split`` (default: all of a bounded split)."""
    from tractor_gym.generator import split_size

    if indices is not None:
        return [int(i) for i in indices]
    size = split_size(split)
    if episodes is not None and int(episodes) < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if size is None:
        if episodes is None:
            raise ValueError(f"split {split!r} is unbounded: give episodes or indices")
        return list(range(int(episodes)))
    if episodes is not None and int(episodes) > size:
        raise ValueError(
            f"episodes={episodes} but split {split!r} has {size} scenarios: give at most {size} "
            f"(or leave it out for all of them)"
        )
    n = size if episodes is None else int(episodes)
    return list(range(n))

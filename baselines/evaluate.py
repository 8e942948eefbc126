"""Evaluate agents on held-out scenarios: one record per episode (floor 6).

:func:`evaluate` runs one agent; :func:`run_tasks` runs many (agent, scenario) episodes over one
pool of worker processes. This module is the one evaluation path of ``baselines``:
:func:`run_episode` (one episode, what every caller runs), :class:`EpisodeWorker` (a worker's
agents and environments, shared by the local pool and the Ray backend), :func:`run_tasks` (the
leaderboard, ``tune``, the collision gallery) and :func:`parallel_map` (the one process pool,
also used by ``reproduce_paper``). The evaluator

- resets the environment with ``seed=index``: scenario ``index`` of the split, and the slip and
  sensor noise of that scenario (the env draws it from its own per-scenario stream), so every
  agent meets the same scenarios and the same noise (paired evaluation);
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
    "EpisodeWorker",
    "EvalRun",
    "Task",
    "agent_info",
    "canonical_json",
    "config_hash",
    "effective_config",
    "episode_key",
    "evaluate",
    "git_commit",
    "is_privileged",
    "limit_threads",
    "make_env",
    "parallel_map",
    "plain",
    "prepare_run",
    "run_episode",
    "run_tasks",
    "scenario_indices",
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


def agent_info(info: Mapping[str, Any], agent: Agent) -> dict[str, Any]:
    """What ``agent`` receives of ``info``: :func:`strip_info` for a normal agent; the whole info
    but ``episode_metrics`` plus ``true_conditions`` (a mapping of the flat ``true_<condition>``
    keys) for an agent whose class says ``privileged = True`` (:func:`is_privileged`; a bound
    such as ``mpc-truth``, labelled as such)."""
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
    ``env_config`` overrides, then ``extra``."""
    cfg: dict[str, Any] = {"split": split, "vehicle": vehicle, "realism": realism}
    cfg.update(dict(getattr(agent, "env_config", {}) or {}))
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


def run_episode(
    env: Any,
    agent: Agent,
    index: int,
    record_trajectory: bool = False,
    options: Mapping[str, Any] | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One episode: ``env.reset(seed=index, options=options)``, then the agent acts on the
    stripped info (:func:`strip_info`) until the episode ends.

    Returns ``(result, reset_meta)``: result holds the episode metrics, the step count, the
    agent's compute time and (with ``record_trajectory``) the trajectory of the true rear-axle
    pose and the scene; reset_meta the reset info's ``scenario_id``, ``strata``,
    ``plan_status``, ``reference`` and ``scenario``."""
    t_start = time.perf_counter()
    obs, info = env.reset(seed=int(index), options=None if options is None else dict(options))
    a_info = agent_info(info, agent)
    reset_meta = {
        "scenario_id": info.get("scenario_id"),
        "strata": info.get("strata"),
        "plan_status": info.get("plan_status"),
        "reference": info.get("reference"),
        "scenario": info.get("scenario"),
    }
    scene = _scene(info) if record_trajectory else None
    agent.reset(a_info)
    act_s = 0.0
    steps = 0
    xs: list[float] = []
    ys: list[float] = []
    while True:
        t0 = time.perf_counter()
        action = agent.act(obs, a_info)
        act_s += time.perf_counter() - t0
        obs, _reward, terminated, truncated, info = env.step(action)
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
            env = self.env_for(key)
            result, reset_meta = run_episode(env, self.run.agents[key], task.index, task.trajectory)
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
    the order they finished. ``fn`` must be picklable (a module-level function)."""
    results: list[Any] = []

    def done(res: Any) -> None:
        results.append(res)
        if on_result is not None:
            on_result(res)

    jobs = max(1, int(jobs))
    if jobs == 1 or len(items) <= 1:
        for item in items:
            done(fn(item))
        return results
    ctx = _mp_context()
    with ctx.Pool(min(jobs, len(items)), initializer=initializer, initargs=initargs) as pool:
        for res in pool.imap_unordered(fn, list(items), chunksize=1):
            done(res)
    return results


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
    (agent, member, index)."""
    import queue as queue_mod

    jobs = max(1, int(jobs))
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
            bar.set_postfix_str(f"{rec['agent']} #{rec['index']} {m.get('termination')}")

    worker = None
    try:
        if total == 0:
            pass
        elif jobs == 1 or len(tasks) == 1:
            limit_threads()
            worker = EpisodeWorker(pickle.loads(pickle.dumps(run)))
            for t in tasks:
                worker.run_task(t, done)
        else:
            ctx = _mp_context()
            q = ctx.Queue()
            n_proc = min(jobs, len(tasks))
            payload = pickle.dumps(run)
            with ctx.Pool(n_proc, initializer=_init_pool_worker, initargs=(payload, q)) as pool:
                res = pool.map_async(_pool_task, list(tasks), chunksize=1)
                got = 0
                while got < total:
                    try:
                        rec = q.get(timeout=0.2)
                    except queue_mod.Empty:
                        if res.ready():
                            res.get()  # re-raises a worker's exception
                            while got < total:  # finished: drain what is left
                                done(q.get(timeout=10.0))
                                got += 1
                        continue
                    done(rec)
                    got += 1
                res.get()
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
    if size is None:
        if episodes is None:
            raise ValueError(f"split {split!r} is unbounded: give episodes or indices")
        return list(range(int(episodes)))
    n = size if episodes is None else min(int(episodes), size)
    if n < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    return list(range(n))

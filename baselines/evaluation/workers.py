"""Workers and the process pool (floor 7): many episodes over one pool of workers.

:func:`evaluate` runs one agent; :func:`run_tasks` runs many (agent, scenario) episodes over one
pool of worker processes: :class:`EpisodeWorker` (a worker's agents and environments, shared by
the local pool and the Ray backend, :mod:`baselines.evaluation.distributed`), :func:`run_tasks`
(the leaderboard, ``tune``, the collision gallery) and :func:`parallel_map` (the one process
pool, also used by the paper reproduction). Every episode is
:func:`baselines.evaluation.episodes.run_episode`.

Workers are started with the ``forkserver`` context (``spawn`` where there is none); each builds
its own environments and keeps ``torch`` to one thread.

Imports: :mod:`baselines.agents`, :mod:`baselines.evaluation.episodes` and ``tractor_gym``.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import queue as queue_mod
import signal
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import tractor_gym
from baselines.agents.base import Agent, is_privileged
from baselines.agents.registry import make_agent
from baselines.evaluation.episodes import (
    ENV_ID,
    HARD_KILL_GRACE_S,
    Budget,
    EpisodeError,
    agent_fingerprint,
    config_hash,
    effective_config,
    episode_record,
    error_record,
    is_error,
    make_env,
    plain,
    publish_deadlines,
    resolved_config,
    run_episode,
    user_interrupted,
    user_interrupts,
)
from baselines.evaluation.processes import (
    die_with_runner,
    kill_pids,
    mp_context,
    publish_pid,
    single_worker_context,
)
from tractor_gym.generator import split_size
from tractor_gym.utils import canonical_json, git_commit, git_dirty

__all__ = [
    "EpisodeWorker",
    "EvalRun",
    "Task",
    "check_jobs",
    "evaluate",
    "limit_threads",
    "parallel_map",
    "prepare_run",
    "run_tasks",
    "scenario_indices",
    "split_unpicklable",
]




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
    budget: Budget = field(default_factory=Budget)  # the agents' time budgets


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
        self.key_no = {k: i for i, k in enumerate(run.meta or run.agents)}
        self._pristine: dict[str, bytes] = {}  # agents as shipped, to restore after a timeout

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
            agent = self.run.agents[key]
            if key not in self._pristine:
                with contextlib.suppress(Exception):  # (split_unpicklable checked it)
                    self._pristine[key] = pickle.dumps(agent)
            try:
                env = self.env_for(key)
                result, reset_meta = run_episode(
                    env,
                    agent,
                    task.index,
                    task.trajectory,
                    budget=self.run.budget,
                    key_no=self.key_no.get(key, -1),
                )
            except EpisodeError as exc:
                emit(error_record(self.run.meta[key], task.index, str(exc), exc.phase))
                if exc.phase == "timeout" and key in self._pristine:
                    # stopped in the middle of its code: the next episode gets a fresh copy
                    self.run.agents[key] = pickle.loads(self._pristine[key])
                continue
            except BaseException as exc:  # any failure is the episode's record
                if isinstance(exc, KeyboardInterrupt) and user_interrupted():
                    raise
                msg = (
                    f"agent {self.run.meta[key]['agent']!r} on scenario index {task.index}: "
                    f"{type(exc).__name__}: {exc}"
                )
                emit(error_record(self.run.meta[key], task.index, msg, "episode"))
                continue
            emit(episode_record(self.run.meta[key], task.index, result, reset_meta))
        return len(task.keys)

    def close(self) -> None:
        for env in self.envs.values():
            env.close()
        self.envs.clear()


_POOL: dict[str, Any] = {}  # in a pool process of run_tasks: its EpisodeWorker and record queue


def _init_worker(
    runner_pid: int,
    slots: Any,
    slot_next: Any,
    deadlines: bool,
    initializer: Callable[..., None],
    initargs: tuple,
) -> None:
    """A worker of this module's pools (:func:`parallel_map`'s and the episode pool's): dies
    with its runner, publishes its pid in ``slots`` (for the runner to kill it on an error or
    Ctrl-C) and, with ``deadlines``, the deadline of each agent call (for the watchdog), then
    ``initializer(*initargs)``."""
    die_with_runner(runner_pid)
    i = publish_pid(slots, slot_next)
    if deadlines:
        publish_deadlines(slots, i)
    initializer(*initargs)


def _init_episode_worker(payload: bytes, queue: Any) -> None:
    """The episode pool's worker: one thread (:func:`limit_threads`), the run's EpisodeWorker
    (unpickled after the limit: agents may import torch) and the record queue."""
    limit_threads()
    _POOL["worker"] = EpisodeWorker(pickle.loads(payload))
    _POOL["queue"] = queue


def _pool_task(task: Task) -> int:
    return _POOL["worker"].run_task(task, _POOL["queue"].put)


def prepare_run(
    agents: Mapping[str, Agent],
    split: str,
    vehicle: str,
    realism: Any,
    env_extra: Mapping[str, Any] | None = None,
    budget: Budget | None = None,
) -> EvalRun:
    """Configs and constant record fields of every agent key (builds one env per distinct
    config to read its resolved config and the split's content hash); ``budget``: the agents'
    time budgets (default :class:`Budget`). An agent whose ``name`` is not a non-empty string,
    or whose ``params()`` raises, is a ValueError naming it."""
    configs: dict[str, dict[str, Any]] = {}
    meta: dict[str, dict[str, Any]] = {}
    cache: dict[str, tuple[str, str, dict[str, Any]]] = {}
    commit, dirty = git_commit(), git_dirty()
    for key, agent in agents.items():
        name = getattr(agent, "name", None)
        if not isinstance(name, str) or not name:
            raise ValueError(
                f"agent {key!r}: its name must be a non-empty string, got {name!r} "
                f"({type(agent).__name__}.name)"
            )
        try:
            params = plain(agent.params() if hasattr(agent, "params") else {})
            canonical_json(params)
        except BaseException as exc:  # the agent's code
            if isinstance(exc, KeyboardInterrupt) and user_interrupted():
                raise
            raise ValueError(
                f"agent {name!r}: params() failed or is not JSON-like: "
                f"{type(exc).__name__}: {exc}"
            ) from None
        cfg = effective_config(agent, split, vehicle, realism, env_extra)
        configs[key] = cfg
        h = canonical_json(cfg)
        if h not in cache:
            env = make_env(cfg)
            try:
                resolved = resolved_config(env, cfg)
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
            "agent_params": params,
            "uses_map": bool(getattr(agent, "uses_map", False)),
            "privileged": is_privileged(agent),
            "git_commit": commit,
            "git_dirty": dirty,
            "tractor_gym_version": tractor_gym.__version__,
            "env_id": ENV_ID,
            "env_config": plain(cfg),
            "env_config_hash": chash,
            "split": split,
            "split_hash": shash,
            "vehicle": vehicle,
            "realism": plain(realism),
        }
    return EvalRun(dict(agents), configs, meta, budget if budget is not None else Budget())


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
    n_proc = min(jobs, len(items))
    ctx = mp_context()
    pids = ctx.Array("d", 4 * n_proc, lock=False)  # the workers' pids (slots of 4, as the pool's)
    pid_next = ctx.Value("i", 0)
    pool = ProcessPoolExecutor(
        n_proc,
        mp_context=ctx,
        initializer=_init_worker,
        initargs=(os.getpid(), pids, pid_next, False, initializer, initargs),
    )
    normal = False
    try:
        pending = {pool.submit(fn, item) for item in items}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                done(fut.result())
        normal = True
    finally:
        if not normal:  # an error or Ctrl-C: a worker may be deep in a long item
            kill_pids(pids[4 * i] for i in range(min(int(pid_next.value), n_proc)))
        pool.shutdown(wait=True, cancel_futures=True)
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
        except BaseException as exc:  # any pickling failure is the agent's (its __reduce__...)
            if isinstance(exc, KeyboardInterrupt) and user_interrupted():
                raise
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
        run.budget,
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
    run: EvalRun,
    payload: bytes,
    tasks: Sequence[Task],
    n_proc: int,
    got: Callable[[dict[str, Any]], None],
    ctx: Any = None,
) -> list[Task]:
    """Run ``tasks`` over a fresh pool of ``n_proc`` workers (of the multiprocessing context
    ``ctx``, default :func:`mp_context`), records to ``got``. Returns []
    when every task finished, else the tasks that were running when a worker died (the pool
    is then shut down; the caller re-runs what has no record: the suspects alone, the rest in
    the next pool).

    The watchdog: each worker publishes the deadline of the agent call it is in; a worker
    still in it :data:`HARD_KILL_GRACE_S` after the deadline (its agent ignored SIGALRM) gets
    its episode recorded as ``timeout`` and is killed. On any exit but the normal one (an
    error, the user's Ctrl-C) every worker is killed before the pool is shut down."""
    ctx = ctx or mp_context()
    q = ctx.Queue()
    slots = ctx.Array("d", 4 * n_proc, lock=False)  # per worker: pid, deadline, index, key no
    slot_next = ctx.Value("i", 0)
    keys = list(run.meta or run.agents)
    pool = ProcessPoolExecutor(
        n_proc,
        mp_context=ctx,
        initializer=_init_worker,
        initargs=(os.getpid(), slots, slot_next, True, _init_episode_worker, (payload, q)),
    )
    futs = {pool.submit(_pool_task, t): t for t in tasks}
    broken: list[Task] = []
    expected = sum(len(t.keys) for t in tasks)
    n = 0

    def take(timeout: float) -> None:
        nonlocal n
        got(q.get(timeout=timeout))
        n += 1

    def watchdog() -> None:
        now = time.monotonic()
        for i in range(min(int(slot_next.value), n_proc)):
            pid, deadline, index, key_no = slots[4 * i : 4 * i + 4]
            if deadline <= 0 or now <= deadline + HARD_KILL_GRACE_S or not 0 <= key_no < len(keys):
                continue
            key = keys[int(key_no)]
            meta = run.meta[key]
            b = run.budget
            msg = (
                f"agent {meta['agent']!r} on scenario index {int(index)}: over its time budget "
                f"(step {b.step_s} s, episode {b.episode_s} s; --step-budget, --episode-budget) "
                f"and still running {HARD_KILL_GRACE_S:g} s later (it ignored the stop): its "
                "worker process was killed"
            )
            got(error_record(meta, int(index), msg, "timeout"))
            slots[4 * i + 1] = 0.0
            with contextlib.suppress(ProcessLookupError):
                os.kill(int(pid), signal.SIGKILL)

    running: set[int] = set()  # ids of the tasks in the workers at the last look

    def is_broken(f: Any) -> bool:
        return f.done() and isinstance(f.exception(), BrokenProcessPool)

    normal = False
    try:
        while True:
            with contextlib.suppress(queue_mod.Empty):
                take(0.1)
            if run.budget.active:
                watchdog()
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
        normal = True
    finally:
        if not normal:
            kill_pids(slots[4 * i] for i in range(min(int(slot_next.value), n_proc)))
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
    ctx = single_worker_context() if jobs == 1 else mp_context()
    for stream in (sys.stdout, sys.stderr):  # a forked worker must not repeat buffered text
        with contextlib.suppress(Exception):
            stream.flush()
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
        suspects = missing(_pool_generation(run, payload, todo, min(jobs, len(todo)), got, ctx))
        if not suspects and len(have) == before:
            suspects = missing(todo)  # no progress at all: run each alone (always ends)
        suspect_ids = {(t.index, k) for t in suspects for k in t.keys}
        for t in suspects:  # alone in a fresh worker each: an innocent neighbour just runs
            for k in t.keys:
                single = Task(t.index, (k,), t.trajectory)
                for _attempt in range(WORKER_RETRIES):
                    if not missing(_pool_generation(run, payload, [single], 1, got, ctx)):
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
        with user_interrupts():
            run, tasks, errors = split_unpicklable(run, tasks)
            for rec in errors:
                done(rec)
            if not tasks:
                pass
            elif jobs == 1 and not run.budget.active:  # in this process: nothing can stop it
                limit_threads()
                worker = EpisodeWorker(pickle.loads(pickle.dumps(run)))
                for t in tasks:
                    worker.run_task(t, done)
            else:  # in workers (one with jobs=1: where an agent over budget can be stopped)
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
    budget: Budget | None = None,
) -> list[dict]:
    """Evaluate one agent (an :class:`Agent` or a spec for :func:`make_agent`) on scenarios of
    ``split``: ``indices`` if given, else the first ``episodes`` (default: all of the split).

    Returns one record per episode, sorted by index: agent name, member, version, fingerprint
    and parameters, git commit, tractor_gym version, env id, env config and its hash, split and
    its content hash, index, scenario_id, strata, plan status, ``metrics`` (every episode
    metric of the env), steps, ``compute_ms_per_step`` (the agent's ``act`` time) and
    ``wall_time_s``; with ``trajectories`` (indices) also the true trajectory and the scene.
    ``budget``: the agent's time budgets (:class:`Budget`; default on, so the agent runs in a
    worker process also with ``jobs=1``; ``Budget(None, None)``: no limit, in this process).
    Deterministic: the same agent on the same scenarios gives the same records except the
    timing fields (:data:`TIMING_FIELDS`).
    """
    agent = make_agent(agent)
    idx = scenario_indices(split, episodes, indices)
    key = f"{agent.name}#{getattr(agent, 'member', '')}"
    run = prepare_run({key: agent}, split, vehicle, realism, env_config, budget)
    traj = set(int(i) for i in trajectories)
    tasks = [Task(i, (key,), i in traj) for i in idx]
    return run_tasks(run, tasks, jobs, progress, on_record, desc=agent.name)


def scenario_indices(
    split: str, episodes: int | None = None, indices: Iterable[int] | None = None
) -> list[int]:
    """The scenario indices to run: ``indices`` if given, else the first ``episodes`` of
    ``split`` (default: all of a bounded split)."""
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

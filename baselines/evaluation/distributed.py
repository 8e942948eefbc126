"""Run leaderboard episodes and PPO training seeds as Ray tasks (optional extra ``distributed``).

::

    python -m baselines.leaderboard --backend ray --episodes 20        # local Ray instance
    RAY_ADDRESS=HEAD:6379 python -m baselines.leaderboard --backend ray
    python -m baselines.train_ppo --seeds 0-2 --backend ray --out models/ppo/TractorAvoid-v0

Only Ray's core is used (tasks), not RLlib: Ray 2.60's RLlib extra pins gymnasium 1.2.2, older than
tractor-gym's. The cluster comes from ``RAY_ADDRESS`` (``ray start --head`` on one machine,
``ray start --address=HEAD:6379`` on the others) or, when unset, a local Ray instance is started.
Every node must hold this checkout at the same path (workers import it through ``PYTHONPATH``),
and training runs need their output directory on storage every node sees.

Results are identical to a local run: a task evaluates a fixed chunk of the leaderboard's
:class:`~baselines.evaluation.workers.Task` s (one scenario index, every agent that still needs it) with the
same code as the local backend (:func:`baselines.evaluation.workers.prepare_run` on the driver, a
:class:`baselines.evaluation.workers.EpisodeWorker` in the worker), returns its records only when the whole chunk has
finished, and the driver merges them keyed by (agent, member, index) (:func:`merge_records`). A
task that raises or whose worker dies is retried (``max_retries``, ``retry_exceptions``); a retry
re-runs the whole chunk and only one attempt's records ever reach the driver, so an episode is
never counted twice, and a missing one is an error.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import pickle
import sys
import uuid
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from baselines.evaluation.episodes import episode_key
from baselines.evaluation.workers import EpisodeWorker, limit_threads

__all__ = [
    "DEFAULT_RETRIES",
    "episode_key",
    "init_ray",
    "merge_records",
    "ray_map",
    "run_episodes_ray",
    "train_seeds_ray",
]

DEFAULT_RETRIES = 3
ROOT = Path(__file__).resolve().parent.parent
#: Chunks per cluster CPU when the chunk size is automatic (load balance vs per-task overhead).
CHUNKS_PER_CPU = 4
MAX_CHUNK = 25


def init_ray(address: str | None = None, num_cpus: int | None = None) -> None:
    """Connect to ``address`` / ``RAY_ADDRESS``, or start a local instance (idempotent)."""
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise ValueError("--backend ray needs Ray: pip install 'tractor-gym[distributed]'") from exc
    if ray.is_initialized():
        return
    address = address or os.environ.get("RAY_ADDRESS") or None
    kwargs: dict[str, Any] = {"ignore_reinit_error": True, "log_to_driver": False}
    if address:
        kwargs["address"] = address
    else:
        kwargs.update(num_cpus=num_cpus, include_dashboard=False)
    # Workers must import this checkout's packages: put it first on their Python path (keeping
    # the driver's own PYTHONPATH), one thread per BLAS/OpenMP pool.
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    env = {"PYTHONPATH": path, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    kwargs["runtime_env"] = {"env_vars": env}
    ray.init(**kwargs)


def cluster_cpus() -> int:
    import ray

    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def ray_map(
    fn: Callable[..., Any],
    arg_list: Sequence[tuple],
    *,
    max_retries: int = DEFAULT_RETRIES,
    num_cpus: float = 1.0,
    progress: bool = True,
    desc: str = "ray tasks",
    on_result: Callable[[int, Any], None] | None = None,
) -> list[Any]:
    """Run ``fn(*args)`` for every args tuple as a Ray task; results in input order.

    Each task is retried up to ``max_retries`` times on an exception (``retry_exceptions``) or a
    lost worker. ``on_result(i, result)`` is called in this process as each task finishes. If a
    task still fails, the tasks not yet finished are cancelled and its error is raised (a
    ``RayTaskError`` that is also an instance of the task's own exception type).
    """
    import ray

    remote = ray.remote(num_cpus=num_cpus, max_retries=max_retries, retry_exceptions=True)(fn)
    index = {remote.remote(*args): i for i, args in enumerate(arg_list)}
    results: list[Any] = [None] * len(index)
    pending = list(index)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(pending), desc=desc, unit="task", dynamic_ncols=True, file=sys.stderr)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                i = index.pop(ref)
                results[i] = ray.get(ref)
                if on_result is not None:
                    on_result(i, results[i])
                if bar is not None:
                    bar.update(1)
    except BaseException:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref)
        raise
    finally:
        if bar is not None:
            bar.close()
    return results


def merge_records(
    chunks: Iterable[list[dict]], key: Callable[[dict], tuple], expected: Iterable[tuple]
) -> list[dict]:
    """Merge per-task record lists: exactly one record per expected key, in ``expected`` order."""
    by_key: dict[tuple, dict] = {}
    for chunk in chunks:
        for rec in chunk:
            k = key(rec)
            if k in by_key:
                raise ValueError(f"episode {k} was returned twice by the Ray tasks")
            by_key[k] = rec
    expected = list(expected)
    missing = [k for k in expected if k not in by_key]
    if missing:
        raise ValueError(
            f"{len(missing)} episodes missing from the Ray results, e.g. {missing[:3]}"
        )
    extra = set(by_key) - set(expected)
    if extra:
        raise ValueError(f"unexpected episodes in the Ray results: {sorted(extra)[:3]}")
    return [by_key[k] for k in expected]


# ------------------------------------------------------------------------------ leaderboard
_WORKER_RUN: dict[str, Any] = {}  # in a Ray worker: the run payload's digest and its worker


@contextlib.contextmanager
def _in_dir(cwd: str | None):
    """Run in the driver's working directory when this node has it (relative agent paths such
    as ``sb3:runs/ppo/seed0`` then mean the same as on the driver)."""
    if cwd and os.path.isdir(cwd) and os.getcwd() != cwd:
        with contextlib.chdir(cwd):
            yield
    else:
        yield


def _eval_chunk(payload: bytes, tasks: Sequence[Any], cwd: str | None = None) -> list[dict]:
    """Ray task: every episode of ``tasks`` (evaluate.Task) with the local backend's code; the
    records of the whole chunk, returned only when it has finished."""
    digest = hashlib.sha256(payload).hexdigest()
    with _in_dir(cwd):
        if _WORKER_RUN.get("digest") != digest:  # a new run: (re)build this worker's state
            old = _WORKER_RUN.pop("worker", None)
            if old is not None:
                with contextlib.suppress(Exception):
                    old.close()
            limit_threads()
            _WORKER_RUN["worker"] = EpisodeWorker(pickle.loads(payload))
            _WORKER_RUN["digest"] = digest
        if "torch" in sys.modules:
            sys.modules["torch"].set_num_threads(1)
        worker: EpisodeWorker = _WORKER_RUN["worker"]
        records: list[dict] = []
        for task in tasks:
            worker.run_task(task, records.append)
    return records


def _chunks(tasks: Sequence[Any], size: int) -> list[list[Any]]:
    return [list(tasks[i : i + size]) for i in range(0, len(tasks), size)]


def run_episodes_ray(
    run: Any,
    tasks: Sequence[Any],
    *,
    chunk_size: int | None = None,
    max_retries: int = DEFAULT_RETRIES,
    progress: bool = True,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    desc: str = "episodes",
    task_fn: Callable[..., list[dict]] | None = None,
) -> list[dict[str, Any]]:
    """The Ray counterpart of :func:`baselines.evaluation.workers.run_tasks`: ``tasks`` (evaluate.Task) of
    ``run`` (:func:`baselines.evaluation.workers.prepare_run`) in chunks of ``chunk_size`` scenarios per
    Ray task (default: about :data:`CHUNKS_PER_CPU` chunks per cluster CPU, at most
    :data:`MAX_CHUNK`). ``on_record`` is called in this process with each record of a chunk as
    the chunk finishes. Returns the records sorted by (agent, member, index), exactly one per
    (task, agent key) pair. ``task_fn(payload, tasks, cwd)`` replaces the chunk function
    (tests inject faults with it)."""
    tasks = list(tasks)
    if not tasks:
        return []
    init_ray()
    import ray

    if chunk_size is None:
        chunk_size = math.ceil(len(tasks) / (CHUNKS_PER_CPU * cluster_cpus()))
        chunk_size = max(1, min(MAX_CHUNK, chunk_size))
    chunks = _chunks(tasks, int(chunk_size))
    expected = [
        (run.meta[k]["agent"], run.meta[k]["member"], int(t.index)) for t in tasks for k in t.keys
    ]
    if len(set(expected)) != len(expected):
        raise ValueError("the tasks list an (agent, member, scenario) episode twice")
    payload = ray.put(pickle.dumps(run))  # shipped once per node, not once per task
    cwd = os.getcwd()
    seen: set[tuple] = set()
    n_eps = 0

    def got(i: int, recs: list[dict]) -> None:
        nonlocal n_eps
        for rec in recs:  # fail fast on a duplicate; merge_records re-checks everything
            k = episode_key(rec)
            if k in seen:
                raise ValueError(f"episode {k} was returned twice by the Ray tasks")
            seen.add(k)
        for rec in recs:
            if on_record is not None:
                on_record(rec)
        n_eps += len(recs)

    results = ray_map(
        task_fn or _eval_chunk,
        [(payload, chunk, cwd) for chunk in chunks],
        max_retries=max_retries,
        progress=progress,
        desc=f"{desc} ({len(expected)} episodes in {len(chunks)} tasks)",
        on_result=got,
    )
    merged = merge_records(results, episode_key, expected)
    merged.sort(key=lambda r: (r["agent"], r["member"], r["index"]))
    return merged


# --------------------------------------------------------------------------------- training
_MARKER = ".ray_attempt"


def _resumable(out: Path, since: float) -> bool:
    """``out`` holds this job's own config and checkpoint(s) (every candidate
    ``_latest_checkpoint`` could pick was written after ``since``, so none is stale)."""
    if not (out / "config.yaml").is_file() or (out / "config.yaml").stat().st_mtime < since:
        return False
    cands = (
        list((out / "checkpoints").glob("ppo_*_steps.zip"))
        if (out / "checkpoints").is_dir()
        else []
    )
    if (out / "final_model.zip").exists():
        cands.append(out / "final_model.zip")
    return bool(cands) and all(p.stat().st_mtime >= since for p in cands)


def _train_one(
    seed: int,
    out: str,
    common: dict[str, Any],
    token: str,
    cwd: str | None,
    train_fn: Callable[..., Any],
) -> str:
    """Ray task: one training run, as ``train_fn(seed=seed, out=out, **common)`` locally.

    The first attempt starts afresh like the local backend (over an old run directory only
    with ``overwrite`` in ``common``); a retry of the same job (``token``) resumes from this
    job's own latest checkpoint, or replaces its own partial output."""
    kw = dict(common)
    kw["progress_bar"] = False
    run_dir = Path(out)
    run_dir.mkdir(parents=True, exist_ok=True)
    marker = run_dir / _MARKER
    retry = marker.is_file() and marker.read_text() == token
    if not retry:
        marker.write_text(token)
    resume = retry and _resumable(run_dir, marker.stat().st_mtime)
    if retry and not resume:
        kw["overwrite"] = True  # this job's own partial output
    with _in_dir(cwd):
        path = train_fn(seed=seed, out=out, resume=resume, **kw)
    marker.unlink(missing_ok=True)
    return str(path)


def train_seeds_ray(
    seeds: Sequence[int],
    root: Path,
    common: dict[str, Any],
    train_fn: Callable[..., Any],
    *,
    max_retries: int = DEFAULT_RETRIES,
    progress: bool = True,
    task_fn: Callable[..., str] | None = None,
) -> list[str]:
    """One training run per seed as a Ray task, ``train_fn(seed=, out=root/seed{N}, resume=,
    **common)`` (the trainer passes its own :func:`baselines.training.train_ppo.train`, so this module
    never imports the trainer): same outputs as a local run.

    Run directories must be on storage every worker sees (one machine, or a shared filesystem).
    A task is given ``common["threads"]`` CPUs (torch threads; default 1). A failed task is
    retried up to ``max_retries`` times; the retry resumes from the run's latest checkpoint (a
    resumed run continues the same timestep count, though not bit for bit the uninterrupted
    one). ``task_fn(seed, out, common, token, cwd, train_fn)`` replaces the task function
    (tests). ``train_fn`` must be importable by the workers (a module-level function)."""
    init_ray()
    root = Path(root).resolve()
    common = dict(common)
    cfg = common.get("config_path")
    if cfg is not None and not Path(cfg).is_absolute():
        common["config_path"] = str(Path(cfg).resolve())
    token = uuid.uuid4().hex
    cwd = os.getcwd()
    args = [(int(s), str(root / f"seed{s}"), common, token, cwd, train_fn) for s in seeds]
    cpus = float(max(1, int(common.get("threads") or 1)))
    return ray_map(
        task_fn or _train_one,
        args,
        desc="training seeds",
        num_cpus=cpus,
        max_retries=max_retries,
        progress=progress,
    )

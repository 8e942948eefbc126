"""The tractor-gym leaderboard: which agent avoids obstacles best, and by how much? (floor 7)

::

    python -m baselines.leaderboard                       # every shipped agent, all 200 test scenarios
    python -m baselines.leaderboard --episodes 20 --jobs 2
    python -m baselines.leaderboard --agents paper,mypkg.mod:MyAgent,sb3:runs/ppo/seed0
    python -m baselines.leaderboard --shard 0/4 --out results/s0   # ... then:
    python -m baselines.leaderboard merge results/leaderboard results/s0 results/s1 ...

Protocol, ranking rule (score_version 2.0) and output files: ``docs/leaderboard.md``.
Outputs in ``--out`` (default ``results/leaderboard``): ``episodes.jsonl`` (one record per
episode, appended and flushed as episodes end), ``episodes.csv``, ``run.json``,
``summary.json``, ``leaderboard.md`` and the plots ``profile.png``, ``strata.png``,
``gallery.png``; all but ``episodes.jsonl`` are written atomically at the end.

This module is the command line and the run; the jobs live in :mod:`baselines.evaluation.records`
(per-episode values, ``episodes.jsonl`` / ``.csv``, resume and shard merging),
:mod:`baselines.evaluation.ranking` (the ranking rule and ``summary.json``), :mod:`baselines.evaluation.report`
(``leaderboard.md``) and :mod:`baselines.evaluation.plots`; their public names are re-exported here.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.agents.base import Agent
from baselines.agents.learned import LEARNED_ROWS, PPO_MODELS_DIR, ppo_members
from baselines.agents.registry import make_agent
from baselines.evaluation import stats
from baselines.evaluation.cli_args import (
    DEFAULT_OUT,
    budget_args,
    build_parser,
    check_count,
    merge_parser,
    parse_realism,
    parse_shard,
)
from baselines.evaluation.distributed import run_episodes_ray
from baselines.evaluation.episodes import EPISODE_BUDGET_S, STEP_BUDGET_S, Budget, is_error, plain
from baselines.evaluation.plots import plot_gallery, plot_profile, plot_strata
from baselines.evaluation.ranking import (
    BOOTSTRAP_STRATUM,
    ENV_NAME,
    RANKING,
    RULE_TEXT,
    SCORE_VERSION,
    Row,
    comparable_summary,
    rank_rows,
    summarize,
)
from baselines.evaluation.records import (
    CONTINUOUS_METRICS,
    STRATA_KEYS,
    SUCCESS_MIN_SPEED_RATIO,
    count_duplicates,
    current_records,
    episode_collision,
    episode_success,
    episode_values,
    merge_shards,
    read_records,
    record_key,
    write_csv,
)
from baselines.evaluation.report import (
    TABLE_HEADER,
    leaderboard_markdown,
    leaderboard_table,
    print_table,
)
from baselines.evaluation.rundir import (
    EXIT_FAILED,
    EXIT_OK,
    RunDirError,
    RunLock,
    check_owner,
    claim,
    cli,
)
from baselines.evaluation.workers import (
    Task,
    check_jobs,
    prepare_run,
    run_tasks,
    scenario_indices,
    split_unpicklable,
)
from tractor_gym.limits import read_json_file
from tractor_gym.utils import atomic_write_text

__all__ = [
    "BOOTSTRAP_STRATUM",
    "CONTINUOUS_METRICS",
    "ENV_NAME",
    "RANKING",
    "RULE_TEXT",
    "SCORE_VERSION",
    "STRATA_KEYS",
    "SUCCESS_MIN_SPEED_RATIO",
    "TABLE_HEADER",
    "Row",
    "build_parser",
    "collision_gallery",
    "comparable_summary",
    "current_records",
    "episode_collision",
    "episode_success",
    "episode_values",
    "gallery_indices",
    "leaderboard_markdown",
    "leaderboard_table",
    "main",
    "merge",
    "plot_gallery",
    "plot_profile",
    "plot_strata",
    "print_table",
    "rank_rows",
    "read_records",
    "record_key",
    "run_leaderboard",
    "summarize",
    "write_csv",
    "write_outputs",
]



def _resolve_agents(
    specs: Sequence[str], trust_pickles: bool = False
) -> tuple[list[tuple[str, Agent]], dict[str, str]]:
    """(key, agent) pairs for the specs (``ppo`` expands to one agent per seed) and the
    skipped specs with their messages."""
    out: list[tuple[str, Agent]] = []
    skipped: dict[str, str] = {}
    seen: set[str] = set()
    for spec in specs:
        if spec in LEARNED_ROWS:
            root = PPO_MODELS_DIR if spec == "ppo" else LEARNED_ROWS[spec]
            members = ppo_members(root, trust_pickles=trust_pickles, name=spec)
            if not members:
                skipped[spec] = f"{spec}: no shipped models found in {root} (skipped)"
                continue
            agents: list[Agent] = list(members)
        else:
            agents = [make_agent(spec, trust_pickles=trust_pickles)]
        for a in agents:
            if not isinstance(getattr(a, "name", None), str) or not a.name:
                raise ValueError(
                    f"--agents {spec}: the agent's name must be a non-empty string, got "
                    f"{getattr(a, 'name', None)!r}"
                )
            key = f"{a.name}#{getattr(a, 'member', '')}"
            if key in seen:
                raise ValueError(
                    f"agent {a.name!r} (member {getattr(a, 'member', '')!r}) is listed twice"
                )
            seen.add(key)
            out.append((key, a))
    return out, skipped


def gallery_indices(indices: Sequence[int], n: int) -> list[int]:
    """``n`` scenario indices spread evenly over ``indices`` (the gallery)."""
    idx = sorted(int(i) for i in indices)
    if n <= 0 or not idx:
        return []
    if n >= len(idx):
        return idx
    pos = np.round(np.linspace(0, len(idx) - 1, n)).astype(int)
    return sorted({idx[p] for p in pos})


def run_leaderboard(
    agents: Sequence[str],
    split: str = "test",
    episodes: int | None = None,
    vehicle: str = "df2204",
    realism: Any = "field",
    out: str | Path = DEFAULT_OUT,
    jobs: int = 1,
    shard: str | None = None,
    resume: bool = False,
    seed: int = stats.DEFAULT_SEED,
    resamples: int = stats.DEFAULT_RESAMPLES,
    gallery: int = 6,
    plots: bool = True,
    progress: bool = True,
    command: str | None = None,
    quiet: bool = False,
    backend: str = "local",
    trust_pickles: bool = False,
    overwrite: bool = False,
    step_budget_s: float | None = STEP_BUDGET_S,
    episode_budget_s: float | None = EPISODE_BUDGET_S,
) -> dict[str, Any]:
    """Run (or resume) a leaderboard and write every output file; returns the summary.
    ``step_budget_s`` / ``episode_budget_s``: the agents' time budgets
    (:class:`baselines.evaluation.episodes.Budget`; None: no limit).
    ``out`` is locked for the run (:mod:`baselines.evaluation.rundir`); an existing run there needs
    ``resume`` (same split, vehicle, realism, scenarios and shard) or ``overwrite``.
    ``trust_pickles`` lets ``sb3:``/``ppo`` agents load SB3's pickles (runs code from them).

    ``backend``: ``"local"`` (this machine, ``jobs`` worker processes) or ``"ray"`` (Ray tasks
    on the cluster of ``RAY_ADDRESS`` or a local Ray instance, see :mod:`baselines.evaluation.distributed`;
    ``jobs`` is ignored). Both give the same records, up to the timing fields."""
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    if backend == "local":
        check_jobs(jobs)
    t0 = time.perf_counter()
    out = Path(out)
    scenario_indices(split, episodes)  # bad input fails before anything is written
    parse_shard(shard)
    budget = Budget(step_budget_s, episode_budget_s)
    check_count("--resamples", resamples, 1)
    check_count("--gallery", gallery, 0)
    check_count("--seed", seed, 0)
    with claim(
        out,
        marker=RUN_MARKERS,
        overwrite=overwrite,
        resume=resume,
        command=command,
        what="leaderboard run",
        clear=OUTPUT_FILES,
    ):
        summary = _run_leaderboard(
            agents, split, episodes, vehicle, realism, out, jobs, shard, resume, seed,
            resamples, gallery, plots, progress, command, quiet, backend, trust_pickles, budget,
        )  # fmt: skip
    if not quiet:
        print(f"wrote {out}/ in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return summary


#: The files whose presence (non-empty) marks a leaderboard run directory.
RUN_MARKERS = ("episodes.jsonl", "run.json")
#: What ``--overwrite`` removes before the new run.
OUTPUT_FILES = (
    "episodes.jsonl",
    "episodes.csv",
    "run.json",
    "summary.json",
    "leaderboard.md",
    "profile.png",
    "strata.png",
    "gallery.png",
    "error.log",
)
#: run.json fields a ``--resume`` must match (they decide which episodes the run holds); the
#: scenarios (``indices``) may grow (extend the run), never shrink.
RESUME_FIELDS = ("split", "vehicle", "realism", "indices", "shard")


def _check_resume(out: Path, run_info: Mapping[str, Any]) -> None:
    """A RunDirError when the stored run (``OUT/run.json``) was started with other settings."""
    path = out / "run.json"
    if not path.is_file():
        return
    try:
        prev = read_json_file(path, "--resume: run file", mapping=True)
    except ValueError as exc:
        raise RunDirError(
            f"--resume: {path} is not a leaderboard run file ({exc}); pass --overwrite to "
            "replace the run, or choose another --out"
        ) from None
    _explain_agents(out, prev, run_info)
    for f in RESUME_FIELDS:
        a, b = plain(prev.get(f)), plain(run_info.get(f))
        if f == "indices" and set(a or []) <= set(b or []):
            if set(a or []) < set(b or []):
                print(
                    f"--resume: extending the run in {out} from {len(a or [])} to "
                    f"{len(b or [])} scenarios",
                    file=sys.stderr,
                )
            continue
        if a != b:
            if f == "indices":
                a = f"{len(a or [])} scenarios (episodes={prev.get('episodes')})"
                b = (
                    f"{len(b or [])} scenarios (episodes={run_info.get('episodes')}), which "
                    "would drop scenarios of the run (--resume may extend a run, never narrow it)"
                )
            raise RunDirError(
                f"--resume: {out} holds a run with {f} = {a}, this command asks for {b}; resume "
                f"with the run's settings (its command: {prev.get('command')!r}), pass "
                f"--overwrite to replace it, or choose another --out"
            )


def _explain_agents(out: Path, prev: Mapping[str, Any], run_info: Mapping[str, Any]) -> None:
    """Say which agents a ``--resume`` with another ``--agents`` keeps, adds and drops (the
    dropped agents' records stay in episodes.jsonl; the summary is of this run's agents)."""
    old = [str(a) for a in prev.get("agents") or []]
    new = [str(a) for a in run_info.get("agents") or []]
    if old == new:
        return
    keep = [a for a in new if a in old]
    add = [a for a in new if a not in old]
    drop = [a for a in old if a not in new]
    print(
        f"--resume: the run in {out} had --agents {','.join(old) or '(none)'}; keeping "
        f"{', '.join(keep) or 'none'}, adding {', '.join(add) or 'none'}, dropping "
        f"{', '.join(drop) or 'none'} from the summary (their records stay in "
        "episodes.jsonl; resume with the old --agents to report them again)",
        file=sys.stderr,
    )


def _run_leaderboard(
    agents: Sequence[str],
    split: str,
    episodes: int | None,
    vehicle: str,
    realism: Any,
    out: Path,
    jobs: int,
    shard: str | None,
    resume: bool,
    seed: int,
    resamples: int,
    gallery: int,
    plots: bool,
    progress: bool,
    command: str | None,
    quiet: bool,
    backend: str,
    trust_pickles: bool,
    budget: Budget,
) -> dict[str, Any]:
    pairs, skipped = _resolve_agents(agents, trust_pickles)
    for msg in skipped.values():
        print(msg, file=sys.stderr if quiet else sys.stdout)
    all_idx = scenario_indices(split, episodes)
    sh = parse_shard(shard)
    indices = [i for i in all_idx if sh is None or i % sh[1] == sh[0]]
    gal = set(gallery_indices(all_idx, gallery))
    run = prepare_run(dict(pairs), split, vehicle, realism, budget=budget)
    keys = {
        key: {
            f: run.meta[key][f]
            for f in ("agent", "member", "agent_fingerprint", "env_config_hash", "split_hash")
        }
        for key, _ in pairs
    }
    jsonl = out / "episodes.jsonl"
    existing = read_records(jsonl, repair=True) if resume else []
    if not resume:
        atomic_write_text(jsonl, "")
    dup = count_duplicates(existing)
    if dup:
        print(
            f"--resume: dropped {dup} duplicate record(s) of {len(existing)} in {jsonl} "
            "(episodes written twice; each episode counts once)",
            file=sys.stderr,
        )
    done = {record_key(r) for r in existing if not is_error(r)}  # failed ones run again

    def wanted(key: str, index: int) -> bool:
        k = keys[key]
        return (
            k["agent"],
            k["member"],
            index,
            k["agent_fingerprint"],
            k["env_config_hash"],
            k["split_hash"],
        ) not in done

    tasks = []
    for i in indices:
        ks = tuple(key for key, _ in pairs if wanted(key, i))
        if ks:
            tasks.append(Task(i, ks, i in gal))
    run_info = {
        "split": split,
        "vehicle": vehicle,
        "realism": realism,
        "episodes": episodes,
        "indices": indices,
        "agents": list(agents),
        "keys": keys,
        "shard": shard,
        "gallery": sorted(gal),
        "seed": seed,
        "resamples": resamples,
        "skipped": skipped,
        "command": command,
        "split_hash": next(iter(keys.values()))["split_hash"] if keys else None,
        "budget": {"step_s": budget.step_s, "episode_s": budget.episode_s},
    }
    if resume:
        _check_resume(out, run_info)
    atomic_write_text(out / "run.json", json.dumps(plain(run_info), indent=2) + "\n")
    n_todo = sum(len(t.keys) for t in tasks)
    if not quiet:
        print(
            f"{n_todo} episodes to run ({len(pairs)} agents x {len(indices)} scenarios"
            f"{', resuming' if resume else ''}; "
            f"{'backend=ray' if backend == 'ray' else f'jobs={jobs}'})",
            file=sys.stderr,
        )
    _run_appending(out, jsonl, run, tasks, jobs, backend, progress, run_info, n_todo, quiet)
    records = read_records(jsonl)
    return write_outputs(out, records, run_info, plots=plots, quiet=quiet)


def _run_appending(
    out: Path,
    jsonl: Path,
    run: Any,
    tasks: list[Task],
    jobs: int,
    backend: str,
    progress: bool,
    run_info: Mapping[str, Any],
    n_todo: int,
    quiet: bool,
) -> None:
    """Run ``tasks``, appending each record to ``jsonl`` as it comes (after checking that this
    runner still owns ``out``); on the user's Ctrl-C, write the summary of the records so far
    and re-raise."""
    n_new = 0
    with jsonl.open("a") as fh:

        def append(rec: dict[str, Any]) -> None:
            nonlocal n_new
            check_owner(out)  # a runner that lost the lock writes nothing more
            fh.write(json.dumps(rec, allow_nan=False) + "\n")
            fh.flush()
            n_new += 1

        try:
            if backend == "ray":
                run, tasks, errors = split_unpicklable(run, tasks)
                for rec in errors:
                    append(rec)
                run_episodes_ray(
                    run, tasks, progress=progress, on_record=append, desc="leaderboard"
                )
            else:
                run_tasks(
                    run, tasks, jobs=jobs, progress=progress, on_record=append, desc="leaderboard"
                )
        except KeyboardInterrupt:  # the user's Ctrl-C: the summary of what ran, then stop
            fh.flush()
            print(
                f"leaderboard: interrupted after {n_new} of {n_todo} episodes; writing the "
                f"summary of the records so far ('--resume' continues the run in {out})",
                file=sys.stderr,
            )
            write_outputs(out, read_records(jsonl), run_info, plots=False, quiet=quiet)
            raise


def write_outputs(
    out: Path,
    records: Sequence[Mapping],
    run_info: Mapping[str, Any],
    plots: bool = True,
    quiet: bool = False,
) -> dict[str, Any]:
    """Every output file but ``episodes.jsonl`` (and ``run.json``) from the records of the run
    ``run_info``: csv, summary, plots, markdown; returns the summary."""
    check_owner(out)
    cur = current_records(records, run_info)
    resamples = run_info.get("resamples")
    summary = summarize(
        cur,
        run=run_info,
        resamples=stats.DEFAULT_RESAMPLES if resamples is None else int(resamples),
        seed=int(run_info.get("seed") or 0),
    )
    write_csv(out / "episodes.csv", cur)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, allow_nan=False) + "\n")
    made: list[str] = []
    failed = summary.get("failed") or {}
    cur = [r for r in cur if r["agent"] not in failed]  # plots: the ranked agents only
    if plots and cur:
        plot_profile(cur, summary["order"], out / "profile.png", int(run_info.get("seed") or 0))
        made.append("profile.png")
        plot_strata(summary, out / "strata.png")
        made.append("strata.png")
        if plot_gallery(cur, summary["order"], out / "gallery.png"):
            made.append("gallery.png")
    atomic_write_text(out / "leaderboard.md", leaderboard_markdown(summary, made))
    if not quiet:
        print_table(summary)
    return summary


def merge(
    out: str | Path,
    shard_dirs: Sequence[str | Path],
    command: str | None = None,
    plots: bool = True,
    quiet: bool = False,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Merge shard outputs (``--shard i/n`` runs) into ``out``: the records of every shard, one
    summary over all of them (identical to a single run's, up to ``created``/``command`` and
    timings). An existing run in ``out`` is replaced only with ``overwrite``."""
    out = Path(out)
    merged, run_info = merge_shards(shard_dirs)
    run_info["command"] = command
    dropped = run_info.pop("dropped_duplicates", 0)
    if not quiet or dropped:
        print(
            f"merge: {len(merged)} records from {len(shard_dirs)} shard(s); dropped {dropped} "
            "duplicate record(s) (an episode recorded twice counts once)",
            file=sys.stderr,
        )
    with claim(
        out,
        marker=RUN_MARKERS,
        overwrite=overwrite,
        command=command,
        what="leaderboard run",
        clear=OUTPUT_FILES,
    ):
        atomic_write_text(
            out / "episodes.jsonl", "".join(json.dumps(r, allow_nan=False) + "\n" for r in merged)
        )
        atomic_write_text(out / "run.json", json.dumps(plain(run_info), indent=2) + "\n")
        return write_outputs(out, merged, run_info, plots=plots, quiet=quiet)


def collision_gallery(
    out: str | Path,
    indices: Sequence[int] | None = None,
    max_scenarios: int = 6,
    jobs: int = 1,
    name: str = "gallery_collisions.png",
) -> list[int]:
    """Re-run (deterministically) the scenarios where some agent of OUT's run collided (or
    ``indices``) for every agent with trajectory recording, and draw them to ``OUT/name``.
    Returns the scenario indices drawn (empty: nothing to draw)."""
    out = Path(out)
    if not (out / "run.json").is_file():
        raise RunDirError(f"gallery: {out} is not a leaderboard run directory (no run.json)")
    info = read_json_file(out / "run.json", "gallery: run file", mapping=True)
    if not isinstance(info.get("indices"), list) or not isinstance(info.get("keys"), dict):
        raise RunDirError(f"gallery: {out / 'run.json'} is not a leaderboard run file")
    if max_scenarios < 1:
        raise ValueError(f"gallery --max must be >= 1, got {max_scenarios}")
    cur = [
        r for r in current_records(read_records(out / "episodes.jsonl"), info) if not is_error(r)
    ]
    if indices is None:
        hit = sorted({int(r["index"]) for r in cur if episode_collision(r.get("metrics") or {})})
        indices = hit[:max_scenarios]
    indices = [int(i) for i in indices]
    missing = sorted(set(indices) - {int(i) for i in info["indices"]})
    if missing:
        raise ValueError(
            f"gallery --indices: {missing[:10]} not among the run's {len(info['indices'])} "
            f"scenarios (indices {min(info['indices'], default='-')}.."
            f"{max(info['indices'], default='-')})"
        )
    if not indices:
        return []
    pairs, _ = _resolve_agents(info["agents"])
    firsts: dict[str, tuple[str, Agent]] = {}
    for key, a in pairs:  # one member per row is enough for a picture
        firsts.setdefault(a.name, (key, a))
    run = prepare_run(dict(firsts.values()), info["split"], info["vehicle"], info["realism"])
    for key, meta in run.meta.items():
        want = info["keys"].get(key)
        if want and want["agent_fingerprint"] != meta["agent_fingerprint"]:
            print(
                f"warning: agent {meta['agent']} changed since the run (fingerprint "
                f"{want['agent_fingerprint']} -> {meta['agent_fingerprint']})",
                file=sys.stderr,
            )
    tasks = [Task(i, tuple(run.agents), True) for i in indices]
    with RunLock(out, f"gallery {out}"):
        recs = [r for r in run_tasks(run, tasks, jobs=jobs, progress=False) if not is_error(r)]
        order = [n for n in json.loads((out / "summary.json").read_text())["order"] if n in firsts]
        plot_gallery(recs, order or list(firsts), out / name)
    return indices


# =============================================================================================
# CLI
# =============================================================================================
def main(argv: Sequence[str] | None = None) -> int:
    """The CLI; exit codes (docs/leaderboard.md): 0 ok, 1 some episodes failed, 2 bad input
    or usage (e.g. OUT in use or holding a run), 3 internal error (traceback in OUT/error.log
    or a temp file)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = (
        "python -m baselines.leaderboard " + shlex.join(argv)
        if argv
        else "python -m baselines.leaderboard"
    )
    where: dict[str, Any] = {}

    def body() -> int:
        if argv and argv[0] == "merge":
            a = merge_parser().parse_args(argv[1:])
            where["out"] = a.out
            summary = merge(
                a.out, a.shards, command=command, plots=not a.no_plots, overwrite=a.overwrite
            )
            return _status(summary)
        if argv and argv[0] == "gallery":
            g = argparse.ArgumentParser(
                prog="python -m baselines.leaderboard gallery",
                description="Draw every agent's trajectory on the scenarios where some agent "
                "collided (or on --indices): OUT/gallery_collisions.png.",
                formatter_class=argparse.ArgumentDefaultsHelpFormatter,
            )
            g.add_argument("out", help="the run directory of a leaderboard run")
            g.add_argument("--indices", default=None, help="comma list of scenario indices")
            g.add_argument("--max", type=int, default=6, help="most scenarios drawn")
            g.add_argument("--jobs", type=int, default=1, help="worker processes")
            a = g.parse_args(argv[1:])
            try:
                idx = None if a.indices is None else [int(x) for x in a.indices.split(",") if x]
            except ValueError:
                raise ValueError(
                    f"gallery --indices must be a comma list of integers, got {a.indices!r}"
                ) from None
            if idx == []:
                raise ValueError("gallery --indices is empty")
            drawn = collision_gallery(a.out, idx, a.max, a.jobs)
            print(f"drew scenarios {drawn}" if drawn else "no collisions to draw")
            return EXIT_OK
        a = build_parser().parse_args(argv)
        where["out"] = a.out
        specs = [s.strip() for s in a.agents.split(",") if s.strip()]
        if not specs:
            raise ValueError("--agents is empty")
        summary = run_leaderboard(
            specs,
            split=a.split,
            episodes=a.episodes,
            vehicle=a.vehicle,
            realism=parse_realism(a.realism),
            out=a.out,
            jobs=a.jobs,
            shard=a.shard,
            resume=a.resume,
            seed=a.seed,
            resamples=a.resamples,
            gallery=a.gallery,
            plots=not a.no_plots,
            progress=not a.no_progress,
            trust_pickles=a.trust_pickles,
            command=command,
            backend=a.backend,
            overwrite=a.overwrite,
            **budget_args(a),
        )
        return _status(summary)

    return cli("leaderboard", body, lambda: where.get("out"))


def _status(summary: Mapping[str, Any]) -> int:
    """Exit 1 (with one line per failed agent on stderr) when some episodes failed."""
    failed = summary.get("failed") or {}
    for name, f in failed.items():
        print(
            f"leaderboard: {name}: {f['errors']} episodes failed (see summary.json 'failed'; "
            "--resume re-runs them)",
            file=sys.stderr,
        )
    return EXIT_FAILED if failed else EXIT_OK


if __name__ == "__main__":
    sys.exit(main())

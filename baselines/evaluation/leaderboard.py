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
from baselines.agents.registry import BUILTIN_AGENTS, make_agent
from baselines.evaluation import stats
from baselines.evaluation.distributed import run_episodes_ray
from baselines.evaluation.episodes import is_error, plain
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
from baselines.evaluation.rundir import EXIT_FAILED, EXIT_OK, RunDirError, RunLock, claim, cli
from baselines.evaluation.workers import (
    Task,
    check_jobs,
    prepare_run,
    run_tasks,
    scenario_indices,
    split_unpicklable,
)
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

DEFAULT_OUT = Path("results/leaderboard")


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


def _parse_shard(spec: str | None) -> tuple[int, int] | None:
    if spec is None:
        return None
    try:
        i, n = (int(x) for x in spec.split("/"))
    except ValueError:
        raise ValueError(f"--shard must look like i/n (e.g. 0/4), got {spec!r}") from None
    if not (n >= 1 and 0 <= i < n):
        raise ValueError(f"--shard i/n needs 0 <= i < n, got {spec!r}")
    return i, n


def _parse_realism(spec: str) -> Any:
    s = spec.strip()
    if s.startswith("{"):
        return json.loads(s)
    return s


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
) -> dict[str, Any]:
    """Run (or resume) a leaderboard and write every output file; returns the summary.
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
    _parse_shard(shard)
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
            resamples, gallery, plots, progress, command, quiet, backend, trust_pickles,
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
        prev = json.loads(path.read_text())
    except json.JSONDecodeError:
        return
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
) -> dict[str, Any]:
    pairs, skipped = _resolve_agents(agents, trust_pickles)
    for msg in skipped.values():
        print(msg, file=sys.stderr if quiet else sys.stdout)
    all_idx = scenario_indices(split, episodes)
    sh = _parse_shard(shard)
    indices = [i for i in all_idx if sh is None or i % sh[1] == sh[0]]
    gal = set(gallery_indices(all_idx, gallery))
    run = prepare_run(dict(pairs), split, vehicle, realism)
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
    with jsonl.open("a") as fh:

        def append(rec: dict[str, Any]) -> None:
            fh.write(json.dumps(rec, allow_nan=False) + "\n")
            fh.flush()

        if backend == "ray":
            run, tasks, errors = split_unpicklable(run, tasks)
            for rec in errors:
                append(rec)
            run_episodes_ray(run, tasks, progress=progress, on_record=append, desc="leaderboard")
        else:
            run_tasks(
                run, tasks, jobs=jobs, progress=progress, on_record=append, desc="leaderboard"
            )
    records = read_records(jsonl)
    return write_outputs(out, records, run_info, plots=plots, quiet=quiet)


def write_outputs(
    out: Path,
    records: Sequence[Mapping],
    run_info: Mapping[str, Any],
    plots: bool = True,
    quiet: bool = False,
) -> dict[str, Any]:
    """Every output file but ``episodes.jsonl`` (and ``run.json``) from the records of the run
    ``run_info``: csv, summary, plots, markdown; returns the summary."""
    cur = current_records(records, run_info)
    summary = summarize(
        cur,
        run=run_info,
        resamples=int(run_info.get("resamples") or stats.DEFAULT_RESAMPLES),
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
    info = json.loads((out / "run.json").read_text())
    cur = [
        r for r in current_records(read_records(out / "episodes.jsonl"), info) if not is_error(r)
    ]
    if indices is None:
        hit = sorted({int(r["index"]) for r in cur if episode_collision(r.get("metrics") or {})})
        indices = hit[:max_scenarios]
    indices = [int(i) for i in indices]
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
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m baselines.leaderboard",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description="Evaluate agents on the held-out TractorAvoid-v0 scenarios and rank them "
        "(safety first: collisions, then successes, then detour-window lateral RMSE IQM). "
        "Subcommands: 'merge OUT SHARD_DIR...' merges --shard outputs; 'gallery OUT' draws the "
        "scenarios where an agent collided.",
    )
    p.add_argument(
        "--agents",
        default=",".join(BUILTIN_AGENTS),
        help="comma list: built-in names, 'sb3:DIR' or 'module:Class'",
    )
    p.add_argument("--split", default="test", help="held-out split: val (100) or test (200)")
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="only the first N scenarios of the split; None = all",
    )
    p.add_argument("--vehicle", default="df2204", help="vehicle preset (configs/vehicles/)")
    p.add_argument(
        "--realism",
        default="field",
        help="'field' (each scenario's own drawn conditions and working speed), 'realistic', "
        "'ideal' or a JSON mapping of overrides",
    )
    p.add_argument("--out", default=str(DEFAULT_OUT), help="run directory for the results")
    p.add_argument("--jobs", type=int, default=1, help="worker processes")
    p.add_argument(
        "--backend",
        choices=["local", "ray"],
        default="local",
        help="local: this machine (--jobs processes); ray: Ray tasks on the cluster of "
        "RAY_ADDRESS, else a local Ray instance",
    )
    p.add_argument(
        "--shard", default=None, help="i/n: only scenarios with index %% n == i; None = all"
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="keep OUT/episodes.jsonl and run only the missing and the failed episodes (the "
        "run's split, vehicle, realism, --episodes and --shard must match)",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing run in OUT (without it, or --resume, an existing run is "
        "an error)",
    )
    p.add_argument("--seed", type=int, default=stats.DEFAULT_SEED, help="bootstrap seed")
    p.add_argument(
        "--resamples",
        type=int,
        default=stats.DEFAULT_RESAMPLES,
        help="bootstrap resamples (confidence intervals, paired rank ties)",
    )
    p.add_argument("--gallery", type=int, default=6, help="scenarios in gallery.png")
    p.add_argument(
        "--no-plots", action="store_true", help="skip profile.png, strata.png, gallery.png"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--trust-pickles",
        action="store_true",
        help="load sb3:DIR / ppo models from SB3's pickled model.zip + vecnormalize.pkl; this "
        "RUNS CODE from those files: only for directories you trust; off = safe files only",
    )
    return p


def _merge_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m baselines.leaderboard merge",
        description="Merge the outputs of --shard runs.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("out", help="run directory for the merged results")
    p.add_argument("shards", nargs="+", help="the --out directories of the shard runs")
    p.add_argument("--no-plots", action="store_true", help="skip the plots")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run in OUT")
    return p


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
            a = _merge_parser().parse_args(argv[1:])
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
            idx = None if a.indices is None else [int(x) for x in a.indices.split(",") if x]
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
            realism=_parse_realism(a.realism),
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

"""Tune a classical agent's parameters on the ``val`` split (never on ``test``).

::

    python -m baselines.tune paper          # L_d grid (x wheelbase), nominal speed
    python -m baselines.tune best-constant  # (L_d, v) grid
    python -m baselines.tune adaptive-pp    # t_la, L_min, v
    python -m baselines.tune rpp            # speed, curvature regulation, obstacle slow-down
    python -m baselines.tune stanley        # gain, v
    python -m baselines.tune pp-dc          # L_d, v (model-based, baselines.agents.model_based)
    python -m baselines.tune mpc            # weights, v (mpc-truth reads the same parameters)
    python -m baselines.tune AGENT --episodes 50 --jobs 2 --dry-run

Every agent is tuned under the default ``field`` conditions (each val scenario with its own drawn
actuators, slip, RTK and nominal working speed) with speed grids that can meet score 2.0's rule
(mean speed >= 0.95 x nominal). Every grid point meets the same scenarios and noise (paired); the winner is chosen by the
leaderboard's ranking rule on point estimates: fewest collisions, then most successes, then the
lowest detour-window lateral-RMSE IQM (the first grid point wins exact ties). The result is
written atomically to ``configs/agents/AGENT.yaml``: the parameters, the grid, every grid
point's scores, the command and the date.

``rpp`` reuses the look-ahead schedule (t_la, L_min, L_max) of ``configs/agents/adaptive-pp.yaml``
(tune adaptive-pp first) and tunes its regulation on top of it.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import itertools
import math
import shlex
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import yaml

from baselines.agents.base import Agent, agent_config_path, load_agent_params
from baselines.agents.model_based import make_model_based
from baselines.agents.pursuit import build_builtin, builtin_defaults
from baselines.evaluation import stats
from baselines.evaluation.episodes import is_error
from baselines.evaluation.records import episode_values
from baselines.evaluation.rundir import EXIT_FAILED, EXIT_OK, RunDirError, RunLock, cli
from baselines.evaluation.workers import Task, prepare_run, run_tasks, scenario_indices
from tractor_gym.utils import atomic_write_text, git_commit, git_dirty, to_plain

__all__ = ["GRIDS", "main", "score_key", "tune"]

#: The realism every agent is tuned under: the env's default, each val scenario with its own drawn
#: field conditions (tractor_gym.conditions) and nominal working speed.
TUNE_REALISM = "field"
#: Speed ratios that can meet score 2.0's rule (mean speed >= 0.95 x nominal): commanding exactly
#: 0.95 gives a mean of only 0.9503-0.9511 x nominal (DESIGN-NOTES 7), so the grid starts at 0.96.
SPEEDS = [0.96, 1.0]

#: Per agent: realism it is tuned under, and the grid (parameter -> values). Grids are kept small
#: (the machine has 2 shared cores): they span the region the earlier realistic tuning and the
#: field prototype (DESIGN-NOTES 7: best constant 0.75 L at 0.95 v) found.
GRIDS: dict[str, dict[str, Any]] = {
    "paper": {
        # The paper's rule: its own speed (nominal) and the fixed look-ahead that is best on val
        # under the default conditions. Not "the val optimum under ideal": without lag, dead time
        # and slip the error grows with L_d^2, so that optimum is always the shortest look-ahead
        # offered, which diverges under the actuators (measured: 40 % collisions on test).
        "realism": TUNE_REALISM,
        "grid": {"lookahead_wb": [0.4, 0.5, 0.6, 0.75, 1.0, 1.5]},
        "fixed": {"speed_ratio": 1.0},
        "note": "the paper gives no look-ahead: the fixed look-ahead that is best on val under "
        "the default (field) conditions at the scenario's nominal speed (the ideal-realism "
        "optimum is degenerate: always the shortest look-ahead allowed, which diverges under lag "
        "and dead time)",
    },
    "best-constant": {
        "realism": TUNE_REALISM,
        "grid": {"lookahead_wb": [0.4, 0.5, 0.6, 0.75, 1.0], "speed_ratio": SPEEDS},
        "fixed": {},
        "note": "the best constant (look-ahead, speed) under the field conditions",
    },
    "adaptive-pp": {
        "realism": TUNE_REALISM,
        # t_la x v must reach the ~1 wb (3 m) that constant pursuit needs under field: 2-3 s
        "grid": {"t_la_s": [2.0, 2.5, 3.0], "l_min_wb": [0.5, 0.75], "speed_ratio": SPEEDS},
        "fixed": {"l_max_wb": 2.0},
        "note": "L_d = clamp(v t_la, L_min, L_max) with v the sensed speed",
    },
    "rpp": {
        "realism": TUNE_REALISM,
        # rpp slows down in curves and near obstacles: it needs more than 0.96 x nominal
        # commanded for its mean to meet the rule
        "grid": {
            "speed_ratio": [1.0, 1.05, 1.1],
            "r_reg_rmin": [2.0, 3.0],
            "obstacle_min_ratio": [0.85, 1.0],
        },
        "fixed": {},
        "from": {"adaptive-pp": ("t_la_s", "l_min_wb", "l_max_wb")},
        "note": "look-ahead schedule from adaptive-pp; regulation tuned on top",
    },
    "stanley": {
        "realism": TUNE_REALISM,
        "grid": {"gain": [0.1, 0.25, 0.5], "speed_ratio": SPEEDS},
        "fixed": {"softening_mps": 0.5},
        "note": "Stanley in the steering action mode",
    },
    "pp-dc": {
        "realism": TUNE_REALISM,
        # 0.15-0.2 L diverge at the distribution's corner (dead time 0.4 s, lag 0.2 s):
        # tests/test_model_based.py
        "grid": {"lookahead_wb": [0.25, 0.3], "speed_ratio": SPEEDS},
        "fixed": {},
        "note": "pure pursuit on the pose predicted over the nominal (identified) dead time and "
        "steering lag",
    },
    "mpc": {
        "realism": TUNE_REALISM,
        "grid": {"r_du": [500.0, 2000.0], "speed_ratio": SPEEDS},
        "fixed": {},
        "note": "Kalman filter + steering-chain identification + Smith predictor + linear MPC "
        "(OSQP); mpc-truth (the privileged bound) reads the same parameters",
    },
}
#: Model-based agents (baselines.agents.model_based), built with explicit parameters by the tuner.
MODEL_BASED = ("pp-dc", "mpc")

RULE = (
    "fewest collisions, then most successes, then lowest detour-window lateral-RMSE IQM "
    "(point estimates on the val episodes; the first grid point wins exact ties)"
)


def score_key(score: Mapping[str, Any]) -> tuple[float, float, float]:
    iqm = score["detour_lateral_rmse_iqm_cm"]
    return (score["collisions"], -score["successes"], math.inf if iqm is None else iqm)


def build(name: str, params: Mapping[str, Any]) -> Agent:
    """The agent ``name`` with explicit parameters (classical or model-based)."""
    if name in MODEL_BASED:
        return make_model_based(name, **params)
    return build_builtin(name, params)


def _points(spec: Mapping[str, Any], name: str = "") -> list[dict[str, Any]]:
    fixed: dict[str, Any] = {}
    if name in MODEL_BASED:  # every other parameter stays what its YAML file says
        fixed = {k: v for k, v in build(name, {}).params().items() if k not in spec["grid"]}
    fixed.update(spec.get("fixed") or {})
    for source, keys in (spec.get("from") or {}).items():
        tuned = load_agent_params(source, builtin_defaults(source))
        fixed.update({k: tuned[k] for k in keys})
    grid = spec["grid"]
    names = list(grid)
    return [{**fixed, **dict(zip(names, combo))} for combo in itertools.product(*grid.values())]


def _score(recs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    vals = [episode_values(r) for r in recs]
    arr = {k: np.array([v[k] for v in vals]) for k in vals[0]}

    def iqm(k: str) -> float | None:
        x = stats.iqm(arr[k])
        return None if math.isnan(x) else round(float(x), 4)

    return {
        "n": len(recs),
        "collisions": int(arr["collision_rate"].sum()),
        "successes": int(arr["success_rate"].sum()),
        "detour_lateral_rmse_iqm_cm": iqm("detour_lateral_rmse_cm"),
        "lateral_rmse_iqm_cm": iqm("lateral_rmse_cm"),
        "lateral_max_iqm_cm": iqm("lateral_max_cm"),
        "mean_speed_mps": round(float(np.nanmean(arr["mean_speed_mps"])), 4),
    }


def tune(
    name: str,
    episodes: int | None = None,
    split: str = "val",
    jobs: int = 1,
    realism: str | None = None,
    vehicle: str = "df2204",
    write: bool = True,
    progress: bool = True,
    command: str | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Evaluate the grid of ``name`` on ``split`` and (with ``write``) store the winner in
    ``configs/agents/<name>.yaml``: replacing an existing file needs ``overwrite``; the file is
    locked (:class:`baselines.evaluation.rundir.RunLock`) while the grid runs. Failed episodes raise
    :class:`TuningFailed` (nothing is written)."""
    if not write:
        return _tune(name, episodes, split, jobs, realism, vehicle, False, progress, command)
    path = agent_config_path(name)
    if path.is_file() and not overwrite:
        raise RunDirError(
            f"{path} exists (tuned parameters, tracked by git): pass --overwrite to replace it, "
            "or --dry-run to print the scores only"
        )
    with RunLock(path.parent, command, name=f".{path.stem}.lock"):
        return _tune(name, episodes, split, jobs, realism, vehicle, True, progress, command)


class TuningFailed(RuntimeError):
    """Some episodes of the grid failed (error records): no winner is chosen (exit 1)."""


def _tune(
    name: str,
    episodes: int | None,
    split: str,
    jobs: int,
    realism: str | None,
    vehicle: str,
    write: bool,
    progress: bool,
    command: str | None,
) -> dict[str, Any]:
    if name not in GRIDS:
        raise ValueError(f"no tuning grid for {name!r}; valid: {', '.join(GRIDS)}")
    if split == "test":
        raise ValueError("tuning on the test split is not allowed (held out): use val")
    spec = GRIDS[name]
    realism = realism or spec["realism"]
    points = _points(spec, name)
    agents = {}
    for j, p in enumerate(points):
        a = build(name, p)
        a.member = f"grid{j:02d}"
        agents[f"{name}#{a.member}"] = a
    idx = scenario_indices(split, episodes)
    t0 = time.perf_counter()
    run = prepare_run(agents, split, vehicle, realism)
    tasks = [Task(i, tuple(agents)) for i in idx]
    recs = run_tasks(run, tasks, jobs=jobs, progress=progress, desc=f"tune {name}")
    errors = [r for r in recs if is_error(r)]
    if errors:
        raise TuningFailed(
            f"{len(errors)} of {len(recs)} episodes failed, nothing written; first: "
            f"{errors[0]['error']['message']}"
        )
    wall = time.perf_counter() - t0
    by_member: dict[str, list] = {}
    for r in recs:
        by_member.setdefault(r["member"], []).append(r)
    scores = []
    for j, p in enumerate(points):
        s = _score(by_member[f"grid{j:02d}"])
        scores.append({"params": p, **s})
    best = min(range(len(scores)), key=lambda j: (score_key(scores[j]), j))
    chosen = scores[best]["params"]
    now = _dt.datetime.now(_dt.UTC).replace(microsecond=0)
    command = command or f"python -m baselines.tune {name}"
    doc = {
        "agent": name,
        "params": chosen,
        "tuning": {
            "split": split,
            "split_hash": next(iter(run.meta.values()))["split_hash"],
            "episodes": len(idx),
            "realism": realism,
            "vehicle": vehicle,
            "rule": RULE,
            "note": spec.get("note"),
            "command": command,
            "date": now.isoformat(),
            "git_commit": git_commit(),
            "git_dirty": git_dirty(),
            "wall_time_s": round(wall, 1),
            "jobs": jobs,
            "grid": spec["grid"],
            "fixed": {k: v for k, v in chosen.items() if k not in spec["grid"]},
            "best": scores[best],
            "scores": scores,
        },
    }
    if write:
        path = agent_config_path(name)
        header = (
            f"# Tuned parameters of the `{name}` agent ({spec.get('note')}).\n"
            f"# Written by: {command}\n"
            f"# Date: {now.isoformat()}  (git {git_commit()}, {len(idx)} {split} scenarios, "
            f"realism {realism}, {wall:.0f} s with --jobs {jobs})\n"
            f"# Selection: {RULE}.\n"
        )
        atomic_write_text(
            path,
            header
            + yaml.safe_dump(to_plain(doc), sort_keys=False, width=100, default_flow_style=None),
        )
        print(f"wrote {path}", file=sys.stderr)
    return doc


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(prog="python -m baselines.tune", description=__doc__.split("\n")[0])
    p.add_argument("agent", choices=sorted(GRIDS))
    p.add_argument("--episodes", type=int, default=None, help="first N val scenarios (default all)")
    p.add_argument("--split", default="val")
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--realism", default=None, help="override the agent's tuning realism")
    p.add_argument("--vehicle", default="df2204")
    p.add_argument("--dry-run", action="store_true", help="print the scores, write nothing")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the existing configs/agents/<agent>.yaml (tracked by git)",
    )
    a = p.parse_args(argv)

    def body() -> int:
        try:
            doc = tune(
                a.agent,
                a.episodes,
                a.split,
                a.jobs,
                a.realism,
                a.vehicle,
                write=not a.dry_run,
                progress=not a.no_progress,
                command="python -m baselines.tune " + shlex.join(argv),
                overwrite=a.overwrite,
            )
        except TuningFailed as exc:
            print(f"tune: {exc}", file=sys.stderr)
            return EXIT_FAILED
        _print_scores(a.agent, doc)
        return EXIT_OK

    return cli("tune", body)


def _print_scores(agent: str, doc: Mapping[str, Any]) -> None:
    a = argparse.Namespace(agent=agent)
    t = doc["tuning"]
    keys = list(t["grid"])
    print(
        f"{a.agent}: {t['episodes']} {t['split']} scenarios, realism {t['realism']}, "
        f"{t['wall_time_s']} s"
    )
    print(" | ".join([*keys, "coll", "succ", "detour RMSE IQM", "RMSE IQM", "speed"]))
    for s in t["scores"]:
        mark = "  <- chosen" if s["params"] == doc["params"] else ""
        print(
            " | ".join(
                [
                    *(str(s["params"][k]) for k in keys),
                    str(s["collisions"]),
                    str(s["successes"]),
                    str(s["detour_lateral_rmse_iqm_cm"]),
                    str(s["lateral_rmse_iqm_cm"]),
                    str(s["mean_speed_mps"]),
                ]
            )
            + mark
        )
    print(f"chosen: {doc['params']}")


if __name__ == "__main__":
    sys.exit(main())

"""The per-scenario best constant: what one (look-ahead, speed) per scenario buys (floor 7).

::

    python -m baselines.oracle                      # test 0-199 under the default conditions
    python -m baselines.oracle --episodes 40 --jobs 2 --out results/oracle

Every point of a (look-ahead, speed) grid drives constant pure pursuit (the ``best-constant``
agent with those parameters) on every scenario; per scenario the oracle keeps the point that is
best *in hindsight* by the leaderboard's rule applied to that one episode (no collision, then
success, then the lowest detour-window lateral RMSE; the first grid point wins exact ties). The
resulting line is an oracle, not an agent: it picks its constant after seeing the episode, on
``test``. It bounds any policy that chooses one constant per scenario (from the visible
nominal speed, say); a policy that adapts within the episode can go beyond it.

Outputs in ``--out`` (default ``results/oracle``), written atomically: ``oracle.json`` (the grid,
per-scenario choices and metrics, the summary) and ``oracle.md`` (the summary and the choices'
histogram). Speeds start at 0.96 x nominal: score 2.0 needs a mean >= 0.95 x nominal.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import shlex
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.agents.pursuit import build_builtin
from baselines.evaluation import stats
from baselines.evaluation.episodes import plain
from baselines.evaluation.records import episode_values
from baselines.evaluation.workers import Task, prepare_run, run_tasks, scenario_indices
from tractor_gym.utils import atomic_write_text, git_commit, git_dirty

__all__ = ["DEFAULT_GRID", "episode_key_of", "main", "oracle", "pick"]

DEFAULT_GRID: dict[str, list[float]] = {
    "lookahead_wb": [0.3, 0.4, 0.5, 0.6, 0.75, 1.0, 1.5],
    "speed_ratio": [0.96, 1.0],
}
DEFAULT_OUT = Path("results/oracle")


def episode_key_of(values: Mapping[str, float]) -> tuple[float, float, float]:
    """The leaderboard's rule on one episode: collision (0/1), then -success, then the
    detour-window lateral RMSE (inf where undefined)."""
    rmse = values["detour_lateral_rmse_cm"]
    return (
        values["collision_rate"],
        -values["success_rate"],
        rmse if math.isfinite(rmse) else math.inf,
    )


def pick(per_point: Sequence[Mapping[str, float]]) -> int:
    """Index of the best grid point for one scenario (first wins exact ties)."""
    return min(range(len(per_point)), key=lambda j: (episode_key_of(per_point[j]), j))


def oracle(
    split: str = "test",
    episodes: int | None = None,
    grid: Mapping[str, Sequence[float]] | None = None,
    vehicle: str = "df2204",
    realism: Any = "field",
    jobs: int = 1,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the grid on ``split`` and pick the per-scenario best constant; returns the document
    written to ``oracle.json``."""
    grid = {k: list(v) for k, v in (grid or DEFAULT_GRID).items()}
    names = list(grid)
    points = [dict(zip(names, combo)) for combo in itertools.product(*grid.values())]
    agents = {}
    for j, p in enumerate(points):
        a = build_builtin("best-constant", p)
        a.member = f"grid{j:02d}"
        agents[f"oracle#{a.member}"] = a
    idx = scenario_indices(split, episodes)
    t0 = time.perf_counter()
    run = prepare_run(agents, split, vehicle, realism)
    recs = run_tasks(run, [Task(i, tuple(agents)) for i in idx], jobs=jobs, progress=progress,
                     desc="oracle")
    wall = time.perf_counter() - t0
    vals: dict[int, dict[int, dict[str, float]]] = {}
    for r in recs:
        vals.setdefault(int(r["index"]), {})[int(r["member"][4:])] = episode_values(r)
    chosen: list[dict[str, Any]] = []
    for i in sorted(vals):
        per = [vals[i][j] for j in range(len(points))]
        j = pick(per)
        v = per[j]
        chosen.append(
            {
                "index": i,
                "point": j,
                "params": points[j],
                "collision": bool(v["collision_rate"]),
                "success": bool(v["success_rate"]),
                "detour_lateral_rmse_cm": v["detour_lateral_rmse_cm"],
                "lateral_rmse_cm": v["lateral_rmse_cm"],
                "lateral_mean_cm": v["lateral_mean_cm"],
                "mean_speed_mps": v["mean_speed_mps"],
            }
        )
    d = np.array([c["detour_lateral_rmse_cm"] for c in chosen], dtype=float)
    counts: dict[str, int] = {}
    for c in chosen:
        label = ", ".join(f"{k} {c['params'][k]}" for k in names)
        counts[label] = counts.get(label, 0) + 1
    best_single = []
    for j, p in enumerate(points):
        col = [vals[i][j] for i in sorted(vals)]
        best_single.append(
            {
                "params": p,
                "collisions": int(sum(c["collision_rate"] for c in col)),
                "successes": int(sum(c["success_rate"] for c in col)),
                "detour_lateral_rmse_iqm_cm": stats.iqm(
                    np.array([c["detour_lateral_rmse_cm"] for c in col], dtype=float)
                ),
            }
        )
    summary = {
        "n_scenarios": len(chosen),
        "collisions": int(sum(c["collision"] for c in chosen)),
        "successes": int(sum(c["success"] for c in chosen)),
        "detour_lateral_rmse_iqm_cm": stats.iqm(d),
        "detour_lateral_rmse_iqm_ci95": list(stats.bootstrap_ci(d, "iqm", None)),
        "lateral_mean_cm_mean": float(np.nanmean([c["lateral_mean_cm"] for c in chosen])),
        "choices": dict(sorted(counts.items(), key=lambda kv: -kv[1])),
    }
    return plain(
        {
            "what": "per-scenario best constant pure pursuit (look-ahead, speed) in hindsight: "
            "an oracle line, not an agent",
            "split": split,
            "split_hash": next(iter(run.meta.values()))["split_hash"],
            "vehicle": vehicle,
            "realism": realism,
            "grid": grid,
            "rule": "per scenario: no collision, then success, then the lowest detour-window "
            "lateral RMSE (first grid point wins exact ties)",
            "git_commit": git_commit(),
            "git_dirty": git_dirty(),
            "wall_time_s": round(wall, 1),
            "jobs": jobs,
            "summary": summary,
            "grid_points": best_single,
            "scenarios": chosen,
        }
    )


def _markdown(doc: Mapping[str, Any]) -> str:
    s = doc["summary"]
    ci = s["detour_lateral_rmse_iqm_ci95"]
    lines = [
        f"# Per-scenario best constant (oracle), split `{doc['split']}` ({s['n_scenarios']} "
        f"scenarios, realism `{doc['realism']}`)\n",
        f"- {doc['what']}; rule: {doc['rule']}",
        f"- grid: {json.dumps(doc['grid'])}; {doc['wall_time_s']} s with --jobs {doc['jobs']}",
        f"- detour RMSE IQM {s['detour_lateral_rmse_iqm_cm']:.2f} cm "
        f"[{ci[0]:.2f}, {ci[1]:.2f}], collisions {s['collisions']}, successes "
        f"{s['successes']}/{s['n_scenarios']}\n",
        "| constant (every scenario) | collisions | successes | detour RMSE IQM, cm |",
        "|---|---|---|---|",
    ]
    for g in doc["grid_points"]:
        p = ", ".join(f"{k} {v}" for k, v in g["params"].items())
        lines.append(
            f"| {p} | {g['collisions']} | {g['successes']} | "
            f"{g['detour_lateral_rmse_iqm_cm']:.2f} |"
        )
    lines += ["", "| chosen constant | scenarios |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in s["choices"].items()]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(
        prog="python -m baselines.oracle",
        description=__doc__.split("\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--split", default="test", help="split to run on (the oracle is for test)")
    p.add_argument("--episodes", type=int, default=None, help="first N scenarios; None = all")
    p.add_argument("--vehicle", default="df2204", help="vehicle preset")
    p.add_argument("--realism", default="field", help="conditions (the env's realism)")
    p.add_argument("--lookaheads", default=None, help="comma list of look-aheads (x wheelbase)")
    p.add_argument("--speeds", default=None, help="comma list of speed ratios (x nominal)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes")
    p.add_argument("--out", default=str(DEFAULT_OUT), help="output directory")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    a = p.parse_args(argv)
    grid = dict(DEFAULT_GRID)
    try:
        if a.lookaheads:
            grid["lookahead_wb"] = [float(x) for x in a.lookaheads.split(",") if x]
        if a.speeds:
            grid["speed_ratio"] = [float(x) for x in a.speeds.split(",") if x]
        doc = oracle(a.split, a.episodes, grid, a.vehicle, a.realism, a.jobs, not a.no_progress)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    doc["command"] = "python -m baselines.oracle " + shlex.join(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "oracle.json", json.dumps(doc, indent=2, allow_nan=False) + "\n")
    md = _markdown(doc)
    atomic_write_text(out / "oracle.md", md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The command-line arguments of ``python -m baselines.leaderboard`` and its ``merge``
subcommand (:mod:`baselines.evaluation.leaderboard` runs them).

Imports: :mod:`baselines.agents`, :mod:`baselines.evaluation.episodes` and ``stats``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from baselines.agents.registry import BUILTIN_AGENTS
from baselines.evaluation import stats
from baselines.evaluation.episodes import EPISODE_BUDGET_S, STEP_BUDGET_S, Budget

__all__ = [
    "DEFAULT_OUT",
    "budget_args",
    "build_parser",
    "check_count",
    "merge_parser",
    "parse_realism",
    "parse_shard",
]

DEFAULT_OUT = Path("results/leaderboard")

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
        "--step-budget",
        type=float,
        default=STEP_BUDGET_S,
        help="seconds one agent call (reset or one act) may take; an agent over budget is "
        "stopped and its episode recorded as failed (phase 'timeout'); 0 = no limit",
    )
    p.add_argument(
        "--episode-budget",
        type=float,
        default=EPISODE_BUDGET_S,
        help="seconds an agent's calls may take over one episode; 0 = no limit (with both "
        "budgets 0 and --jobs 1 the agents run in this process)",
    )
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


def merge_parser() -> argparse.ArgumentParser:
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


def budget_args(a: argparse.Namespace) -> dict[str, float | None]:
    """The ``--step-budget`` / ``--episode-budget`` flags as run_leaderboard arguments."""
    b = Budget.from_cli(a.step_budget, a.episode_budget)
    return {"step_budget_s": b.step_s, "episode_budget_s": b.episode_s}


def parse_shard(spec: str | None) -> tuple[int, int] | None:
    if spec is None:
        return None
    try:
        i, n = (int(x) for x in spec.split("/"))
    except ValueError:
        raise ValueError(f"--shard must look like i/n (e.g. 0/4), got {spec!r}") from None
    if not (n >= 1 and 0 <= i < n):
        raise ValueError(f"--shard i/n needs 0 <= i < n, got {spec!r}")
    return i, n


def parse_realism(spec: str) -> Any:
    s = spec.strip()
    if s.startswith("{"):
        try:
            return json.loads(s)
        except json.JSONDecodeError as exc:
            raise ValueError(f"--realism: not a JSON mapping: {exc.msg} at {exc.pos}") from None
    return s


def check_count(flag: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{flag} must be an integer >= {low}, got {value!r}")
    return int(value)

"""The tractor-gym leaderboard: which agent avoids obstacles best, and by how much? (floor 6)

::

    python -m baselines.leaderboard                       # every shipped agent, all 200 test scenarios
    python -m baselines.leaderboard --episodes 20 --jobs 2
    python -m baselines.leaderboard --agents paper,mypkg.mod:MyAgent,sb3:runs/ppo/seed0
    python -m baselines.leaderboard --shard 0/4 --out results/s0   # ... then:
    python -m baselines.leaderboard merge results/leaderboard results/s0 results/s1 ...

Protocol, ranking rule (score_version 1.0) and output files: ``docs/leaderboard.md``.
Outputs in ``--out`` (default ``results/leaderboard``): ``episodes.jsonl`` (one record per
episode, appended and flushed as episodes end), ``episodes.csv``, ``run.json``,
``summary.json``, ``leaderboard.md`` and the plots ``profile.png``, ``strata.png``,
``gallery.png``; all but ``episodes.jsonl`` are written atomically at the end.
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import io
import json
import math
import os
import shlex
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines import stats
from baselines.agents import (
    BUILTIN_AGENTS,
    PPO_MODELS_DIR,
    Agent,
    make_agent,
    ppo_members,
)
from baselines.evaluate import (
    TIMING_FIELDS,
    Task,
    _indices,
    _plain,
    episode_key,
    prepare_run,
    run_tasks,
)

__all__ = [
    "CONTINUOUS_METRICS",
    "RANKING",
    "SCORE_VERSION",
    "collision_gallery",
    "comparable_summary",
    "episode_values",
    "main",
    "merge",
    "rank_rows",
    "read_records",
    "run_leaderboard",
    "summarize",
]

SCORE_VERSION = "1.0"
ENV_NAME = "TractorAvoid-v0"
DEFAULT_OUT = Path("results/leaderboard")
SUCCESS_MIN_SPEED_RATIO = 0.8
BOOTSTRAP_STRATUM = "difficulty"

#: The ranking rule, in order: (summary metric, statistic, "lower"/"higher" is better).
RANKING: tuple[tuple[str, str, str], ...] = (
    ("collision_rate", "mean", "lower"),
    ("success_rate", "mean", "higher"),
    ("detour_lateral_rmse_cm", "iqm", "lower"),
)

#: Continuous summary metrics -> the episode-metric keys they are read from (first present).
CONTINUOUS_METRICS: dict[str, tuple[str, ...]] = {
    "lateral_rmse_cm": ("lateral_rmse_cm",),
    "lateral_mean_cm": ("lateral_mean_cm",),
    "lateral_max_cm": ("lateral_max_cm",),
    "lateral_p95_cm": ("lateral_p95_cm",),
    "detour_lateral_rmse_cm": ("detour_lateral_rmse_cm",),
    "detour_lateral_mean_cm": ("detour_lateral_mean_cm",),
    "detour_lateral_max_cm": ("detour_lateral_max_cm",),
    "detour_lateral_p95_cm": ("detour_lateral_p95_cm",),
    "heading_error_rad": ("heading_rms_rad", "heading_error_rms_rad"),
    "heading_error_max_rad": ("heading_max_rad", "heading_error_max_rad"),
    "mean_speed_mps": ("mean_speed_mps",),
    "time_to_complete_s": ("duration_s",),  # episodes that reached the end only
    "min_clearance_m": ("min_clearance_m",),
    "extra_distance_m": ("extra_distance_m",),
    "steering_effort": ("steering_effort_rps", "steering_effort"),
    "compute_ms_per_step": (),  # the record's own timing field
}
_STRATUM_METRICS = ("detour_lateral_rmse_cm", "lateral_rmse_cm", "lateral_max_cm")
_STRATA_KEYS = ("n_obstacles", "placement", "size", "shape", "difficulty")
_STRATUM_ORDER = {
    "n_obstacles": ("1", "2", "3"),
    "placement": ("centre", "offset", "edge", "boundary"),
    "size": ("pole", "small", "medium", "large"),
    "shape": ("circle", "polygon"),
    "difficulty": ("easy", "medium", "hard"),
}


# =============================================================================================
# records
# =============================================================================================
def _episode_collision(m: Mapping[str, Any]) -> bool:
    return bool(m.get("collision")) or int(m.get("collisions") or 0) > 0


def _episode_success(m: Mapping[str, Any]) -> bool:
    """Score rule 1.0: end reached, no collision, mean speed >= 0.8 x nominal."""
    nominal = m.get("nominal_speed_mps")
    speed = m.get("mean_speed_mps")
    if nominal is None or speed is None:
        return False
    return (
        bool(m.get("reached_end"))
        and not _episode_collision(m)
        and m.get("termination") not in ("off_path", "boundary", "collision")
        and float(speed) >= SUCCESS_MIN_SPEED_RATIO * float(nominal) - 1e-12
    )


def episode_values(rec: Mapping[str, Any]) -> dict[str, float]:
    """Every per-episode value the summary uses (NaN where undefined)."""
    m = rec.get("metrics") or {}
    out: dict[str, float] = {
        "collision_rate": float(_episode_collision(m)),
        "success_rate": float(_episode_success(m)),
    }
    for name, keys in CONTINUOUS_METRICS.items():
        if name == "compute_ms_per_step":
            v = rec.get("compute_ms_per_step")
        elif name == "time_to_complete_s" and not m.get("reached_end"):
            v = None
        else:
            v = next((m[k] for k in keys if m.get(k) is not None), None)
        out[name] = float(v) if v is not None else math.nan
    return out


def read_records(path: str | Path, repair: bool = False) -> list[dict[str, Any]]:
    """Records of an ``episodes.jsonl``. An unterminated last line (an interrupted write) is
    ignored if it is not valid JSON; with ``repair`` the file is rewritten (atomically) so that
    it ends with a complete line. Any other invalid line raises ValueError."""
    path = Path(path)
    if not path.is_file():
        return []
    text = path.read_text()
    lines = text.split("\n")
    tail = lines.pop()  # "" when the file ends with a newline
    recs: list[dict[str, Any]] = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            recs.append(json.loads(line))
        except json.JSONDecodeError:
            raise ValueError(f"{path}: line {i + 1} is not valid JSON") from None
    if tail.strip():
        try:
            recs.append(json.loads(tail))
        except json.JSONDecodeError:
            pass  # the episode being written when the run was interrupted
        if repair:
            _atomic_write(path, "".join(json.dumps(r, allow_nan=False) + "\n" for r in recs))
    return recs


def _atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _record_key(rec: Mapping[str, Any]) -> tuple:
    return (
        *episode_key(rec),
        rec.get("agent_fingerprint"),
        rec.get("env_config_hash"),
        rec.get("split_hash"),
    )


# =============================================================================================
# summary
# =============================================================================================
class _Row:
    """One leaderboard row: its members' per-episode values on a common set of scenarios."""

    def __init__(self, name: str, recs: list[dict[str, Any]]):
        self.name = name
        by_member: dict[str, dict[int, dict]] = {}
        for r in recs:
            by_member.setdefault(r.get("member", ""), {})[int(r["index"])] = r
        self.members = sorted(by_member, key=lambda m: (len(m), m))
        common = set.intersection(*(set(d) for d in by_member.values()))
        self.indices = sorted(common)
        self.by_member = by_member
        first = by_member[self.members[0]]
        self.uses_map = bool(first[self.indices[0]].get("uses_map")) if self.indices else False
        self.strata = {i: first[i].get("strata") or {} for i in self.indices}
        self._values = {
            (m, i): episode_values(by_member[m][i]) for m in self.members for i in self.indices
        }

    def matrix(self, metric: str, indices: Sequence[int] | None = None) -> np.ndarray:
        """(n_scenarios, n_members) values of ``metric``."""
        idx = self.indices if indices is None else indices
        return np.array(
            [[self._values[(m, i)][metric] for m in self.members] for i in idx], dtype=float
        ).reshape(len(idx), len(self.members))

    def labels(self, key: str, indices: Sequence[int] | None = None) -> list[str]:
        idx = self.indices if indices is None else indices
        return [str(self.strata.get(i, {}).get(key, "all")) for i in idx]


def _rate(x: np.ndarray) -> dict[str, Any]:
    v = x[np.isfinite(x)]
    k, n = round(float(v.sum())), int(v.size)
    lo, hi = stats.wilson_interval(k, n)
    return {"value": k / n if n else math.nan, "k": k, "n": n, "ci95": [lo, hi]}


def _continuous(
    x: np.ndarray, strata: Sequence[str] | None, resamples: int, seed: int
) -> dict[str, Any]:
    flat = x[np.isfinite(x)]
    if flat.size == 0:
        return {
            "mean": None,
            "iqm": None,
            "median": None,
            "ci95": [None, None],
            "mean_ci95": [None, None],
            "n": 0,
        }
    return {
        "mean": float(flat.mean()),
        "iqm": stats.iqm(flat),
        "median": float(np.median(flat)),
        "ci95": list(stats.bootstrap_ci(x, "iqm", strata, resamples, seed)),
        "mean_ci95": list(stats.bootstrap_ci(x, "mean", strata, resamples, seed)),
        "n": int(flat.size),
    }


def _point(row: _Row, metric: str, stat: str, indices: Sequence[int]) -> float:
    return stats.STATISTICS[stat](row.matrix(metric, indices))


def _compare(
    a: _Row, b: _Row, indices: Sequence[int], strata: Sequence[str], resamples: int, seed: int
) -> dict[str, Any]:
    """Paired comparison of two rows by the ranking rule on the same scenarios: the deciding
    metric is the first of :data:`RANKING` whose point estimates differ; they tie when the
    paired bootstrap 95 % interval of the difference on it contains 0."""
    for metric, stat, _better in RANKING:
        pa, pb = _point(a, metric, stat, indices), _point(b, metric, stat, indices)
        if not (math.isfinite(pa) and math.isfinite(pb)):
            continue
        if abs(pa - pb) <= 1e-12:
            continue
        res = stats.paired_bootstrap_diff(
            a.matrix(metric, indices), b.matrix(metric, indices), stat, strata, resamples, seed
        )
        lo, hi = res["ci95"]
        tie = bool(lo <= 0.0 <= hi) if math.isfinite(lo) and math.isfinite(hi) else True
        return {
            "deciding_metric": metric,
            "statistic": stat,
            "diff": float(pa - pb),
            "ci95": [lo, hi],
            "tie": tie,
        }
    return {
        "deciding_metric": None,
        "statistic": None,
        "diff": 0.0,
        "ci95": [0.0, 0.0],
        "tie": True,
    }


def _sort_key(row: _Row, indices: Sequence[int]) -> tuple:
    key: list[float] = []
    for metric, stat, better in RANKING:
        v = _point(row, metric, stat, indices)
        if not math.isfinite(v):
            v = math.inf
        elif better == "higher":
            v = -v
        key.append(v)
    return (*key, row.name)


def rank_rows(
    rows: Sequence[_Row], indices: Sequence[int], strata: Sequence[str], resamples: int, seed: int
) -> tuple[list[str], dict[str, int], dict[str, dict]]:
    """Order rows by the ranking rule's point estimates; a row shares the rank of the row above
    it when the two tie (adjacent ties chain); otherwise its rank is its 1-based position.
    Returns (order, rank by name, comparison with the row above by name)."""
    order = sorted(rows, key=lambda r: _sort_key(r, indices))
    ranks: dict[str, int] = {}
    above: dict[str, dict] = {}
    for pos, row in enumerate(order):
        if pos == 0:
            ranks[row.name] = 1
            continue
        prev = order[pos - 1]
        cmp = _compare(row, prev, indices, strata, resamples, seed)
        cmp["agent_above"] = prev.name
        above[row.name] = cmp
        ranks[row.name] = ranks[prev.name] if cmp["tie"] else pos + 1
    return [r.name for r in order], ranks, above


def summarize(
    records: Iterable[Mapping[str, Any]],
    *,
    run: Mapping[str, Any] | None = None,
    resamples: int = stats.DEFAULT_RESAMPLES,
    seed: int = stats.DEFAULT_SEED,
) -> dict[str, Any]:
    """The ``summary.json`` document of a set of episode records (see docs/leaderboard.md)."""
    run = dict(run or {})
    by_row: dict[str, list[dict]] = {}
    for r in records:
        by_row.setdefault(r["agent"], []).append(dict(r))
    rows = {name: _Row(name, recs) for name, recs in by_row.items()}
    rows = {k: v for k, v in rows.items() if v.indices}
    common = sorted(set.intersection(*(set(r.indices) for r in rows.values()))) if rows else []
    any_row = next(iter(rows.values()), None)
    strata_common = any_row.labels(BOOTSTRAP_STRATUM, common) if any_row else []
    order, ranks, above = rank_rows(list(rows.values()), common, strata_common, resamples, seed)
    first_rec = next((r for rs in by_row.values() for r in rs), {})

    agents: dict[str, Any] = {}
    for name in order:
        row = rows[name]
        lab = row.labels(BOOTSTRAP_STRATUM)
        entry: dict[str, Any] = {
            "rank": ranks[name],
            "uses_map": row.uses_map,
            "n_episodes": len(row.indices) * len(row.members),
            "n_scenarios": len(row.indices),
            "agent_version": row.by_member[row.members[0]][row.indices[0]].get("agent_version"),
            "agent_params": row.by_member[row.members[0]][row.indices[0]].get("agent_params"),
            "collision_rate": _rate(row.matrix("collision_rate")),
            "success_rate": _rate(row.matrix("success_rate")),
        }
        for metric in CONTINUOUS_METRICS:
            entry[metric] = _continuous(row.matrix(metric), lab, resamples, seed)
        if len(row.members) > 1 or row.members != [""]:
            entry["seeds"] = _seed_spread(row, lab, resamples, seed)
        if "paper" in rows and name != "paper":
            entry["vs_paper"] = _vs(row, rows["paper"], common, strata_common, resamples, seed)
        entry["tied_with"] = [o for o in order if o != name and ranks[o] == ranks[name]]
        if name in above:
            entry["vs_above"] = above[name]
        entry["per_stratum"] = _per_stratum(row, resamples, seed)
        agents[name] = entry

    return _plain(
        {
            "score_version": SCORE_VERSION,
            "split": run.get("split", first_rec.get("split")),
            "split_hash": run.get("split_hash", first_rec.get("split_hash")),
            "episodes": len(run.get("indices") or common),
            "vehicle": run.get("vehicle", first_rec.get("vehicle")),
            "realism": run.get("realism", first_rec.get("realism")),
            "env_id": ENV_NAME,
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "command": run.get("command"),
            "git_commit": first_rec.get("git_commit"),
            "tractor_gym_version": first_rec.get("tractor_gym_version"),
            "ranking_rule": _RULE_TEXT,
            "bootstrap": {"resamples": resamples, "seed": seed, "strata": BOOTSTRAP_STRATUM},
            "paired_scenarios": len(common),
            "order": order,
            "skipped": run.get("skipped") or {},
            "agents": agents,
        }
    )


_RULE_TEXT = (
    "score 1.0: an episode succeeds iff it reaches the end without collision at a mean speed "
    ">= 0.8 x nominal; agents are ordered by collision rate (lower), then success rate "
    "(higher), then the IQM of the detour-window lateral RMSE (lower); an agent shares the rank "
    "of the agent above it when the stratified paired bootstrap 95 % interval of their "
    "difference on the deciding metric (the first of the three whose point estimates differ) "
    "contains 0"
)


def _vs(
    row: _Row, ref: _Row, indices: Sequence[int], strata: Sequence[str], resamples: int, seed: int
) -> dict[str, Any]:
    metric = "detour_lateral_rmse_cm"
    a, b = row.matrix(metric, indices), ref.matrix(metric, indices)
    poi = stats.probability_of_improvement(a, b, strata, resamples, seed)
    diff = stats.paired_bootstrap_diff(a, b, "mean", strata, resamples, seed)
    diff_iqm = stats.paired_bootstrap_diff(a, b, "iqm", strata, resamples, seed)
    coll = stats.paired_bootstrap_diff(
        row.matrix("collision_rate", indices),
        ref.matrix("collision_rate", indices),
        "mean",
        strata,
        resamples,
        seed,
    )
    return {
        "metric": metric,
        "probability_of_improvement": poi["value"],
        "probability_of_improvement_ci95": poi["ci95"],
        "rmse_diff_cm": {"mean": diff["diff"], "ci95": diff["ci95"]},
        "rmse_iqm_diff_cm": {"value": diff_iqm["diff"], "ci95": diff_iqm["ci95"]},
        "collision_rate_diff": {"value": coll["diff"], "ci95": coll["ci95"]},
    }


def _seed_spread(row: _Row, lab: Sequence[str], resamples: int, seed: int) -> dict[str, Any]:
    per: dict[str, dict[str, float]] = {}
    for j, m in enumerate(row.members):
        col = {
            k: row.matrix(k)[:, j]
            for k in ("collision_rate", "success_rate", "detour_lateral_rmse_cm", "lateral_rmse_cm")
        }
        per[m] = {
            "collision_rate": float(np.nanmean(col["collision_rate"])),
            "success_rate": float(np.nanmean(col["success_rate"])),
            "detour_lateral_rmse_cm_iqm": stats.iqm(col["detour_lateral_rmse_cm"]),
            "lateral_rmse_cm_iqm": stats.iqm(col["lateral_rmse_cm"]),
        }
    spread = {}
    for k in (
        "collision_rate",
        "success_rate",
        "detour_lateral_rmse_cm_iqm",
        "lateral_rmse_cm_iqm",
    ):
        v = np.array([p[k] for p in per.values()], dtype=float)
        spread[k] = {
            "min": float(np.nanmin(v)),
            "max": float(np.nanmax(v)),
            "sd": float(np.nanstd(v, ddof=1)) if v.size > 1 else 0.0,
        }
    return {"members": list(row.members), "n": len(row.members), "per_seed": per, "spread": spread}


def _per_stratum(row: _Row, resamples: int, seed: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in _STRATA_KEYS:
        labels = np.array(row.labels(key))
        groups: dict[str, Any] = {}
        known = _STRATUM_ORDER.get(key, ())
        present = set(labels.tolist())
        for val in [v for v in known if v in present] + sorted(present - set(known)):
            sel = [i for i, lab in zip(row.indices, labels) if lab == val]
            g: dict[str, Any] = {
                "n_scenarios": len(sel),
                "collision_rate": _rate(row.matrix("collision_rate", sel)),
                "success_rate": _rate(row.matrix("success_rate", sel)),
            }
            for metric in _STRATUM_METRICS:
                g[metric] = _continuous(row.matrix(metric, sel), None, resamples, seed)
            groups[val] = g
        out[key] = groups
    return out


def comparable_summary(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The summary without what legitimately differs between two runs of the same episodes:
    ``created``, ``command`` and the timing statistics (``compute_ms_per_step``)."""
    s = json.loads(json.dumps(summary))
    s.pop("created", None)
    s.pop("command", None)
    for entry in (s.get("agents") or {}).values():
        for f in TIMING_FIELDS:
            entry.pop(f, None)
    return s


# =============================================================================================
# reports
# =============================================================================================
def _fmt(v: Any, nd: int = 1) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{nd}f}"


def _fmt_ci(d: Mapping[str, Any], key: str = "iqm", nd: int = 1) -> str:
    ci = d.get("ci95") or [None, None]
    return f"{_fmt(d.get(key), nd)} [{_fmt(ci[0], nd)}, {_fmt(ci[1], nd)}]"


def _fmt_rate(d: Mapping[str, Any]) -> str:
    ci = d.get("ci95") or [None, None]
    pct = lambda x: "-" if x is None else f"{100 * x:.1f}"  # noqa: E731
    return f"{d.get('k')}/{d.get('n')} = {pct(d.get('value'))} % [{pct(ci[0])}, {pct(ci[1])}]"


TABLE_HEADER = (
    "| rank | agent | map | collisions (95 % CI) | success (95 % CI) | detour RMSE IQM, cm "
    "(95 % CI) | RMSE IQM, cm | max \\|e\\| IQM, cm | mean speed, m/s | min clearance, m "
    "| P(better than paper) | ms/step |"
)


def leaderboard_table(summary: Mapping[str, Any]) -> str:
    """The main table (markdown)."""
    lines = [TABLE_HEADER, "|" + "---|" * 12]
    for name in summary["order"]:
        a = summary["agents"][name]
        vs = a.get("vs_paper") or {}
        poi = vs.get("probability_of_improvement")
        label = name
        if a.get("seeds"):
            label += f" ({a['seeds']['n']} seeds)"
        lines.append(
            "| "
            + " | ".join(
                [
                    str(a["rank"]) + ("=" if a.get("tied_with") else ""),
                    label,
                    "yes" if a.get("uses_map") else "no",
                    _fmt_rate(a["collision_rate"]),
                    _fmt_rate(a["success_rate"]),
                    _fmt_ci(a["detour_lateral_rmse_cm"]),
                    _fmt(a["lateral_rmse_cm"]["iqm"]),
                    _fmt(a["lateral_max_cm"]["iqm"]),
                    _fmt(a["mean_speed_mps"]["mean"], 3),
                    _fmt(a["min_clearance_m"]["mean"], 2),
                    "-" if poi is None else f"{poi:.2f}",
                    _fmt(a["compute_ms_per_step"]["mean"], 3),
                ]
            )
            + " |"
        )
    return "\n".join(lines)


def leaderboard_markdown(summary: Mapping[str, Any], plots: Sequence[str] = ()) -> str:
    s = summary
    out = io.StringIO()
    w = out.write
    w(f"# Leaderboard: {s['env_id']}, split `{s['split']}` ({s['episodes']} scenarios)\n\n")
    w(f"- vehicle `{s['vehicle']}`, realism `{s['realism']}`, score version {s['score_version']}\n")
    w(f"- split hash `{s['split_hash']}`\n")
    w(f"- command: `{s['command']}`\n- created {s['created']}, git {s.get('git_commit')}\n")
    w(f"- rule: {s['ranking_rule']}\n")
    w(
        f"- intervals: Wilson 95 % for rates; stratified ({BOOTSTRAP_STRATUM}) percentile "
        f"bootstrap, {s['bootstrap']['resamples']} resamples, seed {s['bootstrap']['seed']}, "
        "for IQMs and paired differences\n\n"
    )
    for msg in (s.get("skipped") or {}).values():
        w(f"> {msg}\n\n")
    w(leaderboard_table(s) + "\n\n")
    w(
        "`=` after a rank: tied with a neighbour (see `vs_above` in summary.json). "
        "P(better than paper): probability that the agent's detour-window lateral RMSE is lower "
        "than paper's on the same scenario.\n\n"
    )
    # comparisons with the row above
    w("## Deciding comparisons (each agent against the one above it)\n\n")
    w("| agent | vs | deciding metric | difference | 95 % CI | tie |\n|---|---|---|---|---|---|\n")
    for name in s["order"]:
        c = s["agents"][name].get("vs_above")
        if not c:
            continue
        ci = c.get("ci95") or [None, None]
        nd = 2 if c.get("deciding_metric") == "detour_lateral_rmse_cm" else 3
        w(
            f"| {name} | {c['agent_above']} | {c.get('deciding_metric') or '(all equal)'} "
            f"({c.get('statistic') or '-'}) | {_fmt(c.get('diff'), nd)} | "
            f"[{_fmt(ci[0], nd)}, {_fmt(ci[1], nd)}] | {'yes' if c['tie'] else 'no'} |\n"
        )
    w("\n")
    # seeds
    seeded = [n for n in s["order"] if s["agents"][n].get("seeds")]
    if seeded:
        w("## Spread across training seeds\n\n")
        w(
            "| agent | seed | collision rate | success rate | detour RMSE IQM, cm |\n"
            "|---|---|---|---|---|\n"
        )
        for n in seeded:
            sd = s["agents"][n]["seeds"]
            for m, p in sd["per_seed"].items():
                w(
                    f"| {n} | {m} | {_fmt(p['collision_rate'], 3)} | {_fmt(p['success_rate'], 3)} "
                    f"| {_fmt(p['detour_lateral_rmse_cm_iqm'])} |\n"
                )
            sp = sd["spread"]
            w(
                f"| {n} | min-max (sd) | {_fmt(sp['collision_rate']['min'], 3)}-"
                f"{_fmt(sp['collision_rate']['max'], 3)} ({_fmt(sp['collision_rate']['sd'], 3)}) "
                f"| {_fmt(sp['success_rate']['min'], 3)}-{_fmt(sp['success_rate']['max'], 3)} "
                f"({_fmt(sp['success_rate']['sd'], 3)}) | "
                f"{_fmt(sp['detour_lateral_rmse_cm_iqm']['min'])}-"
                f"{_fmt(sp['detour_lateral_rmse_cm_iqm']['max'])} "
                f"({_fmt(sp['detour_lateral_rmse_cm_iqm']['sd'])}) |\n"
            )
        w("\n")
    # more metrics
    w("## More metrics (mean; IQM for errors)\n\n")
    w(
        "| agent | detour mean \\|e\\| cm | detour max cm | detour p95 cm | heading RMS rad | "
        "time to complete s | extra distance m | steering effort rad/s |\n"
        "|---|---|---|---|---|---|---|---|\n"
    )
    for n in s["order"]:
        a = s["agents"][n]
        w(
            f"| {n} | {_fmt(a['detour_lateral_mean_cm']['iqm'])} | "
            f"{_fmt(a['detour_lateral_max_cm']['iqm'])} | {_fmt(a['detour_lateral_p95_cm']['iqm'])} "
            f"| {_fmt(a['heading_error_rad']['mean'], 4)} | {_fmt(a['time_to_complete_s']['mean'])} "
            f"| {_fmt(a['extra_distance_m']['mean'], 2)} | {_fmt(a['steering_effort']['mean'], 4)} |\n"
        )
    w("\n")
    # strata
    w("## Detour-window lateral RMSE IQM (cm) and collisions by stratum\n\n")
    for key in _STRATA_KEYS:
        vals: list[str] = []
        for n in s["order"]:
            for v in s["agents"][n]["per_stratum"].get(key, {}):
                if v not in vals:
                    vals.append(v)
        w(f"**{key}**\n\n| agent | " + " | ".join(f"{v}" for v in vals) + " |\n")
        w("|---|" + "---|" * len(vals) + "\n")
        for n in s["order"]:
            ps = s["agents"][n]["per_stratum"].get(key, {})
            cells = []
            for v in vals:
                g = ps.get(v)
                if not g:
                    cells.append("-")
                    continue
                c = g["collision_rate"]
                cells.append(
                    f"{_fmt(g['detour_lateral_rmse_cm']['iqm'])} ({c['k']}/{c['n']} coll.)"
                )
            w(f"| {n} | " + " | ".join(cells) + " |\n")
        w("\n")
    if plots:
        w("## Plots\n\n")
        for p in plots:
            w(f"![{p}]({p})\n\n")
    return out.getvalue()


def _print_table(summary: Mapping[str, Any]) -> None:
    try:
        if not sys.stdout.isatty():
            raise ImportError
        from rich.console import Console
        from rich.table import Table
    except ImportError:
        print(leaderboard_table(summary))
        for msg in (summary.get("skipped") or {}).values():
            print(msg)
        return
    t = Table(title=f"{summary['env_id']} {summary['split']} ({summary['episodes']} scenarios)")
    for col in (
        "rank",
        "agent",
        "map",
        "collisions",
        "success",
        "detour RMSE IQM cm",
        "RMSE IQM cm",
        "speed m/s",
        "P(>paper)",
    ):
        t.add_column(col)
    for name in summary["order"]:
        a = summary["agents"][name]
        poi = (a.get("vs_paper") or {}).get("probability_of_improvement")
        t.add_row(
            str(a["rank"]) + ("=" if a.get("tied_with") else ""),
            name,
            "yes" if a["uses_map"] else "no",
            _fmt_rate(a["collision_rate"]),
            _fmt_rate(a["success_rate"]),
            _fmt_ci(a["detour_lateral_rmse_cm"]),
            _fmt(a["lateral_rmse_cm"]["iqm"]),
            _fmt(a["mean_speed_mps"]["mean"], 3),
            "-" if poi is None else f"{poi:.2f}",
        )
    console = Console()
    console.print(t)
    for msg in (summary.get("skipped") or {}).values():
        console.print(msg)


# =============================================================================================
# plots
# =============================================================================================
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> None:
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)


def plot_profile(
    records: Sequence[Mapping], order: Sequence[str], path: Path, seed: int = 0
) -> None:
    """Performance profile: fraction of episodes with max |e| below each threshold (with a
    95 % bootstrap band)."""
    plt = _plt()
    vals = {
        n: np.array([episode_values(r)["lateral_max_cm"] for r in records if r["agent"] == n])
        for n in order
    }
    allv = np.concatenate([v[np.isfinite(v)] for v in vals.values()] or [np.zeros(1)])
    top = float(np.quantile(allv, 0.99)) * 1.15 if allv.size else 1.0
    thr = np.linspace(0.0, max(top, 1.0), 200)
    rng = np.random.default_rng(seed)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for n in order:
        v = vals[n]
        ax.plot(thr, stats.performance_profile(v, thr), label=n)
        if v.size > 1:
            idx = rng.integers(0, v.size, size=(200, v.size))
            prof = np.array([stats.performance_profile(v[i], thr) for i in idx])
            lo, hi = np.quantile(prof, [0.025, 0.975], axis=0)
            ax.fill_between(thr, lo, hi, alpha=0.15)
    ax.set_xlabel("threshold on the episode's max |lateral error| (cm)")
    ax.set_ylabel("fraction of episodes below")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Lateral-error performance profile (95 % bootstrap bands)")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_strata(summary: Mapping[str, Any], path: Path) -> None:
    """Detour-window lateral RMSE IQM by stratum: grouped bars with 95 % CI whiskers."""
    plt = _plt()
    order = summary["order"]
    fig, axes = plt.subplots(1, len(_STRATA_KEYS), figsize=(4.0 * len(_STRATA_KEYS), 4.0))
    width = 0.8 / max(len(order), 1)
    for ax, key in zip(np.atleast_1d(axes), _STRATA_KEYS):
        vals: list[str] = []
        for n in order:
            for v in summary["agents"][n]["per_stratum"].get(key, {}):
                if v not in vals:
                    vals.append(v)
        x = np.arange(len(vals))
        for j, n in enumerate(order):
            ps = summary["agents"][n]["per_stratum"].get(key, {})
            h, lo, hi = [], [], []
            for v in vals:
                d = (ps.get(v) or {}).get("detour_lateral_rmse_cm") or {}
                c = d.get("iqm")
                ci = d.get("ci95") or [None, None]
                h.append(np.nan if c is None else c)
                lo.append(0.0 if c is None or ci[0] is None else c - ci[0])
                hi.append(0.0 if c is None or ci[1] is None else ci[1] - c)
            ax.bar(
                x + (j - (len(order) - 1) / 2) * width, h, width, yerr=[lo, hi], capsize=2, label=n
            )
        ax.set_xticks(x, vals, rotation=30)
        ax.set_title(key)
        ax.grid(axis="y", alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("detour lateral RMSE IQM (cm)")
    np.atleast_1d(axes)[-1].legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_gallery(records: Sequence[Mapping], order: Sequence[str], path: Path) -> bool:
    """Every agent's true trajectory over the reference and obstacles, in the track frame."""
    recs = [r for r in records if r.get("trajectory") and r.get("scene")]
    indices = sorted({int(r["index"]) for r in recs})
    if not indices:
        return False
    plt = _plt()
    ncol = min(2, len(indices))
    nrow = math.ceil(len(indices) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(7.5 * ncol, 3.2 * nrow), squeeze=False)
    colors = {n: f"C{i % 10}" for i, n in enumerate(order)}
    for ax, idx in zip(axes.ravel(), indices):
        group = [r for r in recs if int(r["index"]) == idx]
        scene = group[0]["scene"]
        track = np.asarray(scene["track"], float)
        o = track[0]
        d = track[-1] - track[0]
        h = math.atan2(d[1], d[0])
        c, s = math.cos(h), math.sin(h)

        def frame(x, y, o=o, c=c, s=s):
            x, y = np.asarray(x, float) - o[0], np.asarray(y, float) - o[1]
            return c * x + s * y, -s * x + c * y

        xs: list[float] = []
        ys: list[float] = []
        for poly in scene.get("obstacles", []):
            p = np.asarray(poly, float)
            u, v = frame(p[:, 0], p[:, 1])
            ax.fill(u, v, color="0.45", alpha=0.8, lw=0)
            xs += [float(u.min()), float(u.max())]
            ys += [float(v.min()), float(v.max())]
        if scene.get("boundary"):
            b = np.asarray(scene["boundary"], float)
            u, v = frame(np.append(b[:, 0], b[0, 0]), np.append(b[:, 1], b[0, 1]))
            ax.plot(u, v, color="brown", lw=1)
        u, v = frame(track[:, 0], track[:, 1])
        ax.plot(u, v, color="0.7", lw=0.8, ls=":")
        ref = scene.get("reference")
        if ref:
            u, v = frame(ref["x"], ref["y"])
            ax.plot(u, v, color="k", lw=1.2, ls="--", label="reference")
            off = np.abs(v) > 0.05
            if off.any():
                xs += [float(u[off].min()), float(u[off].max())]
                ys += [float(v.min()), float(v.max())]
        for r in sorted(
            group, key=lambda r: order.index(r["agent"]) if r["agent"] in order else 99
        ):
            if r.get("member") not in ("", None) and r["member"] != _first_member(
                group, r["agent"]
            ):
                continue
            t = r["trajectory"]
            u, v = frame(t["x"], t["y"])
            m = r.get("metrics") or {}
            tag = " (collision)" if _episode_collision(m) else ""
            ax.plot(u, v, lw=1.0, color=colors.get(r["agent"], "C9"), label=f"{r['agent']}{tag}")
        if xs:  # the detour and the obstacles, at equal scale
            ax.set_xlim(min(xs) - 8.0, max(xs) + 8.0)
            ax.set_ylim(min(ys) - 2.0, max(ys) + 2.0)
        ax.set_aspect("equal", adjustable="box")
        st = group[0].get("strata") or {}
        ax.set_title(
            f"{group[0]['scenario_id']}: {st.get('placement')}, {st.get('size')}, "
            f"{st.get('n_obstacles')} obst., {st.get('difficulty')}",
            fontsize=9,
        )
        ax.set_xlabel("along track (m)")
        ax.set_ylabel("lateral (m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="best")
    for ax in axes.ravel()[len(indices) :]:
        ax.axis("off")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return True


def _first_member(group: Sequence[Mapping], agent: str) -> str:
    ms = sorted(
        {r.get("member", "") for r in group if r["agent"] == agent}, key=lambda m: (len(m), m)
    )
    return ms[0] if ms else ""


# =============================================================================================
# running
# =============================================================================================
def _resolve_agents(
    specs: Sequence[str], trust_pickles: bool = False
) -> tuple[list[tuple[str, Agent]], dict[str, str]]:
    """(key, agent) pairs for the specs (``ppo`` expands to one agent per seed) and the
    skipped specs with their messages."""
    out: list[tuple[str, Agent]] = []
    skipped: dict[str, str] = {}
    seen: set[str] = set()
    for spec in specs:
        if spec == "ppo":
            members = ppo_members(PPO_MODELS_DIR, trust_pickles=trust_pickles)
            if not members:
                skipped["ppo"] = f"ppo: no shipped models found in {PPO_MODELS_DIR} (skipped)"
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
    realism: Any = "realistic",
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
) -> dict[str, Any]:
    """Run (or resume) a leaderboard and write every output file; returns the summary.
    ``trust_pickles`` lets ``sb3:``/``ppo`` agents load SB3's pickles (runs code from them).

    ``backend``: ``"local"`` (this machine, ``jobs`` worker processes) or ``"ray"`` (Ray tasks
    on the cluster of ``RAY_ADDRESS`` or a local Ray instance, see :mod:`baselines.distributed`;
    ``jobs`` is ignored). Both give the same records, up to the timing fields."""
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pairs, skipped = _resolve_agents(agents, trust_pickles)
    for msg in skipped.values():
        print(msg, file=sys.stderr if quiet else sys.stdout)
    all_idx = _indices(split, episodes, None)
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
        _atomic_write(jsonl, "")
    done = {_record_key(r) for r in existing}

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
    _atomic_write(out / "run.json", json.dumps(_plain(run_info), indent=2) + "\n")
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
            from baselines.distributed import run_episodes_ray

            run_episodes_ray(run, tasks, progress=progress, on_record=append, desc="leaderboard")
        else:
            run_tasks(
                run, tasks, jobs=jobs, progress=progress, on_record=append, desc="leaderboard"
            )
    records = read_records(jsonl)
    summary = write_outputs(out, records, run_info, plots=plots, quiet=quiet)
    wall = time.perf_counter() - t0
    if not quiet:
        print(f"wrote {out}/ in {wall:.1f} s", file=sys.stderr)
    return summary


def _current(records: Sequence[Mapping], run_info: Mapping[str, Any]) -> list[dict]:
    """The records of this run (its agents' fingerprints and configs, its indices), last wins."""
    keys = run_info["keys"]
    want = {
        (k["agent"], k["member"], k["agent_fingerprint"], k["env_config_hash"], k["split_hash"])
        for k in keys.values()
    }
    idx = set(int(i) for i in run_info["indices"])
    latest: dict[tuple, dict] = {}
    for r in records:
        k = (
            r["agent"],
            r.get("member", ""),
            r.get("agent_fingerprint"),
            r.get("env_config_hash"),
            r.get("split_hash"),
        )
        if k in want and int(r["index"]) in idx:
            latest[episode_key(r)] = dict(r)
    return [latest[k] for k in sorted(latest)]


_CSV_FIRST = ("agent", "member", "agent_version", "uses_map", "split", "index", "scenario_id")


def write_csv(path: Path, records: Sequence[Mapping]) -> None:
    metric_keys: list[str] = []
    for r in records:
        for k in r.get("metrics") or {}:
            if k not in metric_keys:
                metric_keys.append(k)
    cols = [
        *_CSV_FIRST,
        *(f"stratum_{k}" for k in _STRATA_KEYS),
        "score_collision",
        "score_success",
        *metric_keys,
        "steps",
        "terminated",
        "truncated",
        "plan_status",
        *TIMING_FIELDS,
        "agent_fingerprint",
        "agent_params",
        "env_config_hash",
        "split_hash",
        "git_commit",
        "tractor_gym_version",
    ]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in records:
        m = r.get("metrics") or {}
        st = r.get("strata") or {}
        ev = episode_values(r)
        row = []
        for c in cols:
            if c.startswith("stratum_"):
                v = st.get(c[len("stratum_") :])
            elif c == "score_collision":
                v = int(ev["collision_rate"])
            elif c == "score_success":
                v = int(ev["success_rate"])
            elif c == "agent_params":
                v = json.dumps(r.get("agent_params"), sort_keys=True)
            elif c in m and c not in _CSV_FIRST:
                v = m[c]
            else:
                v = r.get(c)
            row.append("" if v is None else v)
        w.writerow(row)
    _atomic_write(path, buf.getvalue())


def write_outputs(
    out: Path,
    records: Sequence[Mapping],
    run_info: Mapping[str, Any],
    plots: bool = True,
    quiet: bool = False,
) -> dict[str, Any]:
    cur = _current(records, run_info)
    summary = summarize(
        cur,
        run=run_info,
        resamples=int(run_info.get("resamples") or stats.DEFAULT_RESAMPLES),
        seed=int(run_info.get("seed") or 0),
    )
    write_csv(out / "episodes.csv", cur)
    _atomic_write(out / "summary.json", json.dumps(summary, indent=2, allow_nan=False) + "\n")
    made: list[str] = []
    if plots and cur:
        plot_profile(cur, summary["order"], out / "profile.png", int(run_info.get("seed") or 0))
        made.append("profile.png")
        plot_strata(summary, out / "strata.png")
        made.append("strata.png")
        if plot_gallery(cur, summary["order"], out / "gallery.png"):
            made.append("gallery.png")
    _atomic_write(out / "leaderboard.md", leaderboard_markdown(summary, made))
    if not quiet:
        _print_table(summary)
    return summary


def merge(
    out: str | Path,
    shard_dirs: Sequence[str | Path],
    command: str | None = None,
    plots: bool = True,
    quiet: bool = False,
) -> dict[str, Any]:
    """Merge shard outputs (``--shard i/n`` runs) into ``out``: the records of every shard, one
    summary over all of them (identical to a single run's, up to ``created``/``command`` and
    timings)."""
    out = Path(out)
    infos = []
    records: list[dict] = []
    for d in shard_dirs:
        d = Path(d)
        if not (d / "run.json").is_file():
            raise ValueError(f"merge: {d} has no run.json (not a leaderboard output)")
        info = json.loads((d / "run.json").read_text())
        infos.append(info)
        records.extend(_current(read_records(d / "episodes.jsonl"), info))
    base = infos[0]
    for d, info in zip(shard_dirs, infos):
        for f in ("split", "vehicle", "realism", "keys", "seed", "resamples", "gallery"):
            if _plain(info.get(f)) != _plain(base.get(f)):
                raise ValueError(
                    f"merge: {d} differs from {shard_dirs[0]} in {f!r}: "
                    f"{info.get(f)!r} vs {base.get(f)!r}"
                )
    seen: dict[tuple, dict] = {}
    for r in records:
        k = episode_key(r)
        if k in seen:
            a = {f: v for f, v in seen[k].items() if f not in TIMING_FIELDS}
            b = {f: v for f, v in r.items() if f not in TIMING_FIELDS}
            if a != b:
                raise ValueError(f"merge: conflicting records for {k}")
        seen[k] = r
    merged = [seen[k] for k in sorted(seen)]
    indices = sorted({int(i) for info in infos for i in info["indices"]})
    skipped: dict[str, str] = {}
    for info in infos:
        skipped.update(info.get("skipped") or {})
    run_info = dict(base, indices=indices, shard=None, command=command, skipped=skipped)
    out.mkdir(parents=True, exist_ok=True)
    _atomic_write(
        out / "episodes.jsonl", "".join(json.dumps(r, allow_nan=False) + "\n" for r in merged)
    )
    _atomic_write(out / "run.json", json.dumps(_plain(run_info), indent=2) + "\n")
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
    info = json.loads((out / "run.json").read_text())
    cur = _current(read_records(out / "episodes.jsonl"), info)
    if indices is None:
        hit = sorted({int(r["index"]) for r in cur if _episode_collision(r.get("metrics") or {})})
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
    recs = run_tasks(run, tasks, jobs=jobs, progress=False)
    order = [n for n in json.loads((out / "summary.json").read_text())["order"] if n in firsts]
    plot_gallery(recs, order or list(firsts), out / name)
    return indices


# =============================================================================================
# CLI
# =============================================================================================
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m baselines.leaderboard",
        description="Evaluate agents on the held-out TractorAvoid-v0 scenarios and rank them "
        "(safety first: collisions, then successes, then detour-window lateral RMSE IQM). "
        "Subcommands: 'merge OUT SHARD_DIR...' merges --shard outputs; 'gallery OUT' draws the "
        "scenarios where an agent collided.",
    )
    p.add_argument(
        "--agents",
        default=",".join(BUILTIN_AGENTS),
        help="comma list: built-in names, 'sb3:DIR' or 'module:Class' "
        f"(default: {','.join(BUILTIN_AGENTS)})",
    )
    p.add_argument("--split", default="test", help="val or test (default test)")
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="only the first N scenarios of the split (default: all)",
    )
    p.add_argument("--vehicle", default="df2204")
    p.add_argument(
        "--realism", default="realistic", help="'realistic', 'ideal' or a JSON mapping of overrides"
    )
    p.add_argument("--out", default=str(DEFAULT_OUT))
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument(
        "--backend",
        choices=["local", "ray"],
        default="local",
        help="local: this machine (--jobs processes); ray: Ray tasks on the cluster of "
        "RAY_ADDRESS, else a local Ray instance (default local)",
    )
    p.add_argument("--shard", default=None, help="i/n: only scenarios with index %% n == i")
    p.add_argument(
        "--resume",
        action="store_true",
        help="keep OUT/episodes.jsonl and run only the missing episodes",
    )
    p.add_argument("--seed", type=int, default=stats.DEFAULT_SEED, help="bootstrap seed")
    p.add_argument(
        "--resamples",
        type=int,
        default=stats.DEFAULT_RESAMPLES,
        help=f"bootstrap resamples (default {stats.DEFAULT_RESAMPLES})",
    )
    p.add_argument("--gallery", type=int, default=6, help="scenarios in gallery.png (default 6)")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument(
        "--trust-pickles",
        action="store_true",
        help="load sb3:DIR / ppo models from SB3's pickled model.zip + vecnormalize.pkl; this "
        "RUNS CODE from those files: only for directories you trust (default: safe files only)",
    )
    return p


def _merge_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m baselines.leaderboard merge",
        description="Merge the outputs of --shard runs.",
    )
    p.add_argument("out")
    p.add_argument("shards", nargs="+")
    p.add_argument("--no-plots", action="store_true")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = (
        "python -m baselines.leaderboard " + shlex.join(argv)
        if argv
        else "python -m baselines.leaderboard"
    )
    try:
        if argv and argv[0] == "merge":
            a = _merge_parser().parse_args(argv[1:])
            merge(a.out, a.shards, command=command, plots=not a.no_plots)
            return 0
        if argv and argv[0] == "gallery":
            g = argparse.ArgumentParser(
                prog="python -m baselines.leaderboard gallery",
                description="Draw every agent's trajectory on the scenarios where some agent "
                "collided (or on --indices): OUT/gallery_collisions.png.",
            )
            g.add_argument("out")
            g.add_argument("--indices", default=None, help="comma list of scenario indices")
            g.add_argument("--max", type=int, default=6)
            g.add_argument("--jobs", type=int, default=1)
            a = g.parse_args(argv[1:])
            idx = None if a.indices is None else [int(x) for x in a.indices.split(",") if x]
            drawn = collision_gallery(a.out, idx, a.max, a.jobs)
            print(f"drew scenarios {drawn}" if drawn else "no collisions to draw")
            return 0
        a = build_parser().parse_args(argv)
        specs = [s.strip() for s in a.agents.split(",") if s.strip()]
        if not specs:
            raise ValueError("--agents is empty")
        run_leaderboard(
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
        )
        return 0
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

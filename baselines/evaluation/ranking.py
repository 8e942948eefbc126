"""Leaderboard ranking (score rule 2.0): rows of agents, paired comparisons with stratified
bootstrap intervals, ranks with ties, and the ``summary.json`` document (floor 7)."""

from __future__ import annotations

import datetime as _dt
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from baselines.evaluation import stats
from baselines.evaluation.breakdown import (
    CONDITION_KEYS,
    LEVEL_ORDER,
    condition_levels,
    condition_spread,
)
from baselines.evaluation.episodes import TIMING_FIELDS, is_error, plain
from baselines.evaluation.records import (
    CONTINUOUS_METRICS,
    STRATA_KEYS,
    episode_values,
    stratum_levels,
)

__all__ = [
    "BOOTSTRAP_STRATUM",
    "ENV_NAME",
    "RANKING",
    "RULE_TEXT",
    "SCORE_VERSION",
    "Row",
    "comparable_summary",
    "failed_agents",
    "rank_rows",
    "summarize",
]

SCORE_VERSION = "2.0"  # 2.0: success needs >= 0.95 x nominal speed (was 0.8)
ENV_NAME = "TractorAvoid-v0"
BOOTSTRAP_STRATUM = "difficulty"

#: The ranking rule, in order: (summary metric, statistic, "lower"/"higher" is better).
RANKING: tuple[tuple[str, str, str], ...] = (
    ("collision_rate", "mean", "lower"),
    ("success_rate", "mean", "higher"),
    ("detour_lateral_rmse_cm", "iqm", "lower"),
)

_STRATUM_METRICS = ("detour_lateral_rmse_cm", "lateral_rmse_cm", "lateral_max_cm")


class Row:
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
        #: a bound fed the truth (records say ``"privileged": true``): shown, never ranked
        self.privileged = any(r.get("privileged") is True for r in recs)
        self.strata = {i: first[i].get("strata") or {} for i in self.indices}
        self.conditions = {i: condition_levels(first[i]) for i in self.indices}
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

    def condition_labels(self, key: str) -> list[str | None]:
        """The level of condition ``key`` per scenario (None without conditions)."""
        return [(self.conditions.get(i) or {}).get(key) for i in self.indices]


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


def _point(row: Row, metric: str, stat: str, indices: Sequence[int]) -> float:
    return stats.STATISTICS[stat](row.matrix(metric, indices))


def _compare(
    a: Row, b: Row, indices: Sequence[int], strata: Sequence[str], resamples: int, seed: int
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


def _sort_key(row: Row, indices: Sequence[int]) -> tuple:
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
    rows: Sequence[Row], indices: Sequence[int], strata: Sequence[str], resamples: int, seed: int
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
    records = list(records)
    failed = failed_agents(records)
    by_row: dict[str, list[dict]] = {}
    for r in records:
        if r["agent"] not in failed:
            by_row.setdefault(r["agent"], []).append(dict(r))
    rows = {name: Row(name, recs) for name, recs in by_row.items()}
    rows = {k: v for k, v in rows.items() if v.indices}
    common = sorted(set.intersection(*(set(r.indices) for r in rows.values()))) if rows else []
    any_row = next(iter(rows.values()), None)
    strata_common = any_row.labels(BOOTSTRAP_STRATUM, common) if any_row else []
    ranked = [r for r in rows.values() if not r.privileged]
    order, ranks, above = rank_rows(ranked, common, strata_common, resamples, seed)
    # privileged rows (bounds fed the truth): below the ranked agents, by the same sort, unranked
    bounds = [r.name for r in sorted((r for r in rows.values() if r.privileged),
                                     key=lambda r: _sort_key(r, common))]
    first_rec = next((r for rs in by_row.values() for r in rs), {})

    agents: dict[str, Any] = {}
    for name in [*order, *bounds]:
        row = rows[name]
        lab = row.labels(BOOTSTRAP_STRATUM)
        entry: dict[str, Any] = {
            "rank": ranks.get(name),
            "privileged": row.privileged,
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
        entry["tied_with"] = (
            [] if row.privileged else [o for o in order if o != name and ranks[o] == ranks[name]]
        )
        if name in above:
            entry["vs_above"] = above[name]
        entry["per_stratum"] = _per_stratum(row, resamples, seed)
        entry["per_condition"] = _per_condition(row, resamples, seed)
        agents[name] = entry

    return plain(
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
            "git_dirty": first_rec.get("git_dirty"),
            "tractor_gym_version": first_rec.get("tractor_gym_version"),
            "ranking_rule": RULE_TEXT,
            "bootstrap": {"resamples": resamples, "seed": seed, "strata": BOOTSTRAP_STRATUM},
            "paired_scenarios": len(common),
            "order": order,
            "bounds": bounds,
            "conditions": condition_spread(r for rs in by_row.values() for r in rs),
            "skipped": run.get("skipped") or {},
            "failed": failed,
            "agents": agents,
        }
    )


def failed_agents(records: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """The agents with failed episodes (error records): per agent the number of errors, of
    episodes that ran, and up to three distinct messages. They are not ranked (their results
    would cover fewer scenarios than the others'); ``--resume`` re-runs the failed episodes."""
    out: dict[str, dict[str, Any]] = {}
    for r in records:
        e = out.setdefault(r["agent"], {"errors": 0, "episodes_ok": 0, "messages": []})
        if is_error(r):
            e["errors"] += 1
            msg = str((r.get("error") or {}).get("message"))
            if msg not in e["messages"] and len(e["messages"]) < 3:
                e["messages"].append(msg)
        else:
            e["episodes_ok"] += 1
    return {k: v for k, v in sorted(out.items()) if v["errors"]}


RULE_TEXT = (
    "score 2.0: an episode succeeds iff it reaches the end without collision at a mean speed "
    ">= 0.95 x the scenario's nominal speed; agents are ordered by collision rate (lower), then success rate "
    "(higher), then the IQM of the detour-window lateral RMSE (lower); an agent shares the rank "
    "of the agent above it when the stratified paired bootstrap 95 % interval of their "
    "difference on the deciding metric (the first of the three whose point estimates differ) "
    "contains 0; a privileged row (a bound fed the true state and conditions) is shown below "
    "the ranked agents and never ranked"
)


def _vs(
    row: Row, ref: Row, indices: Sequence[int], strata: Sequence[str], resamples: int, seed: int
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


def _seed_spread(row: Row, lab: Sequence[str], resamples: int, seed: int) -> dict[str, Any]:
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


def _per_stratum(row: Row, resamples: int, seed: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in STRATA_KEYS:
        labels = np.array(row.labels(key))
        groups: dict[str, Any] = {}
        for val in stratum_levels(key, labels.tolist()):
            sel = [i for i, lab in zip(row.indices, labels) if lab == val]
            groups[val] = _group(row, sel, resamples, seed)
        out[key] = groups
    return out


def _group(row: Row, sel: Sequence[int], resamples: int, seed: int) -> dict[str, Any]:
    g: dict[str, Any] = {
        "n_scenarios": len(sel),
        "collision_rate": _rate(row.matrix("collision_rate", sel)),
        "success_rate": _rate(row.matrix("success_rate", sel)),
    }
    for metric in _STRATUM_METRICS:
        g[metric] = _continuous(row.matrix(metric, sel), None, resamples, seed)
    return g


def _per_condition(row: Row, resamples: int, seed: int) -> dict[str, Any]:
    """Per field condition and level (:func:`baselines.evaluation.breakdown.condition_levels`): the same
    statistics as per stratum; empty when the records carry no conditions."""
    out: dict[str, Any] = {}
    for key in CONDITION_KEYS:
        labels = row.condition_labels(key)
        if all(lab is None for lab in labels):
            continue
        out[key] = {
            lev: _group(row, [i for i, lab in zip(row.indices, labels) if lab == lev], resamples, seed)
            for lev in LEVEL_ORDER[key]
            if lev in labels
        }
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

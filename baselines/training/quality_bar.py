"""The learned rows' quality bar (floor 8): the numbers of ``python -m baselines.ppo_report``.

Each learned row against its reference agents on the same scenarios (paired bootstrap of the
detour-RMSE IQM, outcomes, the field-condition breakdown), the gap to the oracle and whether the
targets are met; :mod:`baselines.training.ppo_report` writes them up.

Imports: :mod:`baselines.agents`, :mod:`baselines.evaluation` and ``tractor_gym``.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.agents.learned import LEARNED_ROWS
from baselines.evaluation.breakdown import CONDITION_KEYS, LEVEL_ORDER
from baselines.evaluation.episodes import is_error
from baselines.evaluation.ranking import BOOTSTRAP_STRATUM, Row
from baselines.evaluation.records import current_records, read_records, stratum_levels
from baselines.evaluation.stats import DEFAULT_RESAMPLES, DEFAULT_SEED, iqm, paired_bootstrap_diff
from tractor_gym.limits import read_json_file

__all__ = [
    "DEFAULT_ORACLE",
    "METRIC",
    "MPC_RATIO_TARGET",
    "PURSUIT_AGENTS",
    "REL_TARGET",
    "TARGET_SCENARIOS",
    "compare_rows",
    "load_oracle",
    "quality_bar",
]

METRIC = "detour_lateral_rmse_cm"
#: the classical agents that drive the ``pursuit`` mode (issue 16's reference set for ``ppo``)
PURSUIT_AGENTS = ("paper", "best-constant", "adaptive-pp", "rpp")
REL_TARGET = -0.15  # ppo: IQM at least 15 % below the best pursuit agent's
MPC_RATIO_TARGET = 1.3  # the second learned row: IQM at most 1.3 x mpc's
TARGET_SCENARIOS = 200  # the targets are for the whole test split under field conditions
DEFAULT_ORACLE = Path("results/oracle/oracle.json")


# -------------------------------------------------------------------------------- numbers
def _seed_mean(m: np.ndarray) -> np.ndarray:
    """Per scenario the mean over the row's members (NaN where none has a value)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows -> NaN, on purpose
        return np.nanmean(m, axis=1)


def _outcomes(learned: Any, ref: Any, idx: Any) -> dict[str, Any]:
    """Collision and success counts of the learned row and its reference on scenarios ``idx``."""
    return {
        "collisions": _count(learned.matrix("collision_rate", idx)),
        "ref_collisions": _count(ref.matrix("collision_rate", idx)),
        "successes": _count(learned.matrix("success_rate", idx)),
        "ref_successes": _count(ref.matrix("success_rate", idx)),
    }


def _count(m: np.ndarray) -> dict[str, Any]:
    """k of n episodes (finite values of a 0/1 metric, pooled over members)."""
    v = m[np.isfinite(m)]
    k, n = round(float(v.sum())), int(v.size)
    return {"k": k, "n": n, "rate": k / n if n else math.nan}


def _pair(
    a: np.ndarray,
    b: np.ndarray,
    strata: Sequence[str] | None,
    resamples: int,
    seed: int,
) -> dict[str, Any]:
    """IQMs of two paired per-scenario vectors, the relative difference and the paired bootstrap
    interval of the IQM difference ``a - b`` (cm)."""
    ia, ib = iqm(a), iqm(b)
    d = paired_bootstrap_diff(a, b, "iqm", strata, resamples, seed)
    rel = ia / ib - 1.0 if math.isfinite(ia) and math.isfinite(ib) and ib > 0 else math.nan
    return {
        "iqm": ia,
        "ref_iqm": ib,
        "rel": rel,
        "ratio": rel + 1.0,
        "diff": d["diff"],
        "ci95": list(d["ci95"]),
        "n": d["n"],
    }


def compare_rows(
    learned: Row,
    ref: Row,
    resamples: int = DEFAULT_RESAMPLES,
    seed: int = DEFAULT_SEED,
    breakdown: bool = True,
) -> dict[str, Any]:
    """``learned`` (seeds averaged per scenario) against ``ref`` on their common scenarios: the
    detour-RMSE IQMs, relative difference and paired stratified bootstrap interval, collisions and
    successes (pooled over seeds), per seed the same, and (``breakdown``) per condition level and
    difficulty stratum."""
    idx = sorted(set(learned.indices) & set(ref.indices))
    if not idx:
        raise ValueError(f"{learned.name} and {ref.name} share no scenarios")
    strata = learned.labels(BOOTSTRAP_STRATUM, idx)
    a_m, b_m = learned.matrix(METRIC, idx), ref.matrix(METRIC, idx)
    a, b = _seed_mean(a_m), _seed_mean(b_m)
    out: dict[str, Any] = {
        "agent": learned.name,
        "reference": ref.name,
        "indices": idx,
        "members": list(learned.members),
        "values": a,
        "ref_values": b,
        **_pair(a, b, strata, resamples, seed),
        "pooled_iqm": iqm(a_m),
        **_outcomes(learned, ref, idx),
        "mean_speed_mps": float(np.nanmean(learned.matrix("mean_speed_mps", idx))),
        "ref_mean_speed_mps": float(np.nanmean(ref.matrix("mean_speed_mps", idx))),
    }
    per_seed = {}
    coll, succ = learned.matrix("collision_rate", idx), learned.matrix("success_rate", idx)
    for j, mem in enumerate(learned.members):
        per_seed[mem or "-"] = {
            **_pair(a_m[:, j], b, strata, resamples, seed),
            "collisions": _count(coll[:, j]),
            "successes": _count(succ[:, j]),
        }
    out["per_seed"] = per_seed
    if breakdown:
        out["breakdown"] = _breakdown(learned, ref, idx, a, b, resamples, seed)
    return out


def _breakdown(
    learned: Row,
    ref: Row,
    idx: Sequence[int],
    a: np.ndarray,
    b: np.ndarray,
    resamples: int,
    seed: int,
) -> list[dict[str, Any]]:
    """Per condition level (records with ``true_conditions``) and difficulty stratum: the two
    IQMs, the relative difference, the paired IQM difference's interval (unstratified within the
    group) and the collision / success counts."""
    pos = {i: k for k, i in enumerate(idx)}
    groups: list[tuple[str, str, list[int]]] = []
    cond = {i: learned.conditions.get(i) or {} for i in idx}
    for key in CONDITION_KEYS:
        labels = [cond[i].get(key) for i in idx]
        for lev in LEVEL_ORDER[key]:
            sel = [i for i, lab in zip(idx, labels) if lab == lev]
            if sel:
                groups.append((key, lev, sel))
    diff_labels = learned.labels(BOOTSTRAP_STRATUM, idx)
    for lev in stratum_levels(BOOTSTRAP_STRATUM, diff_labels):
        groups.append(
            (BOOTSTRAP_STRATUM, lev, [i for i, lab in zip(idx, diff_labels) if lab == lev])
        )
    out = []
    for key, lev, sel in groups:
        rows = np.array([pos[i] for i in sel])
        out.append(
            {
                "key": key,
                "level": lev,
                "n": len(sel),
                **_pair(a[rows], b[rows], None, resamples, seed),
                **_outcomes(learned, ref, sel),
            }
        )
    return out


# -------------------------------------------------------------------------------- oracle
def load_oracle(
    path: Path, split: str | None, realism: Any, split_hashes: set[str]
) -> tuple[dict[int, dict[str, Any]] | None, str]:
    """The oracle's per-scenario choice (index -> its ``oracle.json`` entry: detour RMSE, success,
    mean speed) and a line saying what it is, or ``(None, why not)`` when the file is missing or
    was made on another split, realism or scenario set (its ``split_hash`` must be one of the
    run's records')."""
    if not path.is_file():
        return None, f"no oracle file {path} (run `python -m baselines.oracle` on this split)"
    doc = read_json_file(path, "ppo_report", mapping=True)
    if doc.get("split") != split:
        return None, f"{path} is for split {doc.get('split')!r}, the run for {split!r}"
    if json.dumps(doc.get("realism"), sort_keys=True) != json.dumps(realism, sort_keys=True):
        return None, f"{path} is for realism {doc.get('realism')!r}, the run for {realism!r}"
    if split_hashes and doc.get("split_hash") not in split_hashes:
        return None, (
            f"{path}: split hash {str(doc.get('split_hash'))[:12]} matches no record of the run "
            "(other scenarios or env version)"
        )
    vals = {int(s["index"]): dict(s) for s in doc.get("scenarios", [])}
    return vals, f"`{path}` ({len(vals)} `{split}` scenarios, git {str(doc.get('git_commit'))[:7]})"


def _oracle_gap(
    cmp: Mapping[str, Any],
    learned: Row,
    oracle: Mapping[int, Mapping[str, Any]],
    resamples: int,
    seed: int,
) -> dict[str, Any]:
    """The fraction of the reference-to-oracle IQM gap the learned row closes on the scenarios
    all three share, the paired difference learned - oracle, per condition level the two IQMs,
    and the successes and mean speed / nominal of both (a row below the line that drives slower
    than the oracle may buy accuracy with speed)."""
    pos = {i: k for k, i in enumerate(cmp["indices"])}
    idx = [i for i in cmp["indices"] if i in oracle]
    if not idx:
        return {"n": 0}
    rows = np.array([pos[i] for i in idx])
    a, b = np.asarray(cmp["values"])[rows], np.asarray(cmp["ref_values"])[rows]
    o = np.array([_num(oracle[i].get(METRIC)) for i in idx], dtype=float)
    succ = [oracle[i].get("success") for i in idx]
    nominal = {
        i: _num(learned.by_member[learned.members[0]][i]["metrics"].get("nominal_speed_mps"))
        for i in idx
    }
    speed = learned.matrix("mean_speed_mps", idx) / np.array([nominal[i] for i in idx])[:, None]
    o_speed = np.array([_num(oracle[i].get("mean_speed_mps")) / nominal[i] for i in idx])
    ia, ib, io = iqm(a), iqm(b), iqm(o)
    gap = ib - io
    frac = (ib - ia) / gap if gap > 0 else math.nan
    d = paired_bootstrap_diff(a, o, "iqm", learned.labels(BOOTSTRAP_STRATUM, idx), resamples, seed)
    ok = np.isfinite(a) & np.isfinite(o)
    below = int((a[ok] < o[ok]).sum())
    levels = []
    for key in CONDITION_KEYS:
        labels = [(learned.conditions.get(i) or {}).get(key) for i in idx]
        for lev in LEVEL_ORDER[key]:
            sel = np.array([k for k, lab in enumerate(labels) if lab == lev], dtype=int)
            if sel.size:
                levels.append(
                    {
                        "key": key,
                        "level": lev,
                        "n": int(sel.size),
                        "iqm": iqm(a[sel]),
                        "oracle_iqm": iqm(o[sel]),
                    }
                )
    return {
        "n": len(idx),
        "iqm": ia,
        "ref_iqm": ib,
        "oracle_iqm": io,
        "gap_cm": gap,
        "fraction_closed": frac,
        "beyond": bool(math.isfinite(ia) and math.isfinite(io) and ia < io),
        "diff": d["diff"],
        "ci95": list(d["ci95"]),
        "scenarios_below_oracle": below,
        "scenarios_compared": int(ok.sum()),
        "levels": levels,
        "successes": _count(learned.matrix("success_rate", idx)),
        "oracle_successes": None if None in succ else _count(np.array(succ, dtype=float)),
        "speed_ratio": float(np.nanmean(speed)),
        "oracle_speed_ratio": float(np.nanmean(o_speed)) if np.isfinite(o_speed).any() else None,
    }


def _num(v: Any) -> float:
    return math.nan if v is None else float(v)


# ----------------------------------------------------------------------------------- bar
def _records(run_dir: Path) -> tuple[list[dict], dict[str, Any]]:
    records = read_records(run_dir / "episodes.jsonl")
    run_info: dict[str, Any] = {}
    if (run_dir / "run.json").is_file():
        run_info = read_json_file(run_dir / "run.json", "ppo_report", mapping=True)
        if run_info.get("keys") and run_info.get("indices") is not None:
            records = current_records(records, run_info)
    summary = {}
    if (run_dir / "summary.json").is_file():
        summary = read_json_file(run_dir / "summary.json", "ppo_report", mapping=True)
    if summary.get("failed"):
        raise ValueError(
            f"{run_dir}: the run has failed episodes ({', '.join(summary['failed'])}): re-run "
            "them with the leaderboard's --resume first"
        )
    bad = sorted({r["agent"] for r in records if is_error(r)})
    if bad:
        raise ValueError(
            f"{run_dir}: failed episodes of {', '.join(bad)}: re-run them with --resume"
        )
    first = records[0] if records else {}
    info = {
        "episodes_git": sorted({str(r["git_commit"])[:7] for r in records if r.get("git_commit")}),
        "split": summary.get("split", run_info.get("split", first.get("split"))),
        "realism": summary.get("realism", run_info.get("realism", first.get("realism"))),
    }
    return records, info


def _residual_of(records: Sequence[Mapping[str, Any]]) -> str | None:
    """The classical agent a learned row is a residual on (its records' ``agent_params``)."""
    for r in records:
        p = r.get("agent_params") or {}
        if isinstance(p, Mapping) and p.get("residual"):
            return str(p["residual"])
    return None


def quality_bar(
    run_dir: str | Path,
    oracle_path: str | Path | None = DEFAULT_ORACLE,
    resamples: int = DEFAULT_RESAMPLES,
    seed: int = DEFAULT_SEED,
) -> dict[str, Any]:
    """The bar's figures for every learned row present in ``run_dir`` (see the module doc)."""
    run_dir = Path(run_dir)
    records, info = _records(run_dir)
    by_agent: dict[str, list[dict]] = {}
    for r in records:
        by_agent.setdefault(r["agent"], []).append(r)
    learned_names = [n for n in LEARNED_ROWS if n in by_agent]
    if not learned_names:
        raise ValueError(
            f"{run_dir}: no episodes of a learned row ({', '.join(LEARNED_ROWS)}): run the "
            "leaderboard with the shipped models"
        )
    rows = {n: Row(n, recs) for n, recs in by_agent.items()}
    split_hashes = {str(r["split_hash"]) for r in records if r.get("split_hash")}
    out: dict[str, Any] = {
        "run_dir": str(run_dir),
        **info,
        "resamples": resamples,
        "bootstrap_seed": seed,
        "rows": {},
    }
    for name in learned_names:
        learned = rows[name]
        residual = _residual_of(by_agent[name])
        entry: dict[str, Any] = {"residual": residual, "members": list(learned.members)}
        if name == "ppo":
            cands = [a for a in PURSUIT_AGENTS if a in rows]
            if not cands:
                entry["missing"] = f"none of {', '.join(PURSUIT_AGENTS)} in the run"
                out["rows"][name] = entry
                continue
            iqms = {}
            for a in cands:
                idx = sorted(set(rows[a].indices) & set(learned.indices))
                iqms[a] = iqm(_seed_mean(rows[a].matrix(METRIC, idx))) if idx else math.nan
            best = min(cands, key=lambda a: (iqms[a] if math.isfinite(iqms[a]) else math.inf, a))
            cmp = compare_rows(learned, rows[best], resamples, seed)
            cmp["candidates"] = iqms
            targets = {
                "rel": cmp["rel"] <= REL_TARGET,
                "ci": math.isfinite(cmp["ci95"][1]) and cmp["ci95"][1] < 0,
                "collisions": cmp["collisions"]["rate"] <= cmp["ref_collisions"]["rate"] + 1e-12,
                "success": cmp["successes"]["rate"] >= cmp["ref_successes"]["rate"] - 1e-12,
            }
            oracle, why = (None, "no --oracle given")
            if oracle_path is not None:
                oracle, why = load_oracle(
                    Path(oracle_path), info["split"], info["realism"], split_hashes
                )
            entry["oracle_source"] = why
            if oracle is not None:
                entry["oracle"] = _oracle_gap(cmp, learned, oracle, resamples, seed)
        else:
            if "mpc" not in rows:
                entry["missing"] = "no mpc row in the run"
                out["rows"][name] = entry
                continue
            cmp = compare_rows(learned, rows["mpc"], resamples, seed)
            on_mpc = residual == "mpc"
            ratio_ok = cmp["ratio"] < 1.0 if on_mpc else cmp["ratio"] <= MPC_RATIO_TARGET
            targets = {
                "ratio": bool(ratio_ok),
                "collisions": cmp["collisions"]["rate"] <= cmp["ref_collisions"]["rate"] + 1e-12,
            }
            if on_mpc:
                targets["ci"] = math.isfinite(cmp["ci95"][1]) and cmp["ci95"][1] < 0
        entry["comparison"] = cmp
        entry["targets"] = {k: bool(v) for k, v in targets.items()}
        entry["met"] = all(entry["targets"].values())
        out["rows"][name] = entry
    return out

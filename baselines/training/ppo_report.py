"""The issue-16 quality bar of the learned rows, computed from a leaderboard run (floor 6).

::

    python -m baselines.ppo_report RUN_DIR [--oracle results/oracle/oracle.json] [--out FILE]
                                   [--update-docs | --doc FILE]

For each learned row of :data:`baselines.agents.LEARNED_ROWS` present in ``RUN_DIR/episodes.jsonl``
(``ppo``, ``ppo-mpc-residual``), its seeds averaged per scenario (the row's value on a scenario is
the mean over its seeds), on the scenarios it shares with its reference, with paired bootstrap 95 %
intervals stratified like the leaderboard's (:data:`baselines.ranking.BOOTSTRAP_STRATUM`):

- ``ppo`` against the best classical agent that drives the ``pursuit`` mode (:data:`PURSUIT_AGENTS`;
  best = the lowest detour-window lateral RMSE IQM in the same run): the relative IQM difference
  (target <= -15 %), the paired IQM difference's interval (target entirely below 0), collisions (no
  more) and success rate (no lower); per-seed figures; with ``--oracle`` (``baselines.oracle``'s
  ``oracle.json``, the per-scenario best constant in hindsight) on the same split, realism and
  scenarios: the fraction of the gap from the reference to the oracle line it closes, and whether
  (and where) it goes beyond it.
- every other learned row against ``mpc``: the IQM ratio (target <= 1.3; a residual on ``mpc``
  itself: < 1.0 with the paired interval below 0) and collisions (no more than ``mpc``).

Each target is MET / NOT MET with its numbers; where a row misses one, the report breaks the row
and its reference down by field-condition level (``true_conditions``,
:func:`baselines.breakdown.condition_levels`) and by difficulty stratum.

The Markdown (naming the command, the commit and the date) is written atomically to ``--out``
(default ``RUN_DIR/ppo_report.md``) and printed; only ``--update-docs`` (or ``--doc FILE``) copies
it between the ``<!-- PPO-REPORT:START -->`` / ``END`` markers of ``docs/ppo.md``. A run directory
whose lock is live (a run in progress) is refused (exit 2); exit codes: :func:`baselines.rundir.cli`.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import json
import math
import shlex
import sys
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.agents import LEARNED_ROWS
from baselines.breakdown import CONDITION_KEYS, CONDITION_UNITS, LEVEL_ORDER
from baselines.evaluate import is_error
from baselines.ranking import BOOTSTRAP_STRATUM, Row
from baselines.records import current_records, read_records, stratum_levels
from baselines.rundir import (
    LOCK_NAME,
    RunDirBusy,
    RunDirError,
    RunLock,
    cli,
    lock_is_stale,
    read_lock,
)
from baselines.stats import DEFAULT_RESAMPLES, DEFAULT_SEED, iqm, paired_bootstrap_diff
from tractor_gym.utils import atomic_write_text

__all__ = [
    "DOCS_PPO",
    "END",
    "METRIC",
    "MPC_RATIO_TARGET",
    "PURSUIT_AGENTS",
    "REL_TARGET",
    "START",
    "compare_rows",
    "load_oracle",
    "main",
    "quality_bar",
    "report_markdown",
    "write_into",
]

START, END = "<!-- PPO-REPORT:START -->", "<!-- PPO-REPORT:END -->"
METRIC = "detour_lateral_rmse_cm"
#: the classical agents that drive the ``pursuit`` mode (issue 16's reference set for ``ppo``)
PURSUIT_AGENTS = ("paper", "best-constant", "adaptive-pp", "rpp")
REL_TARGET = -0.15  # ppo: IQM at least 15 % below the best pursuit agent's
MPC_RATIO_TARGET = 1.3  # the second learned row: IQM at most 1.3 x mpc's
TARGET_SCENARIOS = 200  # the targets are for the whole test split under field conditions
DOCS_PPO = Path("docs/ppo.md")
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
    doc = json.loads(path.read_text())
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
        run_info = json.loads((run_dir / "run.json").read_text())
        if run_info.get("keys") and run_info.get("indices") is not None:
            records = current_records(records, run_info)
    summary = {}
    if (run_dir / "summary.json").is_file():
        summary = json.loads((run_dir / "summary.json").read_text())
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


def _met(ok: bool | None) -> str:
    return "n/a" if ok is None else ("MET" if ok else "NOT MET")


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


# -------------------------------------------------------------------------------- markdown
def _f(v: Any, nd: int = 2, sign: bool = False) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:+.{nd}f}" if sign else f"{v:.{nd}f}"


def _pct(v: Any, nd: int = 1, sign: bool = True) -> str:
    if v is None or not math.isfinite(v):
        return "-"
    return f"{100 * v:+.{nd}f} %" if sign else f"{100 * v:.{nd}f} %"


def _ci(c: Sequence[float]) -> str:
    return f"[{_f(c[0], sign=True)}, {_f(c[1], sign=True)}]"


def _cnt(c: Mapping[str, Any]) -> str:
    return f"{c['k']}/{c['n']} ({_pct(c['rate'], sign=False)})"


def _breakdown_md(cmp: Mapping[str, Any], name: str) -> list[str]:
    ref = cmp["reference"]
    lines = [
        "",
        f"Where `{name}` stands against `{ref}`, by field-condition level and difficulty "
        "(detour RMSE IQM, cm; paired IQM difference with an unstratified bootstrap 95 % "
        "interval within the group; collisions and successes over all episodes):",
        "",
        f"| condition | level | scenarios | {name} IQM | {ref} IQM | rel. diff | diff, cm "
        f"(95 % CI) | collisions {name} / {ref} | successes {name} / {ref} |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for g in cmp["breakdown"]:
        unit = CONDITION_UNITS.get(g["key"], ("", 1.0))[0]
        cond = f"{g['key']} ({unit})" if unit else g["key"]
        lines.append(
            f"| {cond} | {g['level']} | {g['n']} | {_f(g['iqm'])} | {_f(g['ref_iqm'])} | "
            f"{_pct(g['rel'])} | {_f(g['diff'], sign=True)} {_ci(g['ci95'])} | "
            f"{g['collisions']['k']}/{g['collisions']['n']} / "
            f"{g['ref_collisions']['k']}/{g['ref_collisions']['n']} | "
            f"{g['successes']['k']}/{g['successes']['n']} / "
            f"{g['ref_successes']['k']}/{g['ref_successes']['n']} |"
        )
    return lines


def _seeds_md(cmp: Mapping[str, Any]) -> list[str]:
    ref = cmp["reference"]
    lines = [
        "",
        f"| seed | detour RMSE IQM, cm | rel. diff vs `{ref}` | paired diff, cm (95 % CI) | "
        "collisions | successes |",
        "|---|---|---|---|---|---|",
    ]
    for mem, s in cmp["per_seed"].items():
        lines.append(
            f"| {mem} | {_f(s['iqm'])} | {_pct(s['rel'])} | {_f(s['diff'], sign=True)} "
            f"{_ci(s['ci95'])} | {_cnt(s['collisions'])} | {_cnt(s['successes'])} |"
        )
    return lines


def _ppo_md(e: Mapping[str, Any]) -> list[str]:
    c, t = e["comparison"], e["targets"]
    ref = c["reference"]
    cands = ", ".join(
        f"`{a}` {_f(v)}" for a, v in sorted(c["candidates"].items(), key=lambda kv: kv[1])
    )
    res = f", a residual on `{e['residual']}`" if e.get("residual") else ""
    lines = [
        f"### `ppo` ({len(e['members'])} seeds{res}): **{_met(e['met'])}**",
        "",
        f"Reference: `{ref}`, the best classical agent driving the `pursuit` mode in this run "
        f"(detour RMSE IQM on the scenarios shared with `ppo`: {cands} cm). "
        f"{len(c['indices'])} paired scenarios; `ppo` {_f(c['iqm'])} cm (seeds averaged per "
        f"scenario; the leaderboard's table pools the seeds' episodes: {_f(c['pooled_iqm'])} cm), "
        f"`{ref}` {_f(c['ref_iqm'])} cm; mean speed {_f(c['mean_speed_mps'], 3)} vs "
        f"{_f(c['ref_mean_speed_mps'], 3)} m/s.",
        "",
        "| target | measured | |",
        "|---|---|---|",
        f"| detour RMSE IQM <= {_pct(REL_TARGET, 0)} vs `{ref}` | {_pct(c['rel'])} "
        f"({_f(c['iqm'])} vs {_f(c['ref_iqm'])} cm) | {_met(t['rel'])} |",
        f"| paired IQM difference's 95 % interval below 0 | {_f(c['diff'], sign=True)} cm "
        f"{_ci(c['ci95'])} | {_met(t['ci'])} |",
        f"| collisions no more than `{ref}` | {_cnt(c['collisions'])} vs "
        f"{_cnt(c['ref_collisions'])} | {_met(t['collisions'])} |",
        f"| success rate no lower than `{ref}` | {_cnt(c['successes'])} vs "
        f"{_cnt(c['ref_successes'])} | {_met(t['success'])} |",
    ]
    lines += _seeds_md(c)
    lines += ["", "Oracle line (per-scenario best constant in hindsight, `baselines.oracle`): "]
    o = e.get("oracle")
    if not o:
        lines[-1] += f"not compared: {e.get('oracle_source')}."
    elif not o["n"]:
        lines[-1] += f"{e['oracle_source']} shares no scenario with the run."
    else:
        lines[-1] += (
            f"{e['oracle_source']}; on the {o['n']} scenarios shared: oracle "
            f"{_f(o['oracle_iqm'])} cm, `{ref}` {_f(o['ref_iqm'])} cm, `ppo` {_f(o['iqm'])} cm. "
            f"`ppo` closes {_pct(o['fraction_closed'], sign=False)} of the {_f(o['gap_cm'])} cm gap"
            f" from `{ref}` to the oracle line; paired IQM difference ppo - oracle "
            f"{_f(o['diff'], sign=True)} cm {_ci(o['ci95'])}; below the oracle's constant on "
            f"{o['scenarios_below_oracle']}/{o['scenarios_compared']} scenarios. "
        )
        os_, ls = o.get("oracle_successes"), o["successes"]
        speed = (
            f"mean speed {_f(o['speed_ratio'], 3)} x nominal vs the oracle's "
            f"{_f(o['oracle_speed_ratio'], 3)} x"
        )
        if os_ is not None:
            speed += f"; successes {_cnt(ls)} vs the oracle's {_cnt(os_)}"
        if o["beyond"]:
            beyond = sorted(
                (g for g in o["levels"] if g["iqm"] < g["oracle_iqm"]),
                key=lambda g: g["iqm"] / g["oracle_iqm"],
            )
            lines[-1] += (
                "It goes **beyond** the line (a policy that adapts within an episode can); "
                "most at "
                + ", ".join(
                    f"{g['key']} {g['level']} ({_f(g['iqm'])} vs {_f(g['oracle_iqm'])} cm, "
                    f"{g['n']} sc.)"
                    for g in beyond[:5]
                )
                + f" ({speed})."
            )
            if os_ is not None and ls["rate"] < os_["rate"] - 1e-12:
                lines[-1] += (
                    " It succeeds less often than the oracle: part of that is accuracy bought "
                    "with speed, not a better tracker."
                )
        else:
            lines[-1] += f"It does not go beyond the line ({speed})."
    if not e["met"]:
        lines += _breakdown_md(c, "ppo")
    return lines


def _second_md(name: str, e: Mapping[str, Any]) -> list[str]:
    c, t = e["comparison"], e["targets"]
    on_mpc = e.get("residual") == "mpc"
    res = f", a residual on `{e['residual']}`" if e.get("residual") else ""
    want = "< 1.0 (a residual on `mpc`)" if on_mpc else f"<= {MPC_RATIO_TARGET}"
    lines = [
        f"### `{name}` ({len(e['members'])} seeds{res}): **{_met(e['met'])}**",
        "",
        f"{len(c['indices'])} paired scenarios; `{name}` {_f(c['iqm'])} cm (seeds averaged per "
        f"scenario; pooled episodes {_f(c['pooled_iqm'])} cm), `mpc` {_f(c['ref_iqm'])} cm; "
        f"mean speed {_f(c['mean_speed_mps'], 3)} vs {_f(c['ref_mean_speed_mps'], 3)} m/s; "
        "paired IQM difference "
        f"{_f(c['diff'], sign=True)} cm {_ci(c['ci95'])}.",
        "",
        "| target | measured | |",
        "|---|---|---|",
        f"| detour RMSE IQM ratio to `mpc` {want} | {_f(c['ratio'], 3)} | {_met(t['ratio'])} |",
    ]
    if "ci" in t:
        lines.append(
            f"| paired IQM difference's 95 % interval below 0 | {_f(c['diff'], sign=True)} cm "
            f"{_ci(c['ci95'])} | {_met(t['ci'])} |"
        )
    lines.append(
        f"| collisions no more than `mpc` | {_cnt(c['collisions'])} vs "
        f"{_cnt(c['ref_collisions'])} | {_met(t['collisions'])} |"
    )
    lines += _seeds_md(c)
    if not e["met"]:
        lines += _breakdown_md(c, name)
    return lines


def report_markdown(bar: Mapping[str, Any], command: str, commit: str | None = None) -> str:
    """The report section (between the doc markers) of a :func:`quality_bar` result."""
    if commit is None:
        from tractor_gym.utils import git_commit

        commit = git_commit()[:7]
    when = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        START,
        f"_Generated by `{command}` at git {commit}, {when}, from `{bar['run_dir']}` "
        f"(episodes run at git {', '.join(bar.get('episodes_git') or ['?'])}; split "
        f"`{bar['split']}`, realism `{bar['realism']}`; paired bootstrap {bar['resamples']} "
        f"resamples stratified by {BOOTSTRAP_STRATUM}, seed {bar['bootstrap_seed']}; the "
        f"metric: detour-window lateral RMSE)._",
        "",
    ]
    n = max(
        (len(e["comparison"]["indices"]) for e in bar["rows"].values() if "comparison" in e),
        default=0,
    )
    if bar["split"] != "test" or n < TARGET_SCENARIOS or bar["realism"] != "field":
        lines += [
            f"**Not the targets' run**: issue 16's targets are for {TARGET_SCENARIOS} `test` "
            f"scenarios under the default `field` conditions; this run has {n} `{bar['split']}` "
            f"scenarios under `{bar['realism']}`. The verdicts below are this run's only.",
            "",
        ]
    for name, e in bar["rows"].items():
        if "missing" in e:
            lines += [f"### `{name}`: not compared ({e['missing']})", ""]
            continue
        lines += (_ppo_md(e) if name == "ppo" else _second_md(name, e)) + [""]
    lines.append(END)
    return "\n".join(lines)


def write_into(doc: Path, section: str) -> None:
    """Replace the marked section of ``doc`` with ``section`` (appended when it has no markers;
    a new doc is created), atomically."""
    text = doc.read_text() if doc.exists() else f"# PPO\n\n{START}\n{END}\n"
    if START in text and END in text:
        head, rest = text.split(START, 1)
        _, tail = rest.split(END, 1)
        text = head + section + tail
    else:
        text = text.rstrip() + "\n\n" + section + "\n"
    atomic_write_text(doc, text)


# -------------------------------------------------------------------------------------- cli
def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(
        prog="python -m baselines.ppo_report", description=__doc__.split("\n")[0]
    )
    ap.add_argument("run_dir", nargs="?", default="results/leaderboard")
    ap.add_argument(
        "--oracle",
        default=str(DEFAULT_ORACLE),
        help="oracle.json of baselines.oracle on the same split ('none': skip)",
    )
    ap.add_argument("--out", default=None, help="the report file (default RUN_DIR/ppo_report.md)")
    ap.add_argument("--resamples", type=int, default=DEFAULT_RESAMPLES, help="bootstrap resamples")
    ap.add_argument("--doc", default=None, help="also write the section into this markdown file")
    ap.add_argument(
        "--update-docs",
        action="store_true",
        help=f"also write the section into the tracked {DOCS_PPO} (same as --doc {DOCS_PPO})",
    )
    args = ap.parse_args(argv)
    if args.update_docs and args.doc is not None:
        ap.error("give --update-docs or --doc, not both")
    doc = DOCS_PPO if args.update_docs else (Path(args.doc) if args.doc else None)

    def body() -> int:
        run_dir = Path(args.run_dir)
        if not (run_dir / "episodes.jsonl").is_file():
            raise RunDirError(f"{run_dir} is not a leaderboard run directory (no episodes.jsonl)")
        held = read_lock(run_dir / LOCK_NAME)
        if held and not lock_is_stale(held):  # never report a run in progress
            raise RunDirBusy(
                f"{run_dir} is being written by a run (host {held.get('host')}, pid "
                f"{held.get('pid')}): report it when that run has finished"
            )
        if args.resamples < 100:
            raise ValueError(f"--resamples must be >= 100, got {args.resamples}")
        cmd = "python -m baselines.ppo_report " + shlex.join(argv)
        oracle = None if args.oracle.lower() == "none" else Path(args.oracle)
        out = Path(args.out) if args.out else run_dir / "ppo_report.md"
        # writing into the run directory: own it meanwhile (no run starts in it); a report
        # written elsewhere only reads it (a read-only run directory can be reported)
        inside = out.resolve().parent == run_dir.resolve()
        with RunLock(run_dir, cmd) if inside else contextlib.nullcontext():
            bar = quality_bar(run_dir, oracle, resamples=args.resamples)
            md = report_markdown(bar, cmd.strip())
            atomic_write_text(out, md + "\n")
        print(md)
        print(f"wrote {out}", file=sys.stderr)
        if doc is not None:
            write_into(doc, md)
            print(f"wrote the section into {doc}", file=sys.stderr)
        return 0

    return cli("ppo_report", body)


if __name__ == "__main__":
    sys.exit(main())

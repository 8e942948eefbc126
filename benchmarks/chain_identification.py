"""How well ``chain-pp``'s identifier knows the steering chain when the detour comes (issue 22).

Drives ``chain-pp`` (its fitted rule, ``configs/agents/chain-pp.yaml``) on scenarios of a split,
as the evaluator does (``seed = index``, the agent sees the stripped info), and records per
episode the true chain (read from the env's info by this script, never by the agent), the
control step at which the identifier first leaves the nominal chain, the time from which its
dead time and lag stay within ``TOL`` of the truth up to the detour's start (``settled_s``;
None: never settled before the detour), and the identified chain at
the first detour window's start and at the last window's end, with the look-ahead the rule gives
for it beside the look-ahead it gives for the true chain. Prints the summary as JSON and writes
every episode's row with ``--out FILE`` (an existing one only with ``--overwrite``).

    python benchmarks/chain_identification.py --split val --episodes 100 --out runs/chain-ident-val.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from baselines.agents.base import agent_info
from baselines.agents.chain import CHAIN_FEATURES, build_chain
from baselines.evaluation.episodes import effective_config, make_env
from tractor_gym.generator import SPLITS
from tractor_gym.utils import atomic_write_text

CHAIN = CHAIN_FEATURES[:3]
TOL = (0.03, 0.05)  # s: dead time, lag (the rate limit is not identifiable here: not required)


def settled_s(trace: list[tuple[float, tuple]], true: tuple, until_s: float) -> float | None:
    """The first time from which every estimate of ``trace`` ((t_s, chain) per step) up to
    ``until_s`` has its dead time and lag within :data:`TOL` of ``true``."""
    t_settle = None
    for t, chain in trace:
        if t > until_s:
            break
        ok = all(abs(chain[j] - true[j]) <= TOL[j] for j in range(2))
        if not ok:
            t_settle = None
        elif t_settle is None:
            t_settle = t
    return t_settle


def episode(env, agent, index: int) -> dict:
    """One episode's identification row (see the module docstring)."""
    obs, info = env.reset(seed=index, options={"index": index})
    true = tuple(float(info[f"true_{k}"]) for k in CHAIN)
    v_nom = float(info["nominal_speed_mps"])
    a_info = agent_info(info, agent, env)
    agent.reset(a_info)
    nominal = agent.chain()
    length_m = float(env.reference["s"][-1])
    wins = sorted(env.detour_windows)
    s_start, s_end = (wins[0][0], wins[-1][1]) if wins else (np.inf, np.inf)
    row: dict = {"index": index, "true": true, "nominal": nominal, "nominal_speed_mps": v_nom,
                 "first_identified_s": None, "at_start": None, "at_end": None}
    trace: list[tuple[float, tuple]] = []
    while True:
        action = agent.act(obs, a_info)
        chain, t_s = agent.chain(), float(a_info.get("t_s", 0.0))
        s_m = float(a_info.get("progress", 0.0)) * length_m
        trace.append((t_s, chain))
        if row["first_identified_s"] is None and chain != nominal:
            row["first_identified_s"] = t_s
        for key, s_at in (("at_start", s_start), ("at_end", s_end)):
            if row[key] is None and s_m >= s_at:
                row[key] = {"t_s": t_s, "chain": chain}
        obs, _, term, trunc, info = env.step(action)
        if term or trunc:
            break
        a_info = agent_info(info, agent)
    t_start = row["at_start"]["t_s"] if row["at_start"] else np.inf
    row["settled_s"] = settled_s(trace, true, t_start)
    row["detour_lateral_rmse_cm"] = info["episode_metrics"].get("detour_lateral_rmse_cm")
    rule = agent.active_rule
    row["lookahead_true_wb"] = float(rule.lookahead_wb((*true, v_nom)))
    for key in ("at_start", "at_end"):
        if row[key] is not None:
            row[key]["lookahead_wb"] = float(rule.lookahead_wb((*row[key]["chain"], v_nom)))
    return row


def summary(rows: list[dict]) -> dict:
    """Convergence and error figures over the rows."""
    out: dict = {"n": len(rows)}
    first = [r["first_identified_s"] for r in rows]
    got = [t for t in first if t is not None]
    out["identified_ever"] = len(got)
    out["first_identified_s_median"] = float(np.median(got)) if got else None
    out["first_identified_s_p90"] = float(np.percentile(got, 90)) if got else None
    settled = [r["settled_s"] for r in rows if r["settled_s"] is not None]
    out["settled_before_detour"] = len(settled)
    out["settled_tolerance_s"] = {"dead_time_s": TOL[0], "steer_tau_s": TOL[1]}
    out["settled_s_median"] = float(np.median(settled)) if settled else None
    out["settled_s_p90"] = float(np.percentile(settled, 90)) if settled else None
    for key in ("at_start", "at_end"):
        have = [r for r in rows if r[key] is not None]
        t = np.array([r["true"] for r in have])
        e = np.array([r[key]["chain"] for r in have])
        nom = np.array([r["nominal"] for r in have])
        s: dict = {"n": len(have), "t_s_median": float(np.median([r[key]["t_s"] for r in have]))}
        s["still_nominal"] = int(sum(r[key]["chain"] == r["nominal"] for r in have))
        for j, name in enumerate(CHAIN):
            err = e[:, j] - t[:, j]
            s[name] = {
                "mae": float(np.abs(err).mean()),
                "bias": float(err.mean()),
                "nominal_mae": float(np.abs(nom[:, j] - t[:, j]).mean()),
                "corr_with_true": float(np.corrcoef(e[:, j], t[:, j])[0, 1]) if np.ptp(e[:, j]) else None,
            }
        dl = np.log([r[key]["lookahead_wb"] for r in have]) - np.log([r["lookahead_true_wb"] for r in have])
        s["log_lookahead_error"] = {"mae": float(np.abs(dl).mean()), "bias": float(dl.mean()),
                                    "rms": float(np.sqrt((dl**2).mean()))}
        out[key] = s
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--split", default="val", help=f"one of {', '.join(SPLITS)}")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--realism", default="field")
    p.add_argument("--out", default=None, help="JSON file for the rows and the summary")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    a = p.parse_args(argv)
    if a.episodes < 1:
        print(f"error: --episodes must be >= 1, got {a.episodes}", file=sys.stderr)
        return 2
    if a.split not in SPLITS:
        print(f"error: --split must be one of {', '.join(SPLITS)}, got {a.split!r}", file=sys.stderr)
        return 2
    if a.out and Path(a.out).exists() and not a.overwrite:
        print(f"error: --out {a.out} exists: pass --overwrite to replace it", file=sys.stderr)
        return 2
    agent = build_chain("chain-pp")
    try:
        env = make_env(effective_config(agent, a.split, "df2204", a.realism))
    except ValueError as exc:  # e.g. an unknown --realism
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        rows = [episode(env, agent, i) for i in range(a.episodes)]
    finally:
        env.close()
    doc = {"split": a.split, "realism": a.realism, "agent_params": agent.params(),
           "summary": summary(rows), "rows": rows}
    if a.out:
        atomic_write_text(Path(a.out), json.dumps(doc, indent=1) + "\n")
    print(json.dumps(doc["summary"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Check the PPO quality bar on a leaderboard run and print it (``--update-docs``: write the
figures into the tracked ``docs/ppo.md``; ``--doc FILE``: into another file).

    python -m baselines.ppo_report [results/leaderboard] [--update-docs | --doc FILE]

The bar (pooled over the shipped seeds, on the run's split under its realism):

1. the upper end of PPO's collision-rate Wilson interval is no higher than that of the top-ranked
   classical agent;
2. against every classical agent whose mean speed is at least PPO's minus 2 %, PPO's paired
   lateral-RMSE difference (per scenario: PPO's mean over seeds minus the agent's) has a
   stratified bootstrap 95 % interval entirely below 0. Reported for the detour-window RMSE (the
   ranking metric) and the whole-track RMSE.

Everything is computed from ``episodes.jsonl``; the document gets the generated section between
the ``<!-- PPO-REPORT:START -->`` / ``END`` markers, with the command, commit and date.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from baselines.records import episode_values, read_records
from baselines.rundir import LOCK_NAME, RunDirBusy, RunDirError, cli, lock_is_stale, read_lock
from baselines.stats import paired_bootstrap_diff, wilson_interval

START, END = "<!-- PPO-REPORT:START -->", "<!-- PPO-REPORT:END -->"
CLASSICAL = ("paper", "best-constant", "adaptive-pp", "rpp", "stanley")
METRICS = ("detour_lateral_rmse_cm", "lateral_rmse_cm")


def _by_agent(records: list[dict]) -> dict[str, dict[int, list[dict]]]:
    out: dict[str, dict[int, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for r in records:
        out[r["agent"]][int(r["index"])].append(episode_values(r) | {"_strata": r.get("strata")})
    return out


def quality_bar(run_dir: Path, resamples: int = 2000, seed: int = 0) -> dict[str, Any]:
    """The bar's figures from a leaderboard run directory (needs a ``ppo`` row)."""
    records = read_records(run_dir / "episodes.jsonl")
    summary = json.loads((run_dir / "summary.json").read_text())
    if summary.get("failed"):
        raise ValueError(
            f"{run_dir}: the run has failed episodes ({', '.join(summary['failed'])}): re-run "
            "them with the leaderboard's --resume first"
        )
    agents = _by_agent(records)
    if "ppo" not in agents:
        raise ValueError(
            f"{run_dir}: no ppo episodes (run the leaderboard with the shipped models)"
        )
    indices = sorted(agents["ppo"])
    seeds = sorted({r.get("member", "") for r in records if r["agent"] == "ppo"})

    def rate(name: str, key: str) -> dict[str, Any]:
        per = [v[key] for i in indices for v in agents[name][i]]
        k, n = int(np.nansum(per)), len(per)
        lo, hi = wilson_interval(k, n)
        return {"k": k, "n": n, "value": k / n if n else float("nan"), "ci95": [lo, hi]}

    def per_scenario(name: str, key: str) -> np.ndarray:
        return np.array(
            [
                np.nanmean([v[key] for v in agents[name][i]]) if agents[name].get(i) else np.nan
                for i in indices
            ]
        )

    strata = [
        agents["ppo"][i][0]["_strata"].get("difficulty") if agents["ppo"][i][0]["_strata"] else None
        for i in indices
    ]
    classical = [a for a in CLASSICAL if a in agents]
    ranks = {a: summary["agents"][a]["rank"] for a in classical if a in summary["agents"]}
    top = min(classical, key=lambda a: (ranks.get(a, 99), a))
    ppo_coll, top_coll = rate("ppo", "collision_rate"), rate(top, "collision_rate")
    ppo_speed = float(np.nanmean(per_scenario("ppo", "mean_speed_mps")))
    rows = []
    all_ok = ppo_coll["ci95"][1] <= top_coll["ci95"][1] + 1e-12
    for a in classical:
        speed = float(np.nanmean(per_scenario(a, "mean_speed_mps")))
        row: dict[str, Any] = {
            "agent": a,
            "mean_speed_mps": speed,
            "compared": speed >= 0.98 * ppo_speed,
        }
        for m in METRICS:
            d = paired_bootstrap_diff(
                per_scenario("ppo", m),
                per_scenario(a, m),
                "mean",
                strata=strata,
                resamples=resamples,
                seed=seed,
            )
            row[m] = d
        row["below_zero"] = bool(
            row["detour_lateral_rmse_cm"]["ci95"][1] < 0 and row["lateral_rmse_cm"]["ci95"][1] < 0
        )
        if row["compared"] and not row["below_zero"]:
            all_ok = False
        rows.append(row)
    return {
        "run_dir": str(run_dir),
        "split": summary.get("split"),
        "realism": summary.get("realism"),
        "episodes": len(indices),
        "seeds": seeds,
        "ppo": {
            "collision_rate": ppo_coll,
            "success_rate": rate("ppo", "success_rate"),
            "mean_speed_mps": ppo_speed,
            **{m: float(np.nanmean(per_scenario("ppo", m))) for m in METRICS},
            "per_seed": summary["agents"].get("ppo", {}).get("seeds"),
        },
        "top_classical": {"agent": top, "collision_rate": top_coll},
        "comparisons": rows,
        "met": bool(all_ok),
    }


def _git() -> str:
    from tractor_gym.utils import git_commit

    return git_commit()[:7]


def report_markdown(bar: dict[str, Any], command: str) -> str:
    p = bar["ppo"]
    c = p["collision_rate"]
    t = bar["top_classical"]["collision_rate"]
    lines = [
        START,
        f"_Generated by `{command}` at git {_git()}, "
        f"{dt.datetime.now(dt.UTC).strftime('%Y-%m-%d %H:%M UTC')}, from "
        f"`{bar['run_dir']}` ({bar['episodes']} `{bar['split']}` scenarios, realism "
        f"`{bar['realism']}`, seeds {', '.join(bar['seeds'])})._",
        "",
        f"**Quality bar: {'MET' if bar['met'] else 'NOT MET'}.**",
        "",
        f"1. Collisions: PPO {c['k']}/{c['n']} = {100 * c['value']:.1f} % "
        f"[{100 * c['ci95'][0]:.1f}, {100 * c['ci95'][1]:.1f}] vs the top-ranked classical agent "
        f"`{bar['top_classical']['agent']}` {t['k']}/{t['n']} [{100 * t['ci95'][0]:.1f}, "
        f"{100 * t['ci95'][1]:.1f}] (upper ends compared: "
        f"{'ok' if c['ci95'][1] <= t['ci95'][1] + 1e-12 else 'higher'}).",
        f"2. PPO mean speed {p['mean_speed_mps']:.3f} m/s; mean detour RMSE "
        f"{p['detour_lateral_rmse_cm']:.2f} cm, whole-track RMSE {p['lateral_rmse_cm']:.2f} cm. "
        "Paired differences PPO minus agent (per scenario, PPO averaged over seeds; stratified "
        "bootstrap 95 %):",
        "",
        "| agent | mean speed, m/s | within 2 % of PPO's speed or faster | detour RMSE diff, cm "
        "(95 % CI) | whole-track RMSE diff, cm (95 % CI) | interval below 0 |",
        "|---|---|---|---|---|---|",
    ]
    for r in bar["comparisons"]:
        d, w = r["detour_lateral_rmse_cm"], r["lateral_rmse_cm"]
        lines.append(
            f"| {r['agent']} | {r['mean_speed_mps']:.3f} | {'yes' if r['compared'] else 'no'} | "
            f"{d['diff']:+.2f} [{d['ci95'][0]:+.2f}, {d['ci95'][1]:+.2f}] | "
            f"{w['diff']:+.2f} [{w['ci95'][0]:+.2f}, {w['ci95'][1]:+.2f}] | "
            f"{'yes' if r['below_zero'] else 'no'} |"
        )
    lines += ["", END]
    return "\n".join(lines)


def write_into(doc: Path, section: str) -> None:
    text = doc.read_text() if doc.exists() else f"# PPO\n\n{START}\n{END}\n"
    if START in text and END in text:
        head, rest = text.split(START, 1)
        _, tail = rest.split(END, 1)
        text = head + section + tail
    else:
        text = text.rstrip() + "\n\n" + section + "\n"
    tmp = doc.with_name(f".{doc.name}.tmp")
    tmp.write_text(text)
    tmp.replace(doc)


DOCS_PPO = Path("docs/ppo.md")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m baselines.ppo_report")
    ap.add_argument("run_dir", nargs="?", default="results/leaderboard")
    ap.add_argument(
        "--doc",
        default=None,
        help="also write the section into this markdown file (default: print only)",
    )
    ap.add_argument(
        "--update-docs",
        action="store_true",
        help=f"write the section into the tracked {DOCS_PPO} (same as --doc {DOCS_PPO})",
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
        bar = quality_bar(run_dir)
        cmd = "python -m baselines.ppo_report " + " ".join(
            argv if argv is not None else sys.argv[1:]
        )
        md = report_markdown(bar, cmd.strip())
        print(md)
        if doc is not None:
            write_into(doc, md)
            print(f"wrote the section into {doc}", file=sys.stderr)
        return 0

    return cli("ppo_report", body)


if __name__ == "__main__":
    sys.exit(main())

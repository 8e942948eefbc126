"""Seeds of one learned run, evaluated as separate leaderboard agents, compared as one row
(issue 22: the ``ppo-truth`` bound on ``test``) against classical rows of the same leaderboard
run: the seeds averaged per scenario, the paired bootstrap of the detour-RMSE IQM difference
stratified like the leaderboard's (:func:`baselines.training.quality_bar.compare_rows`), per
seed the same, collisions and successes, and the fraction of the reference-to-oracle gap closed
for a given oracle IQM. Several run directories of the same split and realism may be given
(e.g. the classical rows from an earlier run: an episode is a function of its scenario index;
an agent's index found in two runs is refused). Error episodes are dropped and counted per agent;
every named agent must have episodes (else exit 2 with one line naming it).

    python benchmarks/bound_rows.py runs/s4/lb-truth-test [MORE_RUNS] --seeds sb3:truth-paired,sb3:truth-paired-s1,sb3:truth-paired-s2 --refs rpp,adaptive-pp --oracle-iqm 4.90
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from baselines.evaluation.episodes import is_error
from baselines.evaluation.ranking import Row
from baselines.evaluation.records import read_records
from baselines.training.quality_bar import compare_rows


class _Refused(Exception):
    """A bad argument: one line for stderr, exit 2."""


def _read_runs(runs: list[str]) -> tuple[list[dict], dict[str, int]]:
    """The episode records of ``runs`` without error episodes, and the count of error episodes
    dropped per agent; an (agent, index) found in two runs is refused (which would count?)."""
    recs: list[dict] = []
    dropped: dict[str, int] = {}
    seen: dict[tuple[str, int], str] = {}
    for run in runs:
        here: set[tuple[str, int]] = set()
        for r in read_records(Path(run) / "episodes.jsonl"):
            key = (str(r.get("agent")), int(r["index"]))
            if key in seen:
                raise _Refused(f"agent {key[0]!r} index {key[1]} is in both {seen[key]} and {run}")
            here.add(key)
            if is_error(r):
                dropped[key[0]] = dropped.get(key[0], 0) + 1
            else:
                recs.append(r)
        seen.update(dict.fromkeys(here, run))
    return recs, dropped


def _named(recs: list[dict], names: list[str], flag: str) -> list[dict]:
    """The records of the agents ``names`` (each must have some), ``member`` set to the agent."""
    have = {r["agent"] for r in recs}
    missing = [n for n in names if n not in have]
    if not names or missing:
        raise _Refused(f"{flag}: no (non-error) episodes of {missing or names} in the runs")
    return [dict(r, member=r["agent"]) for r in recs if r["agent"] in names]


def _rows(args: argparse.Namespace, recs: list[dict]) -> tuple[Row, dict[str, Row]]:
    """The seeds' row and the reference rows of ``args``."""
    learned = _named(recs, args.seeds.split(","), "--seeds")
    row = Row(args.name, [dict(r, agent=args.name) for r in learned])
    refs = {}
    for ref in (x for x in args.refs.split(",") if x):
        ref_recs = [r for r in recs if r["agent"] == ref]
        if not ref_recs:
            raise _Refused(f"--refs: no (non-error) episodes of {ref!r} in the runs")
        refs[ref] = Row(ref, ref_recs)
    for spec in args.ref_row:
        label, eq, agents = spec.partition("=")
        if not eq or not label:
            raise _Refused(f"--ref-row {spec!r} is not LABEL=a,b,c")
        named = _named(recs, agents.split(","), f"--ref-row {label}")
        refs[label] = Row(label, [dict(r, agent=label) for r in named])
    for r in (row, *refs.values()):
        if not r.indices:
            raise _Refused(f"row {r.name!r}: its members share no scenario index")
    return row, refs


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument(
        "runs", nargs="+",
        help="leaderboard run directories (their episodes.jsonl) of the same split and realism",
    )
    p.add_argument("--seeds", required=True, help="comma list of the agents that are one row's seeds")
    p.add_argument("--refs", default="rpp,adaptive-pp")
    p.add_argument("--name", default="ppo-truth")
    p.add_argument(
        "--ref-row", action="append", default=[],
        help="LABEL=a,b,c: another row of seeds (agents) as a reference (repeatable)",
    )
    p.add_argument("--oracle-iqm", type=float, help="the oracle's IQM on the same scenarios (cm)")
    args = p.parse_args(argv)
    try:
        recs, dropped = _read_runs(args.runs)
        if len({(r.get("split"), json.dumps(r.get("realism"), sort_keys=True)) for r in recs}) > 1:
            raise _Refused("the runs differ in split or realism")
        row, refs = _rows(args, recs)
    except (_Refused, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = {"n_scenarios": len(row.indices), "members": row.members,
           "error_episodes_dropped": dropped, "vs": {}}
    for ref, ref_row in refs.items():
        c = compare_rows(row, ref_row, breakdown=False)
        keep = ("iqm", "ref_iqm", "rel", "diff", "ci95", "n", "collisions", "ref_collisions",
                "successes", "ref_successes", "per_seed")
        res = {k: c[k] for k in keep}
        if args.oracle_iqm is not None:
            gap = c["ref_iqm"] - args.oracle_iqm
            res["fraction_of_gap_closed"] = (c["ref_iqm"] - c["iqm"]) / gap
            res["per_seed_fraction_of_gap_closed"] = {
                m: (c["ref_iqm"] - s["iqm"]) / gap for m, s in c["per_seed"].items()
            }
        out["vs"][ref] = res
    print(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())

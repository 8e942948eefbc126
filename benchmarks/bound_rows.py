"""Seeds of one learned run, evaluated as separate leaderboard agents, compared as one row
(issue 22: the ``ppo-truth`` bound on ``test``) against classical rows of the same leaderboard
run: the seeds averaged per scenario, the paired bootstrap of the detour-RMSE IQM difference
stratified like the leaderboard's (:func:`baselines.training.quality_bar.compare_rows`), per
seed the same, collisions and successes, and the fraction of the reference-to-oracle gap closed
for a given oracle IQM. Several run directories of the same split and realism may be given
(e.g. the classical rows from an earlier run: an episode is a function of its scenario index).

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
    recs = [
        r for run in args.runs for r in read_records(Path(run) / "episodes.jsonl") if not is_error(r)
    ]
    if len({(r.get("split"), json.dumps(r.get("realism"), sort_keys=True)) for r in recs}) > 1:
        print("error: the runs differ in split or realism", file=sys.stderr)
        return 2
    seeds = args.seeds.split(",")
    learned = [dict(r, member=r["agent"], agent=args.name) for r in recs if r["agent"] in seeds]
    row = Row(args.name, learned)
    out = {"n_scenarios": len(row.indices), "members": row.members, "vs": {}}
    refs = {ref: Row(ref, [r for r in recs if r["agent"] == ref]) for ref in args.refs.split(",") if ref}
    for spec in args.ref_row:
        label, _, agents = spec.partition("=")
        names = agents.split(",")
        refs[label] = Row(label, [dict(r, member=r["agent"], agent=label) for r in recs if r["agent"] in names])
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

"""Screen learned runs against the classical agents (floor 8, ``python -m baselines.learned``,
entry module ``baselines/learned.py``): evaluate run directories and agents on ``val`` under the
field conditions, and compare screens by a paired bootstrap of the detour-RMSE IQM.

    python -m baselines.learned screen runs/ppo-field/seed0 --indices 0-39

Imports: :mod:`baselines.agents`, :mod:`baselines.evaluation`, :mod:`baselines.training.config`
and ``tractor_gym``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.agents.base import Agent
from baselines.agents.learned import LearnedAgent, StudentAgent
from baselines.agents.pursuit import ConstantPursuitAgent
from baselines.agents.registry import make_agent
from baselines.agents.student import is_student_dir
from baselines.evaluation.stats import iqm, paired_bootstrap_diff
from baselines.evaluation.workers import evaluate
from baselines.training.config import parse_seeds
from baselines.training.curves import paired_spread
from tractor_gym.utils import atomic_write_text

__all__ = ["compare", "main", "screen"]

def _summary(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    failed = [r for r in records if "metrics" not in r]
    if failed:  # an error record (the agent raised, or ran over its time budget): no metrics
        err = failed[0].get("error") or {}
        raise ValueError(
            f"{len(failed)} of {len(records)} episodes failed, e.g. index "
            f"{failed[0].get('index')}: {err.get('phase', '?')}: {err.get('message', '?')}"
        )
    m = [r["metrics"] for r in records]
    det = [float(x["detour_lateral_rmse_cm"]) for x in m]
    return {
        "n": len(m),
        "detour_rmse_iqm_cm": round(iqm([v for v in det if np.isfinite(v)]), 3),
        "collisions": int(sum(bool(x["collision"]) for x in m)),
        "successes": int(sum(bool(x["success"]) for x in m)),
        "speed_over_nominal": round(
            float(np.mean([x["mean_speed_mps"] / x["nominal_speed_mps"] for x in m])), 4
        ),
    }


def screen(
    agents: Mapping[str, Agent | str], indices: Sequence[int], split: str = "val", jobs: int = 1
) -> dict[str, dict[str, Any]]:
    """Evaluate ``agents`` (label -> agent or spec) on ``indices`` of ``split`` under the env's
    default (field) conditions; per label the IQM of the detour-window lateral RMSE, collisions,
    successes, mean speed / nominal, and the per-scenario RMSE (for paired comparisons)."""
    out = {}
    for label, ag in agents.items():
        recs = evaluate(ag, split=split, indices=indices, realism="field", jobs=jobs, progress=False)
        s = _summary(recs)
        s["per_scenario_cm"] = [
            round(float(r["metrics"]["detour_lateral_rmse_cm"]), 3) for r in recs
        ]
        out[label] = s
    return out


def compare(reference: str, others: Sequence[str]) -> dict[str, Any]:
    """Paired bootstrap of the detour-RMSE IQM difference (other minus reference, cm) over the
    same scenarios, from ``screen --out`` files; each argument is ``LABEL@FILE``."""
    def load(spec: str) -> dict[str, Any]:
        label, _, path = spec.partition("@")
        data = json.loads(Path(path).read_text())
        if label not in data:
            raise ValueError(f"{path} has no agent {label!r} (has {sorted(data)})")
        return data[label]

    ref = load(reference)
    out = {}
    for spec in others:
        o = load(spec)
        d = paired_bootstrap_diff(o["per_scenario_cm"], ref["per_scenario_cm"], stat="iqm")
        out[spec] = {
            "iqm_cm": o["detour_rmse_iqm_cm"],
            "reference_iqm_cm": ref["detour_rmse_iqm_cm"],
            "diff_cm": round(float(d["diff"]), 3),
            "ci95": [round(float(x), 3) for x in d["ci95"]],
            "ratio": round(o["detour_rmse_iqm_cm"] / ref["detour_rmse_iqm_cm"], 3),
            "collisions": [o["collisions"], ref["collisions"]],
            "successes": [o["successes"], ref["successes"]],
        }
    return out


def _agent_from(spec: str) -> Agent:
    if spec.startswith("constant:"):  # constant:L_wb,v_ratio
        lw, vr = (float(x) for x in spec.split(":", 1)[1].split(","))
        return ConstantPursuitAgent(lw, vr, name=f"constant-{lw:g}L-{vr:g}v")
    if Path(spec).is_dir():  # a teacher deployed with its student, or a run
        return StudentAgent(spec) if is_student_dir(spec) else LearnedAgent(spec)
    return make_agent(spec)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m baselines.learned")
    sub = p.add_subparsers(dest="cmd", required=True)
    sc = sub.add_parser("screen", help="evaluate run dirs / agents on val under field conditions")
    sc.add_argument("agents", nargs="+", help="run dirs, agent names or constant:L_wb,v_ratio")
    sc.add_argument("--indices", default="0-39")
    sc.add_argument("--split", default="val")
    sc.add_argument("--jobs", type=int, default=1)
    sc.add_argument("--out", help="write the summary JSON here")
    cp = sub.add_parser(
        "compare", help="paired IQM difference of screen results (JSON files from screen --out)"
    )
    cp.add_argument("reference", help="LABEL@FILE of the reference agent")
    cp.add_argument("others", nargs="+", help="LABEL@FILE of each agent to compare")
    ps = sub.add_parser(
        "paired-spread", help="a paired_baseline run's return spread across scenarios, before/after"
    )
    ps.add_argument("run", help="run directory (its monitor/batched.monitor.csv)")
    ps.add_argument("--blocks", type=int, default=4, help="blocks of episodes (default 4)")
    args = p.parse_args(argv)
    if args.cmd == "paired-spread":
        try:
            rows = paired_spread(Path(args.run), args.blocks)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        for row in rows:
            print(json.dumps(row))
        return 0
    if args.cmd == "compare":
        print(json.dumps(compare(args.reference, args.others), indent=1))
        return 0
    try:
        res = screen(
            {a: _agent_from(a) for a in args.agents},
            parse_seeds(args.indices),
            args.split,
            args.jobs,
        )
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for label, s in res.items():
        print(json.dumps({"agent": label, **{k: v for k, v in s.items() if k != "per_scenario_cm"}}))
    if args.out:
        atomic_write_text(Path(args.out), json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Planner benchmark, measured side by side against an older commit in the same run (issue 14).

Run: ``PYTHONPATH=. python benchmarks/bench_planner.py [--ref REF] [--rounds 3] [--n 500]``

``--ref`` (default: the merge base of HEAD and ``main``) is extracted with ``git archive`` into a
temporary directory; each round runs the same worker (this file, ``--worker``) once with
``PYTHONPATH`` = that tree and once with the current tree, in alternating order, so both see the
same machine load. Printed, every row as new / old:

* ``paper``: the paper scenario, file -> verified plan (``load_scenario`` + ``plan``), median over
  ``--repeats`` runs per round (pooled over rounds);
* ``set p50 / p95 / p99 / max``: per-scenario wall time of ``plan`` on the fixed seeded set
  (``benchmarks/planner_scenarios.py``: ``--n`` random scenarios, 1-4 circles / polygons near a
  60 m track, both vehicle presets, 30 % with a field boundary), all results ok or not; each
  scenario's time is its median over the rounds;
* ``train reset CPU``: ``TractorAvoid-v0`` ``reset`` on ``train`` (a new scenario planned each
  time), CPU time (``time.process_time``), median over ``--resets`` seeds;
* ``train plan CPU``: the planning itself, ``plan(generate("train", i))`` for the same number of
  train indices, CPU time median (what a plan store cannot save the first time);
* status counts on the set: ok, infeasible, "no feasible side", and the scenarios that were "no
  feasible side" on the old tree and are ok now (recovered by gentler / narrower detours);
* the detour attempts and modes used (``diagnostics["detour_attempts"]`` / ``["detour_mode"]``,
  new tree only);
* refusal certificates (issue 23, new tree): how many refusals carry a certificate of each kind,
  and the *planner misses* (refusals without a failed necessary condition) with their figures;
* what the slowest 5 % of the set (new tree, CPU) are: plans the old tree refused, plans on a
  fallback detour, plans on the tightest one, refusals.

``--profile-tail`` also profiles (cProfile, current tree) the slowest 5 % of the set.
Absolute times depend on the machine and its load; quote the ratios. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import collections
import cProfile
import io
import json
import pstats
import statistics
import sys
import tempfile
import time
from pathlib import Path

from reftree import default_ref, extract, run_worker  # benchmarks/ is on sys.path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
TARGETS = {"paper": 0.55, "set p95": 0.4, "set p99": 0.5, "train reset": 0.3,
           "train plan": 0.3}


# ----------------------------------------------------------------------------------------------
# worker: runs under PYTHONPATH=<tree>, imports only public names present in old and new trees
# ----------------------------------------------------------------------------------------------
def _worker(task: str, n: int, repeats: int) -> dict:
    sys.path.insert(0, str(HERE))
    from planner_scenarios import scenario_set

    from tractor_gym.planning import plan
    from tractor_gym.scenario import builtin_scenario_path, load_scenario, scenario_from_mapping

    if task == "paper":
        path = builtin_scenario_path("paper")
        plan(load_scenario(path))  # warm-up (imports, caches)
        out, cpu = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            p = plan(load_scenario(path))
            cpu.append(1e3 * (time.process_time() - c0))
            out.append(1e3 * (time.perf_counter() - t0))
        return {"times_ms": out, "cpu_ms": cpu, "status": p.status,
                "min_clearance_m": p.diagnostics.get("min_clearance_m")}
    if task == "set":
        data = scenario_set(n)
        plan(scenario_from_mapping(data[0]))  # warm-up
        rows = []
        for d in data:
            sc = scenario_from_mapping(d)
            t0, c0 = time.perf_counter(), time.process_time()
            p = plan(sc)
            cpu = 1e3 * (time.process_time() - c0)
            ms = 1e3 * (time.perf_counter() - t0)
            cert = p.diagnostics.get("certificate") or {}
            rows.append({"ms": ms, "cpu_ms": cpu, "status": p.status, "reason": p.reason[:300],
                         "attempts": p.diagnostics.get("detour_attempts"),
                         "modes": p.diagnostics.get("detour_mode"),
                         "retries": p.diagnostics.get("retries"),
                         "miss": p.diagnostics.get("planner_miss"),
                         "cert_kind": cert.get("kind"),
                         "cert": cert.get("summary", "")[:400],
                         "tail": p.reason[-400:]})
        return {"rows": rows}
    if task == "train-plan":
        from tractor_gym.generator import generate

        plan(generate("train", 999))  # warm-up
        out = []
        for i in range(repeats):
            sc = generate("train", 1000 + i)
            c0 = time.process_time()
            plan(sc)
            out.append(1e3 * (time.process_time() - c0))
        return {"cpu_ms": out}
    if task == "reset":
        import gymnasium as gym

        import tractor_gym  # noqa: F401  (registers TractorAvoid-v0)

        env = gym.make("TractorAvoid-v0", config={"split": "train"})
        env.reset(seed=0)
        out = []
        for i in range(repeats):
            t0 = time.process_time()
            env.reset(seed=1000 + i)
            out.append(1e3 * (time.process_time() - t0))
        env.close()
        return {"cpu_ms": out}
    raise ValueError(f"unknown task {task!r}")


def _run_worker(tree: Path, task: str, n: int, repeats: int) -> dict:
    return run_worker(__file__, tree, [task, "--n", str(n), "--repeats", str(repeats)])



def _pct(values: list[float], q: float) -> float:
    xs = sorted(values)
    k = (len(xs) - 1) * q / 100.0
    lo = int(k)
    hi = min(lo + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (k - lo)


def _profile_tail(n: int) -> None:
    sys.path.insert(0, str(HERE))
    from planner_scenarios import scenario_set

    from tractor_gym.planning import plan
    from tractor_gym.scenario import scenario_from_mapping

    scs = [scenario_from_mapping(d) for d in scenario_set(n)]
    plan(scs[0])
    times = []
    for i, sc in enumerate(scs):
        t0 = time.perf_counter()
        plan(sc)
        times.append((time.perf_counter() - t0, i))
    slow = [i for _, i in sorted(times, reverse=True)[: max(1, n // 20)]]
    prof = cProfile.Profile()
    prof.enable()
    for i in slow:
        plan(scs[i])
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("cumulative").print_stats(30)
    print(f"\nslowest 5 % of the set (current tree): scenarios {sorted(slow)}")
    print(buf.getvalue())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", default=None, help="older commit (default: merge base with main)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--n", type=int, default=500, help="scenarios in the seeded set")
    ap.add_argument("--repeats", type=int, default=30, help="paper-scenario plans per round")
    ap.add_argument("--resets", type=int, default=40, help="train resets per round")
    ap.add_argument("--new-ref", default=None, help="a commit instead of the working tree")
    ap.add_argument("--only", nargs="*", default=["paper", "set", "reset", "train-plan"],
                    choices=["paper", "set", "reset", "train-plan"])
    ap.add_argument("--profile-tail", action="store_true")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--json", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        out = _worker(args.worker, args.n, args.repeats)
        Path(args.json).write_text(json.dumps(out))
        return

    ref = args.ref or default_ref()
    with tempfile.TemporaryDirectory() as tmp, tempfile.TemporaryDirectory() as tmp_new:
        old_tree = Path(tmp)
        sha = extract(ref, old_tree)
        new_tree = ROOT
        if args.new_ref:
            new_tree = Path(tmp_new)
            extract(args.new_ref, new_tree)
        trees = {"old": old_tree, "new": new_tree}
        res: dict[str, dict[str, list]] = {k: collections.defaultdict(list) for k in trees}
        for rnd in range(args.rounds):
            order = ("old", "new") if rnd % 2 == 0 else ("new", "old")
            for name in order:
                tree = trees[name]
                if "paper" in args.only:
                    p = _run_worker(tree, "paper", 0, args.repeats)
                    res[name]["paper"].append(statistics.median(p["times_ms"]))
                    res[name]["paper_cpu"].append(statistics.median(p["cpu_ms"]))
                    res[name]["paper_status"] = [p["status"], p["min_clearance_m"]]
                if "set" in args.only:
                    res[name]["set_rounds"].append(_run_worker(tree, "set", args.n, 0)["rows"])
                if "reset" in args.only:
                    r = _run_worker(tree, "reset", 0, args.resets)
                    res[name]["reset"].append(statistics.median(r["cpu_ms"]))
                if "train-plan" in args.only:
                    r = _run_worker(tree, "train-plan", 0, args.resets)
                    res[name]["train_plan"].append(statistics.median(r["cpu_ms"]))
            print(f"round {rnd + 1}/{args.rounds} done", file=sys.stderr)

    def per_scenario(name: str, key: str) -> list[float]:
        rounds = res[name]["set_rounds"]
        return [min(r[i][key] for r in rounds) for i in range(len(rounds[0]))]

    table = []
    for name in ("old", "new"):
        row: dict[str, float] = {}
        if "paper" in args.only:
            row["paper"] = min(res[name]["paper"])
            row["paper CPU"] = min(res[name]["paper_cpu"])
        if "set" in args.only:
            for key, label in (("ms", "set"), ("cpu_ms", "set CPU")):
                ps = per_scenario(name, key)
                row.update({f"{label} p50": _pct(ps, 50), f"{label} p95": _pct(ps, 95),
                            f"{label} p99": _pct(ps, 99), f"{label} max": max(ps)})
        if "reset" in args.only:
            row["train reset CPU"] = min(res[name]["reset"])
        if "train-plan" in args.only:
            row["train plan CPU"] = min(res[name]["train_plan"])
        table.append(row)
    old, new = table
    print(f"\nplanner benchmark: new = {args.new_ref or 'working tree'}, old = {ref[:12]} ({sha}); {args.rounds} "
          f"interleaved rounds, {args.n} seeded scenarios, {args.repeats} paper plans and "
          f"{args.resets} train resets per round; per round the median (paper, resets), per "
          f"scenario its time; the best round is kept (the least disturbed by other load)")
    print(f"{'measure':<22} {'old ms':>9} {'new ms':>9} {'new/old':>8} {'target':>8}")
    for key in old:
        ratio = new[key] / old[key]
        base = key.replace(" CPU", "")
        tgt = f"<= {TARGETS[key]}" if key in TARGETS else (
            f"<= {TARGETS[base]}" if base in TARGETS else "")
        print(f"{key:<22} {old[key]:9.2f} {new[key]:9.2f} {ratio:8.3f} {tgt:>8}")
    if "paper" in args.only:
        print(f"paper plan: old {res['old']['paper_status']}, new {res['new']['paper_status']} "
              "(status, min clearance m)")
    if "set" not in args.only:
        return

    rows_old, rows_new = res["old"]["set_rounds"][0], res["new"]["set_rounds"][0]
    for name, rows in (("old", rows_old), ("new", rows_new)):
        c = collections.Counter(r["status"] for r in rows)
        nfs = sum("no feasible side" in r["reason"] for r in rows)
        print(f"{name}: {dict(c)}, 'no feasible side' {nfs}")
    was = [i for i, r in enumerate(rows_old) if "no feasible side" in r["reason"]]
    rec = [i for i in was if rows_new[i]["status"] == "ok"]
    lost = [i for i, (a, b) in enumerate(zip(rows_old, rows_new))
            if a["status"] == "ok" and b["status"] != "ok"]
    print(f"recovered 'no feasible side' -> ok: {len(rec)} of {len(was)}; ok -> not ok: "
          f"{len(lost)} {lost[:20]}")
    same = [i for i, (a, b) in enumerate(zip(rows_old, rows_new)) if a["status"] == b["status"]]
    if same and "set_rounds" in res["old"]:
        for key in ("ms", "cpu_ms"):
            po, pn = per_scenario("old", key), per_scenario("new", key)
            xo, xn = [po[i] for i in same], [pn[i] for i in same]
            print(f"like for like ({len(same)} scenarios of the same status on both trees), "
                  f"{'wall' if key == 'ms' else 'CPU'}: p95 {_pct(xn, 95) / _pct(xo, 95):.3f}x, "
                  f"p99 {_pct(xn, 99) / _pct(xo, 99):.3f}x")
    if "set_rounds" in res["old"]:  # what the tail is made of (new tree, CPU)
        pn = per_scenario("new", "cpu_ms")
        tail = sorted(range(len(pn)), key=lambda i: -pn[i])[: max(1, len(pn) // 20)]
        kinds = collections.Counter(
            "recovered" if i in rec else "refused" if rows_new[i]["status"] != "ok"
            else "walked" if any(a for a in (rows_new[i].get("attempts") or [])) else "tightest"
            for i in tail)
        print(f"slowest 5 % of the set (new, CPU >= {pn[tail[-1]]:.1f} ms): {dict(kinds)} "
              "(recovered: refused by the old tree; walked: a fallback detour; tightest: "
              "attempt 0)")
    att = collections.Counter(str(r.get("attempts")) for r in rows_new if r["status"] == "ok")
    print(f"detour attempts used by ok plans (new): {dict(att)}")
    modes = collections.Counter(m for r in rows_new if r["status"] == "ok"
                                for m in (r.get("modes") or []))
    print(f"detour modes of ok plans' detours (new): {dict(modes)}")
    refused = [i for i, r in enumerate(rows_new) if r["status"] != "ok"]
    kinds = collections.Counter(str(rows_new[i].get("cert_kind")) for i in refused)
    misses = [i for i in refused if rows_new[i].get("miss")]
    print(f"refusals (new): {len(refused)}; certificates by kind {dict(kinds)}; planner misses "
          f"(no failed necessary condition): {len(misses)} {misses}")
    for i in misses:
        print(f"  miss bench-{i}: ...{rows_new[i]['tail']}")
    for i in refused[:3]:
        if not rows_new[i].get("miss"):
            print(f"  e.g. bench-{i}: {rows_new[i]['cert']}")
    if args.profile_tail:
        _profile_tail(args.n)


if __name__ == "__main__":
    main()

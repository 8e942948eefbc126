"""Check: the plans of the current tree against an older commit's, scenario by scenario (issue 14).

Run: ``PYTHONPATH=. python benchmarks/compare_plans.py [--ref REF] [--splits val test]
[--shipped] [--set N]``

Plans every ``val`` / ``test`` scenario (DF2204, as the leaderboard does), the shipped scenarios
(``--shipped``, default on) and optionally the first N of the benchmark's seeded set, once with the
old tree (``git archive`` of ``--ref``, default the merge base with main, run in a subprocess)
and once with this one, and prints per group: status changes, and for plans ok in both the
largest deviation of the reference paths (symmetric: every sample's distance to the other path's
polyline), of the end headings, and the differences of the reported extra length and clearance.
Exit status 1 if a status changed on val / test / shipped (their tightest detours fit, so the
gentler-detour ladder must not change them) or a path moved by more than ``--tol`` m (default
0.2 m: the solver tolerance's own scale, measured with ``--new-ref REF --new-eps 1e-6``: the
previous commit's 1e-4 plans lie up to 0.37 m (val) / 0.16 m (test) from its 1e-6 plans).
"""

from __future__ import annotations

import argparse
import io
import os
import pickle
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def _worker(out: str, splits: list[str], shipped: bool, n_set: int, eps: float | None) -> None:
    sys.path.insert(0, str(HERE))
    from tractor_gym.generator import generate, split_size
    from tractor_gym.planning import PlannerConfig, plan
    from tractor_gym.scenario import builtin_scenario_path, load_scenario, scenario_from_mapping

    rows = {}
    cfg = PlannerConfig() if eps is None else PlannerConfig(qp_eps=eps)

    def add(key: str, sc: object) -> None:
        p = plan(sc, config=cfg)
        d = p.diagnostics
        ref = p.reference
        rows[key] = {"status": p.status, "reason": p.reason,
                     "xy": np.column_stack([ref.x, ref.y]), "heading": ref.heading.copy(),
                     "s": ref.s.copy(),
                     "extra": d.get("extra_length_m"), "clear": d.get("min_clearance_m"),
                     "max_k": d.get("max_curvature")}

    for split in splits:
        for i in range(split_size(split)):
            add(f"{split}/{i}", generate(split, i))
    if shipped:
        for name in ("paper", "paper-platform"):
            add(f"shipped/{name}", load_scenario(builtin_scenario_path(name)))
    if n_set:
        from planner_scenarios import scenario_set

        for i, d in enumerate(scenario_set(n_set)):
            add(f"set/{i}", scenario_from_mapping(d))
    Path(out).write_bytes(pickle.dumps(rows))


def _plans(tree: Path, args: argparse.Namespace, eps: float | None = None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    with tempfile.NamedTemporaryFile(suffix=".pkl") as fh:
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", fh.name,
               "--splits", *args.splits, "--set", str(args.set)]
        if eps is not None:
            cmd += ["--eps", str(eps)]
        if not args.shipped:
            cmd.append("--no-shipped")
        subprocess.run(cmd, check=True, env=env, cwd=tempfile.gettempdir())
        return pickle.loads(Path(fh.name).read_bytes())


def _deviation(a: np.ndarray, b: np.ndarray) -> float:
    import shapely

    la, lb = shapely.LineString(a), shapely.LineString(b)
    return max(float(np.max(shapely.distance(shapely.points(a), lb))),
               float(np.max(shapely.distance(shapely.points(b), la))))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", default=None)
    ap.add_argument("--splits", nargs="*", default=["val", "test"])
    ap.add_argument("--no-shipped", dest="shipped", action="store_false")
    ap.add_argument("--set", type=int, default=0, help="first N scenarios of the seeded set")
    ap.add_argument("--new-ref", default=None, help="a commit instead of the working tree")
    ap.add_argument("--eps", type=float, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--new-eps", type=float, default=None,
                    help="qp_eps of the new side (e.g. --new-ref REF --new-eps 1e-6 measures "
                         "the solver tolerance's own effect)")
    ap.add_argument("--tol", type=float, default=0.2,
                    help="allowed path deviation (m); qp_eps 1e-4 itself moves the previous "
                         "commit's val plans by up to 0.37 m against qp_eps 1e-6")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        _worker(args.worker, args.splits, args.shipped, args.set, args.eps)
        return 0
    ref = args.ref or subprocess.run(["git", "-C", str(ROOT), "merge-base", "HEAD", "main"],
                                     check=True, capture_output=True, text=True).stdout.strip()
    def tree_of(commit: str, dest: str) -> Path:
        blob = subprocess.run(["git", "-C", str(ROOT), "archive", commit, "tractor_gym",
                               "configs"], check=True, capture_output=True).stdout
        with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
            tar.extractall(dest, filter="data")
        return Path(dest)

    with tempfile.TemporaryDirectory() as tmp_old, tempfile.TemporaryDirectory() as tmp_new:
        old = _plans(tree_of(ref, tmp_old), args)
        new = _plans(ROOT if args.new_ref is None else tree_of(args.new_ref, tmp_new), args,
                     args.new_eps)
    bad = False
    groups = sorted({k.split("/")[0] for k in old})
    print(f"old = {ref[:12]}, new = {args.new_ref or 'working tree'}")
    for grp in groups:
        keys = [k for k in old if k.startswith(grp + "/")]
        changed = [k for k in keys if old[k]["status"] != new[k]["status"]]
        both = [k for k in keys if old[k]["status"] == new[k]["status"] == "ok"]
        dev = {k: _deviation(old[k]["xy"], new[k]["xy"]) for k in both}
        worst = max(dev, key=dev.get) if dev else None
        dh = max((float(np.max(np.abs(np.interp(old[k]["s"], new[k]["s"], new[k]["heading"])
                                      - old[k]["heading"]))) for k in both), default=0.0)
        dext = max((abs(old[k]["extra"] - new[k]["extra"]) for k in both), default=0.0)
        dcl = [new[k]["clear"] - old[k]["clear"] for k in both]
        n_ok_old = sum(old[k]["status"] == "ok" for k in keys)
        n_ok_new = sum(new[k]["status"] == "ok" for k in keys)
        print(f"{grp}: {len(keys)} plans, ok old {n_ok_old} / new {n_ok_new}, status changed "
              f"{len(changed)} {changed[:10]}")
        if both:
            print(f"  ok in both ({len(both)}): max path deviation {dev[worst]:.2e} m ({worst}), "
                  f"heading at equal arc length {dh:.2e} rad, extra length {dext:.2e} m, reported "
                  f"clearance new - old in [{min(dcl):+.3f}, {max(dcl):+.3f}] m (the exact "
                  f"minimum now, issue 13.9)")
        if grp != "set" and (changed or (dev and dev[worst] > args.tol)):
            bad = True
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

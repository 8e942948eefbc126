"""Check: every plan bit-identical to an older commit's (or to a saved hash file).

Run: ``PYTHONPATH=. .venv/bin/python benchmarks/hash_plans.py --ref 8464f89``
(or ``--write FILE [--ref COMMIT]`` to save one tree's hashes, ``--compare FILE`` to check this
tree against them).

Plans the first 500 scenarios of the benchmark's seeded set (``planner_scenarios.scenario_set``;
``--set N`` for the first N, e.g. ``--set 2000``), ``val`` 0-99, ``test`` 0-199, ``train`` 0-59
and the two shipped scenarios (862 plans with the default 500, DF2204, default ``PlannerConfig``) and hashes each with SHA-256 over the reference, initial and track
paths' arrays (x, y, heading, curvature, s) and the JSON of status, reason and ``Plan.to_dict()``
without its samples and without any timing (keys containing "time" or ending in "_ms"): sides,
detour modes, diagnostics, certificates. ``--ref`` extracts the commit's ``tractor_gym`` with
``git archive`` and plans it in its own process (``PYTHONPATH`` = that tree); the scenario set is
this tree's ``benchmarks/planner_scenarios.py`` for both. Exit status 1 if any plan's hash differs
(the differing keys are printed), 0 otherwise. Takes ~2 min a tree on one core (500 seeded).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from reftree import extract, run_worker  # noqa: E402


def _strip_timings(obj: Any) -> Any:
    """``obj`` without the dict keys that hold timings (they differ run to run)."""
    if isinstance(obj, dict):
        return {k: _strip_timings(v) for k, v in obj.items()
                if not ("time" in k or k.endswith("_ms"))}
    if isinstance(obj, (list, tuple)):
        return [_strip_timings(v) for v in obj]
    return obj


def plan_hash(p: Any) -> str:
    """SHA-256 hex digest of a ``Plan``'s paths, status, reason and timing-free dict."""
    import numpy as np

    m = hashlib.sha256()
    for path in (p.reference, p.initial, p.track):
        for k in ("x", "y", "heading", "curvature", "s"):
            m.update(np.ascontiguousarray(getattr(path, k)).tobytes())
    d = p.to_dict()
    d.pop("samples")
    d["diagnostics"] = _strip_timings(d["diagnostics"])
    d["detours"] = _strip_timings(d["detours"])
    m.update(json.dumps([p.status, p.reason, d], sort_keys=True, default=repr).encode())
    return m.hexdigest()


def _worker(out: str, n_set: int) -> None:
    """Hash every plan (the first ``n_set`` of the seeded set and the rest) with the
    ``tractor_gym`` on ``PYTHONPATH``; write {key: hash} to ``out``."""
    import os

    from planner_scenarios import scenario_set

    import tractor_gym
    from tractor_gym.generator import generate
    from tractor_gym.planning import plan
    from tractor_gym.scenario import builtin_scenario_path, load_scenario, scenario_from_mapping

    tree = Path(os.environ["PYTHONPATH"].split(os.pathsep)[0]).resolve()
    if not Path(tractor_gym.__file__).resolve().is_relative_to(tree):
        raise SystemExit(f"tractor_gym imported from {tractor_gym.__file__}, not under {tree}")
    items: list[tuple[str, Any]] = [(f"set/{i}", lambda d=d: scenario_from_mapping(d))
                                    for i, d in enumerate(scenario_set(n_set))]
    items += [(f"val/{i}", lambda i=i: generate("val", i)) for i in range(100)]
    items += [(f"test/{i}", lambda i=i: generate("test", i)) for i in range(200)]
    items += [(f"train/{i}", lambda i=i: generate("train", i)) for i in range(60)]
    items += [(f"shipped/{n}", lambda n=n: load_scenario(builtin_scenario_path(n)))
              for n in ("paper", "paper-platform")]
    hashes = {key: plan_hash(plan(make())) for key, make in items}
    Path(out).write_text(json.dumps(hashes, indent=0))


def _hashes(ref: str | None, n_set: int) -> tuple[str, dict[str, str]]:
    """(label, hashes) of commit ``ref``'s tree, or of this tree when ``ref`` is None."""
    args = ["--set", str(n_set)]
    if ref is None:
        return "this tree", run_worker(__file__, HERE.parent, args)
    with tempfile.TemporaryDirectory() as tmp:
        sha = extract(ref, Path(tmp))
        return sha, run_worker(__file__, Path(tmp), args)


def _compare(old: dict[str, str], new: dict[str, str], label: str) -> int:
    """Print the comparison per group; 1 if any key or hash differs."""
    if old.keys() != new.keys():
        print(f"different plan sets: {len(old)} ({label}) vs {len(new)} (this tree)")
        return 1
    groups: dict[str, int] = {}
    for k in old:
        groups[k.split("/")[0]] = groups.get(k.split("/")[0], 0) + 1
    diff = [k for k in old if old[k] != new[k]]
    print(f"compared {len(old)} plans with {label} {groups}: {len(diff)} differ"
          + (f": {diff[:20]}" if diff else " (all bit-identical)"))
    return 1 if diff else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 epilog="e.g. PYTHONPATH=. .venv/bin/python "
                                        "benchmarks/hash_plans.py --ref 8464f89")
    ap.add_argument("--ref", default=None,
                    help="commit to compare with (or, with --write, whose hashes to write)")
    ap.add_argument("--write", default=None, metavar="FILE",
                    help="write the hashes (of --ref's tree, else this tree's) to FILE as JSON")
    ap.add_argument("--compare", default=None, metavar="FILE",
                    help="compare this tree's hashes with FILE (written by --write)")
    ap.add_argument("--set", type=int, default=500, metavar="N", dest="n_set",
                    help="plan the first N scenarios of the seeded set (default 500)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.n_set < 0:
        ap.error(f"--set must be >= 0, got {args.n_set}")
    if args.worker:
        _worker(args.json, args.n_set)
        return 0
    if args.write is not None:
        if args.compare is not None:
            ap.error("--write and --compare exclude each other")
        label, hashes = _hashes(args.ref, args.n_set)
        Path(args.write).write_text(json.dumps(hashes, indent=0))
        print(f"{len(hashes)} plans of {label} hashed -> {args.write}")
        return 0
    if args.compare is not None:
        if args.ref is not None:
            ap.error("--compare and --ref exclude each other")
        old = json.loads(Path(args.compare).read_text())
        return _compare(old, _hashes(None, args.n_set)[1], args.compare)
    if args.ref is None:
        ap.error("give --ref COMMIT, --write FILE or --compare FILE")
    label, old = _hashes(args.ref, args.n_set)
    return _compare(old, _hashes(None, args.n_set)[1], label)


if __name__ == "__main__":
    sys.exit(main())

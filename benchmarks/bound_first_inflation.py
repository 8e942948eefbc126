"""Estimate (not a bound): the seeded set's tail with an oracle first clearance inflation.

Run: ``PYTHONPATH=. python benchmarks/bound_first_inflation.py [--n 500] [--repeats 2]``

Plans every scenario of the benchmark's seeded set (``planner_scenarios.scenario_set``) with the
default ``PlannerConfig`` and takes each plan's CPU time (``time.process_time``, the best of
``--repeats``). For every plan that made a clearance-inflation retry it plans the scenario again
with its OFCs inflated from the start by the inflation the retries ended with (an *oracle* first
inflation: it knows the answer a scenario-only rule would have to predict), and takes that plan's
time instead. Printed: p50 / p95 / p99 of the set both ways and their ratio, and how many oracle
plans needed no retry. This is an estimate, not a bound: a pre-inflated first pass is a different
QP and may plan differently (and a rule could in principle pick a cheaper, different inflation),
and the times are one noisy run's. Multiplying its ratio by ``bench_planner.py``'s new / old
ratio, measured in another run on other plans' times, gives only an approximate figure against
an older commit (percentile ratios do not compose exactly). It is a measurement, not a planner
mode.

The planner has no public way to start from a given inflation, so this script patches the
private ``tractor_gym.planning.planner._Planner.__init__`` to set it: a benchmark's probe of the
internals, never used by the library. Absolute times depend on the machine; nothing is asserted.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from planner_scenarios import scenario_set  # noqa: E402

import tractor_gym.planning.planner as planner_mod  # noqa: E402
from tractor_gym.planning import plan  # noqa: E402
from tractor_gym.scenario import scenario_from_mapping  # noqa: E402


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q))


def _cpu_ms(sc, repeats: int) -> tuple[float, object]:
    best, p = float("inf"), None
    for _ in range(repeats):
        c0 = time.process_time()
        p = plan(sc)
        best = min(best, 1e3 * (time.process_time() - c0))
    return best, p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500, help="scenarios in the seeded set")
    ap.add_argument("--repeats", type=int, default=2, help="plans per scenario (best kept)")
    args = ap.parse_args()
    for name in ("n", "repeats"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} must be >= 1, got {getattr(args, name)}")
    scs = [scenario_from_mapping(d) for d in scenario_set(args.n)]
    plan(scs[0])  # warm-up
    preset: dict[str, np.ndarray | None] = {"inflation_m": None}
    init = planner_mod._Planner.__init__

    def init_preset(self, *a, **k) -> None:
        init(self, *a, **k)
        if preset["inflation_m"] is not None:
            self.infl = preset["inflation_m"].copy()
            self._set_geometry()

    planner_mod._Planner.__init__ = init_preset
    base, oracle, retried, clean = [], [], 0, 0
    for sc in scs:
        ms, p = _cpu_ms(sc, args.repeats)
        base.append(ms)
        if p.diagnostics.get("retries"):
            retried += 1
            preset["inflation_m"] = np.asarray(p.diagnostics["ofc_inflation_m"], float)
            ms, q = _cpu_ms(sc, args.repeats)
            preset["inflation_m"] = None
            clean += q.status == "ok" and not q.diagnostics.get("retries")
        oracle.append(ms)
    print(f"{args.n} seeded plans, {retried} with a clearance-inflation retry; the oracle first "
          f"inflation plans {clean} of them ok without a retry (CPU ms, best of {args.repeats})")
    print(f"{'':8} {'as is':>9} {'oracle':>9} {'ratio':>7}")
    for q in (50, 95, 99):
        a, b = _pct(base, q), _pct(oracle, q)
        print(f"p{q:<7} {a:9.2f} {b:9.2f} {b / a:7.3f}")


if __name__ == "__main__":
    main()

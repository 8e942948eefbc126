"""Benchmark of tractor_gym.planning.minsnap against a cvxpy formulation of the same QP and
against an older commit's minsnap (issue 14).

Run: ``PYTHONPATH=. python benchmarks/bench_minsnap.py [--repeats N] [--segments K] [--ref REF]``.

The instance is a 6 m-radius detour (arc off the track, straight, round the obstacle, straight,
arc back), ``K`` segments (default 20), corridor 0.5 m in the path frame, curvature_max = 0.15 1/m
(sound rows: speed floor + inscribed polygon).  Printed (median over repeats, ms):
  (a) ours: build + solve (``minimum_snap`` wall time, dense checks included; cold: no warm
      start; called as the planner calls it: the degree's constant blocks (``PolynomialBasis``)
      built once and the knots' arc lengths passed, ``knot_arclength``)
  (a') the same call on ``--ref`` (default: the merge base with main; ``git archive`` into a
      temporary directory, run in a subprocess, interleaved with ours), and the ratio
  (b) ours: OSQP solve only
  (c) ours: warm re-solve after ``update(l=, u=)`` (same bounds; and the corridor 1 cm narrower)
  (d) cvxpy: build + solve from scratch each repeat (OSQP at the same eps; Clarabel)
  (e) cvxpy: solver-only time (``problem.solver_stats.solve_time``)
and the ratios cvxpy / ours (wall, and CPU time: ``time.process_time``, steadier on a shared
machine) and old / ours, and the relative objective differences.  Timings are noisy: compare the
ratios, measured side by side.  Nothing is asserted.
"""

from __future__ import annotations

import argparse
import inspect
import io
import json
import math
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import osqp

ROOT = Path(__file__).resolve().parents[1]
if not os.environ.get("BENCH_MINSNAP_TREE"):  # a worker imports the tree in PYTHONPATH instead
    sys.path.insert(0, str(ROOT))

from tractor_gym.planning import minsnap as _minsnap  # noqa: E402
from tractor_gym.planning.minsnap import (  # noqa: E402
    MinSnapSettings,
    build_qp,
    minimum_snap,
    snap_cost_matrix,
)


def lines_and_arcs(pieces, ds=0.02):
    pts = [np.zeros(2)]
    p, th = np.zeros(2), 0.0
    for length, k in pieces:
        s = np.linspace(0.0, length, max(1, int(np.ceil(length / ds))) + 1)[1:]
        if abs(k) < 1e-12:
            q = p + np.outer(s, [np.cos(th), np.sin(th)])
        else:
            q = p + np.stack(
                [(np.sin(th + k * s) - np.sin(th)) / k, -(np.cos(th + k * s) - np.cos(th)) / k], 1
            )
        pts.append(q)
        p, th = q[-1], th + k * length
    return np.vstack(pts)


def instance(n_seg: int, angle_deg: float = 40.0, radius: float = 6.0):
    a = radius * math.radians(angle_deg)
    ref = lines_and_arcs([(4.0, 0), (a, 1 / radius), (2.0, 0), (2 * a, -1 / radius), (2.0, 0),
                          (a, 1 / radius), (4.0, 0)])
    s = np.r_[0, np.cumsum(np.linalg.norm(np.diff(ref, axis=0), axis=1))]
    sk = np.linspace(0, s[-1], n_seg + 1)
    knots = np.stack([np.interp(sk, s, ref[:, 0]), np.interp(sk, s, ref[:, 1])], 1)
    return ref, knots, s, sk


def mono_rows(n, r, tau, T):
    j = np.arange(n + 1)
    fac = np.array([math.perm(int(x), r) if x >= r else 0 for x in j], float)
    return fac * np.asarray(tau)[:, None] ** np.clip(j - r, 0, None) / np.asarray(T)[:, None] ** r


def cvxpy_build_and_solve(ref, knots, s_ref, S, settings, solver, qp):
    """Vectorised cvxpy formulation (monomial coefficients) of the same first-round QP."""
    import cvxpy as cp
    import scipy.sparse as sp

    n = settings.degree
    n1 = n + 1
    k = len(knots) - 1
    T = np.diff(S)
    c = cp.Variable((k * n1, 2))
    q = snap_cost_matrix(n)
    L = np.linalg.cholesky(q[4:, 4:]).T
    W = sp.block_diag([T[i] ** -3.5 * np.hstack([np.zeros((4, 4)), L]) for i in range(k)])
    cost = cp.sum_squares(W @ c)

    def sel(seg, tau, r):  # (m, k*n1) rows evaluating the r-th derivative w.r.t. u
        rows = mono_rows(n, r, tau, T[seg])
        m = len(seg)
        cols = seg[:, None] * n1 + np.arange(n1)
        return sp.csr_matrix((rows.ravel(), (np.repeat(np.arange(m), n1), cols.ravel())),
                             shape=(m, k * n1))

    cons = []
    ends = np.array([0, k - 1])
    et = np.array([0.0, 1.0])
    tan0 = np.array([[1.0, 0.0], [1.0, 0.0]])
    cons.append(sel(ends, et, 0) @ c == knots[[0, -1]])
    cons.append(sel(ends, et, 1) @ c == tan0)
    for r in (2, 3):
        cons.append(sel(ends, et, r) @ c == 0)
    left = np.arange(k - 1)
    for r in range(settings.continuity + 1):
        cons.append(sel(left, np.ones(k - 1), r) @ c == sel(left + 1, np.zeros(k - 1), r) @ c)
    seg, tau, s = qp.sample_segment, qp.sample_tau, qp.sample_s
    j = np.clip(np.searchsorted(s_ref, s, side="right") - 1, 0, len(s_ref) - 2)
    d = ref[j + 1] - ref[j]
    tan = d / np.linalg.norm(d, axis=1)[:, None]
    pos = ref[j] + ((s - s_ref[j]) / (s_ref[j + 1] - s_ref[j]))[:, None] * d
    nor = np.stack([-tan[:, 1], tan[:, 0]], 1)
    p0, p1, p2 = sel(seg, tau, 0) @ c, sel(seg, tau, 1) @ c, sel(seg, tau, 2) @ c
    hs = settings.corridor_half_size_m
    lat = cp.sum(cp.multiply(p0 - pos, nor), axis=1)
    lon = cp.sum(cp.multiply(p0 - pos, tan), axis=1)
    cons += [cp.abs(lat) <= hs, cp.abs(lon) <= hs]
    cons.append(cp.sum(cp.multiply(p1, tan), axis=1) >= settings.speed_floor)
    N = settings.polygon_sides
    ang = (2 * np.arange(N) + 1) * np.pi / N
    G = np.stack([np.cos(ang), np.sin(ang)], 1)  # (N, 2)
    h = settings.curvature_max * settings.speed_floor**2 * math.cos(math.pi / N)
    cons.append(p2 @ G.T <= h)
    prob = cp.Problem(cp.Minimize(1e3 * cost), cons)
    if solver == "OSQP":
        with warnings.catch_warnings():  # its status is printed instead
            warnings.simplefilter("ignore")
            prob.solve(solver=cp.OSQP, eps_abs=settings.eps_abs, eps_rel=settings.eps_rel,
                       max_iter=settings.max_iter, polishing=False, ignore_dpp=True)
    else:
        prob.solve(solver=cp.CLARABEL, ignore_dpp=True)
    return prob.status, prob.value / 1e3, prob.solver_stats.solve_time


def median_ms(xs):
    return 1e3 * statistics.median(xs)


def _call_kwargs(ref, sk, settings):
    """minimum_snap keywords as the planner calls it: the degree's constants built once and the
    knots' arc lengths passed (an older tree lacks both and projects the knots itself)."""
    kw = dict(start_tangent=[1.0, 0.0], end_tangent=[1.0, 0.0], reference=ref, settings=settings)
    params = inspect.signature(minimum_snap).parameters
    if "basis" in params:
        kw["basis"] = _minsnap.PolynomialBasis.of(settings.degree,
                                                  settings.check_points_per_segment)
    if "knot_arclength" in params:
        kw["knot_arclength"] = sk
    return kw


def _worker(segments: int, repeats: int) -> dict:
    ref, knots, _, sk = instance(segments)
    kw = _call_kwargs(ref, sk, MinSnapSettings(curvature_max=0.15))
    minimum_snap(knots, **kw)
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        res = minimum_snap(knots, **kw)
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - t)
    return {"wall": wall, "cpu": cpu, "objective": res.objective, "status": res.status,
            "iterations": res.iterations}


def _old_tree(ref: str, dest: str) -> Path:
    blob = subprocess.run(["git", "-C", str(ROOT), "archive", ref, "tractor_gym", "configs"],
                          check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        tar.extractall(dest, filter="data")
    return Path(dest)


def _run(tree: Path, segments: int, repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), BENCH_MINSNAP_TREE="1")
    with tempfile.NamedTemporaryFile("r", suffix=".json") as fh:
        subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", fh.name,
                        "--segments", str(segments), "--repeats", str(repeats)], check=True,
                       env=env, cwd=tempfile.gettempdir())
        return json.load(open(fh.name))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--segments", type=int, default=20)
    ap.add_argument("--ref", default=None, help="older commit (default: merge base with main)")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved old / new rounds")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        Path(args.worker).write_text(json.dumps(_worker(args.segments, args.repeats)))
        return
    ref, knots, s_ref, S = instance(args.segments)
    settings = MinSnapSettings(curvature_max=0.15)
    kw = _call_kwargs(ref, S, settings)
    old_ref = args.ref or subprocess.run(["git", "-C", str(ROOT), "merge-base", "HEAD", "main"],
                                         check=True, capture_output=True,
                                         text=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        old_tree = _old_tree(old_ref, tmp)
        side = {"old": [], "new": []}
        for rnd in range(args.rounds):
            for name in (("old", "new") if rnd % 2 == 0 else ("new", "old")):
                side[name].append(_run(old_tree if name == "old" else ROOT, args.segments,
                                       args.repeats))
    best = {k: min(v, key=lambda r: statistics.median(r["cpu"])) for k, v in side.items()}

    res = minimum_snap(knots, **kw)  # warm-up (imports, caches)
    wall, solve, cpu_ours = [], [], []
    for _ in range(args.repeats):
        t, c = time.perf_counter(), time.process_time()
        res = minimum_snap(knots, **kw)
        cpu_ours.append(time.process_time() - c)
        wall.append(time.perf_counter() - t)
        solve.append(res.solve_time_ms / 1e3)
    print(f"instance: {args.segments} segments, {res.n_variables} variables, "
          f"{res.n_constraints} rows, {res.n_samples} samples, status {res.status!r}, "
          f"refinements {res.refinements}, iterations {res.iterations}")
    print(f"  max curvature {res.max_curvature:.5f} (K_max 0.15), "
          f"corridor violation {res.max_corridor_violation_m:.2e} m")

    # warm re-solve after update() on the first-round QP
    qp = build_qp(knots, **kw)
    opts = dict(eps_abs=settings.eps_abs, eps_rel=settings.eps_rel, max_iter=settings.max_iter,
                polishing=False, warm_starting=True, verbose=False, scaling=settings.osqp_scaling,
                rho=settings.osqp_rho, alpha=settings.osqp_alpha)
    m = len(qp.sample_segment)
    lat_rows = qp.n_eq + np.arange(m) * qp.rows_per_sample  # first row of a sample: lateral
    l2, u2 = qp.l.copy(), qp.u.copy()
    l2[lat_rows] += 0.01  # corridor 1 cm narrower on both sides
    u2[lat_rows] -= 0.01
    warm_same, warm_tight, warm_status = [], [], set()
    for _ in range(args.repeats):
        for lo, hi, out in ((qp.l, qp.u, warm_same), (l2, u2, warm_tight)):
            solver = osqp.OSQP(algebra="builtin")
            solver.setup(qp.P, np.zeros(qp.P.shape[0]), qp.A, qp.l, qp.u, **opts)
            solver.solve(raise_error=False)
            t = time.perf_counter()
            solver.update(l=lo, u=hi)
            r2 = solver.solve(raise_error=False)
            out.append(time.perf_counter() - t)
            warm_status.add(r2.info.status)

    rows = [
        ("(a) ours build+solve", median_ms(wall)),
        ("(a') same, this tree, CPU (best round)", median_ms(best["new"]["cpu"])),
        (f"(a') same, {old_ref[:10]}, CPU (best round)", median_ms(best["old"]["cpu"])),
        ("(b) ours OSQP solve only", median_ms(solve)),
        ("(c) ours warm re-solve, update() same bounds", median_ms(warm_same)),
        ("(c') ours warm re-solve, corridor 1 cm narrower", median_ms(warm_tight)),
    ]
    print(f"  warm re-solve statuses: {sorted(warm_status)}")
    try:
        import cvxpy  # noqa: F401
    except ImportError:
        print("cvxpy not installed: skipping the comparison")
        cvx = {}
    else:
        cvx = {}
        for solver_name in ("OSQP", "CLARABEL"):
            tot, slv, vals, stats, cpu = [], [], [], set(), []
            for _ in range(max(3, args.repeats // 3)):
                t, c = time.perf_counter(), time.process_time()
                status, value, st = cvxpy_build_and_solve(ref, knots, s_ref, S, settings,
                                                          solver_name, qp)
                cpu.append(time.process_time() - c)
                tot.append(time.perf_counter() - t)
                slv.append(st)
                vals.append(value)
                stats.add(status)
            cvx[solver_name] = (median_ms(tot), median_ms(slv), statistics.median(vals), stats,
                                median_ms(cpu))
            rows.append((f"(d) cvxpy[{solver_name}] build+solve", cvx[solver_name][0]))
            rows.append((f"(e) cvxpy[{solver_name}] solver only", cvx[solver_name][1]))

    print(f"\n{'measure':44s} {'median ms':>10s}")
    for name, ms in rows:
        print(f"{name:44s} {ms:10.2f}")
    ours_total = rows[0][1]
    ours_solve = rows[3][1]
    o, nw = best["old"], best["new"]
    print(f"\nold {old_ref[:10]} / this tree, minimum_snap CPU: "
          f"{statistics.median(o['cpu']) / statistics.median(nw['cpu']):.2f}x "
          f"(iterations {o['iterations']} / {nw['iterations']}, objective {o['objective']:.8g} / "
          f"{nw['objective']:.8g}, status {o['status']!r} / {nw['status']!r})")
    ours_cpu = median_ms(cpu_ours)
    for name, (tot, slv, val, stats, cpu_ms) in cvx.items():
        print(f"\ncvxpy[{name}] status {sorted(stats)}: objective {val:.8g} vs ours "
              f"{res.objective:.8g} (relative difference {res.objective / val - 1:+.2e})")
        print(f"  ratio cvxpy/ours, build+solve: {tot / ours_total:.1f}x wall, "
              f"{cpu_ms / ours_cpu:.1f}x CPU ({cpu_ms:.2f} / {ours_cpu:.2f} ms); "
              f"solver only: {slv / ours_solve:.1f}x")
    print("\ntargets (reported, not asserted): solve <= 5 ms median; build+solve >= 10x faster "
          "than cvxpy end to end")


if __name__ == "__main__":
    main()

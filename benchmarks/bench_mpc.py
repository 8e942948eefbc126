"""Model-based trackers against best-constant, side by side: tracking and per-step compute time.

Run: ``PYTHONPATH=. python benchmarks/bench_mpc.py [--agents best-constant,pp-dc,mpc,mpc-truth]
[--split val] [--indices 0:40] [--conditions realistic|field] [--jobs 2]``

``--conditions realistic``: the env's ``realistic`` preset for every scenario. ``field``: each
scenario's :func:`tractor_gym.conditions.draw_conditions` laid over it (actuator, slip and RTK
through the env's ``realism`` config; the nominal working speed through the scenario's ``speed``,
passed as a user scenario whose noise stream is seeded with the scenario index). The privileged
``mpc-truth`` gets the full info (``true_*``) and, with ``field``, ``true_conditions``.

Columns: detour-window lateral RMSE IQM (cm), collisions, successes, ratio of the IQM to the
first agent's, and the agent's ``act`` time per control step (mean and p99, ms): wall-clock
(``perf_counter``) and the thread's CPU time (``thread_time``; on a shared machine the wall clock
also counts the time the process waits for a core), measured in the same processes. The MPC's
targets: mean <= 0.7 ms, p99 <= 3 ms.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing as mp
import time

import numpy as np

from baselines.agents.base import strip_info
from baselines.agents.registry import make_agent
from baselines.evaluation.episodes import effective_config, make_env
from baselines.evaluation.stats import iqm
from tractor_gym.conditions import draw_conditions

_ENVS: dict = {}


def _make(label: str, params: dict) -> object:
    name = label.split("@")[0]
    over = params.get(label) or {}
    if over:
        from baselines.agents.model_based import make_model_based

        return make_model_based(name, **over)
    return make_agent(name)


def _episode(task: tuple[str, str, int, str, dict]) -> dict:
    label, split, index, conditions, params = task
    agent = _make(label, params)
    cfg = effective_config(agent, split, "df2204", "realistic")
    key = repr(sorted(cfg.items()))
    env = _ENVS.get(key) or _ENVS.setdefault(key, make_env(cfg))
    priv = bool(getattr(agent, "privileged", False))
    extra = {}
    if conditions == "field":
        c = draw_conditions(split, index)
        # every field reset passes a realism mapping with the same keys (the env merges mappings)
        realism = {"base": "realistic", **c.realism_overrides()}
        env.reset(seed=index, options={"config": {"realism": realism}})
        scen = dataclasses.replace(env.unwrapped.scenario, speed=c.nominal_speed_mps)
        obs, info = env.reset(
            seed=index, options={"scenario": scen, "config": {"realism": realism}}
        )
        extra = {"true_conditions": c.to_dict()}
    else:
        obs, info = env.reset(seed=index)
    see = (lambda i: {**i, **extra}) if priv else strip_info
    info = {**info, **env.unwrapped.rich_info()}  # the rich objects an evaluator adds at reset
    agent.reset(see(info))
    times, cpu = [], []
    while True:
        t0, c0 = time.perf_counter(), time.thread_time()
        action = agent.act(obs, see(info))
        times.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
        obs, _, term, trunc, info = env.step(action)
        if term or trunc:
            break
    m = info["episode_metrics"]
    return {
        "agent": label,
        "index": index,
        "detour_rmse_cm": m["detour_lateral_rmse_cm"],
        "collision": bool(m["collision"]),
        "success": bool(m["success"]),
        "termination": m["termination"],
        "times_ms": (np.array(times) * 1e3).tolist(),
        "cpu_ms": (np.array(cpu) * 1e3).tolist(),
        "model_changes": int(getattr(agent, "model_changes", 0)),
        "solver_failures": int(getattr(agent, "solver_failures", 0)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", default="best-constant,pp-dc,mpc,mpc-truth")
    ap.add_argument("--split", default="val")
    ap.add_argument("--indices", default="0:40")
    ap.add_argument("--conditions", choices=("realistic", "field"), default="realistic")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument(
        "--params",
        default="{}",
        help='JSON overrides per agent label, e.g. \'{"mpc@soft": {"r_du": 8000}}\' (a label '
        "is a model-based agent's name, optionally with @tag)",
    )
    args = ap.parse_args()
    params = json.loads(args.params)
    lo, hi = (int(v) for v in args.indices.split(":"))
    names = [a.strip() for a in args.agents.split(",") if a.strip()]
    tasks = [(n, args.split, i, args.conditions, params) for i in range(lo, hi) for n in names]
    t0 = time.perf_counter()
    if args.jobs > 1:
        with mp.get_context("forkserver").Pool(args.jobs) as pool:
            rows = pool.map(_episode, tasks, chunksize=1)
    else:
        rows = [_episode(t) for t in tasks]
    wall = time.perf_counter() - t0
    print(
        f"split {args.split} {lo}:{hi}, conditions {args.conditions}, {len(tasks)} episodes, "
        f"{wall:.0f} s with --jobs {args.jobs}"
    )
    print(
        f"{'agent':<22}{'IQM cm':>8}{'x first':>9}{'coll':>6}{'succ':>6}"
        f"{'ms mean':>9}{'ms p99':>8}{'cpu mean':>9}{'cpu p99':>8}{'fails':>7}{'re-id':>7}"
    )
    first = None
    for n in names:
        rs = [r for r in rows if r["agent"] == n]
        q = iqm([r["detour_rmse_cm"] for r in rs])
        first = q if first is None else first
        ms = np.concatenate([r["times_ms"] for r in rs])
        cpu = np.concatenate([r["cpu_ms"] for r in rs])
        print(
            f"{n:<22}{q:>8.3f}{q / first:>9.3f}{sum(r['collision'] for r in rs):>6d}"
            f"{sum(r['success'] for r in rs):>6d}{ms.mean():>9.3f}{np.percentile(ms, 99):>8.3f}"
            f"{cpu.mean():>9.3f}{np.percentile(cpu, 99):>8.3f}"
            f"{sum(r['solver_failures'] for r in rs):>7d}{sum(r['model_changes'] for r in rs):>7d}"
        )
        bad = [(r["index"], r["termination"]) for r in rs if r["termination"] != "success"]
        if bad:
            print(f"{'':<22}not successful: {bad}")


if __name__ == "__main__":
    main()

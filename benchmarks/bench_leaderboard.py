"""Time the leaderboard of the five classical agents with --jobs 1 and --jobs 2, side by side.

    python benchmarks/bench_leaderboard.py               # 20 test scenarios
    python benchmarks/bench_leaderboard.py --episodes 200 --jobs 2

Prints the wall time of each run (episodes, summary statistics and plots included), the
episodes per second, the speed-up of 2 jobs over 1, and the time extrapolated to all 200 test
scenarios. Target: the five classical agents on all 200 test scenarios in <= 3 minutes on 2
cores. Timings on a shared machine are noisy: compare the ratios measured in one call.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
import tempfile
import time

CLASSICAL = ["paper", "best-constant", "adaptive-pp", "rpp", "stanley"]


def bench(episodes: int, jobs: int, plots: bool = True) -> tuple[float, int]:
    from baselines.evaluation.leaderboard import run_leaderboard

    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            s = run_leaderboard(
                CLASSICAL,
                split="test",
                episodes=episodes,
                out=out,
                jobs=jobs,
                plots=plots,
                progress=False,
                quiet=True,
            )
        wall = time.perf_counter() - t0
    n = sum(a["n_episodes"] for a in s["agents"].values())
    return wall, n


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--jobs", default="1,2", help="comma list of job counts (default 1,2)")
    p.add_argument("--no-plots", action="store_true")
    a = p.parse_args(argv)
    jobs = [int(j) for j in a.jobs.split(",")]
    print(
        f"five classical agents x {a.episodes} test scenarios; {os.cpu_count()} CPUs; "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    times: dict[int, float] = {}
    for j in jobs:
        wall, n = bench(a.episodes, j, plots=not a.no_plots)
        times[j] = wall
        per200 = wall * 200 / a.episodes
        print(
            f"--jobs {j}: {wall:7.1f} s for {n} episodes ({n / wall:5.1f} episodes/s); "
            f"extrapolated to 200 scenarios: {per200:6.1f} s "
            f"({'meets' if per200 <= 180 else 'misses'} the 180 s target)"
        )
    if 1 in times and 2 in times:
        print(f"speed-up of --jobs 2 over --jobs 1: {times[1] / times[2]:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())

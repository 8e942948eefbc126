"""Learning curves and seed summaries of training runs (floor 8): ``learning_curve.csv`` /
``.png`` from the monitor files and ``evaluations.npz``, ``seeds_summary.json``.

Imports: ``tractor_gym``; ``matplotlib`` inside :func:`write_learning_curve` (optional).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tractor_gym.utils import atomic_write_bytes, atomic_write_text

__all__ = ["paired_spread", "summarize_seeds", "write_learning_curve"]


def write_learning_curve(out: Path) -> None:
    """learning_curve.csv and .png from the monitor files and evaluations.npz."""
    rows: list[tuple[int, str, float, float]] = []
    mon = out / "monitor"
    # Training episodes (Monitor CSVs: r, l, t per episode and env; order by wall time t)
    # (curriculum stages write theirs to monitor/from<timesteps>/: ordered by stage, then time)
    episodes: list[tuple[int, float, float, float]] = []
    if mon.is_dir():
        for f in sorted(mon.rglob("*.monitor.csv")):
            stage = f.parent.name
            order = int(stage[4:]) if stage.startswith("from") and stage[4:].isdigit() else 0
            with f.open() as fh:
                fh.readline()  # JSON header
                for r in csv.DictReader(fh):
                    episodes.append((order, float(r["t"]), float(r["r"]), float(r["l"])))
    episodes.sort()
    steps = np.cumsum([e[3] for e in episodes]) if episodes else np.array([])
    for (_, _, r, _), st in zip(episodes, steps, strict=True):
        rows.append((int(st), "train_episode_reward", r, float("nan")))
    ev = out / "evaluations.npz"
    if ev.exists():
        d = np.load(ev)
        succ = d["successes"] if "successes" in d.files else None
        for i, t in enumerate(d["timesteps"]):
            res = np.asarray(d["results"][i], float)
            rows.append((int(t), "eval_mean_reward", float(res.mean()), float(res.std())))
            if succ is not None:
                rows.append((int(t), "eval_success_rate", float(np.mean(succ[i])), float("nan")))
    rows.sort(key=lambda r: (r[0], r[1]))
    lines = ["timesteps,series,value,std"] + [f"{a},{b},{c:.6g},{d:.6g}" for a, b, c, d in rows]
    atomic_write_text(out / "learning_curve.csv", "\n".join(lines) + "\n")
    try:  # optional heavy dependency (the render / dev extras)
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(7, 4))
    tr = [(a, c) for a, b, c, _ in rows if b == "train_episode_reward"]
    if tr:
        x, y = np.array(tr).T
        k = max(1, len(y) // 50)
        ys = np.convolve(y, np.ones(k) / k, mode="valid")
        ax.plot(x[k - 1 :], ys, color="0.6", label=f"train episode reward (mean of {k})")
    evr = [(a, c, d) for a, b, c, d in rows if b == "eval_mean_reward"]
    if evr:
        x, y, s = np.array(evr).T
        ax.errorbar(x, y, yerr=s, fmt="o-", color="C0", label="val evaluation (mean +- sd)")
    ax.set_xlabel("timesteps")
    ax.set_ylabel("episode reward")
    ax.set_title(f"PPO learning curve: {out}")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="lower right")
    sr = [(a, c) for a, b, c, _ in rows if b == "eval_success_rate"]
    if sr:
        ax2 = ax.twinx()
        x, y = np.array(sr).T
        ax2.plot(x, y, "s--", color="C2", label="val success rate")
        ax2.set_ylim(-0.02, 1.02)
        ax2.set_ylabel("val success rate", color="C2")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, dpi=110, format="png")
    plt.close(fig)
    atomic_write_bytes(out / "learning_curve.png", buf.getvalue())


def summarize_seeds(root: Path, seeds: Sequence[int]) -> dict[str, Any]:
    """A summary across seed runs (final val evaluation, timesteps, wall time)."""
    per_seed = {}
    for s in seeds:
        d = root / f"seed{s}"
        info: dict[str, Any] = {}
        if (d / "train_stats.json").exists():
            info.update(json.loads((d / "train_stats.json").read_text()))
        if (d / "evaluations.npz").exists():
            ev = np.load(d / "evaluations.npz")
            means = [float(np.mean(r)) for r in ev["results"]]
            info["best_val_reward"] = max(means)
            info["last_val_reward"] = means[-1]
            if "successes" in ev.files:
                info["best_val_success"] = float(max(np.mean(x) for x in ev["successes"]))
        per_seed[f"seed{s}"] = info
    vals = [v["best_val_reward"] for v in per_seed.values() if "best_val_reward" in v]
    summary = {
        "seeds": list(seeds),
        "runs": per_seed,
        "best_val_reward_mean": float(np.mean(vals)) if vals else None,
        "best_val_reward_sd": float(np.std(vals, ddof=1)) if len(vals) > 1 else None,
    }
    atomic_write_text(root / "seeds_summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def paired_spread(run: Path, blocks: int = 4) -> list[dict[str, Any]]:
    """The spread across scenarios of a paired run's training returns (``interface.
    paired_baseline``; its monitor rows hold ``train_return`` = R - R_base and ``base_return``),
    before pairing (their sum, the unpaired return of the same episode) and after, in ``blocks``
    consecutive blocks of episodes (training order) and over all: per block the episode range,
    the std and mean of both and the ratio of the stds."""
    path = Path(run) / "monitor" / "batched.monitor.csv"
    if not path.is_file():
        raise ValueError(f"{run}: no monitor/batched.monitor.csv (a batched paired run writes one)")
    with path.open() as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    if not rows or "train_return" not in rows[0]:
        raise ValueError(f"{path}: no train_return column (not a paired_baseline run, or no episode yet)")
    after = np.array([float(r["train_return"]) for r in rows])
    before = after + np.array([float(r["base_return"]) for r in rows])
    n = len(after)
    cuts = [(n * i // blocks, n * (i + 1) // blocks) for i in range(blocks)] + [(0, n)]
    out = []
    for a, b in cuts:
        if b - a < 2:
            continue
        sb, sa = float(before[a:b].std()), float(after[a:b].std())
        out.append({"episodes": [a, b], "std_before": round(sb, 3), "mean_before": round(float(before[a:b].mean()), 3),
                    "std_after": round(sa, 3), "mean_after": round(float(after[a:b].mean()), 4),
                    "ratio": round(sb / sa, 2) if sa > 0 else None})
    return out

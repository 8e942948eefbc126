"""Leaderboard plots: the lateral-error performance profile, the per-stratum bars and the
trajectory gallery (matplotlib, Agg; each PNG written atomically) (floor 6)."""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines import stats
from baselines.records import STRATA_KEYS, episode_collision, episode_values
from tractor_gym.utils import atomic_write_bytes

__all__ = ["plot_gallery", "plot_profile", "plot_strata"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".") or "png", dpi=110)
    atomic_write_bytes(path, buf.getvalue())


def plot_profile(
    records: Sequence[Mapping], order: Sequence[str], path: Path, seed: int = 0
) -> None:
    """Performance profile: fraction of episodes with max |e| below each threshold (with a
    95 % bootstrap band)."""
    plt = _plt()
    vals = {
        n: np.array([episode_values(r)["lateral_max_cm"] for r in records if r["agent"] == n])
        for n in order
    }
    allv = np.concatenate([v[np.isfinite(v)] for v in vals.values()] or [np.zeros(1)])
    top = float(np.quantile(allv, 0.99)) * 1.15 if allv.size else 1.0
    thr = np.linspace(0.0, max(top, 1.0), 200)
    rng = np.random.default_rng(seed)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for n in order:
        v = vals[n]
        ax.plot(thr, stats.performance_profile(v, thr), label=n)
        if v.size > 1:
            idx = rng.integers(0, v.size, size=(200, v.size))
            prof = np.array([stats.performance_profile(v[i], thr) for i in idx])
            lo, hi = np.quantile(prof, [0.025, 0.975], axis=0)
            ax.fill_between(thr, lo, hi, alpha=0.15)
    ax.set_xlabel("threshold on the episode's max |lateral error| (cm)")
    ax.set_ylabel("fraction of episodes below")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Lateral-error performance profile (95 % bootstrap bands)")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_strata(summary: Mapping[str, Any], path: Path) -> None:
    """Detour-window lateral RMSE IQM by stratum: grouped bars with 95 % CI whiskers."""
    plt = _plt()
    order = summary["order"]
    fig, axes = plt.subplots(1, len(STRATA_KEYS), figsize=(4.0 * len(STRATA_KEYS), 4.0))
    width = 0.8 / max(len(order), 1)
    for ax, key in zip(np.atleast_1d(axes), STRATA_KEYS):
        vals: list[str] = []
        for n in order:
            for v in summary["agents"][n]["per_stratum"].get(key, {}):
                if v not in vals:
                    vals.append(v)
        x = np.arange(len(vals))
        for j, n in enumerate(order):
            ps = summary["agents"][n]["per_stratum"].get(key, {})
            h, lo, hi = [], [], []
            for v in vals:
                d = (ps.get(v) or {}).get("detour_lateral_rmse_cm") or {}
                c = d.get("iqm")
                ci = d.get("ci95") or [None, None]
                h.append(np.nan if c is None else c)
                lo.append(0.0 if c is None or ci[0] is None else c - ci[0])
                hi.append(0.0 if c is None or ci[1] is None else ci[1] - c)
            ax.bar(
                x + (j - (len(order) - 1) / 2) * width, h, width, yerr=[lo, hi], capsize=2, label=n
            )
        ax.set_xticks(x, vals, rotation=30)
        ax.set_title(key)
        ax.grid(axis="y", alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("detour lateral RMSE IQM (cm)")
    np.atleast_1d(axes)[-1].legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_gallery(records: Sequence[Mapping], order: Sequence[str], path: Path) -> bool:
    """Every agent's true trajectory over the reference and obstacles, in the track frame."""
    recs = [r for r in records if r.get("trajectory") and r.get("scene")]
    indices = sorted({int(r["index"]) for r in recs})
    if not indices:
        return False
    plt = _plt()
    ncol = min(2, len(indices))
    nrow = math.ceil(len(indices) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(7.5 * ncol, 3.2 * nrow), squeeze=False)
    colors = {n: f"C{i % 10}" for i, n in enumerate(order)}
    for ax, idx in zip(axes.ravel(), indices):
        group = [r for r in recs if int(r["index"]) == idx]
        scene = group[0]["scene"]
        track = np.asarray(scene["track"], float)
        o = track[0]
        d = track[-1] - track[0]
        h = math.atan2(d[1], d[0])
        c, s = math.cos(h), math.sin(h)

        def frame(x, y, o=o, c=c, s=s):
            x, y = np.asarray(x, float) - o[0], np.asarray(y, float) - o[1]
            return c * x + s * y, -s * x + c * y

        xs: list[float] = []
        ys: list[float] = []
        for poly in scene.get("obstacles", []):
            p = np.asarray(poly, float)
            u, v = frame(p[:, 0], p[:, 1])
            ax.fill(u, v, color="0.45", alpha=0.8, lw=0)
            xs += [float(u.min()), float(u.max())]
            ys += [float(v.min()), float(v.max())]
        if scene.get("boundary"):
            b = np.asarray(scene["boundary"], float)
            u, v = frame(np.append(b[:, 0], b[0, 0]), np.append(b[:, 1], b[0, 1]))
            ax.plot(u, v, color="brown", lw=1)
        u, v = frame(track[:, 0], track[:, 1])
        ax.plot(u, v, color="0.7", lw=0.8, ls=":")
        ref = scene.get("reference")
        if ref:
            u, v = frame(ref["x"], ref["y"])
            ax.plot(u, v, color="k", lw=1.2, ls="--", label="reference")
            off = np.abs(v) > 0.05
            if off.any():
                xs += [float(u[off].min()), float(u[off].max())]
                ys += [float(v.min()), float(v.max())]
        for r in sorted(
            group, key=lambda r: order.index(r["agent"]) if r["agent"] in order else 99
        ):
            if r.get("member") not in ("", None) and r["member"] != _first_member(
                group, r["agent"]
            ):
                continue
            t = r["trajectory"]
            u, v = frame(t["x"], t["y"])
            m = r.get("metrics") or {}
            tag = " (collision)" if episode_collision(m) else ""
            ax.plot(u, v, lw=1.0, color=colors.get(r["agent"], "C9"), label=f"{r['agent']}{tag}")
        if xs:  # the detour and the obstacles, at equal scale
            ax.set_xlim(min(xs) - 8.0, max(xs) + 8.0)
            ax.set_ylim(min(ys) - 2.0, max(ys) + 2.0)
        ax.set_aspect("equal", adjustable="box")
        st = group[0].get("strata") or {}
        ax.set_title(
            f"{group[0]['scenario_id']}: {st.get('placement')}, {st.get('size')}, "
            f"{st.get('n_obstacles')} obst., {st.get('difficulty')}",
            fontsize=9,
        )
        ax.set_xlabel("along track (m)")
        ax.set_ylabel("lateral (m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="best")
    for ax in axes.ravel()[len(indices) :]:
        ax.axis("off")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return True


def _first_member(group: Sequence[Mapping], agent: str) -> str:
    ms = sorted(
        {r.get("member", "") for r in group if r["agent"] == agent}, key=lambda m: (len(m), m)
    )
    return ms[0] if ms else ""

"""Leaderboard plots: the lateral-error performance profile, the per-stratum bars and the
trajectory gallery (matplotlib, Agg; each PNG written atomically) (floor 7).

Readable when agents differ by an order of magnitude: the profile's threshold axis is
logarithmic, the stratum bars clip an outlier agent (its bars are cut at the axis top and
labelled with their value), the gallery adds a panel of each trajectory's deviation from the
reference in cm; every agent keeps one colour and line style in all three figures, and legends
sit outside the axes."""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.evaluation import stats
from baselines.evaluation.records import STRATA_KEYS, episode_collision, episode_values
from tractor_gym.utils import atomic_write_bytes

__all__ = [
    "agent_styles", "clip_limit", "plot_chain_rule", "plot_gallery", "plot_profile", "plot_strata"]

#: line styles cycled with the colours, so agents that overlap stay distinguishable
_LINESTYLES: tuple[Any, ...] = ("-", "--", "-.", ":", (0, (5, 1.5)), (0, (3, 1, 1, 1, 1, 1)))
#: an agent whose largest value exceeds this multiple of the median agent's is clipped
OUTLIER_RATIO = 3.0
#: tick marks of the gallery's deviation panels (cm, symlog)
_DEV_TICKS = (-300, -100, -30, -10, -3, 0, 3, 10, 30, 100, 300)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".") or "png", dpi=110, bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())


def agent_styles(order: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Agent name -> matplotlib line keywords (colour, linestyle), stable in the rank order."""
    return {
        n: {"color": f"C{i % 10}", "ls": _LINESTYLES[i % len(_LINESTYLES)]}
        for i, n in enumerate(order)
    }


def clip_limit(per_agent_max: Mapping[str, float], ratio: float = OUTLIER_RATIO) -> float | None:
    """The axis top that keeps the ordinary agents readable, or None when no agent is an
    outlier: agents above ``ratio`` x the median of the agents' maxima are clipped; the limit is
    1.3 x the largest of the rest."""
    vals = {n: v for n, v in per_agent_max.items() if math.isfinite(v)}
    if len(vals) < 2:
        return None
    med = float(np.median(list(vals.values())))
    if med <= 0:
        return None
    rest = [v for v in vals.values() if v <= ratio * med]
    if len(rest) == len(vals) or not rest:
        return None
    return 1.3 * max(rest)


def plot_profile(
    records: Sequence[Mapping], order: Sequence[str], path: Path, seed: int = 0
) -> None:
    """Performance profile: fraction of episodes with max |e| below each threshold (with a
    95 % bootstrap band), on a logarithmic threshold axis."""
    plt = _plt()
    vals = {
        n: np.array([episode_values(r)["lateral_max_cm"] for r in records if r["agent"] == n])
        for n in order
    }
    allv = np.concatenate([v[np.isfinite(v)] for v in vals.values()] or [np.zeros(0)])
    allv = allv[allv > 0]
    if allv.size:
        lo_t = max(float(allv.min()) / 1.3, 1e-3)
        hi_t = max(float(allv.max()) * 1.15, lo_t * 10.0)
    else:
        lo_t, hi_t = 0.1, 100.0
    thr = np.geomspace(lo_t, hi_t, 300)
    rng = np.random.default_rng(seed)
    styles = agent_styles(order)
    fig, ax = plt.subplots(figsize=(8.5, 4.2))
    for n in order:
        v = vals[n]
        ax.plot(thr, stats.performance_profile(v, thr), lw=1.6, label=n, **styles[n])
        if v.size > 1:
            idx = rng.integers(0, v.size, size=(200, v.size))
            prof = np.array([stats.performance_profile(v[i], thr) for i in idx])
            lo, hi = np.quantile(prof, [0.025, 0.975], axis=0)
            ax.fill_between(thr, lo, hi, color=styles[n]["color"], alpha=0.12, lw=0)
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda x, _p: f"{x:g}"))
    ax.set_xlabel("threshold on the episode's max |lateral error| (cm, log scale)")
    ax.set_ylabel("fraction of episodes below")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, title="agent (rank order)")
    ax.set_title("Lateral-error performance profile (95 % bootstrap bands)")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def _stratum_values(summary: Mapping[str, Any], key: str) -> list[str]:
    vals: list[str] = []
    for n in summary["order"]:
        for v in summary["agents"][n]["per_stratum"].get(key, {}):
            if v not in vals:
                vals.append(v)
    return vals


def _stratum_bar(
    summary: Mapping[str, Any], agent: str, key: str, vals: Sequence[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(IQM, CI low, CI high) of the detour RMSE per stratum value (NaN where missing)."""
    ps = summary["agents"][agent]["per_stratum"].get(key, {})
    c, lo, hi = [], [], []
    for v in vals:
        d = (ps.get(v) or {}).get("detour_lateral_rmse_cm") or {}
        ci = d.get("ci95") or [None, None]
        c.append(math.nan if d.get("iqm") is None else float(d["iqm"]))
        lo.append(math.nan if ci[0] is None else float(ci[0]))
        hi.append(math.nan if ci[1] is None else float(ci[1]))
    return np.array(c), np.array(lo), np.array(hi)


def plot_strata(summary: Mapping[str, Any], path: Path) -> None:
    """Detour-window lateral RMSE IQM by stratum: grouped bars with 95 % CI whiskers, one panel
    per stratum key; an outlier agent's bars are clipped at the axis top and labelled."""
    plt = _plt()
    order = list(summary["order"])
    styles = agent_styles(order)
    bars = {
        key: {n: _stratum_bar(summary, n, key, _stratum_values(summary, key)) for n in order}
        for key in STRATA_KEYS
    }
    peak = {
        n: float(np.nanmax([np.nanmax(np.r_[b[n][0], b[n][2], -np.inf]) for b in bars.values()]))
        for n in order
    }
    top = clip_limit(peak)
    clipped = [n for n in order if top is not None and peak[n] > top]
    ncol = 3
    nrow = math.ceil((len(STRATA_KEYS) + 1) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 3.6 * nrow), squeeze=False)
    flat = axes.ravel()
    width = 0.8 / max(len(order), 1)
    for ax, key in zip(flat, STRATA_KEYS):
        vals = _stratum_values(summary, key)
        x = np.arange(len(vals))
        for j, n in enumerate(order):
            c, lo, hi = bars[key][n]
            xs = x + (j - (len(order) - 1) / 2) * width
            shown = c if top is None else np.minimum(c, top)
            err = np.vstack([np.nan_to_num(c - lo), np.nan_to_num(hi - c)])
            if top is not None:  # whiskers of clipped bars are meaningless: drop them
                err[:, c > top] = 0.0
                err[1] = np.minimum(err[1], np.maximum(top - c, 0.0))
            cont = ax.bar(xs, shown, width, yerr=err, capsize=2, color=styles[n]["color"],
                          error_kw={"lw": 0.8}, label=n)
            if top is not None:
                for patch, xi, ci in zip(cont.patches, xs, c):
                    if math.isfinite(ci) and ci > top:  # cut: hatched, value written inside
                        patch.set_hatch("//")
                        patch.set_edgecolor("white")
                        ax.annotate(f"{ci:.0f}", (xi, top), xytext=(0, 1.5),
                                    textcoords="offset points", ha="center", va="bottom",
                                    fontsize=7, annotation_clip=False)
        ax.set_xticks(x, vals, rotation=20)
        ax.set_title(key, pad=12)
        ax.grid(axis="y", alpha=0.3)
        if top is not None:
            ax.set_ylim(0, top)
    for ax in axes[:, 0]:
        ax.set_ylabel("detour lateral RMSE IQM (cm)")
    for ax in flat[len(STRATA_KEYS):]:
        ax.axis("off")
    handles, labels = flat[0].get_legend_handles_labels()
    note = ""
    if clipped:
        note = (f"\nhatched bars ({', '.join(clipped)}) are cut\nat {top:.1f} cm; "
                "the number above\nis the value (cm)")
    flat[len(STRATA_KEYS)].legend(handles, labels, loc="center", fontsize=9,
                                  title="agent (rank order)" + note, title_fontsize=8)
    fig.suptitle("Detour-window lateral RMSE IQM by stratum (95 % CI whiskers)")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def _frame(track: np.ndarray):
    """Track frame: origin at the first track point, x along the start-end chord."""
    o = track[0]
    d = track[-1] - track[0]
    h = math.atan2(d[1], d[0])
    c, s = math.cos(h), math.sin(h)

    def frame(x, y):
        x, y = np.asarray(x, float) - o[0], np.asarray(y, float) - o[1]
        return c * x + s * y, -s * x + c * y

    return frame


def _equal_limits(
    ax: Any, fig: Any, xlim: tuple[float, float], ylim: tuple[float, float]
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Limits that contain ``xlim`` x ``ylim`` at 1 m = 1 m in the axes' box (the box stays the
    size the grid gave it, so the panel beneath keeps the same width)."""
    pos = ax.get_position()
    ratio = (pos.height * fig.get_figheight()) / max(pos.width * fig.get_figwidth(), 1e-9)
    (x0, x1), (y0, y1) = xlim, ylim
    w, h = x1 - x0, y1 - y0
    if h < w * ratio:
        h = w * ratio
    else:
        w = h / ratio
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    return (cx - w / 2, cx + w / 2), (cy - h / 2, cy + h / 2)


def _signed_offset(u: np.ndarray, v: np.ndarray, ru: np.ndarray, rv: np.ndarray) -> np.ndarray:
    """Signed distance (left +) of each point (u, v) to the polyline (ru, rv)."""
    p = np.stack([u, v], axis=1)
    a = np.stack([ru[:-1], rv[:-1]], axis=1)
    seg = np.stack([np.diff(ru), np.diff(rv)], axis=1)
    ll = np.maximum((seg**2).sum(axis=1), 1e-12)
    out = np.empty(len(p))
    for k in range(0, len(p), 512):  # bounded memory for long trajectories
        q = p[k : k + 512, None, :] - a[None]
        t = np.clip((q * seg[None]).sum(axis=2) / ll[None], 0.0, 1.0)
        d = q - t[..., None] * seg[None]
        dist = np.hypot(d[..., 0], d[..., 1])
        j = dist.argmin(axis=1)
        rows = np.arange(len(j))
        cross = seg[j, 0] * q[rows, j, 1] - seg[j, 1] * q[rows, j, 0]
        out[k : k + 512] = np.sign(cross) * dist[rows, j]
    return out


def plot_gallery(records: Sequence[Mapping], order: Sequence[str], path: Path) -> bool:
    """Every agent's true trajectory over the reference and obstacles in the track frame, and
    beneath it each trajectory's signed deviation from the reference (cm, symlog scale) over
    the same along-track axis. One legend for the whole figure, outside the panels; a collision
    is marked with a cross where the trajectory ends."""
    recs = [r for r in records if r.get("trajectory") and r.get("scene")]
    indices = sorted({int(r["index"]) for r in recs})
    if not indices:
        return False
    plt = _plt()
    names = list(order) + sorted({r["agent"] for r in recs} - set(order))
    styles = agent_styles(names)
    ncol = min(2, len(indices))
    nrow = math.ceil(len(indices) / ncol)
    fig = plt.figure(figsize=(7.5 * ncol, 4.6 * nrow))
    top = 1.0 - 0.55 / fig.get_figheight()  # room for the legend above the panels
    outer = fig.add_gridspec(nrow, ncol, hspace=0.4, wspace=0.18, top=top, bottom=0.04)
    for cell, idx in zip(outer, indices):
        inner = cell.subgridspec(2, 1, height_ratios=[2.0, 1.0], hspace=0.08)
        ax = fig.add_subplot(inner[0])
        axd = fig.add_subplot(inner[1])
        group = [r for r in recs if int(r["index"]) == idx]
        scene = group[0]["scene"]
        track = np.asarray(scene["track"], float)
        frame = _frame(track)
        xs: list[float] = []
        ys: list[float] = []
        for poly in scene.get("obstacles", []):
            p = np.asarray(poly, float)
            u, v = frame(p[:, 0], p[:, 1])
            ax.fill(u, v, color="0.55", alpha=0.85, lw=0, zorder=1)
            xs += [float(u.min()), float(u.max())]
            ys += [float(v.min()), float(v.max())]
        if scene.get("boundary"):
            b = np.asarray(scene["boundary"], float)
            u, v = frame(np.append(b[:, 0], b[0, 0]), np.append(b[:, 1], b[0, 1]))
            ax.plot(u, v, color="brown", lw=1)
        u, v = frame(track[:, 0], track[:, 1])
        ax.plot(u, v, color="0.7", lw=0.8, ls=":")
        ref = scene.get("reference")
        ru = rv = None
        if ref:
            ru, rv = frame(ref["x"], ref["y"])
            ax.plot(ru, rv, color="k", lw=2.6, alpha=0.25, label="reference", zorder=2)
            off = np.abs(rv) > 0.05
            if off.any():
                xs += [float(ru[off].min()), float(ru[off].max())]
                ys += [float(rv.min()), float(rv.max())]
        hit: list[str] = []
        dev_max = 3.0
        for r in sorted(group, key=lambda r: names.index(r["agent"])):
            if r.get("member") not in ("", None) and r["member"] != _first_member(
                group, r["agent"]
            ):
                continue
            t = r["trajectory"]
            tu, tv = frame(t["x"], t["y"])
            sty = styles[r["agent"]]
            ax.plot(tu, tv, lw=1.1, label=r["agent"], zorder=3, **sty)
            if ru is not None and len(ru) > 1:
                dev = 100.0 * _signed_offset(tu, tv, ru, rv)
                dev_max = max(dev_max, float(np.abs(dev).max(initial=0.0)))
                axd.plot(tu, dev, lw=1.0, **sty)
            if episode_collision(r.get("metrics") or {}):
                hit.append(r["agent"])
                ax.plot(tu[-1], tv[-1], "X", color=sty["color"], ms=9, mec="k", zorder=4)
        if xs:  # the detour and the obstacles, at equal scale (limits fitted to the box)
            xlim, ylim = _equal_limits(ax, fig, (min(xs) - 8.0, max(xs) + 8.0),
                                       (min(ys) - 1.5, max(ys) + 1.5))
            ax.set_xlim(*xlim)
            ax.set_ylim(*ylim)
            axd.set_xlim(*xlim)
        st = group[0].get("strata") or {}
        title = (
            f"{group[0]['scenario_id']}: {st.get('placement')}, {st.get('size')}, "
            f"{st.get('n_obstacles')} obst., {st.get('difficulty')}"
        )
        if hit:
            title += f" - collision: {', '.join(hit)}"
        ax.set_title(title, fontsize=9, color="firebrick" if hit else "k")
        ax.set_ylabel("lateral (m)")
        ax.grid(alpha=0.3)
        ax.tick_params(labelbottom=False)
        axd.axhline(0.0, color="k", lw=0.6, alpha=0.5)
        axd.set_yscale("symlog", linthresh=3.0, linscale=0.6)
        axd.set_ylim(-1.25 * dev_max, 1.25 * dev_max)
        axd.set_yticks([t for t in _DEV_TICKS if abs(t) <= 1.25 * dev_max])
        axd.yaxis.set_major_formatter(plt.FuncFormatter(lambda x, _p: f"{x:g}"))
        axd.yaxis.set_minor_locator(plt.NullLocator())
        axd.set_ylabel("off ref. (cm)", fontsize=8)
        axd.set_xlabel("along track (m)")
        axd.grid(alpha=0.3)
    handles = [plt.Line2D([], [], color="k", lw=2.6, alpha=0.25, label="reference")]
    handles += [plt.Line2D([], [], lw=1.4, label=n, **styles[n]) for n in names]
    handles.append(plt.Line2D([], [], ls="", marker="X", ms=8, color="0.4", mec="k",
                              label="collision (where it stopped)"))
    handles.append(plt.matplotlib.patches.Patch(color="0.55", label="obstacle"))
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, top + 0.01),
               ncol=min(len(handles), 5), fontsize=9, frameon=False)
    _save(fig, path)
    plt.close(fig)
    return True


def _first_member(group: Sequence[Mapping], agent: str) -> str:
    ms = sorted(
        {r.get("member", "") for r in group if r["agent"] == agent}, key=lambda m: (len(m), m)
    )
    return ms[0] if ms else ""


def plot_chain_rule(
    labels_wb: np.ndarray,
    x_true: np.ndarray,
    pred_true_wb: np.ndarray,
    path: Path,
    pred_identified_wb: np.ndarray | None = None,
    identified_rows: np.ndarray | None = None,
    l_bounds_wb: tuple[float, float] = (0.3, 1.5),
    title: str = "",
) -> None:
    """``chain-pp``'s rule against the oracle's labels, two panels: the per-scenario best
    constant look-ahead (wb) against the rule's (fed the true chain, and the chain identified at
    the detour's start for the rows ``identified_rows``), and the best look-ahead against the
    steering lag (s), coloured by the dead time (s). ``x_true`` (n, 4): the rule's features."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.6))
    lo, hi = l_bounds_wb
    jit = 1.0 + 0.02 * np.random.default_rng(0).standard_normal(len(labels_wb))  # ties on the grid
    a1.scatter(pred_true_wb, labels_wb * jit, s=14, alpha=0.7, label="rule fed the true chain")
    if pred_identified_wb is not None and identified_rows is not None:
        a1.scatter(pred_identified_wb, labels_wb[identified_rows] * jit[identified_rows], s=14,
                   marker="x", alpha=0.7, label="rule fed the identified chain (detour start)")
    a1.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="equal")
    a1.set_xscale("log")
    a1.set_yscale("log")
    a1.set_xlabel("rule's look-ahead L / wheelbase")
    a1.set_ylabel("oracle's best constant L / wheelbase (jittered 2 %)")
    a1.legend(fontsize=8, loc="upper left")
    sc = a2.scatter(x_true[:, 1], labels_wb * jit, c=x_true[:, 0], s=16, cmap="viridis")
    a2.set_yscale("log")
    a2.minorticks_off()
    a2.set_xlabel("steering lag tau (s)")
    a2.set_ylabel("oracle's best constant L / wheelbase (jittered 2 %)")
    fig.colorbar(sc, ax=a2, label="dead time (s)")
    ticks = [v for v in (0.3, 0.4, 0.5, 0.6, 0.75, 1.0, 1.5) if lo <= v <= hi]
    a1.set_xticks(ticks, [f"{v:g}" for v in ticks])
    a1.minorticks_off()
    for ax in (a1, a2):
        ax.set_yticks(ticks, [f"{v:g}" for v in ticks])
        ax.axhline(lo, color="0.6", lw=0.6)
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    _save(fig, path)
    plt.close(fig)

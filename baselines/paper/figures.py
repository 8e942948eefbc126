"""The figures of the paper-reproduction study: per setting family, the counterparts of the
paper's Figs. 13-17 (path, lateral and heading deviation, steering), the actuator speed sweep
and the look-ahead x speed sensitivity map (matplotlib, Agg; PNGs written atomically) (floor 8).
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from baselines.paper.settings import FAMILIES, REALISM_LABELS, SETTINGS
from baselines.paper.study import Study
from tractor_gym.utils import atomic_write_bytes

__all__ = ["write_figures"]


def _savefig(fig: Any, path: Path, dpi: int) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format="png")
    atomic_write_bytes(path, buf.getvalue())


def write_figures(study: Study, fig_dir: Path, dpi: int = 110) -> list[Path]:
    """Every figure of ``study`` into ``fig_dir``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths: list[Path] = []
    trajs = {
        (r["setting"], r["realism"]): r
        for r in study.records
        if r.get("kind") == "track" and "trajectory" in r
    }
    for fam in FAMILIES:
        keys = [k for k in study.settings if SETTINGS[k].family == fam]
        if not keys:
            continue
        fig, axes = plt.subplots(
            4, len(keys), figsize=(max(5.2 * len(keys) + 1.0, 9.0), 12.5), squeeze=False
        )
        for j, k in enumerate(keys):
            s = SETTINGS[k]
            ideal, real = trajs.get((k, "ideal")), trajs.get((k, "realistic"))
            ax = axes[0, j]
            some = real or ideal
            if some is None:
                continue
            ax.plot(
                some["reference"]["x"],
                some["reference"]["y"],
                color="tab:green",
                lw=2.5,
                label="reference (min-snap)",
            )
            for rec, col, ls, lab in (
                (ideal, "tab:blue", "--", "ideal"),
                (real, "tab:red", "-", "realistic"),
            ):
                if rec is not None:
                    tr = rec["trajectory"]
                    ax.plot(tr["x"], tr["y"], color=col, ls=ls, lw=1.2, label=f"tracked, {lab}")
            for poly in some["obstacles"]:
                ax.fill(poly[:, 0], poly[:, 1], color="0.35", label="obstacle")
            ax.set_title(f"{s.label}\n(a) path (axes not to scale)", fontsize=10)
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            if j == 0:
                ax.legend(fontsize=8, loc="lower left")
            panels = (
                ("lateral_error", 100.0, "lateral deviation (cm)", "(b) lateral deviation"),
                ("heading_error", 1.0, "heading deviation (rad)", "(c) heading deviation"),
                ("steer", 1.0, "front-wheel angle (rad)", "(d) front-wheel steering"),
            )
            for i, (key, scale, ylab, title) in enumerate(panels, start=1):
                ax = axes[i, j]
                for rec, col, ls, lab in (
                    (ideal, "tab:blue", "--", "ideal"),
                    (real, "tab:red", "-", "realistic"),
                ):
                    if rec is not None:
                        tr = rec["trajectory"]
                        ax.plot(tr["t"], tr[key] * scale, color=col, ls=ls, lw=1.0, label=lab)
                ax.axhline(0.0, color="0.6", lw=0.6)
                ax.set_title(title, fontsize=10)
                ax.set_ylabel(ylab)
                ax.grid(alpha=0.3)
                if i == 3:
                    ax.set_xlabel("time (s)")
                if key == "lateral_error":
                    peak = max(
                        float(np.max(np.abs(rec["trajectory"][key]))) * scale
                        for rec in (ideal, real)
                        if rec is not None
                    )
                    if peak > 30.0:  # a diverging run: keep the cm-scale ideal trace visible
                        ax.set_yscale("symlog", linthresh=5.0)
                        ticks = [t for t in (5, 20, 100, 300) if t <= 1.2 * peak]
                        ticks = sorted({0, *ticks, *(-t for t in ticks)})
                        ax.set_yticks(ticks, [f"{t:g}" for t in ticks])
                        ax.set_title(title + " (symlog: linear within +-5 cm)", fontsize=10)
                if key == "lateral_error" and s.paper.get("lateral_mean_cm"):
                    ax.axhline(
                        s.paper["lateral_mean_cm"],
                        color="k",
                        ls=":",
                        lw=0.9,
                        label=f"paper mean |e| {s.paper['lateral_mean_cm']} cm",
                    )
                    ax.axhline(-s.paper["lateral_mean_cm"], color="k", ls=":", lw=0.9)
                if key == "heading_error" and s.paper.get("heading"):
                    for b in s.paper["heading"]:
                        ax.axhline(b, color="k", ls=":", lw=0.9)
                if key == "steer" and s.paper.get("steer"):
                    for b in s.paper["steer"]:
                        ax.axhline(b, color="k", ls=":", lw=0.9)
                if j == 0 or key == "lateral_error":
                    ax.legend(fontsize=8, loc="best")
        fig.suptitle(
            f"{FAMILIES[fam]}: `paper` agent on the shipped scenario\n(dotted: the paper's values)",
            fontsize=12,
        )
        fig.tight_layout()
        p = fig_dir / f"tracking_{fam}.png"
        _savefig(fig, p, dpi)
        plt.close(fig)
        paths.append(p)

    g = study.sensitivity
    if g:
        paths.append(_sensitivity_figure(g, study.paper_agent, fig_dir / "sensitivity.png", dpi))
    if study.sweep:
        paths.append(
            _sweep_figure(study.sweep, study.paper_agent, fig_dir / "speed_sweep.png", dpi)
        )
    return paths


def _sweep_figure(sw: Mapping[str, Any], paper: Mapping[str, Any], path: Path, dpi: int) -> Path:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 5.2))
    styles = {
        "ideal": ("k", "o"),
        "dead_time": ("tab:blue", "."),
        "lag": ("tab:orange", "."),
        "rate_limit": ("tab:green", "."),
        "actuators": ("tab:purple", "D"),
        "slip": ("tab:brown", "v"),
        "realistic": ("tab:red", "s"),
    }
    for rl, cells in sw.items():
        vs = sorted(cells)
        m = np.array([cells[v]["lateral_mean_cm"]["mean"] for v in vs])
        lo = np.array([cells[v]["lateral_mean_cm"]["lo"] for v in vs])
        hi = np.array([cells[v]["lateral_mean_cm"]["hi"] for v in vs])
        col, mk = styles.get(rl, (None, "."))
        ax.plot(vs, m, marker=mk, color=col, label=REALISM_LABELS.get(rl, rl), lw=1.6)
        if np.isfinite(lo).all():
            ax.fill_between(
                vs, np.maximum(lo, 1e-3), hi, color=ax.lines[-1].get_color(), alpha=0.15
            )
        for v in vs:
            if cells[v]["failed"]:
                ax.annotate(
                    f"{cells[v]['failed']}/{cells[v]['n']} fail",
                    (v, cells[v]["lateral_mean_cm"]["mean"]),
                    fontsize=7,
                    xytext=(3, 4),
                    textcoords="offset points",
                    color=ax.lines[-1].get_color(),
                )
    ax.set_yscale("log")
    ax.set_xlabel("speed (m/s)")
    ax.set_ylabel("mean |e|, whole track (cm)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(
        f"`paper` agent (L_d = {paper.get('lookahead_wb')} L), `paper` family, DF2204:\n"
        "mean |e| against speed per realism (band: 95 % t interval over the scenarios)",
        fontsize=10,
    )
    fig.tight_layout()
    _savefig(fig, path, dpi)
    plt.close(fig)
    return path


def _sensitivity_figure(
    g: Mapping[str, Any], paper: Mapping[str, Any], path: Path, dpi: int
) -> Path:
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    lds, vs = g["lookahead_wb"], g["speeds_mps"]
    panels = (
        ("lateral_mean_cm", "mean |e|, whole track (cm)"),
        ("detour_lateral_mean_cm", "mean |e|, detour window (cm)"),
        ("steering_effort_rps", "steering effort mean |d delta/dt| (rad/s)"),
    )
    fig, axes = plt.subplots(1, 3, figsize=(19, 6.4))
    paper_ld = float(paper.get("lookahead_wb", math.nan))
    paper_v = sorted({s.speed_mps for s in SETTINGS.values() if s.vehicle == "df2204"})
    for ax, (key, title) in zip(axes, panels):
        z = np.asarray(g[key], float)
        pos = z[np.isfinite(z) & (z > 0)]
        norm = LogNorm(vmin=max(pos.min(), 1e-3), vmax=pos.max()) if pos.size else None
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis", norm=norm)
        fig.colorbar(im, ax=ax, shrink=0.85)
        for i in range(len(vs)):
            for j in range(len(lds)):
                val = z[i, j]
                txt = f"{val:.3g}" if math.isfinite(val) else "-"
                if g["fail"][i, j] > 0:
                    txt += f"\n{g['fail'][i, j]:.0%} {g['fail_kind'][i][j]}"
                rgba = im.cmap(im.norm(val)) if math.isfinite(val) else (0, 0, 0, 1)
                lum = 0.299 * rgba[0] + 0.587 * rgba[1] + 0.114 * rgba[2]
                ax.text(
                    j,
                    i,
                    txt,
                    ha="center",
                    va="center",
                    fontsize=7.5,
                    color="k" if lum > 0.55 else "w",
                )
        ax.set_xticks(range(len(lds)), [f"{x:g}" for x in lds])
        ax.set_yticks(range(len(vs)), [f"{v:g}" for v in vs])
        ax.set_xlabel("look-ahead L_d (wheelbases; DF2204 L = 3.042 m)")
        ax.set_ylabel("speed (m/s)")
        ax.set_title(title, fontsize=10)
        for v in paper_v:
            if v in vs and paper_ld in lds:
                ax.add_patch(
                    Rectangle(
                        (lds.index(paper_ld) - 0.5, vs.index(v) - 0.5),
                        1,
                        1,
                        fill=False,
                        ec="red",
                        lw=2.0,
                    )
                )
    fig.suptitle(
        f"Sensitivity under `realistic` (DF2204, `paper` scenario family, mean over {g['n']} "
        f"scenarios per cell; red boxes: the `paper` agent's L_d = {paper_ld:g} L at the paper's "
        "speeds)",
        fontsize=11,
    )
    fig.tight_layout()
    _savefig(fig, path, dpi)
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------------ markdown

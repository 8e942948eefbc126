"""Matplotlib figure of a plan (what the paper's Figs. 4-6 show), imported lazily.

``plan_figure(plan)`` draws, in the top panel, the track, each obstacle's true shape and its OFC
layers (inner / middle / outer; the circle of radius R_min actually followed where an OFC was
rounded), the initial shortest-tangent path with G, H, E, F, J, I marked, the QP corridor and the
optimised path; the bottom panel shows curvature along the path with the +-K_max lines and the
detour windows. Each kind of element has one legend entry (outside the axes), however many
obstacles or detours there are; the top panel's height follows the drawing's aspect.
matplotlib is only imported when a figure is made; no pyplot state is touched (Agg canvas).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plan_figure", "save_plan_figure"]


def plan_figure(plan: Any, scenario: Any = None, title: str | None = None) -> Any:
    """A ``matplotlib.figure.Figure`` of ``plan`` (a :class:`~tractor_gym.planning.Plan`);
    ``scenario`` adds the obstacles' true shapes and the field boundary."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Polygon as PolygonPatch

    fig = Figure(figsize=(11, 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax, axk = fig.subplots(2, 1, height_ratios=[2.2, 1.0])
    tr, ref, ini = plan.track, plan.reference, plan.initial
    ax.plot(tr.x, tr.y, color="0.55", ls="--", lw=1.0, label="track A-B")
    ax.plot([tr.x[0], tr.x[-1]], [tr.y[0], tr.y[-1]], "k.", ms=8)
    ax.annotate("A", (tr.x[0], tr.y[0]), textcoords="offset points", xytext=(-10, 6))
    ax.annotate("B", (tr.x[-1], tr.y[-1]), textcoords="offset points", xytext=(4, 6))
    if scenario is not None:
        if scenario.boundary is not None:
            ax.add_patch(PolygonPatch(scenario.boundary, closed=True, fill=False, ec="green",
                                      lw=1.2, label="field boundary"))
        for obs in scenario.obstacles:
            if obs.kind == "circle":
                ax.add_patch(CirclePatch(obs.center, obs.radius, color="saddlebrown", alpha=0.8))
            else:
                ax.add_patch(PolygonPatch(obs.vertices, closed=True, color="saddlebrown",
                                          alpha=0.8))
    for k, o in enumerate(plan.ofcs):
        lab = k == 0
        ax.add_patch(CirclePatch(o.center, o.inner_radius, fill=False, ec="k", lw=1.0,
                                 label="OFC inner" if lab else None))
        ax.add_patch(CirclePatch(o.center, o.middle_radius, fill=False, ec="k", lw=0.9, ls="--",
                                 label="OFC middle" if lab else None))
        ax.add_patch(CirclePatch(o.center, o.outer_radius, fill=False, ec="k", lw=0.9, ls=":",
                                 label="OFC outer" if lab else None))
    labelled: set[str] = set()

    def once(label: str) -> str | None:
        """``label`` the first time it is asked for, then None: one legend entry per kind."""
        if label in labelled:
            return None
        labelled.add(label)
        return label

    for det in plan.detours:
        lo = det.corridor_points - det.corridor_normals * det.corridor_right_m[:, None]
        hi = det.corridor_points + det.corridor_normals * det.corridor_left_m[:, None]
        ax.fill(np.concatenate([lo[:, 0], hi[::-1, 0]]), np.concatenate([lo[:, 1], hi[::-1, 1]]),
                color="tab:orange", alpha=0.18, lw=0, label=once("QP corridor"))
        ip = det.initial
        for c, r, rd in zip(ip.wrap_centers, ip.wrap_radii, ip.rounded):
            if rd:
                ax.add_patch(CirclePatch(c, r, fill=False, ec="tab:purple", lw=0.8, ls="-.",
                                         label=once("OFC rounded up to R_min")))
        for name, p in ip.key_points.items():
            ax.plot(*p, "o", color="tab:blue", ms=4)
            ax.annotate(name, p, textcoords="offset points", xytext=(3, 4), color="tab:blue",
                        fontsize=9)
        ax.plot(*det.knots.T, "x", color="tab:orange", ms=4, label=once("QP knots"))
    ax.plot(ini.x, ini.y, color="tab:blue", ls="--", lw=1.2, label="initial path (Fig. 5)")
    ax.plot(ref.x, ref.y, color="tab:red", lw=1.6, label="optimised path")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    d = plan.diagnostics
    head = title or f"plan: {plan.status}"
    if plan.status != "ok":
        head += f" - {plan.reason[:110]}"
    ax.set_title(head, fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    # the top panel's height follows the drawing's aspect (no empty bands above and below)
    lim = ax.dataLim
    top_h = float(np.clip(8.2 * (lim.height + 2.0) / max(lim.width + 2.0, 1e-9), 2.6, 9.0))
    ax.get_gridspec().set_height_ratios([top_h, 2.0])
    fig.set_figheight(top_h + 3.0)
    kmax = d.get("curvature_limit")
    axk.plot(ini.s, ini.curvature, color="tab:blue", ls="--", lw=1.0, label="initial path")
    axk.plot(ref.s, ref.curvature, color="tab:red", lw=1.4, label="optimised path")
    if kmax:
        for sgn in (1, -1):
            axk.axhline(sgn * kmax, color="k", ls=":", lw=1.0,
                        label="+-K_max" if sgn > 0 else None)
    for k, (a, b) in enumerate(plan.detour_windows):
        axk.axvspan(a, b, color="0.9", zorder=0, label="detour window" if k == 0 else None)
    axk.set_xlabel("arc length s (m)")
    axk.set_ylabel("curvature (1/m)")
    axk.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return fig


def save_plan_figure(plan: Any, path: str | Path, scenario: Any = None, dpi: int = 110) -> Path:
    """Write the figure as PNG, atomically (``tractor_gym.utils.atomic_write_bytes``)."""
    import io

    from tractor_gym.utils import atomic_write_bytes

    fig = plan_figure(plan, scenario)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return atomic_write_bytes(path, buf.getvalue())

"""The tables of the paper-reproduction report (markdown, generated from a
:class:`~baselines.paper.study.Study`): headline, per setting, the realism presets, the
per-effect attribution, the other classical agents, the sensitivity map and the actuator speed
sweep (floor 8)."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.paper.settings import (
    EXTRA_REALISMS,
    PLATFORM_OVERALL,
    REALISM_LABELS,
    REALISMS,
    SETTINGS,
)
from baselines.paper.study import Study, realism_for

__all__ = ["fmt", "fmt_ci", "tables_markdown"]


def fmt(x: float | None, nd: int = 2) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{nd}f}"


def fmt_ci(c: Mapping[str, float], nd: int = 2) -> str:
    if not math.isfinite(c["lo"]):
        return fmt(c["mean"], nd)
    return f"{fmt(c['mean'], nd)} [{fmt(c['lo'], nd)}, {fmt(c['hi'], nd)}]"


def _rng(r: Sequence[float] | None, nd: int = 3) -> str:
    if r is None or not all(math.isfinite(x) for x in r):
        return "-"
    return f"{r[0]:.{nd}f} .. {r[1]:.{nd}f}"


def _p(x: Any, unit: str = "") -> str:
    if x is None:
        return "not given"
    if isinstance(x, tuple):
        return _rng(x)
    return f"{x:g}{unit}"


def _headline(study: Study, out_dir: Path) -> list[str]:
    """The headline table: paper vs ours, ideal and realistic, per setting."""
    S = study.summary
    L: list[str] = []
    w = L.append
    w("## Headline: paper vs ours\n")
    w(
        "| setting | paper mean abs(e) (cm) | ours ideal (cm) | ours realistic (cm) | "
        "paper RMSE (cm) | ours RMSE ideal | ours RMSE realistic | paper max (cm) | "
        "ours max ideal | ours max realistic |"
    )
    w("|---|---|---|---|---|---|---|---|---|---|")
    for k in study.settings:
        s, row = SETTINGS[k], S[k]["paper"]
        i, r = row["ideal"], row["realistic"]
        w(
            f"| {s.label} | {_p(s.paper['lateral_mean_cm'])} | {fmt_ci(i['lateral_mean_cm'])} | "
            f"{fmt_ci(r['lateral_mean_cm'])} | {_p(s.paper['lateral_rmse_cm'])} | "
            f"{fmt_ci(i['lateral_rmse_cm'])} | {fmt_ci(r['lateral_rmse_cm'])} | "
            f"{_p(s.paper['lateral_max_cm'])} | {fmt_ci(i['lateral_max_cm'])} | "
            f"{fmt_ci(r['lateral_max_cm'])} |"
        )
    trac = [k for k in study.settings if SETTINGS[k].family == "tractor"]
    if len(trac) == 3:
        pm = np.mean([SETTINGS[k].paper["lateral_mean_cm"] for k in trac])
        pr = np.mean([SETTINGS[k].paper["lateral_rmse_cm"] for k in trac])
        om = {
            rl: np.mean([S[k]["paper"][rl]["lateral_mean_cm"]["mean"] for k in trac])
            for rl in EXTRA_REALISMS
        }
        orm = {
            rl: np.mean([S[k]["paper"][rl]["lateral_rmse_cm"]["mean"] for k in trac])
            for rl in EXTRA_REALISMS
        }
        w(
            f"| field test, average of the three speeds (paper's conclusion: mean 5.5, RMSE 4.9) | "
            f"{pm:.2f} | {om['ideal']:.2f} | {om['realistic']:.2f} | {pr:.2f} | "
            f"{orm['ideal']:.2f} | {orm['realistic']:.2f} | not given | - | - |"
        )
    w("")
    po = study.platform_overall
    if po:
        w(
            "Mobile platform, |e| pooled over the three speeds (paper: mean "
            f"{PLATFORM_OVERALL['mean_cm']} cm, overall standard deviation "
            f"{PLATFORM_OVERALL['sd_cm']} cm; we read the paper's SD as that of |e|): "
            + "; ".join(
                f"{rl}: mean {fmt(v['mean_cm'][0])} [{fmt(v['mean_cm'][1])}, {fmt(v['mean_cm'][2])}] "
                f"cm, SD {fmt(v['sd_cm'][0])} [{fmt(v['sd_cm'][1])}, {fmt(v['sd_cm'][2])}] cm "
                f"(shipped: {fmt(v['paper_scenario'][0])} / {fmt(v['paper_scenario'][1])})"
                for rl, v in po.items()
            )
            + ".\n"
        )
    return L


def _per_setting(study: Study, out_dir: Path) -> list[str]:
    """Every quantity the paper reports, per setting."""
    S = study.summary
    L: list[str] = []
    w = L.append
    w("## Per setting: every reported quantity\n")
    w(
        "Heading and steering ranges: the mean over the variants of each episode's minimum and "
        "maximum (*variants*), and the shipped scenario's own range (*shipped*).\n"
    )
    w(
        "| setting | quantity | paper | ideal: variants | ideal: shipped | realistic: variants | "
        "realistic: shipped |"
    )
    w("|---|---|---|---|---|---|---|")
    for k in study.settings:
        s, row = SETTINGS[k], S[k]["paper"]
        i, r = row["ideal"], row["realistic"]
        for q, lab in (
            ("lateral_mean_cm", "mean abs(e) (cm)"),
            ("lateral_max_cm", "max abs(e) (cm)"),
            ("lateral_rmse_cm", "RMSE (cm)"),
            ("detour_lateral_mean_cm", "mean abs(e), detour window (cm)"),
        ):
            pv = s.paper.get(q)
            w(
                f"| {k} | {lab} | {_p(pv)} | {fmt_ci(i[q])} | {fmt(i[q]['paper_scenario'])} | "
                f"{fmt_ci(r[q])} | {fmt(r[q]['paper_scenario'])} |"
            )
        for q, lab in (
            ("heading", "heading deviation (rad)"),
            ("steer", "front-wheel steering (rad)"),
        ):
            w(
                f"| {k} | {lab} | {_p(s.paper.get(q))} | {_rng(i[q]['mean'])} | "
                f"{_rng(i[q]['paper_scenario'])} | {_rng(r[q]['mean'])} | "
                f"{_rng(r[q]['paper_scenario'])} |"
            )
    w("")
    return L


def _realism(study: Study, out_dir: Path) -> list[str]:
    """The realistic presets of both vehicles, field by field."""
    L: list[str] = []
    w = L.append
    w("## Realism used\n")
    w(
        "`ideal`: the rear-axle kinematic bicycle of eq. 18-21 with nothing else (no dead time, "
        "lag, rate limit, speed lag, slip or sensor noise). `realistic`: the vehicle file's "
        "preset, every value an assumption or a table entry cited in `docs/vehicles.md` "
        "(section *Presets*). Each effect alone is that preset with one group kept and the "
        "others ideal (`Realism.with_only`).\n"
    )
    w("| field | DF2204 (tractor, sim) | mobile platform |")
    w("|---|---|---|")
    rt, rp = realism_for("df2204", "realistic"), realism_for("mobile-platform", "realistic")
    for f in dataclasses.fields(rt):
        a, b = getattr(rt, f.name), getattr(rp, f.name)
        if f.name.endswith("_rad") or f.name.endswith("_rps"):
            fa = f"{a:.4g} ({math.degrees(a):.3g} deg)" if isinstance(a, float) else str(a)
            fb = f"{b:.4g} ({math.degrees(b):.3g} deg)" if isinstance(b, float) else str(b)
        else:
            fa, fb = str(a), str(b)
        w(f"| `{f.name}` | {fa} | {fb} |")
    w("")
    return L


def _effects(study: Study, out_dir: Path) -> list[str]:
    """Mean abs(e) per realism effect, and one table per setting."""
    S = study.summary
    L: list[str] = []
    w = L.append
    w("## Which effect contributes what\n")
    w(
        "Mean abs(e) over the variants (cm) of the `paper` agent with each effect alone; in "
        "brackets the paired difference to `ideal` (same variant, same noise seed), with its "
        "95 % t interval.\n"
    )
    w("| realism | " + " | ".join(study.settings) + " |")
    w("|---|" + "---|" * len(study.settings))
    for rl in REALISMS:
        cells = []
        for k in study.settings:
            c = S[k]["paper"][rl]["lateral_mean_cm"]
            d = study.effect_delta[k][rl]
            extra = "" if rl == "ideal" else f" ({fmt_ci(d)})"
            fail = S[k]["paper"][rl]
            bad = fail["n"] - fail["successes"]
            cells.append(f"{fmt(c['mean'])}{extra}" + (f" **{bad} failed**" if bad else ""))
        w(f"| {rl} | " + " | ".join(cells) + " |")
    w("")
    for k in study.settings:
        s = SETTINGS[k]
        w(f"### {s.label}\n")
        w(
            "| realism | mean abs(e) (cm) | delta vs ideal (cm) | RMSE (cm) | max abs(e) (cm) | "
            "detour mean abs(e) (cm) | heading range (rad) | steering range (rad) | "
            "steering effort (rad/s) | successes |"
        )
        w("|---|---|---|---|---|---|---|---|---|---|")
        for rl in REALISMS:
            a = S[k]["paper"][rl]
            w(
                f"| {REALISM_LABELS[rl]} | {fmt_ci(a['lateral_mean_cm'])} | "
                f"{'-' if rl == 'ideal' else fmt_ci(study.effect_delta[k][rl])} | "
                f"{fmt_ci(a['lateral_rmse_cm'])} | {fmt_ci(a['lateral_max_cm'])} | "
                f"{fmt_ci(a['detour_lateral_mean_cm'])} | {_rng(a['heading']['mean'])} | "
                f"{_rng(a['steer']['mean'])} | {fmt(a['steering_effort_rps']['mean'], 3)} | "
                f"{a['successes']}/{a['n']}"
                + (f" ({', '.join(a['terminations'])})" if a["terminations"] else "")
                + " |"
            )
        w("")
    return L


def _other_agents(study: Study, out_dir: Path) -> list[str]:
    """The other classical agents under ideal and realistic."""
    S = study.summary
    L: list[str] = []
    w = L.append
    w("## The other classical agents\n")
    w(
        "Same scenarios, same noise, `ideal` and `realistic` only. Their parameters come from "
        "`configs/agents/<name>.yaml` (tuned on `val` under `realistic`, DF2204); "
        "`best-constant` and `adaptive-pp` drive at 0.85 x the nominal speed and `rpp` "
        "regulates its speed, so they do not all run at the paper's speed (mean speed column).\n"
    )
    for name in study.agents:
        w(f"- `{name}`: `{study.agent_params.get(name)}`")
    for name, note in study.agent_notes.items():
        w(f"- `{name}`: {note}")
    w("")
    w(
        "| setting | agent | ideal mean abs(e) (cm) | realistic mean abs(e) (cm) | realistic RMSE "
        "(cm) | realistic max abs(e) (cm) | realistic mean speed (m/s) | realistic successes |"
    )
    w("|---|---|---|---|---|---|---|---|")
    for k in study.settings:
        for a in study.agents:
            if a not in S[k]:
                continue
            i, r = S[k][a]["ideal"], S[k][a]["realistic"]
            err = i["errors"] + r["errors"]
            if err:
                w(f"| {k} | {a} | failed: {err[0]} | | | | | |")
                continue
            w(
                f"| {k} | {a} | {fmt_ci(i['lateral_mean_cm'])} | {fmt_ci(r['lateral_mean_cm'])} | "
                f"{fmt_ci(r['lateral_rmse_cm'])} | {fmt_ci(r['lateral_max_cm'])} | "
                f"{fmt(r['mean_speed_mps']['mean'])} | {r['successes']}/{r['n']}"
                + (f" ({', '.join(r['terminations'])})" if r["terminations"] else "")
                + " |"
            )
    w("")
    return L


def _figures(study: Study, out_dir: Path) -> list[str]:
    """The figure links and their caption."""
    L: list[str] = []
    w = L.append
    w("## Figures\n")
    for p in study.figures:
        rel = os.path.relpath(p, out_dir)
        w(f"![{p.stem}]({rel})\n")
    w(
        "`tracking_<family>.png`: the counterparts of the paper's Figs. 13-17 for the shipped "
        "scenario: (a) reference and tracked paths with the obstacle, (b) lateral deviation, (c) "
        "heading deviation, (d) front-wheel steering over time, `ideal` (blue, dashed) and "
        "`realistic` (red); dotted lines mark the paper's values. `sensitivity.png`: see below.\n"
    )
    return L


def _sensitivity(study: Study, out_dir: Path) -> list[str]:
    """The look-ahead x speed map under realistic (empty without it)."""
    L: list[str] = []
    w = L.append
    g = study.sensitivity
    if g:
        w("## Sensitivity: look-ahead x speed under `realistic`\n")
        w(
            f"Constant-(L_d, v) pure pursuit (`ConstantPursuitAgent`, target speed = nominal = v) "
            f"on the `paper` family (DF2204), mean over {g['n']} scenario(s) per cell.\n"
        )
        lds, vs = g["lookahead_wb"], g["speeds_mps"]
        w(
            "Mean abs(e), whole track (cm; in brackets the share of episodes that failed and the "
            "commonest failure: *coll.* = contact with the obstacle, *off* = abs(e) above one "
            "wheelbase):\n"
        )
        w("| v (m/s) \\ L_d (L) | " + " | ".join(f"{x:g}" for x in lds) + " |")
        w("|---|" + "---|" * len(lds))
        for i, v in enumerate(vs):
            cells = []
            for j in range(len(lds)):
                c = fmt(g["lateral_mean_cm"][i, j], 1)
                if g["fail"][i, j] > 0:
                    c += f" ({g['fail'][i, j]:.0%} {g['fail_kind'][i][j]})"
                cells.append(c)
            w(f"| {v:g} | " + " | ".join(cells) + " |")
        w("")
        w("Steering effort, mean |d delta/dt| (rad/s; high values = oscillation):\n")
        w("| v (m/s) \\ L_d (L) | " + " | ".join(f"{x:g}" for x in lds) + " |")
        w("|---|" + "---|" * len(lds))
        for i, v in enumerate(vs):
            w(
                f"| {v:g} | "
                + " | ".join(fmt(g["steering_effort_rps"][i, j], 3) for j in range(len(lds)))
                + " |"
            )
        w("")
    return L


def _sweep(study: Study, out_dir: Path) -> list[str]:
    """The actuator effects against speed (empty without the sweep)."""
    L: list[str] = []
    w = L.append
    if study.sweep:
        sw = study.sweep
        speeds = sorted({v for cells in sw.values() for v in cells})
        w("## Actuator effects against speed\n")
        w(
            "The `paper` agent on the `paper` family (DF2204) with each steering-actuator effect "
            "alone, together (`actuators`) and all effects (`realistic`), mean abs(e) over the "
            "shipped scenario and its variants (cm; *F*: episodes that failed):\n"
        )
        w("| realism | " + " | ".join(f"{v:g} m/s" for v in speeds) + " |")
        w("|---|" + "---|" * len(speeds))
        for rl, cells in sw.items():
            row = []
            for v in speeds:
                c = cells.get(v)
                if c is None:
                    row.append("-")
                    continue
                txt = fmt_ci(c["lateral_mean_cm"])
                if c["failed"]:
                    txt += f" F{c['failed']}/{c['n']}"
                row.append(txt)
            w(f"| {rl} | " + " | ".join(row) + " |")
        w("")
    return L


_SECTIONS = (
    _headline,
    _per_setting,
    _realism,
    _effects,
    _other_agents,
    _figures,
    _sensitivity,
    _sweep,
)


def tables_markdown(study: Study, out_dir: Path) -> str:
    """Every table of the report, with its caption, and the figure links (``out_dir``: where
    the markdown goes; figure paths are relative to it)."""
    return "\n".join(line for section in _SECTIONS for line in section(study, out_dir))

"""Leaderboard reports: the markdown of ``leaderboard.md`` and the terminal table, from a
``summary.json`` document (floor 7)."""

from __future__ import annotations

import io
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from baselines.evaluation.breakdown import CONDITION_KEYS, CONDITION_UNITS, LEVEL_ORDER
from baselines.evaluation.ranking import BOOTSTRAP_STRATUM
from baselines.evaluation.records import STRATA_KEYS

__all__ = [
    "BOUND_LABEL",
    "TABLE_HEADER",
    "conditions_markdown",
    "leaderboard_markdown",
    "leaderboard_table",
    "print_table",
]

#: How a privileged row (a bound fed the truth) is labelled: in place of a rank, never ranked.
BOUND_LABEL = "bound (sees the truth)"


def _fmt(v: Any, nd: int = 1) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{nd}f}"


def _fmt_ci(d: Mapping[str, Any], key: str = "iqm", nd: int = 1) -> str:
    ci = d.get("ci95") or [None, None]
    return f"{_fmt(d.get(key), nd)} [{_fmt(ci[0], nd)}, {_fmt(ci[1], nd)}]"


def _fmt_rate(d: Mapping[str, Any]) -> str:
    ci = d.get("ci95") or [None, None]
    pct = lambda x: "-" if x is None else f"{100 * x:.1f}"  # noqa: E731
    return f"{d.get('k')}/{d.get('n')} = {pct(d.get('value'))} % [{pct(ci[0])}, {pct(ci[1])}]"


TABLE_HEADER = (
    "| rank | agent | map | collisions (95 % CI) | success (95 % CI) | detour RMSE IQM, cm "
    "(95 % CI) | RMSE IQM, cm | max \\|e\\| IQM, cm | mean speed, m/s | min clearance, m "
    "| P(better than paper) | ms/step |"
)


def _rank_cell(a: Mapping[str, Any]) -> str:
    if a.get("privileged"):
        return BOUND_LABEL
    return str(a["rank"]) + ("=" if a.get("tied_with") else "")


def _rows(summary: Mapping[str, Any]) -> list[str]:
    """The ranked agents in order, then the bounds (privileged rows, never ranked)."""
    return [*summary["order"], *(summary.get("bounds") or [])]


def leaderboard_table(summary: Mapping[str, Any]) -> str:
    """The main table (markdown): the ranked agents, then the bound rows below them."""
    lines = [TABLE_HEADER, "|" + "---|" * 12]
    for name in _rows(summary):
        a = summary["agents"][name]
        vs = a.get("vs_paper") or {}
        poi = vs.get("probability_of_improvement")
        label = name
        if a.get("seeds"):
            label += f" ({a['seeds']['n']} seeds)"
        lines.append(
            "| "
            + " | ".join(
                [
                    _rank_cell(a),
                    label,
                    "yes" if a.get("uses_map") else "no",
                    _fmt_rate(a["collision_rate"]),
                    _fmt_rate(a["success_rate"]),
                    _fmt_ci(a["detour_lateral_rmse_cm"]),
                    _fmt(a["lateral_rmse_cm"]["iqm"]),
                    _fmt(a["lateral_max_cm"]["iqm"]),
                    _fmt(a["mean_speed_mps"]["mean"], 3),
                    _fmt(a["min_clearance_m"]["mean"], 2),
                    "-" if poi is None else f"{poi:.2f}",
                    _fmt(a["compute_ms_per_step"]["mean"], 3),
                ]
            )
            + " |"
        )
    for name, f in (summary.get("failed") or {}).items():
        lines.append(
            f"| - | {name} | FAILED: {f['errors']} of {f['errors'] + f['episodes_ok']} episodes "
            "failed (not ranked, see below) |" + " |" * 9
        )
    return "\n".join(lines)


def failed_lines(summary: Mapping[str, Any]) -> list[str]:
    """One line per failed agent (errors, and its first error message)."""
    return [
        f"FAILED {name}: {f['errors']} of {f['errors'] + f['episodes_ok']} episodes failed, not "
        f"ranked (--resume re-runs them); first error: {f['messages'][0] if f['messages'] else '?'}"
        for name, f in (summary.get("failed") or {}).items()
    ]


def leaderboard_markdown(summary: Mapping[str, Any], plots: Sequence[str] = ()) -> str:
    s = summary
    out = io.StringIO()
    w = out.write
    w(f"# Leaderboard: {s['env_id']}, split `{s['split']}` ({s['episodes']} scenarios)\n\n")
    w(f"- vehicle `{s['vehicle']}`, realism `{s['realism']}`, score version {s['score_version']}\n")
    w(f"- split hash `{s['split_hash']}`\n")
    w(f"- command: `{s['command']}`\n- created {s['created']}, git {s.get('git_commit')}\n")
    w(f"- rule: {s['ranking_rule']}\n")
    w(
        f"- intervals: Wilson 95 % for rates; stratified ({BOOTSTRAP_STRATUM}) percentile "
        f"bootstrap, {s['bootstrap']['resamples']} resamples, seed {s['bootstrap']['seed']}, "
        "for IQMs and paired differences\n\n"
    )
    for msg in (s.get("skipped") or {}).values():
        w(f"> {msg}\n\n")
    w(leaderboard_table(s) + "\n\n")
    if s.get("failed"):
        w("## Failed agents (not ranked; `--resume` re-runs their failed episodes)\n\n")
        for name, f in s["failed"].items():
            w(f"- **{name}**: {f['errors']} of {f['errors'] + f['episodes_ok']} episodes failed\n")
            for msg in f["messages"]:
                w(f"  - `{msg}`\n")
        w("\n")
    w(
        "`=` after a rank: tied with a neighbour (see `vs_above` in summary.json). "
        "P(better than paper): probability that the agent's detour-window lateral RMSE is lower "
        "than paper's on the same scenario.\n\n"
    )
    if s.get("bounds"):
        w(
            f"`{BOUND_LABEL}`: a privileged row, given the true state and the true conditions "
            "(`true_*` info) by the evaluator; what the plant allows, not an agent: never "
            "ranked.\n\n"
        )
    # comparisons with the row above
    w("## Deciding comparisons (each agent against the one above it)\n\n")
    w("| agent | vs | deciding metric | difference | 95 % CI | tie |\n|---|---|---|---|---|---|\n")
    for name in s["order"]:
        c = s["agents"][name].get("vs_above")
        if not c:
            continue
        ci = c.get("ci95") or [None, None]
        nd = 2 if c.get("deciding_metric") == "detour_lateral_rmse_cm" else 3
        w(
            f"| {name} | {c['agent_above']} | {c.get('deciding_metric') or '(all equal)'} "
            f"({c.get('statistic') or '-'}) | {_fmt(c.get('diff'), nd)} | "
            f"[{_fmt(ci[0], nd)}, {_fmt(ci[1], nd)}] | {'yes' if c['tie'] else 'no'} |\n"
        )
    w("\n")
    # seeds
    seeded = [n for n in s["order"] if s["agents"][n].get("seeds")]
    if seeded:
        w("## Spread across training seeds\n\n")
        w(
            "| agent | seed | collision rate | success rate | detour RMSE IQM, cm |\n"
            "|---|---|---|---|---|\n"
        )
        for n in seeded:
            sd = s["agents"][n]["seeds"]
            for m, p in sd["per_seed"].items():
                w(
                    f"| {n} | {m} | {_fmt(p['collision_rate'], 3)} | {_fmt(p['success_rate'], 3)} "
                    f"| {_fmt(p['detour_lateral_rmse_cm_iqm'])} |\n"
                )
            sp = sd["spread"]
            w(
                f"| {n} | min-max (sd) | {_fmt(sp['collision_rate']['min'], 3)}-"
                f"{_fmt(sp['collision_rate']['max'], 3)} ({_fmt(sp['collision_rate']['sd'], 3)}) "
                f"| {_fmt(sp['success_rate']['min'], 3)}-{_fmt(sp['success_rate']['max'], 3)} "
                f"({_fmt(sp['success_rate']['sd'], 3)}) | "
                f"{_fmt(sp['detour_lateral_rmse_cm_iqm']['min'])}-"
                f"{_fmt(sp['detour_lateral_rmse_cm_iqm']['max'])} "
                f"({_fmt(sp['detour_lateral_rmse_cm_iqm']['sd'])}) |\n"
            )
        w("\n")
    # more metrics
    w("## More metrics (mean; IQM for errors)\n\n")
    w(
        "| agent | detour mean \\|e\\| cm | detour max cm | detour p95 cm | heading RMS rad | "
        "time to complete s | extra distance m | steering effort rad/s |\n"
        "|---|---|---|---|---|---|---|---|\n"
    )
    for n in _rows(s):
        a = s["agents"][n]
        w(
            f"| {n} | {_fmt(a['detour_lateral_mean_cm']['iqm'])} | "
            f"{_fmt(a['detour_lateral_max_cm']['iqm'])} | {_fmt(a['detour_lateral_p95_cm']['iqm'])} "
            f"| {_fmt(a['heading_error_rad']['mean'], 4)} | {_fmt(a['time_to_complete_s']['mean'])} "
            f"| {_fmt(a['extra_distance_m']['mean'], 2)} | {_fmt(a['steering_effort']['mean'], 4)} |\n"
        )
    w("\n")
    # strata
    w("## Detour-window lateral RMSE IQM (cm) and collisions by stratum\n\n")
    for key in STRATA_KEYS:
        vals: list[str] = []
        for n in _rows(s):
            for v in s["agents"][n]["per_stratum"].get(key, {}):
                if v not in vals:
                    vals.append(v)
        w(_group_table(s, key, vals, lambda n, k=key: s["agents"][n]["per_stratum"].get(k, {})))
    w(conditions_markdown(s))
    if plots:
        w("## Plots\n\n")
        for p in plots:
            w(f"![{p}]({p})\n\n")
    return out.getvalue()


def conditions_markdown(summary: Mapping[str, Any]) -> str:
    """The spread of each field condition over the run's scenarios and the per-condition
    breakdown (detour RMSE IQM and collisions per level); empty without conditions."""
    spread = (summary.get("conditions") or {}).get("conditions") or {}
    if not spread:
        return ""
    out = io.StringIO()
    w = out.write
    n = summary["conditions"].get("n_scenarios")
    w(f"## Field conditions over the {n} scenarios\n\n")
    w("| condition | unit | min | p25 | median | p75 | max | scenarios per level |\n")
    w("|---|---|---|---|---|---|---|---|\n")
    for key in CONDITION_KEYS:
        c = spread.get(key)
        if not c:
            continue
        nd = 3 if CONDITION_UNITS[key][0] in ("s", "rad/s", "m/s") else 2
        lev = ", ".join(f"{k} {v}" for k, v in c["levels"].items())
        w(
            f"| {key} | {c['unit']} | {_fmt(c['min'], nd)} | {_fmt(c['p25'], nd)} | "
            f"{_fmt(c['median'], nd)} | {_fmt(c['p75'], nd)} | {_fmt(c['max'], nd)} | {lev} |\n"
        )
    w(
        "\nThe slip bias is binned by its magnitude (levels: `tractor_gym.conditions.LEVELS`).\n\n"
        "## Detour-window lateral RMSE IQM (cm) and collisions by field condition\n\n"
    )
    for key in CONDITION_KEYS:
        if not any(key in (summary["agents"][a].get("per_condition") or {}) for a in _rows(summary)):
            continue
        w(
            _group_table(
                summary,
                key,
                LEVEL_ORDER[key],
                lambda n, k=key: (summary["agents"][n].get("per_condition") or {}).get(k, {}),
            )
        )
    return out.getvalue()


def _group_table(
    summary: Mapping[str, Any],
    title: str,
    levels: Sequence[str],
    groups: Callable[[str], Mapping[str, Any]],
) -> str:
    """One ``**title**`` table: a row per agent, a column per level, each cell the detour RMSE
    IQM and the collisions of that agent's episodes at that level (``groups(agent)[level]``)."""
    lines = [f"**{title}**\n\n| agent | " + " | ".join(levels) + " |\n",
             "|---|" + "---|" * len(levels) + "\n"]
    for name in _rows(summary):
        grp = groups(name)
        cells = []
        for lev in levels:
            g = grp.get(lev)
            if not g:
                cells.append("-")
                continue
            c = g["collision_rate"]
            cells.append(f"{_fmt(g['detour_lateral_rmse_cm']['iqm'])} ({c['k']}/{c['n']} coll.)")
        lines.append(f"| {name} | " + " | ".join(cells) + " |\n")
    return "".join(lines) + "\n"


def print_table(summary: Mapping[str, Any]) -> None:
    try:
        if not sys.stdout.isatty():
            raise ImportError
        from rich.console import Console
        from rich.table import Table
    except ImportError:
        print(leaderboard_table(summary))
        for msg in (summary.get("skipped") or {}).values():
            print(msg)
        for line in failed_lines(summary):
            print(line)
        return
    t = Table(title=f"{summary['env_id']} {summary['split']} ({summary['episodes']} scenarios)")
    for col in (
        "rank",
        "agent",
        "map",
        "collisions",
        "success",
        "detour RMSE IQM cm",
        "RMSE IQM cm",
        "speed m/s",
        "P(>paper)",
    ):
        t.add_column(col)
    for name in _rows(summary):
        a = summary["agents"][name]
        poi = (a.get("vs_paper") or {}).get("probability_of_improvement")
        t.add_row(
            _rank_cell(a),
            name,
            "yes" if a["uses_map"] else "no",
            _fmt_rate(a["collision_rate"]),
            _fmt_rate(a["success_rate"]),
            _fmt_ci(a["detour_lateral_rmse_cm"]),
            _fmt(a["lateral_rmse_cm"]["iqm"]),
            _fmt(a["mean_speed_mps"]["mean"], 3),
            "-" if poi is None else f"{poi:.2f}",
        )
    for name, f in (summary.get("failed") or {}).items():
        t.add_row("-", name, "", f"FAILED ({f['errors']} errors)", "", "", "", "", "")
    console = Console()
    console.print(t)
    for msg in (summary.get("skipped") or {}).values():
        console.print(msg)
    for line in failed_lines(summary):
        console.print(line, markup=False)

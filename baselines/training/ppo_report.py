"""The issue-16 quality bar of the learned rows, computed from a leaderboard run (floor 8).

::

    python -m baselines.ppo_report RUN_DIR [--oracle results/oracle/oracle.json] [--out FILE]
                                   [--update-docs | --doc FILE]

For each learned row of :data:`baselines.agents.LEARNED_ROWS` present in ``RUN_DIR/episodes.jsonl``
(``ppo``, ``ppo-mpc-residual``), its seeds averaged per scenario (the row's value on a scenario is
the mean over its seeds), on the scenarios it shares with its reference, with paired bootstrap 95 %
intervals stratified like the leaderboard's (:data:`baselines.evaluation.ranking.BOOTSTRAP_STRATUM`):

- ``ppo`` against the best classical agent that drives the ``pursuit`` mode (:data:`PURSUIT_AGENTS`;
  best = the lowest detour-window lateral RMSE IQM in the same run): the relative IQM difference
  (target <= -15 %), the paired IQM difference's interval (target entirely below 0), collisions (no
  more) and success rate (no lower); per-seed figures; with ``--oracle`` (``baselines.oracle``'s
  ``oracle.json``, the per-scenario best constant in hindsight) on the same split, realism and
  scenarios: the fraction of the gap from the reference to the oracle line it closes, and whether
  (and where) it goes beyond it.
- every other learned row against ``mpc``: the IQM ratio (target <= 1.3; a residual on ``mpc``
  itself: < 1.0 with the paired interval below 0) and collisions (no more than ``mpc``).

Each target is MET / NOT MET with its numbers; where a row misses one, the report breaks the row
and its reference down by field-condition level (``true_conditions``,
:func:`baselines.evaluation.breakdown.condition_levels`) and by difficulty stratum.

The Markdown (naming the command, the commit and the date) is written atomically to ``--out``
(default ``RUN_DIR/ppo_report.md``) and printed; only ``--update-docs`` (or ``--doc FILE``) copies
it between the ``<!-- PPO-REPORT:START -->`` / ``END`` markers of ``docs/ppo.md``. A run directory
whose lock is live (a run in progress) is refused (exit 2); exit codes: :func:`baselines.evaluation.rundir.cli`.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import math
import shlex
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from baselines.evaluation.breakdown import CONDITION_UNITS
from baselines.evaluation.ranking import BOOTSTRAP_STRATUM
from baselines.evaluation.rundir import (
    LOCK_NAME,
    RunDirBusy,
    RunDirError,
    RunLock,
    cli,
    lock_is_stale,
    read_lock,
)
from baselines.evaluation.stats import DEFAULT_RESAMPLES
from baselines.training.quality_bar import (
    DEFAULT_ORACLE,
    METRIC,
    MPC_RATIO_TARGET,
    PURSUIT_AGENTS,
    REL_TARGET,
    TARGET_SCENARIOS,
    compare_rows,
    load_oracle,
    quality_bar,
)
from tractor_gym.utils import atomic_write_text, git_commit

__all__ = [
    "DOCS_PPO",
    "END",
    "METRIC",
    "MPC_RATIO_TARGET",
    "PURSUIT_AGENTS",
    "REL_TARGET",
    "START",
    "compare_rows",
    "load_oracle",
    "main",
    "quality_bar",
    "report_markdown",
    "write_into",
]

START, END = "<!-- PPO-REPORT:START -->", "<!-- PPO-REPORT:END -->"
DOCS_PPO = Path("docs/ppo.md")


# -------------------------------------------------------------------------------- markdown
def _met(ok: bool | None) -> str:
    return "n/a" if ok is None else ("MET" if ok else "NOT MET")


def _f(v: Any, nd: int = 2, sign: bool = False) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:+.{nd}f}" if sign else f"{v:.{nd}f}"


def _pct(v: Any, nd: int = 1, sign: bool = True) -> str:
    if v is None or not math.isfinite(v):
        return "-"
    return f"{100 * v:+.{nd}f} %" if sign else f"{100 * v:.{nd}f} %"


def _ci(c: Sequence[float]) -> str:
    return f"[{_f(c[0], sign=True)}, {_f(c[1], sign=True)}]"


def _cnt(c: Mapping[str, Any]) -> str:
    return f"{c['k']}/{c['n']} ({_pct(c['rate'], sign=False)})"


def _breakdown_md(cmp: Mapping[str, Any], name: str) -> list[str]:
    ref = cmp["reference"]
    lines = [
        "",
        f"Where `{name}` stands against `{ref}`, by field-condition level and difficulty "
        "(detour RMSE IQM, cm; paired IQM difference with an unstratified bootstrap 95 % "
        "interval within the group; collisions and successes over all episodes):",
        "",
        f"| condition | level | scenarios | {name} IQM | {ref} IQM | rel. diff | diff, cm "
        f"(95 % CI) | collisions {name} / {ref} | successes {name} / {ref} |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for g in cmp["breakdown"]:
        unit = CONDITION_UNITS.get(g["key"], ("", 1.0))[0]
        cond = f"{g['key']} ({unit})" if unit else g["key"]
        lines.append(
            f"| {cond} | {g['level']} | {g['n']} | {_f(g['iqm'])} | {_f(g['ref_iqm'])} | "
            f"{_pct(g['rel'])} | {_f(g['diff'], sign=True)} {_ci(g['ci95'])} | "
            f"{g['collisions']['k']}/{g['collisions']['n']} / "
            f"{g['ref_collisions']['k']}/{g['ref_collisions']['n']} | "
            f"{g['successes']['k']}/{g['successes']['n']} / "
            f"{g['ref_successes']['k']}/{g['ref_successes']['n']} |"
        )
    return lines


def _seeds_md(cmp: Mapping[str, Any]) -> list[str]:
    ref = cmp["reference"]
    lines = [
        "",
        f"| seed | detour RMSE IQM, cm | rel. diff vs `{ref}` | paired diff, cm (95 % CI) | "
        "collisions | successes |",
        "|---|---|---|---|---|---|",
    ]
    for mem, s in cmp["per_seed"].items():
        lines.append(
            f"| {mem} | {_f(s['iqm'])} | {_pct(s['rel'])} | {_f(s['diff'], sign=True)} "
            f"{_ci(s['ci95'])} | {_cnt(s['collisions'])} | {_cnt(s['successes'])} |"
        )
    return lines


def _ppo_md(e: Mapping[str, Any]) -> list[str]:
    c, t = e["comparison"], e["targets"]
    ref = c["reference"]
    cands = ", ".join(
        f"`{a}` {_f(v)}" for a, v in sorted(c["candidates"].items(), key=lambda kv: kv[1])
    )
    res = f", a residual on `{e['residual']}`" if e.get("residual") else ""
    lines = [
        f"### `ppo` ({len(e['members'])} seeds{res}): **{_met(e['met'])}**",
        "",
        f"Reference: `{ref}`, the best classical agent driving the `pursuit` mode in this run "
        f"(detour RMSE IQM on the scenarios shared with `ppo`: {cands} cm). "
        f"{len(c['indices'])} paired scenarios; `ppo` {_f(c['iqm'])} cm (seeds averaged per "
        f"scenario; the leaderboard's table pools the seeds' episodes: {_f(c['pooled_iqm'])} cm), "
        f"`{ref}` {_f(c['ref_iqm'])} cm; mean speed {_f(c['mean_speed_mps'], 3)} vs "
        f"{_f(c['ref_mean_speed_mps'], 3)} m/s.",
        "",
        "| target | measured | |",
        "|---|---|---|",
        f"| detour RMSE IQM <= {_pct(REL_TARGET, 0)} vs `{ref}` | {_pct(c['rel'])} "
        f"({_f(c['iqm'])} vs {_f(c['ref_iqm'])} cm) | {_met(t['rel'])} |",
        f"| paired IQM difference's 95 % interval below 0 | {_f(c['diff'], sign=True)} cm "
        f"{_ci(c['ci95'])} | {_met(t['ci'])} |",
        f"| collisions no more than `{ref}` | {_cnt(c['collisions'])} vs "
        f"{_cnt(c['ref_collisions'])} | {_met(t['collisions'])} |",
        f"| success rate no lower than `{ref}` | {_cnt(c['successes'])} vs "
        f"{_cnt(c['ref_successes'])} | {_met(t['success'])} |",
    ]
    lines += _seeds_md(c)
    lines += ["", "Oracle line (per-scenario best constant in hindsight, `baselines.oracle`): "]
    o = e.get("oracle")
    if not o:
        lines[-1] += f"not compared: {e.get('oracle_source')}."
    elif not o["n"]:
        lines[-1] += f"{e['oracle_source']} shares no scenario with the run."
    else:
        lines[-1] += (
            f"{e['oracle_source']}; on the {o['n']} scenarios shared: oracle "
            f"{_f(o['oracle_iqm'])} cm, `{ref}` {_f(o['ref_iqm'])} cm, `ppo` {_f(o['iqm'])} cm. "
            f"`ppo` closes {_pct(o['fraction_closed'], sign=False)} of the {_f(o['gap_cm'])} cm gap"
            f" from `{ref}` to the oracle line; paired IQM difference ppo - oracle "
            f"{_f(o['diff'], sign=True)} cm {_ci(o['ci95'])}; below the oracle's constant on "
            f"{o['scenarios_below_oracle']}/{o['scenarios_compared']} scenarios. "
        )
        os_, ls = o.get("oracle_successes"), o["successes"]
        speed = (
            f"mean speed {_f(o['speed_ratio'], 3)} x nominal vs the oracle's "
            f"{_f(o['oracle_speed_ratio'], 3)} x"
        )
        if os_ is not None:
            speed += f"; successes {_cnt(ls)} vs the oracle's {_cnt(os_)}"
        if o["beyond"]:
            beyond = sorted(
                (g for g in o["levels"] if g["iqm"] < g["oracle_iqm"]),
                key=lambda g: g["iqm"] / g["oracle_iqm"],
            )
            lines[-1] += (
                "It goes **beyond** the line (a policy that adapts within an episode can); "
                "most at "
                + ", ".join(
                    f"{g['key']} {g['level']} ({_f(g['iqm'])} vs {_f(g['oracle_iqm'])} cm, "
                    f"{g['n']} sc.)"
                    for g in beyond[:5]
                )
                + f" ({speed})."
            )
            if os_ is not None and ls["rate"] < os_["rate"] - 1e-12:
                lines[-1] += (
                    " It succeeds less often than the oracle: part of that is accuracy bought "
                    "with speed, not a better tracker."
                )
        else:
            lines[-1] += f"It does not go beyond the line ({speed})."
    if not e["met"]:
        lines += _breakdown_md(c, "ppo")
    return lines


def _second_md(name: str, e: Mapping[str, Any]) -> list[str]:
    c, t = e["comparison"], e["targets"]
    on_mpc = e.get("residual") == "mpc"
    res = f", a residual on `{e['residual']}`" if e.get("residual") else ""
    want = "< 1.0 (a residual on `mpc`)" if on_mpc else f"<= {MPC_RATIO_TARGET}"
    lines = [
        f"### `{name}` ({len(e['members'])} seeds{res}): **{_met(e['met'])}**",
        "",
        f"{len(c['indices'])} paired scenarios; `{name}` {_f(c['iqm'])} cm (seeds averaged per "
        f"scenario; pooled episodes {_f(c['pooled_iqm'])} cm), `mpc` {_f(c['ref_iqm'])} cm; "
        f"mean speed {_f(c['mean_speed_mps'], 3)} vs {_f(c['ref_mean_speed_mps'], 3)} m/s; "
        "paired IQM difference "
        f"{_f(c['diff'], sign=True)} cm {_ci(c['ci95'])}.",
        "",
        "| target | measured | |",
        "|---|---|---|",
        f"| detour RMSE IQM ratio to `mpc` {want} | {_f(c['ratio'], 3)} | {_met(t['ratio'])} |",
    ]
    if "ci" in t:
        lines.append(
            f"| paired IQM difference's 95 % interval below 0 | {_f(c['diff'], sign=True)} cm "
            f"{_ci(c['ci95'])} | {_met(t['ci'])} |"
        )
    lines.append(
        f"| collisions no more than `mpc` | {_cnt(c['collisions'])} vs "
        f"{_cnt(c['ref_collisions'])} | {_met(t['collisions'])} |"
    )
    lines += _seeds_md(c)
    if not e["met"]:
        lines += _breakdown_md(c, name)
    return lines


def report_markdown(bar: Mapping[str, Any], command: str, commit: str | None = None) -> str:
    """The report section (between the doc markers) of a :func:`quality_bar` result."""
    if commit is None:
        commit = git_commit()[:7]
    when = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        START,
        f"_Generated by `{command}` at git {commit}, {when}, from `{bar['run_dir']}` "
        f"(episodes run at git {', '.join(bar.get('episodes_git') or ['?'])}; split "
        f"`{bar['split']}`, realism `{bar['realism']}`; paired bootstrap {bar['resamples']} "
        f"resamples stratified by {BOOTSTRAP_STRATUM}, seed {bar['bootstrap_seed']}; the "
        f"metric: detour-window lateral RMSE)._",
        "",
    ]
    n = max(
        (len(e["comparison"]["indices"]) for e in bar["rows"].values() if "comparison" in e),
        default=0,
    )
    if bar["split"] != "test" or n < TARGET_SCENARIOS or bar["realism"] != "field":
        lines += [
            f"**Not the targets' run**: issue 16's targets are for {TARGET_SCENARIOS} `test` "
            f"scenarios under the default `field` conditions; this run has {n} `{bar['split']}` "
            f"scenarios under `{bar['realism']}`. The verdicts below are this run's only.",
            "",
        ]
    for name, e in bar["rows"].items():
        if "missing" in e:
            lines += [f"### `{name}`: not compared ({e['missing']})", ""]
            continue
        lines += (_ppo_md(e) if name == "ppo" else _second_md(name, e)) + [""]
    lines.append(END)
    return "\n".join(lines)


def write_into(doc: Path, section: str) -> None:
    """Replace the marked section of ``doc`` with ``section`` (appended when it has no markers;
    a new doc is created), atomically."""
    text = doc.read_text() if doc.exists() else f"# PPO\n\n{START}\n{END}\n"
    if START in text and END in text:
        head, rest = text.split(START, 1)
        _, tail = rest.split(END, 1)
        text = head + section + tail
    else:
        text = text.rstrip() + "\n\n" + section + "\n"
    atomic_write_text(doc, text)


# -------------------------------------------------------------------------------------- cli
def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(
        prog="python -m baselines.ppo_report", description=__doc__.split("\n")[0]
    )
    ap.add_argument("run_dir", nargs="?", default="results/leaderboard")
    ap.add_argument(
        "--oracle",
        default=str(DEFAULT_ORACLE),
        help="oracle.json of baselines.oracle on the same split ('none': skip)",
    )
    ap.add_argument("--out", default=None, help="the report file (default RUN_DIR/ppo_report.md)")
    ap.add_argument("--resamples", type=int, default=DEFAULT_RESAMPLES, help="bootstrap resamples")
    ap.add_argument("--doc", default=None, help="also write the section into this markdown file")
    ap.add_argument(
        "--update-docs",
        action="store_true",
        help=f"also write the section into the tracked {DOCS_PPO} (same as --doc {DOCS_PPO})",
    )
    args = ap.parse_args(argv)
    if args.update_docs and args.doc is not None:
        ap.error("give --update-docs or --doc, not both")
    doc = DOCS_PPO if args.update_docs else (Path(args.doc) if args.doc else None)

    def body() -> int:
        run_dir = Path(args.run_dir)
        if not (run_dir / "episodes.jsonl").is_file():
            raise RunDirError(f"{run_dir} is not a leaderboard run directory (no episodes.jsonl)")
        held = read_lock(run_dir / LOCK_NAME)
        if held and not lock_is_stale(held):  # never report a run in progress
            raise RunDirBusy(
                f"{run_dir} is being written by a run (host {held.get('host')}, pid "
                f"{held.get('pid')}): report it when that run has finished"
            )
        if args.resamples < 100:
            raise ValueError(f"--resamples must be >= 100, got {args.resamples}")
        cmd = "python -m baselines.ppo_report " + shlex.join(argv)
        oracle = None if args.oracle.lower() == "none" else Path(args.oracle)
        out = Path(args.out) if args.out else run_dir / "ppo_report.md"
        # writing into the run directory: own it meanwhile (no run starts in it); a report
        # written elsewhere only reads it (a read-only run directory can be reported)
        inside = out.resolve().parent == run_dir.resolve()
        with RunLock(run_dir, cmd) if inside else contextlib.nullcontext():
            bar = quality_bar(run_dir, oracle, resamples=args.resamples)
            md = report_markdown(bar, cmd.strip())
            atomic_write_text(out, md + "\n")
        print(md)
        print(f"wrote {out}", file=sys.stderr)
        if doc is not None:
            write_into(doc, md)
            print(f"wrote the section into {doc}", file=sys.stderr)
        return 0

    return cli("ppo_report", body)


if __name__ == "__main__":
    sys.exit(main())

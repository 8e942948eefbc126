"""Reproduce the paper's tracking results and attribute them to the realism effects (floor 8).

``python -m baselines.reproduce_paper [--out DIR | --update-docs] [--overwrite] [--episodes N]
[--jobs J] [--settings ...] [--quick]`` (``DIR`` default ``results/reproduction``;
``--update-docs``: ``docs/``, the tracked ``docs/reproduction.md``) runs the ``paper`` agent (pure pursuit with the look-ahead rule of
``configs/agents/paper.yaml``, at the scenario's nominal speed) and the other classical agents on
the paper's settings:

- ``sim-1.5``: the ROS/Gazebo simulation (the DF2204 tractor model at 1.5 m/s, section 3.1);
- ``platform-0.5`` / ``-0.8`` / ``-1.0``: the mobile platform (section 3.2);
- ``tractor-0.6`` / ``-0.8`` / ``-1.0``: the DF2204 field test (section 3.3);

each on the shipped scenario (``paper`` / ``paper-platform``, noise seed 0) and on ``N``
deterministic variants of it (obstacle radius, lateral and longitudinal offset perturbed, noise
seed ``k``), under ``ideal``, ``realistic`` and every realism effect alone
(:meth:`tractor_gym.vehicle.Realism.with_only`). It writes ``DIR/reproduction.md`` (generated;
never edit it by hand) and the figures in ``DIR/figures/``: the counterparts of the paper's
Figs. 13-17 per setting family and a look-ahead x speed sensitivity map.

The parts: :mod:`baselines.paper.study` (settings, variants, units of work, aggregation),
:mod:`baselines.paper.tables` and :mod:`baselines.paper.figures` (generated from the study);
this module holds the command line and the discussion, which is written by hand and quotes only
numbers computed from the study or the vehicle presets; the claims it makes are asserted by
``tests/test_reproduce.py`` on a quick run. :func:`run_reproduction` returns a :class:`Study`
(episode records and the aggregated summary) that the tests read instead of the markdown.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import yaml

from baselines.agents.base import agent_config_path
from baselines.evaluation.rundir import claim, cli
from baselines.evaluation.stats import t_interval
from baselines.evaluation.workers import check_jobs
from baselines.paper.figures import write_figures
from baselines.paper.settings import (
    AGENTS,
    EFFECTS,
    LATERAL_FRACTION,
    LONGITUDINAL_FRACTION,
    PLATFORM_OVERALL,
    QUICK_SENS_LOOKAHEAD_WB,
    QUICK_SENS_SPEEDS_MPS,
    RADIUS_SCALE,
    REALISM_LABELS,
    REALISMS,
    SETTINGS,
    Setting,
)
from baselines.paper.study import Study, realism_for, run_study, scenario_variants, summarise
from baselines.paper.tables import tables_markdown
from tractor_gym.utils import atomic_write_text, git_commit
from tractor_gym.vehicle import load_vehicle

__all__ = [
    "AGENTS",
    "EFFECTS",
    "PLATFORM_OVERALL",
    "QUICK_SENS_LOOKAHEAD_WB",
    "QUICK_SENS_SPEEDS_MPS",
    "REALISMS",
    "REALISM_LABELS",
    "SETTINGS",
    "Setting",
    "Study",
    "discussion",
    "main",
    "min_turning_radius_m",
    "realism_for",
    "render_markdown",
    "run_reproduction",
    "scenario_variants",
    "summarise",
    "t_interval",
]


DEFAULT_OUT = Path("results/reproduction")
DOCS_OUT = Path("docs")


def run_reproduction(
    out_dir: str | Path | None = DEFAULT_OUT,
    episodes: int = 10,
    jobs: int = 1,
    settings: Sequence[str] | None = None,
    quick: bool = False,
    progress: bool = True,
    agents: Sequence[str] = AGENTS,
    sensitivity: bool = True,
    command: str | None = None,
    overwrite: bool = False,
) -> Study:
    """Run the study (:func:`baselines.paper.study.run_study`); with ``out_dir`` write
    ``reproduction.md`` and ``figures/*.png`` there (atomically). ``out_dir`` is locked while
    the study runs; replacing an existing ``reproduction.md`` needs ``overwrite``.

    ``quick``: the sensitivity grid shrinks to 3 x 2 cells on the shipped scenario only and the
    figures are drawn at a lower resolution (for the tests)."""
    t0 = time.perf_counter()
    if out_dir is None:
        study = run_study(episodes, jobs, settings, quick, progress, agents, sensitivity)
        study.wall_time_s = time.perf_counter() - t0
        return study
    cmd = command or "python -m baselines.reproduce_paper"
    with claim(
        out_dir,
        marker=("reproduction.md",),
        overwrite=overwrite,
        command=cmd,
        what="reproduction",
    ) as out:
        study = run_study(episodes, jobs, settings, quick, progress, agents, sensitivity)
        study.figures = write_figures(study, out / "figures", dpi=60 if quick else 110)
        study.wall_time_s = time.perf_counter() - t0
        study.markdown_path = out / "reproduction.md"
        atomic_write_text(study.markdown_path, render_markdown(study, cmd, out))
    study.wall_time_s = time.perf_counter() - t0
    return study


def _git_short() -> str:
    c = git_commit()
    return c[:7] if c != "unknown" else c


def render_markdown(study: Study, command: str, out_dir: Path) -> str:
    """The report: header, method, :func:`baselines.paper.tables.tables_markdown`, then the
    hand-written :func:`discussion`."""
    date = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    pa = study.paper_agent
    L = []
    w = L.append
    w("# Reproducing the paper's tracking results\n")
    w(
        f"<!-- GENERATED FILE: do not edit by hand. -->\n"
        f"Generated by `{command}` at git commit `{_git_short()}` on {date}; "
        f"{study.episodes} scenario variants per setting plus the shipped scenario; "
        f"wall time {study.wall_time_s:.0f} s.\n"
    )
    w(
        "Every number below is ours unless the column says *paper*. Ours: the **`paper` agent** "
        f"(pure pursuit, eq. 23, on the verified min-snap reference, look-ahead "
        f"L_d = {pa.get('lookahead_wb')} x wheelbase, target speed {pa.get('speed_ratio')} x the "
        "scenario's nominal speed, which is set to the paper's speed; the rule and the value come "
        "from `configs/agents/paper.yaml`: the fixed look-ahead best on `val` under `realistic` "
        "at the nominal speed, never fitted to the paper's errors). *variants*: mean over "
        f"{study.episodes} deterministic variants of the shipped scenario (obstacle radius x "
        f"U({RADIUS_SCALE[0]:g}, {RADIUS_SCALE[1]:g}), lateral offset up to "
        f"+-{LATERAL_FRACTION:.3g} and longitudinal offset up to +-{LONGITUDINAL_FRACTION:.3g} of "
        "the work width, noise seed = variant number) with a 95 % Student-t interval over the "
        "variants; "
        "*shipped*: the shipped scenario itself (`paper` / `paper-platform`, noise seed 0).\n"
    )
    w(
        "Definitions (our own; see *The paper's inconsistencies*): lateral error e = signed "
        "perpendicular distance of the **true** rear-axle point from the verified min-snap path, "
        "sampled at every 0.1 s control step; **mean |e|** = mean of |e|, **RMSE** = sqrt(mean "
        "e^2) (always >= mean |e|), **max |e|**; heading deviation = true heading - path heading; "
        "steering = the actual front-wheel angle. Nothing is excluded: the tractor starts on the "
        "path at A with the track heading and at the nominal speed, so there is no acquisition "
        "transient. The *detour window* runs from 5 m before the detour's start to 5 m after its "
        "end.\n"
    )

    w(tables_markdown(study, out_dir))
    w(discussion(study))
    return "\n".join(L).rstrip() + "\n"


def _mean(study: Study, k: str, rl: str, agent: str = "paper") -> float:
    try:
        return float(study.summary[k][agent][rl]["lateral_mean_cm"]["mean"])
    except KeyError:
        return math.nan


def _delta(study: Study, k: str, rl: str) -> float:
    try:
        return float(study.effect_delta[k][rl]["mean"])
    except KeyError:
        return math.nan


def min_turning_radius_m(vehicle: str) -> float:
    """R_min = L / tan(delta_max) of a vehicle file (m)."""
    p = load_vehicle(vehicle)[0]
    return p.wheelbase_m / math.tan(p.max_steer_rad)


def L_d_tan(ld_m: float, beta_rad: float) -> float:
    """Steady pure-pursuit offset L_d tan(beta) in cm."""
    return 100.0 * ld_m * math.tan(beta_rad)


def discussion(study: Study) -> str:
    """The discussion: hand-written interpretation; every number is computed from ``study`` or
    the vehicle presets, and each claim is asserted on a quick run by ``tests/test_reproduce.py``
    (``test_effect_directions``, ``test_ideal_below_paper``, ``test_summary_values_and_intervals``)."""
    keys = study.settings
    ld_wb = float(study.paper_agent.get("lookahead_wb", math.nan))
    ld = {v: ld_wb * load_vehicle(v)[0].wheelbase_m for v in ("df2204", "mobile-platform")}
    slip = {v: realism_for(v, "realistic").slip_bias_rad for v in ld}
    r_min = {v: min_turning_radius_m(v) for v in ld}
    ideal_vs = ", ".join(
        f"{k} {_mean(study, k, 'ideal'):.2f} vs {SETTINGS[k].paper['lateral_mean_cm']:g}"
        for k in keys
    )
    slip_meas = ", ".join(f"{k} {_delta(study, k, 'slip'):+.2f}" for k in keys)
    grid = _paper_grid()
    grid_txt = ", ".join(f"{x:g}" for x in grid) + " L" if grid else "unknown"
    w = [
        "## Discussion\n",
        "Interpretation, written by hand. Each claim below is asserted by "
        "`tests/test_reproduce.py` on a quick run; the numbers are computed from this run or "
        "from the vehicle presets.\n",
        "### What the realism effects do (the `paper` agent)\n",
        "- **`ideal` is below the paper** (mean abs(e), ours vs paper, cm: "
        f"{ideal_vs}): the paper's errors are those of a real or Gazebo-simulated vehicle, not "
        "of the kinematic model, whose error sits at the curvature changes of the detour.",
        "- **Side slip** adds a steady offset of about L_d tan(beta): for the bias alone "
        f"{L_d_tan(ld['df2204'], slip['df2204']):.2f} cm on the DF2204 and "
        f"{L_d_tan(ld['mobile-platform'], slip['mobile-platform']):.2f} cm on the platform "
        f"(L_d = {ld_wb:g} L); the bounded walk around the bias adds to it. Measured, slip "
        f"alone minus ideal (cm): {slip_meas}.",
        "- **Dead time and steering lag** compete with pure pursuit's anticipation: at low "
        "speed they can lower the error, once v tau is comparable with L_d they eat the loop's "
        "phase margin and raise it (the actuator speed sweep above; lag alone is worse than "
        "ideal at 2.5 m/s).",
        "- **GNSS / heading noise** raises the error a little; **speed lag and the "
        "acceleration limit** change nothing (the vehicle starts at the nominal speed and the "
        "agent never changes its target).",
        "",
        "### The paper's inconsistencies and what we did\n",
        '- **RMSE below mean |e|**: the paper\'s "RMSE" is below its mean |e| in the '
        "simulation and at two field speeds, impossible for sqrt(mean e^2); we report our own "
        "definitions (RMSE >= mean |e| on every episode) and compare like with like only for "
        "mean |e|.",
        "- **Minimum turning radii** of the paper's tables are impossible with their own "
        "wheelbases and steering limits; we use R_min = L / tan(delta_max): "
        f"{r_min['df2204']:.2f} m for the DF2204 and {r_min['mobile-platform']:.2f} m for the "
        "platform (`docs/vehicles.md`).",
        "- **Unknown look-ahead, obstacle and actuators**: the paper gives neither L_d nor the "
        "obstacle's size and position nor its vehicles' steering dynamics. The `paper` agent "
        f"uses the rule of `configs/agents/paper.yaml` (L_d = {ld_wb:g} x wheelbase, best on "
        f"`val` under `realistic`, grid {grid_txt}), never fitted to the paper's errors; the "
        "variants' intervals show how much the error depends on the assumed obstacle, and the "
        "`realistic` presets are assumptions cited in `docs/vehicles.md`.",
        "- **The simulation used the tractor model** at 1.5 m/s (section 2.2.2), so `sim-1.5` "
        "runs the DF2204 on the `paper` scenario.",
        "- **No acquisition transient**: every episode starts on the path with the track "
        "heading, straight wheels and the nominal speed; nothing is excluded.",
    ]
    return "\n".join(w) + "\n"


def _paper_grid() -> list[float]:
    """The look-ahead grid the `paper` agent was tuned on (configs/agents/paper.yaml)."""
    try:
        data = yaml.safe_load(agent_config_path("paper").read_text()) or {}
        return [float(x) for x in data["tuning"]["grid"]["lookahead_wb"]]
    except (OSError, KeyError, TypeError, ValueError):
        return []


# ------------------------------------------------------------------------------------ CLI
def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(
        prog="python -m baselines.reproduce_paper",
        description="Reproduce the paper's tracking results (docs/reproduction.md + figures).",
    )
    ap.add_argument(
        "--out",
        default=None,
        help=f"output directory (md here, PNGs in figures/; default {DEFAULT_OUT})",
    )
    ap.add_argument(
        "--update-docs",
        action="store_true",
        help=f"write into {DOCS_OUT}/ (the tracked docs/reproduction.md and docs/figures/)",
    )
    ap.add_argument(
        "--overwrite", action="store_true", help="replace an existing reproduction.md in OUT"
    )
    ap.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="scenario variants per setting (default 10; --quick: 2)",
    )
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument(
        "--settings",
        nargs="+",
        default=None,
        choices=list(SETTINGS),
        help="subset of the settings (default: all)",
    )
    ap.add_argument(
        "--quick",
        action="store_true",
        help="small sensitivity grid and low-resolution figures (tests)",
    )
    ap.add_argument("--no-sensitivity", action="store_true", help="skip the L_d x v grid")
    ap.add_argument("--no-progress", action="store_true", help="no tqdm bars")
    args = ap.parse_args(argv)
    episodes = args.episodes if args.episodes is not None else (2 if args.quick else 10)
    command = " ".join(["python -m baselines.reproduce_paper", *argv])
    if args.update_docs and args.out is not None:
        ap.error("--update-docs writes into docs/: give it or --out, not both")
    out = DOCS_OUT if args.update_docs else Path(args.out or DEFAULT_OUT)

    def body() -> int:
        check_jobs(args.jobs)
        study = run_reproduction(
            out_dir=out,
            episodes=episodes,
            jobs=args.jobs,
            settings=args.settings,
            quick=args.quick,
            progress=not args.no_progress,
            sensitivity=not args.no_sensitivity,
            command=command,
            overwrite=args.overwrite or args.update_docs,
        )
        print(
            f"wrote {study.markdown_path} and {len(study.figures)} figures in "
            f"{study.wall_time_s:.1f} s",
            file=sys.stderr,
        )
        return 0

    return cli("reproduce_paper", body, lambda: out)


if __name__ == "__main__":
    raise SystemExit(main())

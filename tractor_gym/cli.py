"""Command line: ``tractor-gym plan SCENARIO [--out plan.json] [--plot plan.png]``, ``tractor-gym
demo``, ``tractor-gym plans fill --split train --indices 0:1000 --store DIR`` (floor 5).

Subcommands live in :data:`COMMANDS` (name -> (configure, run)): adding one is one ``configure``
function (adds its arguments to a subparser) and one ``run`` function (returns the exit code).

Exit codes (:data:`EXIT_CODES`), one meaning each: 0 success; 1 the plan is infeasible, or the
demo's episode did not end in success; 2 bad input or usage (a ``ValueError`` from validation, a
missing or unwritable file, an argparse error: one line on stderr, never a traceback); 3 an
internal error (a bug): ``main`` prints one line naming the file where the traceback was written.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym

from tractor_gym._resources import config_dir
from tractor_gym.plotting import save_plan_figure
from tractor_gym.utils import atomic_write_text

__all__ = ["COMMANDS", "EXIT_CODES", "build_parser", "main", "resolve_scenario"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3
#: exit status -> meaning (also printed by ``tractor-gym --help``)
EXIT_CODES: dict[int, str] = {
    EXIT_OK: "success",
    EXIT_FAILED: "the plan is infeasible / the demo episode did not end in success",
    EXIT_USAGE: "bad input or usage (the message says which; no traceback)",
    EXIT_INTERNAL: "internal error: one line, and the file holding the traceback",
}


def resolve_scenario(spec: str) -> Any:
    """Load a scenario from a file path, or a shipped scenario by name (``paper``)."""
    # start-up: here, not at the top, so that `tractor-gym --help` imports no numba/scipy
    from tractor_gym.scenario import builtin_scenario_path, load_scenario

    p = Path(spec)
    if p.is_dir():
        raise ValueError(f"scenario {spec!r} is a directory; give a .yaml/.yml/.json file")
    if p.exists() or p.suffix or os.sep in spec or "/" in spec:
        return load_scenario(p)
    return load_scenario(builtin_scenario_path(spec))


def _parse_value(text: str) -> Any:
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def _planner_config(pairs: Sequence[str]) -> Any:
    # start-up: here, not at the top, so that `tractor-gym --help` imports no numba/scipy
    from tractor_gym.planning.planner import PlannerConfig

    values: dict[str, Any] = {}
    for item in pairs:
        if "=" not in item:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        key, val = item.split("=", 1)
        values[key.strip()] = _parse_value(val.strip())
    return PlannerConfig.from_dict(values)


def _write_json_atomic(data: Any, path: Path) -> None:
    atomic_write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")


def _check_output(flag: str, path: Path | None) -> None:
    """Fail before any work when ``path`` cannot be written: its folder is missing or it names
    a folder."""
    if path is None:
        return
    if path.is_dir():
        raise ValueError(f"{flag} {str(path)!r} is a directory; give a file name")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise ValueError(f"{flag} {str(path)!r}: folder {str(parent)!r} does not exist")


def summary(plan: Any, name: str = "") -> str:
    """A few lines: status, curvature vs limit, clearance, extra length, times."""
    d = plan.diagnostics
    lines = [f"plan {name}: {plan.status}" if name else f"plan: {plan.status}"]
    if plan.status != "ok":
        lines.append(f"  reason: {plan.reason}")

    def num(key: str, fmt: str) -> str:
        v = d.get(key)
        return "n/a" if v is None else format(v, fmt)

    lines.append(
        f"  max curvature {num('max_curvature', '.4f')} 1/m (limit "
        f"{num('curvature_limit', '.4f')} 1/m, R_min {num('r_min_m', '.3f')} m)"
    )
    lines.append(
        f"  min clearance {num('min_clearance_m', '.3f')} m (limit "
        f"{num('clearance_limit_m', '.3f')} m)"
    )
    sides = (
        ", ".join(
            f"{'left' if det.side > 0 else 'right'} of {list(det.ofc_indices)}"
            for det in plan.detours
        )
        or "none"
    )
    lines.append(
        f"  extra length {num('extra_length_m', '.2f')} m over the "
        f"{plan.track.length:.2f} m track; detours: {sides}"
    )
    rounded = [i for i, r in enumerate(d.get("rounded") or []) if r]
    if rounded:
        lines.append(f"  OFC rounded up to R_min: obstacle(s) {rounded}")
    lines.append(
        f"  QP {d.get('qp_variables', 0)} variables, {d.get('qp_constraints', 0)} "
        f"constraints, {d.get('qp_iterations', 0)} iterations; solve "
        f"{num('solve_time_ms', '.1f')} ms, total {num('total_time_ms', '.1f')} ms"
    )
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# plan
# ---------------------------------------------------------------------------------------------
def _configure_plan(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario",
        help="scenario file (.yaml/.yml/.json) or a shipped name (paper, paper-platform)",
    )
    p.add_argument("--out", type=Path, help="write the plan as JSON here")
    p.add_argument("--plot", type=Path, help="write a PNG figure of the plan here")
    p.add_argument("--vehicle", help="override the scenario's vehicle (preset name)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="planner setting, e.g. --set rounding=tangent (repeatable)",
    )
    p.add_argument("--quiet", action="store_true", help="print nothing on success")


def _run_plan(args: argparse.Namespace) -> int:
    # start-up: here, not at the top, so that `tractor-gym --help` imports no OSQP/numba
    from tractor_gym.planning.planner import plan

    _check_output("--out", args.out)
    _check_output("--plot", args.plot)
    scenario = resolve_scenario(args.scenario)
    config = _planner_config(args.set)
    result = plan(scenario, vehicle=args.vehicle, config=config)
    if args.out is not None:
        _write_json_atomic(result.to_dict(), args.out)
    if args.plot is not None:
        save_plan_figure(result, args.plot, scenario)
    if not args.quiet or result.status != "ok":
        print(summary(result, scenario.name))
    return EXIT_OK if result.status == "ok" else EXIT_FAILED


def _configure_demo(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario",
        nargs="?",
        default="paper",
        help="scenario file or shipped name (default: paper)",
    )
    p.add_argument("--vehicle", default=None, help="vehicle preset (default: the scenario's)")
    p.add_argument("--realism", default="realistic", help="ideal | realistic (default)")
    p.add_argument(
        "--lookahead",
        type=float,
        default=None,
        help="pure-pursuit look-ahead in wheelbases (default: the `paper` agent's, "
        "configs/agents/paper.yaml)",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=None,
        help="speed in m/s (default: the scenario's nominal speed)",
    )
    p.add_argument("--video", type=Path, default=None, help="write an MP4 of the drive")


def _paper_lookahead_wb(default: float = 0.5) -> float:
    """The `paper` agent's tuned look-ahead (wheelbases), read from configs/agents/paper.yaml."""
    import yaml  # start-up: only the demo reads YAML

    path = config_dir() / "agents" / "paper.yaml"
    if not path.is_file():
        return default
    data = yaml.safe_load(path.read_text()) or {}
    return float((data.get("params") or {}).get("lookahead_wb", default))


#: the env's ``termination`` -> how the demo reports the episode's end
_ENDINGS = {
    "success": "success",
    "collision": "collision",
    "boundary": "collision (field boundary)",
    "off_path": "off path",
    "time_limit": "time limit",
    "end_failed": "end reached, not a success (too slow)",
}


def _run_demo(args: argparse.Namespace) -> int:
    """Plan the scenario, drive it with pure pursuit at a fixed look-ahead, print the errors."""
    _check_output("--video", args.video)
    scenario = resolve_scenario(args.scenario)
    vehicle = args.vehicle or (scenario.vehicle if isinstance(scenario.vehicle, str) else "df2204")
    render = "rgb_array" if args.video is not None else None
    env = gym.make(
        "TractorAvoid-v0", config={"vehicle": vehicle, "realism": args.realism}, render_mode=render
    )
    _obs, info = env.reset(seed=0, options={"scenario": scenario.to_dict()})
    mapper = env.unwrapped.action_mapper
    speed = args.speed if args.speed is not None else info["nominal_speed_mps"]
    if args.lookahead is None:
        args.lookahead = _paper_lookahead_wb()
    action = mapper.to_action(args.lookahead * info["wheelbase_m"], speed)
    frames = []
    while True:
        _obs, _r, terminated, truncated, info = env.step(action)
        if render is not None:
            frames.append(env.render())
        if terminated or truncated:
            break
    m = info["episode_metrics"]
    ended = _ENDINGS.get(str(m.get("termination")), str(m.get("termination")))
    print(f"{scenario.name}: vehicle {vehicle}, realism {args.realism}, episode ended: {ended}")
    print(
        f"  look-ahead {args.lookahead:g} wheelbases, speed {speed:g} m/s, "
        f"{m['duration_s']:.1f} s, collisions {m['collisions']}"
    )
    print(
        f"  lateral error, whole track: mean |e| {m['lateral_mean_cm']:.2f} cm, "
        f"RMSE {m['lateral_rmse_cm']:.2f} cm, max {m['lateral_max_cm']:.2f} cm"
    )
    print(
        f"  lateral error, detour window: mean |e| {m['detour_lateral_mean_cm']:.2f} cm, "
        f"RMSE {m['detour_lateral_rmse_cm']:.2f} cm, max {m['detour_lateral_max_cm']:.2f} cm"
    )
    print(f"  min clearance {m['min_clearance_m']:.2f} m")
    if args.video is not None and frames:
        from moviepy import ImageSequenceClip

        ImageSequenceClip(frames, fps=env.metadata.get("render_fps", 10)).write_videofile(
            str(args.video), logger=None
        )
        print(f"  video: {args.video}")
    env.close()
    return EXIT_OK if m.get("success") else EXIT_FAILED


# ---------------------------------------------------------------------------------------------
# plans: fill the on-disk plan store ahead of a long run
# ---------------------------------------------------------------------------------------------
def _index_range(text: str) -> range:
    """``A:B`` (B excluded) or a single index ``A``."""
    try:
        if ":" in text:
            a, _, b = text.partition(":")
            out = range(int(a), int(b))
        else:
            out = range(int(text), int(text) + 1)
    except ValueError:
        raise ValueError(f"--indices must be A:B or A (integers), got {text!r}") from None
    if out.start < 0 or len(out) == 0:
        raise ValueError(f"--indices must be a non-empty range of indices >= 0, got {text!r}")
    return out


def _configure_plans(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=["fill"], help="fill: plan every index not yet stored")
    p.add_argument("--split", default="train", help="train, val or test (default train)")
    p.add_argument("--indices", required=True, help="index range A:B (B excluded), e.g. 0:1000")
    p.add_argument(
        "--store",
        default=None,
        help="store directory (default: $TRACTOR_GYM_PLAN_STORE)",
    )
    p.add_argument(
        "--config",
        default="{}",
        help="the env config as JSON (vehicle and planner select the plans; default {})",
    )
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _fill_chunk(config: dict, store: str, split: str, indices: list[int]) -> tuple[int, int]:
    """Plan ``indices`` of ``split`` into ``store``: (planned, already stored)."""
    # start-up: here, not at the top, so that `tractor-gym --help` imports no env (numba)
    from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

    env = TractorAvoidEnv(config={**config, "split": split}, plan_store=store)
    source, cfg = env.scenarios, env.env_config
    planned = found = 0
    for index in indices:
        before = source.store.hits
        source.generated(split, index, env.config["vehicle"], cfg.planner_config(), 1)
        if source.store.write_error is not None:  # the env carries on; filling cannot
            raise source.store.write_error
        if source.store.hits > before:
            found += 1
        else:
            planned += 1
    return planned, found


def _run_plans(args: argparse.Namespace) -> int:
    from concurrent.futures import ProcessPoolExecutor

    from tqdm import tqdm  # start-up: only this command shows a bar

    # start-up: here, not at the top, so that `tractor-gym --help` imports no numba/scipy
    from tractor_gym import generator
    from tractor_gym.envs.plan_store import PLAN_STORE_ENV

    store = args.store or os.environ.get(PLAN_STORE_ENV)
    if not store:
        raise ValueError(f"--store is required (or set ${PLAN_STORE_ENV})")
    try:
        config = json.loads(args.config)
    except json.JSONDecodeError as exc:
        raise ValueError(f"--config must be JSON: {exc}") from None
    if not isinstance(config, dict):
        raise ValueError(f"--config must be a JSON object, got {args.config!r}")
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    indices = _index_range(args.indices)
    size = generator.split_size(args.split)  # raises for an unknown split
    if size is not None and indices.stop > size:
        raise ValueError(f"--indices {args.indices}: split {args.split} has {size} scenarios")
    # start-up: here, not at the top, so that `tractor-gym --help` imports no env (numba)
    from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

    TractorAvoidEnv(config={**config, "split": args.split}, plan_store=store)  # validates
    chunk = 16
    parts = [list(indices[i:i + chunk]) for i in range(0, len(indices), chunk)]
    planned = found = 0
    bar = tqdm(total=len(indices), unit="plan", disable=args.quiet, desc=f"plans {args.split}")
    try:
        if args.jobs == 1:
            for part in parts:
                a, b = _fill_chunk(config, store, args.split, part)
                planned, found = planned + a, found + b
                bar.update(len(part))
        else:
            with ProcessPoolExecutor(max_workers=args.jobs) as pool:
                futures = [pool.submit(_fill_chunk, config, store, args.split, part)
                           for part in parts]
                for fut, part in zip(futures, parts, strict=True):
                    a, b = fut.result()
                    planned, found = planned + a, found + b
                    bar.update(len(part))
    finally:
        bar.close()
    print(f"plans {args.split} {args.indices}: {planned} planned, {found} already stored "
          f"in {store}")
    return EXIT_OK


Configure = Callable[[argparse.ArgumentParser], None]
Run = Callable[[argparse.Namespace], int]

#: subcommand name -> (help, add-arguments function, run function)
COMMANDS: dict[str, tuple[str, Configure, Run]] = {
    "plan": (
        "plan and verify an obstacle-avoiding path for a scenario",
        _configure_plan,
        _run_plan,
    ),
    "demo": (
        "plan a scenario and drive it with pure pursuit; print the lateral error",
        _configure_demo,
        _run_demo,
    ),
    "plans": (
        "fill the on-disk plan store (plans fill --split train --indices 0:1000 --store DIR)",
        _configure_plans,
        _run_plans,
    ),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tractor-gym",
        description="tractor-gym: obstacle-avoidance benchmark tools",
        epilog="exit status:\n" + "\n".join(f"  {k} {v}" for k, v in EXIT_CODES.items()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (help_text, configure, run) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        configure(p)
        p.set_defaults(_run=run)
    return parser


def _write_traceback(exc: BaseException) -> str:
    """Write ``exc``'s traceback to a new file in the temporary folder; return its path."""
    fd, name = tempfile.mkstemp(prefix="tractor-gym-error-", suffix=".txt")
    with os.fdopen(fd, "w") as fh:
        fh.write("".join(traceback.format_exception(exc)))
    return name


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code (:data:`EXIT_CODES`: 0 ok, 1 infeasible plan or failed
    demo episode, 2 bad input or usage, 3 internal error)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse usage errors (code 2) and --help (code 0)
        return EXIT_USAGE if exc.code not in (0, None) else EXIT_OK
    if getattr(args, "_run", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    prog = f"tractor-gym {args.command}"
    try:
        return int(args._run(args))
    except (ValueError, OSError) as exc:  # the user's input or files: the message is enough
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: one line here, the traceback in a file
        try:
            where = f"traceback in {_write_traceback(exc)}"
        except OSError as err:  # pragma: no cover - no writable temporary folder
            where = f"(could not write the traceback: {err})"
        print(
            f"{prog}: internal error: {type(exc).__name__}: {exc} - {where}; please report it",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

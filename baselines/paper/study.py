"""The paper-reproduction study (floor 8): the scenario variants, the realism variants, the units of work and their aggregation.

:func:`run_study` runs it (every episode through :func:`baselines.evaluation.episodes.run_episode`, over
the process pool of :func:`baselines.evaluation.workers.parallel_map`) and returns a :class:`Study`;
:mod:`baselines.paper.reproduce_paper` writes it up.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from baselines.agents.base import agent_config_path
from baselines.agents.pursuit import ConstantPursuitAgent
from baselines.agents.registry import make_agent
from baselines.evaluation.episodes import make_env, run_episode
from baselines.evaluation.stats import t_interval
from baselines.evaluation.workers import parallel_map
from baselines.paper.settings import (
    ACTUATORS,
    AGENTS,
    EFFECTS,
    EXTRA_REALISMS,
    LATERAL_FRACTION,
    LONGITUDINAL_FRACTION,
    METRICS,
    PAPER_PLANNER,
    QUICK_SENS_LOOKAHEAD_WB,
    QUICK_SENS_SPEEDS_MPS,
    QUICK_SWEEP_REALISMS,
    QUICK_SWEEP_SPEEDS_MPS,
    RADIUS_SCALE,
    REALISMS,
    SENS_LOOKAHEAD_WB,
    SENS_SPEEDS_MPS,
    SETTINGS,
    SWEEP_REALISMS,
    SWEEP_SPEEDS_MPS,
    Setting,
)
from tractor_gym.scenario import builtin_scenario_path
from tractor_gym.utils import did_you_mean
from tractor_gym.vehicle import load_vehicle

__all__ = [
    "REPRODUCTION_PAPER_PARAMS",
    "Study",
    "realism_for",
    "run_study",
    "run_unit",
    "run_units",
    "scenario_variants",
    "summarise",
]

# ------------------------------------------------------------------------------------ variants
def _base_scenario(name: str) -> dict[str, Any]:
    return yaml.safe_load(builtin_scenario_path(name).read_text())


def _perturb(base: Mapping[str, Any], rng: np.random.Generator) -> dict[str, Any]:
    out = dict(base)
    w = float(base["work_width"])
    (circle,) = [o["circle"] for o in base["obstacles"]]
    cx, cy = (float(c) for c in circle["center"])
    r = float(circle["radius"]) * rng.uniform(*RADIUS_SCALE)
    dy = rng.uniform(-1.0, 1.0) * LATERAL_FRACTION * w
    dx = rng.uniform(-1.0, 1.0) * LONGITUDINAL_FRACTION * w
    out["obstacles"] = [
        {"circle": {"center": [round(cx + dx, 3), round(cy + dy, 3)], "radius": round(r, 3)}}
    ]
    return out


def scenario_variants(
    name: str, n: int, vehicle: str, seed: int = 2024, check: bool = True
) -> list[dict[str, Any]]:
    """The shipped scenario ``name`` (index 0) and ``n`` deterministic variants of it.

    Each variant scales the obstacle radius by U(0.6, 1.6) and shifts it laterally by up to
    0.4/3 and longitudinally by up to 2/3 of the work width. With ``check`` a variant the planner
    rejects is re-drawn (from the same generator, so the list is still deterministic).
    """
    if n < 0:
        raise ValueError(f"episodes must be >= 0, got {n}")
    base = _base_scenario(name)
    base["name"] = name
    out = [base]
    rng = np.random.default_rng([seed, sum(map(ord, name))])
    env = None
    if check:
        env = make_env({"vehicle": vehicle, "realism": "ideal", "planner": dict(PAPER_PLANNER)})
    attempts = 0
    while len(out) < n + 1:
        attempts += 1
        if attempts > 20 * (n + 1):
            raise RuntimeError(f"scenario_variants({name!r}): too many infeasible variants")
        cand = _perturb(base, rng)
        cand["name"] = f"{name}-v{len(out)}"
        if env is not None:
            try:
                env.reset(seed=0, options={"scenario": cand})
            except ValueError:
                continue
        out.append(cand)
    if env is not None:
        env.close()
    return out


# ------------------------------------------------------------------------------------- workers
_W: dict[str, Any] = {}


def _presets(vehicle: str) -> Mapping[str, Any]:
    cache = _W.setdefault("presets", {})
    if vehicle not in cache:
        cache[vehicle] = load_vehicle(vehicle)[1]
    return cache[vehicle]


def _group_fields(presets: Mapping[str, Any], effect: str) -> list[str]:
    """The ``Realism`` fields that ``with_only(effect)`` takes from the realistic preset."""
    only = presets["realistic"].with_only(effect)
    ideal = presets["ideal"]
    return [
        f.name
        for f in dataclasses.fields(only)
        if f.name != "integrator" and getattr(only, f.name) != getattr(ideal, f.name)
    ]


def realism_for(vehicle: str, name: str) -> Any:
    """A ``Realism`` of ``vehicle`` by name: ``ideal``, ``realistic``, an effect alone
    (``Realism.with_only``), ``actuators`` (dead time + lag + rate limit) or ``no_<effect>``
    (realistic with that effect's fields set to their ideal values)."""
    presets = _presets(vehicle)
    if name in ("ideal", "realistic"):
        return presets[name]
    if name in EFFECTS:
        return presets["realistic"].with_only(name)
    real, ideal = presets["realistic"], presets["ideal"]
    if name == "actuators":
        keep = {f: getattr(real, f) for e in ACTUATORS for f in _group_fields(presets, e)}
        return dataclasses.replace(ideal, integrator=real.integrator, **keep)
    if name.startswith("no_") and name[3:] in EFFECTS:
        drop = {f: getattr(ideal, f) for f in _group_fields(presets, name[3:])}
        return dataclasses.replace(real, **drop)
    raise ValueError(
        f"realism: unknown name {name!r}{did_you_mean(name, REALISMS)}; valid: "
        f"{', '.join(REALISMS)}"
    )


def _env(vehicle: str, action_type: str) -> Any:
    envs = _W.setdefault("envs", {})
    key = (vehicle, action_type)
    if key not in envs:
        envs[key] = make_env(
            {
                "vehicle": vehicle,
                "realism": "ideal",
                "action_type": action_type,
                "record_trajectory": True,
                "planner": dict(PAPER_PLANNER),
            }
        )
    return envs[key]


#: The paper agent of the reproduction: the fixed look-ahead best on val under ``realistic`` at the
#: nominal speed (configs/agents/paper.yaml until issue 15). The reproduction keeps its own presets
#: (ideal / realistic) and this tuning; the leaderboard's ``paper`` row is tuned under ``field``.
REPRODUCTION_PAPER_PARAMS = {"lookahead_wb": 0.5, "speed_ratio": 1.0}


def _paper_agent() -> Any:
    p = REPRODUCTION_PAPER_PARAMS
    return ConstantPursuitAgent(p["lookahead_wb"], p["speed_ratio"], name="paper")


def _agent(spec: str | tuple[str, float, float]) -> Any:
    if isinstance(spec, tuple):  # ("const", lookahead_wb, speed_ratio)
        return ConstantPursuitAgent(spec[1], spec[2], name="constant")
    if spec == "paper":
        return _paper_agent()
    cache = _W.setdefault("agents", {})
    if spec not in cache:
        cache[spec] = make_agent(spec)
    return cache[spec]


def _episode(
    agent_spec: str | tuple[str, float, float],
    vehicle: str,
    realism: str,
    scenario: Mapping[str, Any],
    noise_seed: int,
    keep_trajectory: bool,
) -> dict[str, Any]:
    """One episode with :func:`baselines.evaluation.episodes.run_episode` (the agent sees the stripped
    info): the given scenario and realism, noise seed ``noise_seed``."""
    agent = _agent(agent_spec)
    action_type = (getattr(agent, "env_config", {}) or {}).get("action_type", "pursuit")
    env = _env(vehicle, action_type)
    options = {"scenario": dict(scenario), "config": {"realism": realism_for(vehicle, realism)}}
    result, reset_meta = run_episode(env, agent, noise_seed, options=options)
    ref = reset_meta["reference"]
    scen = reset_meta["scenario"]
    m = result["metrics"]
    tr = m["trajectory"]
    e_cm = np.abs(np.asarray(tr["lateral_error"], float)) * 100.0
    rec: dict[str, Any] = {
        k: float(m[k])
        for k in (
            "lateral_mean_cm",
            "lateral_rmse_cm",
            "lateral_max_cm",
            "lateral_p95_cm",
            "detour_lateral_mean_cm",
            "detour_lateral_rmse_cm",
            "detour_lateral_max_cm",
            "heading_min_rad",
            "heading_max_signed_rad",
            "steer_min_rad",
            "steer_max_rad",
            "steering_effort_rps",
            "mean_speed_mps",
        )
    }
    rec.update(
        termination=str(m["termination"]),
        success=bool(m["success"]),
        collisions=int(m["collisions"]),
        n_samples=int(e_cm.size),
        abs_sum_cm=float(e_cm.sum()),
        abs_sq_sum_cm2=float((e_cm * e_cm).sum()),
    )
    if keep_trajectory:
        s = np.asarray(ref["s"], float)
        keep = np.unique(np.searchsorted(s, np.arange(0.0, s[-1] + 1e-9, 0.25)).clip(0, s.size - 1))
        rec["trajectory"] = {
            k: np.asarray(tr[k], float).astype(np.float32)
            for k in ("t", "x", "y", "lateral_error", "heading_error", "steer")
        }
        rec["reference"] = {
            "x": np.asarray(ref["x"], float)[keep],
            "y": np.asarray(ref["y"], float)[keep],
        }
        rec["obstacles"] = [o.as_polygon(48) for o in scen.obstacles]
    return rec


def _track_unit(unit: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Every (agent, realism) pair of one (setting, variant)."""
    setting: Setting = SETTINGS[unit["setting"]]
    scen = dict(unit["scenario"])
    scen["speed"] = setting.speed_mps
    scen["vehicle"] = setting.vehicle
    out = []
    for agent, realism in unit["runs"]:
        keep = unit["variant"] == 0 and agent == "paper" and realism in ("ideal", "realistic")
        base = {
            "kind": "track",
            "setting": setting.key,
            "agent": agent,
            "realism": realism,
            "variant": unit["variant"],
        }
        try:
            rec = _episode(agent, setting.vehicle, realism, scen, unit["variant"], keep)
        except Exception as exc:  # an agent that fails is reported, not fatal
            rec = {"error": f"{type(exc).__name__}: {exc}"}
        out.append({**base, **rec})
    return out


def _sens_unit(unit: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Every look-ahead of one (speed, variant) of the sensitivity grid."""
    scen = dict(unit["scenario"])
    scen["speed"] = unit["speed_mps"]
    out = []
    for ld in unit["lookaheads_wb"]:
        rec = _episode(("const", ld, 1.0), "df2204", "realistic", scen, unit["variant"], False)
        out.append(
            {
                "kind": "sens",
                "lookahead_wb": ld,
                "speed_mps": unit["speed_mps"],
                "variant": unit["variant"],
                **rec,
            }
        )
    return out


def _sweep_unit(unit: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Every realism of one (speed, variant) of the actuator speed sweep (`paper` agent)."""
    scen = dict(unit["scenario"])
    scen["speed"] = unit["speed_mps"]
    out = []
    for rl in unit["realisms"]:
        rec = _episode("paper", "df2204", rl, scen, unit["variant"], False)
        out.append(
            {
                "kind": "sweep",
                "realism": rl,
                "speed_mps": unit["speed_mps"],
                "variant": unit["variant"],
                **rec,
            }
        )
    return out


def _unit_size(u: Mapping[str, Any]) -> int:
    return len(u["runs"] if u["kind"] == "track" else u.get("lookaheads_wb") or u["realisms"])


def run_unit(unit: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The records of one unit of work (a pool task of :func:`run_units`)."""
    fn = {"track": _track_unit, "sens": _sens_unit, "sweep": _sweep_unit}[unit["kind"]]
    return fn(unit)


def run_units(units: Sequence[Mapping[str, Any]], jobs: int, progress: bool) -> list[dict]:
    """Every unit's records, over ``jobs`` processes of :func:`baselines.evaluation.workers.parallel_map`."""
    total = sum(_unit_size(u) for u in units)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, desc="episodes", unit="ep", dynamic_ncols=True, file=sys.stderr)
    records: list[dict] = []

    def done(recs: list[dict]) -> None:
        records.extend(recs)
        if bar is not None:
            bar.update(len(recs))

    _W.clear()
    try:
        parallel_map(run_unit, units, jobs, done)
    finally:
        _W.clear()
        if bar is not None:
            bar.close()
    return records


# ------------------------------------------------------------------------------------ statistics
def _agg(recs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Summary of one (setting, agent, realism): t intervals over the variants (k >= 1), the
    shipped scenario's own value (k = 0)."""
    ok = [r for r in recs if "error" not in r]
    own = next((r for r in ok if r["variant"] == 0), None)
    var = [r for r in ok if r["variant"] != 0]
    out: dict[str, Any] = {
        "n_variants": len(var),
        "errors": [r["error"] for r in recs if "error" in r],
    }
    for k in (*METRICS, "lateral_p95_cm", "steering_effort_rps", "mean_speed_mps"):
        mean, lo, hi = t_interval(r[k] for r in var)
        out[k] = {"mean": mean, "lo": lo, "hi": hi, "paper_scenario": own[k] if own else math.nan}
    for name, (a, b) in {
        "heading": ("heading_min_rad", "heading_max_signed_rad"),
        "steer": ("steer_min_rad", "steer_max_rad"),
    }.items():
        out[name] = {
            "mean": (t_interval(r[a] for r in var)[0], t_interval(r[b] for r in var)[0]),
            "extreme": (
                min((r[a] for r in var), default=math.nan),
                max((r[b] for r in var), default=math.nan),
            ),
            "paper_scenario": (own[a], own[b]) if own else (math.nan, math.nan),
        }
    out["successes"] = sum(bool(r["success"]) for r in ok)
    out["n"] = len(ok)
    out["terminations"] = sorted({r["termination"] for r in ok if not r["success"]})
    return out


def summarise(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Aggregate the track records: ``summary[setting][agent][realism]`` (see :func:`_agg`),
    ``effect_delta[setting][realism]`` (paired difference to ``ideal`` of mean |e| over the
    variants), ``platform_overall`` and ``sensitivity``."""
    track = [r for r in records if r.get("kind") == "track"]
    summary: dict[str, dict[str, dict[str, Any]]] = {}
    groups: dict[tuple[str, str, str], list] = {}
    for r in track:
        groups.setdefault((r["setting"], r["agent"], r["realism"]), []).append(r)
    for (s, a, rl), recs in sorted(groups.items()):
        summary.setdefault(s, {}).setdefault(a, {})[rl] = _agg(recs)

    # paired differences (same variant, same noise seed) to ideal, paper agent
    delta: dict[str, dict[str, Any]] = {}
    for s in summary:
        base = {
            r["variant"]: r
            for r in groups.get((s, "paper", "ideal"), [])
            if "error" not in r and r["variant"] != 0
        }
        for rl in REALISMS:
            recs = [
                r
                for r in groups.get((s, "paper", rl), [])
                if "error" not in r and r["variant"] in base
            ]
            d = [r["lateral_mean_cm"] - base[r["variant"]]["lateral_mean_cm"] for r in recs]
            mean, lo, hi = t_interval(d)
            delta.setdefault(s, {})[rl] = {"mean": mean, "lo": lo, "hi": hi}

    # the platform's pooled |e| over its three speeds (the paper: mean 4.81, sd 3.07 cm)
    overall: dict[str, Any] = {}
    for rl in ("ideal", "realistic"):
        per_var: dict[int, list[float]] = {}
        for r in track:
            if (
                r["agent"] == "paper"
                and r["realism"] == rl
                and "error" not in r
                and SETTINGS[r["setting"]].family == "platform"
            ):
                acc = per_var.setdefault(r["variant"], [0.0, 0.0, 0.0, 0])
                acc[0] += r["n_samples"]
                acc[1] += r["abs_sum_cm"]
                acc[2] += r["abs_sq_sum_cm2"]
                acc[3] += 1
        means, sds = {}, {}
        for k, (n, s1, s2, cnt) in per_var.items():
            if cnt < 3 or n < 2:
                continue
            mu = s1 / n
            means[k] = mu
            sds[k] = math.sqrt(max(s2 / n - mu * mu, 0.0) * n / (n - 1))
        if means:
            overall[rl] = {
                "mean_cm": t_interval(v for k, v in means.items() if k != 0),
                "sd_cm": t_interval(v for k, v in sds.items() if k != 0),
                "paper_scenario": (means.get(0, math.nan), sds.get(0, math.nan)),
            }

    sens = [r for r in records if r.get("kind") == "sens"]
    grid: dict[str, Any] = {}
    if sens:
        lds = sorted({r["lookahead_wb"] for r in sens})
        vs = sorted({r["speed_mps"] for r in sens})
        shape = (len(vs), len(lds))
        arr = {
            k: np.full(shape, np.nan)
            for k in ("lateral_mean_cm", "detour_lateral_mean_cm", "steering_effort_rps", "fail")
        }
        kinds = [["" for _ in lds] for _ in vs]
        short = {"collision": "coll.", "boundary": "coll.", "off_path": "off"}
        for i, v in enumerate(vs):
            for j, ld in enumerate(lds):
                cell = [r for r in sens if r["speed_mps"] == v and r["lookahead_wb"] == ld]
                for k in ("lateral_mean_cm", "detour_lateral_mean_cm", "steering_effort_rps"):
                    arr[k][i, j] = float(np.mean([r[k] for r in cell]))
                arr["fail"][i, j] = float(np.mean([not r["success"] for r in cell]))
                bad = [
                    short.get(r["termination"], r["termination"]) for r in cell if not r["success"]
                ]
                if bad:
                    kinds[i][j] = max(set(bad), key=bad.count)
        grid = {"lookahead_wb": lds, "speeds_mps": vs, "n": len(sens) // (len(lds) * len(vs))}
        grid.update(arr)
        grid["fail_kind"] = kinds
    return {
        "summary": summary,
        "effect_delta": delta,
        "platform_overall": overall,
        "sensitivity": grid,
    }


# ------------------------------------------------------------------------------------ the study
@dataclass
class Study:
    """What :func:`run_reproduction` returns."""

    records: list[dict[str, Any]]
    summary: dict[str, Any]
    effect_delta: dict[str, Any]
    platform_overall: dict[str, Any]
    sensitivity: dict[str, Any]
    sweep: dict[str, Any]
    settings: list[str]
    agents: list[str]
    agent_notes: dict[str, str]
    paper_agent: dict[str, Any]
    episodes: int
    wall_time_s: float
    agent_params: dict[str, Any] = field(default_factory=dict)
    markdown_path: Path | None = None
    figures: list[Path] = field(default_factory=list)


def _available_agents(names: Sequence[str]) -> tuple[list[str], dict[str, str], dict[str, Any]]:
    """The agents that load (with their parameters), and a note for each that did not or that
    runs on built-in defaults."""
    ok, notes, params = [], {}, {}
    for name in names:
        try:
            agent = _paper_agent() if name == "paper" else make_agent(name)
            params[name] = agent.params()
            ok.append(name)
            if not agent_config_path(name).is_file():
                notes[name] = "no configs/agents file: built-in default parameters"
        except Exception as exc:
            notes[name] = f"skipped: {type(exc).__name__}: {exc}"
    if "paper" not in ok:
        raise RuntimeError(f"the paper agent failed to load: {notes.get('paper')}")
    return ok, notes, params


def run_study(
    episodes: int = 10,
    jobs: int = 1,
    settings: Sequence[str] | None = None,
    quick: bool = False,
    progress: bool = True,
    agents: Sequence[str] = AGENTS,
    sensitivity: bool = True,
) -> Study:
    """Run every episode of the study and aggregate it (nothing is written).

    ``quick``: the sensitivity grid shrinks to 3 x 2 cells on the shipped scenario only, and the
    speed sweep to 2 speeds x 2 realisms (for the tests)."""
    t0 = time.perf_counter()
    keys = list(SETTINGS) if not settings else list(settings)
    for k in keys:
        if k not in SETTINGS:
            hint = did_you_mean(k, SETTINGS)
            raise ValueError(f"settings: unknown setting {k!r}{hint}; valid: {', '.join(SETTINGS)}")
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    names, notes, params = _available_agents(agents)

    variants: dict[str, list[dict[str, Any]]] = {}
    for k in keys:
        s = SETTINGS[k]
        if s.scenario not in variants:
            variants[s.scenario] = scenario_variants(s.scenario, episodes, s.vehicle)

    runs = [("paper", rl) for rl in REALISMS] + [
        (a, rl) for a in names if a != "paper" for rl in EXTRA_REALISMS
    ]
    units: list[dict[str, Any]] = [
        {"kind": "track", "setting": k, "variant": i, "scenario": scen, "runs": runs}
        for k in keys
        for i, scen in enumerate(variants[SETTINGS[k].scenario])
    ]
    if sensitivity:
        fam = variants.get("paper") or scenario_variants("paper", episodes, "df2204")
        lds = QUICK_SENS_LOOKAHEAD_WB
        if not quick:
            own = float(params["paper"].get("lookahead_wb", SENS_LOOKAHEAD_WB[0]))
            lds = tuple(sorted({*SENS_LOOKAHEAD_WB, own}))
        vs = QUICK_SENS_SPEEDS_MPS if quick else SENS_SPEEDS_MPS
        sens_scen = fam[:1] if quick else fam
        units += [
            {"kind": "sens", "speed_mps": v, "variant": i, "scenario": scen, "lookaheads_wb": lds}
            for v in vs
            for i, scen in enumerate(sens_scen)
        ]
        sw_v = QUICK_SWEEP_SPEEDS_MPS if quick else SWEEP_SPEEDS_MPS
        sw_r = QUICK_SWEEP_REALISMS if quick else SWEEP_REALISMS
        units += [
            {"kind": "sweep", "speed_mps": v, "variant": i, "scenario": scen, "realisms": sw_r}
            for v in sw_v
            for i, scen in enumerate(sens_scen)
        ]
    # longest units first (slow speeds drive longest) so the pool ends evenly
    units.sort(key=lambda u: -_unit_size(u) / _unit_speed(u))
    records = run_units(units, jobs, progress)
    records.sort(
        key=lambda r: (r["kind"], str(r.get("setting")), str(r.get("agent")), r["variant"])
    )
    agg = summarise(records)
    study = Study(
        records=records,
        summary=agg["summary"],
        effect_delta=agg["effect_delta"],
        platform_overall=agg["platform_overall"],
        sensitivity=agg["sensitivity"],
        sweep=_sweep_summary(records),
        settings=keys,
        agents=names,
        agent_notes=notes,
        paper_agent=params["paper"],
        agent_params=params,
        episodes=episodes,
        wall_time_s=time.perf_counter() - t0,
    )
    return study


def _unit_speed(u: Mapping[str, Any]) -> float:
    if u["kind"] == "track":
        return SETTINGS[u["setting"]].speed_mps
    return float(u["speed_mps"])


def _sweep_summary(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """``sweep[realism][speed]``: mean |e| (t interval over every scenario of the family, the
    shipped one included), max |e| mean, failures."""
    out: dict[str, Any] = {}
    sw = [r for r in records if r.get("kind") == "sweep"]
    for rl in dict.fromkeys(r["realism"] for r in sw):
        for v in sorted({r["speed_mps"] for r in sw if r["realism"] == rl}):
            cell = [r for r in sw if r["realism"] == rl and r["speed_mps"] == v]
            mean, lo, hi = t_interval(r["lateral_mean_cm"] for r in cell)
            out.setdefault(rl, {})[v] = {
                "lateral_mean_cm": {"mean": mean, "lo": lo, "hi": hi},
                "lateral_max_cm": float(np.mean([r["lateral_max_cm"] for r in cell])),
                "failed": sum(not r["success"] for r in cell),
                "n": len(cell),
            }
    return out

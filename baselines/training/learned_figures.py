"""What a learned agent does, in pictures (matplotlib, Agg; each PNG written atomically) (floor 8).

::

    python -m baselines.learned_figures actions RUN_OR_MODEL_DIR [--split test] [--indices 3,17,42]
                                                 [--out results/figures/ppo_actions.png]
    python -m baselines.learned_figures curves DIR [DIR ...] [--out results/figures/learning_curves.png]

``actions``: a few episodes of a trained run (a model directory, or a folder of ``seed*/`` model
directories: ``--seed`` picks one) driven through the leaderboard's episode path
(:func:`baselines.agents.base.agent_info`, the same reset / act / step order as
:func:`baselines.evaluation.episodes.run_episode`), plotted along the station ``s`` (m, the true rear axle
projected onto the agent's reference): the look-ahead it chose (m; for a residual on a pursuit
agent also the base rule's look-ahead, e.g. ``adaptive-pp``'s ``clamp(v t_la, L_min, L_max)``), the
commanded speed / nominal (and the base's), the reference curvature (1/m) and the true lateral
error (cm), detour windows shaded; each column titled with the scenario's true conditions. A
``steering``-mode agent shows its steering command instead of the look-ahead, and a residual on a
steering agent (``mpc``) the base steering and the residual.

``curves``: the learning curves of several runs on one figure (one line per run, legend outside):
the training episode reward (moving mean), the evaluation's detour RMSE where the run recorded it
(an ``evaluations.npz`` key ``detour_lateral_rmse_cm`` or a ``learning_curve.csv`` series
``eval_detour_rmse_cm``), else its mean reward, and the evaluation success rate, over timesteps
(``learning_curve.csv`` / ``evaluations.npz`` as :func:`baselines.training.curves.write_learning_curve`
and SB3's ``EvalCallback`` write them).
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.agents import sb3_io
from baselines.agents.base import Agent, action_mapper_from, agent_info
from baselines.agents.learned import load_model_dir
from baselines.evaluation.episodes import effective_config, make_env
from baselines.evaluation.rundir import cli
from baselines.evaluation.workers import evaluate
from tractor_gym.conditions import FieldConditions
from tractor_gym.geometry import ReferencePath
from tractor_gym.limits import read_yaml_file
from tractor_gym.utils import atomic_write_bytes, did_you_mean

__all__ = [
    "DEFAULT_ACTIONS_OUT",
    "DEFAULT_CURVES_OUT",
    "DEFAULT_INDICES",
    "actions_figure",
    "curves_figure",
    "main",
    "read_curves",
    "resolve_model",
    "trace_episode",
]

DEFAULT_INDICES = (3, 17, 42)
DEFAULT_ACTIONS_OUT = Path("results/figures/ppo_actions.png")
DEFAULT_CURVES_OUT = Path("results/figures/learning_curves.png")
SUCCESS_RATIO = 0.95  # the success rule's speed line (baselines.evaluation.records.SUCCESS_MIN_SPEED_RATIO)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    _plt().close(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_bytes(path, buf.getvalue())


# --------------------------------------------------------------------------------- episodes
def resolve_model(path: str | Path, seed: str | None = None) -> Path:
    """The model directory of ``path``: itself when it holds a model, else its ``seed*/`` model
    directory named ``seed`` (default: the first)."""
    path = Path(path)
    if sb3_io.is_model_dir(path):
        return path
    dirs = sorted(
        (d for d in path.glob("seed*") if sb3_io.is_model_dir(d)),
        key=lambda d: (len(d.name), d.name),
    )
    if not dirs:
        raise ValueError(
            f"{path}: no model (agent.json + policy.npz) here or in its seed*/ folders"
        )
    if seed is None:
        return dirs[0]
    for d in dirs:
        if d.name == seed:
            return d
    names = [d.name for d in dirs]
    raise ValueError(f"--seed {seed!r} is not in {path}{did_you_mean(seed, names)}; valid: {names}")


_PATH_FIELDS = ("x", "y", "s", "heading", "curvature")  # info["reference"] -> ReferencePath


def trace_episode(
    agent: Agent,
    index: int,
    split: str = "test",
    realism: Any = "field",
    vehicle: str = "df2204",
) -> dict[str, Any]:
    """One episode of ``agent`` on ``split`` scenario ``index`` and what it commanded, per
    control step: ``s_m`` (station), ``lookahead_m`` / ``steer_cmd_rad`` (applied), ``speed_ratio``
    (target speed / nominal), ``speed_mps`` (sensed), ``curvature_inv_m`` (reference at ``s``),
    ``lateral_cm`` (true), and for a residual ``base_first`` (the base's look-ahead m or steering
    rad) and ``base_speed_ratio``; plus ``windows`` (detour windows, m), ``conditions``, ``metrics``,
    ``strata``, ``action_type``, ``residual``, ``wheelbase_m``, ``action_ranges``."""
    env = make_env(effective_config(agent, split, vehicle, realism))
    try:
        obs, info = env.reset(seed=int(index), options={"index": int(index)})
        a_info = agent_info(info, agent, env)
        first_info = a_info  # the reset's: reference, detour windows, strata
        mapper = action_mapper_from(a_info)
        ref = a_info["reference"]
        path = ReferencePath(**{k: np.asarray(ref[k], float) for k in _PATH_FIELDS})
        nominal = float(info["nominal_speed_mps"])
        cond = FieldConditions.from_flat(info).to_dict()
        residual = getattr(getattr(agent, "spec", None), "residual", None)
        agent.reset(a_info)
        cols: dict[str, list[float]] = {
            k: []
            for k in (
                "s_m",
                "first",
                "speed_ratio",
                "speed_mps",
                "lateral_cm",
                "base_first",
                "base_speed_ratio",
            )
        }
        k = 0
        while True:
            action = agent.act(obs, a_info)
            if residual is not None:  # what the base commanded this step, before the residual
                b0, b1 = mapper.to_physical(agent.interface.base_action)
                cols["base_first"].append(b0)
                cols["base_speed_ratio"].append(b1 / nominal)
            obs, _r, terminated, truncated, info = env.step(action)
            x, y = float(info["true_pose"][0]), float(info["true_pose"][1])
            s, *_, k = path.project_near(x, y, k)
            cols["s_m"].append(s)
            pursuit = mapper.kind == "pursuit"
            cols["first"].append(float(info["lookahead_m"] if pursuit else info["steer_cmd_rad"]))
            cols["speed_ratio"].append(float(info["target_speed_mps"]) / nominal)
            cols["speed_mps"].append(float(info["speed_mps"]))
            cols["lateral_cm"].append(100.0 * float(info["true_lateral_error"]))
            if terminated or truncated:
                break
            a_info = agent_info(info, agent)
        out: dict[str, Any] = {k: np.asarray(v, float) for k, v in cols.items()}
        out["curvature_inv_m"] = np.interp(out["s_m"], path.s, path.curvature)
        out.update(
            index=int(index),
            split=split,
            action_type=mapper.kind,
            residual=residual,
            windows=[(float(a), float(b)) for a, b in first_info.get("detour_windows", ())],
            conditions=cond,
            nominal_speed_mps=nominal,
            wheelbase_m=float(first_info["wheelbase_m"]),
            action_ranges={k: tuple(map(float, v)) for k, v in mapper.ranges.items()},
            metrics=dict(info["episode_metrics"]),
            strata=dict(first_info.get("strata") or {}),
        )
        key = "lookahead_m" if mapper.kind == "pursuit" else "steer_cmd_rad"
        out[key] = out.pop("first")
        if residual is None:
            out.pop("base_first"), out.pop("base_speed_ratio")
        else:
            out["base_" + key] = out.pop("base_first")
        return out
    finally:
        env.close()


def _conditions_title(t: Mapping[str, Any]) -> str:
    c, m = t["conditions"], t["metrics"]
    st = t.get("strata") or {}
    head = f"{t['split']} #{t['index']}"
    if st:
        head += f" ({st.get('difficulty', '?')}, {st.get('n_obstacles', '?')} obstacles)"
    rmse = m.get("detour_lateral_rmse_cm")
    head += f": detour RMSE {rmse:.1f} cm" if rmse is not None else ""
    return (
        f"{head}\ndead time {c['dead_time_s']:.2f} s, lag {c['steer_tau_s']:.2f} s, rate "
        f"{c['steer_rate_max_rps']:.2f} rad/s,\nslip {math.degrees(c['slip_bias_rad']):+.1f} deg, "
        f"nominal {c['nominal_speed_mps']:.2f} m/s"
    )


def _min_span(ax: Any, span: float) -> None:
    """Widen the y-axis to at least ``span`` around its data (noise is not magnified)."""
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * span, mid + 0.5 * span)


def actions_figure(
    traces: Sequence[Mapping[str, Any]], out: str | Path, label: str = "learned"
) -> Path:
    """The per-episode panels of :func:`trace_episode` results (one column per episode)."""
    plt = _plt()
    n = len(traces)
    if n == 0:
        raise ValueError("actions_figure needs at least one episode")
    fig, axes = plt.subplots(4, n, figsize=(max(5.2 * n, 8.0), 10.5), sharex="col", squeeze=False)
    extra_handles: list[Any] = []
    for j, t in enumerate(traces):
        s = t["s_m"]
        ax = axes[:, j]
        base = t.get("residual")
        if t["action_type"] == "pursuit":
            ax[0].plot(s, t["lookahead_m"], color="C0", label=f"{label}: look-ahead")
            if "base_lookahead_m" in t:
                ax[0].plot(s, t["base_lookahead_m"], color="0.35", ls="--", label=f"{base} rule")
            ax[0].set_ylabel("look-ahead, m")
        else:
            cmd = np.degrees(t["steer_cmd_rad"])
            if "base_steer_cmd_rad" in t:
                b = np.degrees(t["base_steer_cmd_rad"])
                ax[0].plot(s, b, color="0.35", ls="--", label=f"{base} steering")
                twin = ax[0].twinx()  # the residual is small next to the steering: own scale
                twin.plot(s, cmd - b, color="C0", lw=1.0, label=f"{label}: residual (right axis)")
                twin.set_ylabel("residual, deg", color="C0")
                extra_handles += twin.get_legend_handles_labels()[0] if j == 0 else []
            else:
                ax[0].plot(s, cmd, color="C0", label=f"{label}: steering command")
            ax[0].set_ylabel("steering, deg")
        ax[1].plot(s, t["speed_ratio"], color="C1", label=f"{label}: target speed")
        if "base_speed_ratio" in t:
            ax[1].plot(s, t["base_speed_ratio"], color="0.35", ls="--", label=f"{base} speed")
        ax[1].axhline(SUCCESS_RATIO, color="C3", lw=0.8, ls=":", label="0.95 (success rule)")
        ax[1].set_ylabel("speed / nominal")
        ax[2].plot(s, t["curvature_inv_m"], color="C2")
        ax[2].set_ylabel("reference curvature, 1/m")
        ax[3].plot(s, t["lateral_cm"], color="C4")
        ax[3].axhline(0.0, color="0.6", lw=0.6)
        ax[3].set_ylabel("lateral error (true), cm")
        ax[3].set_xlabel("station s, m")
        for a in ax:
            for w0, w1 in t["windows"]:
                a.axvspan(w0, w1, color="0.85", zorder=0)
            a.grid(alpha=0.3)
        ax[0].set_title(_conditions_title(t), fontsize=9)
        _min_span(ax[1], 0.06)  # speed / nominal: a near-constant speed is not magnified
        if t["action_type"] == "pursuit":
            _min_span(ax[0], 0.2)  # look-ahead, m
    h0, _l0 = axes[0, 0].get_legend_handles_labels()
    h1, _l1 = axes[1, 0].get_legend_handles_labels()
    from matplotlib.patches import Patch

    handles = [*h0, *extra_handles, *h1, Patch(color="0.85", label="detour window (obstacle)")]
    fig.legend(
        handles=handles,
        loc="lower center",
        ncol=min(6 if n > 1 else 3, len(handles)),
        bbox_to_anchor=(0.5, -0.04),
        frameon=False,
    )
    fig.tight_layout()
    return _save(fig, Path(out))


# ----------------------------------------------------------------------------------- curves
def read_curves(run: str | Path) -> dict[str, Any]:
    """A run's learning curves: ``train`` (timesteps, episode reward), ``eval_reward`` (timesteps,
    mean), ``eval_success`` (timesteps, rate) and ``eval_detour_rmse_cm`` (timesteps, mean) where
    recorded, from ``learning_curve.csv`` and ``evaluations.npz``; missing series are empty."""
    run = Path(run)
    series: dict[str, list[tuple[float, float]]] = {
        "train": [],
        "eval_reward": [],
        "eval_success": [],
        "eval_detour_rmse_cm": [],
    }
    names = {
        "train_episode_reward": "train",
        "eval_mean_reward": "eval_reward",
        "eval_success_rate": "eval_success",
        "eval_detour_rmse_cm": "eval_detour_rmse_cm",
    }
    lc = run / "learning_curve.csv"
    if lc.is_file():
        with lc.open() as fh:
            for r in csv.DictReader(fh):
                key = names.get(r["series"])
                if key is not None:
                    series[key].append((float(r["timesteps"]), float(r["value"])))
    ev = run / "evaluations.npz"
    if ev.is_file():
        d = np.load(ev, allow_pickle=False)
        t = np.asarray(d["timesteps"], float)
        fill = {
            "eval_reward": "results",
            "eval_success": "successes",
            "eval_detour_rmse_cm": "detour_lateral_rmse_cm",
        }
        for key, npz_key in fill.items():
            if not series[key] and npz_key in d.files:
                vals = np.asarray(d[npz_key], float).reshape(len(t), -1)
                series[key] = [(float(x), float(np.nanmean(v))) for x, v in zip(t, vals)]
    out: dict[str, Any] = {}
    for k, v in series.items():
        v.sort()
        out[k] = np.array(v, float).reshape(-1, 2)
    if not any(out[k].size for k in out):
        raise ValueError(f"{run}: no learning_curve.csv or evaluations.npz with curves")
    return out


def _smooth(y: np.ndarray, n: int = 20) -> tuple[np.ndarray, int]:
    k = max(1, y.size // n)
    return np.convolve(y, np.ones(k) / k, mode="valid"), k


def reference_on_eval_episodes(run: str | Path, agent: str) -> float:
    """The mean detour RMSE (cm) of a leaderboard ``agent`` on the evaluation episodes of
    ``run`` (its config's ``eval`` split, scenarios 0..n-1, the run's realism and vehicle): the
    line a learned run's evaluations are read against."""

    hp = read_yaml_file(Path(run) / "config.yaml", "run config", mapping=True).get("hyperparams")
    hp = hp if isinstance(hp, dict) else {}
    ev = hp.get("eval") or {}
    env = hp.get("env_config") or {}
    recs = evaluate(
        agent,
        split=str(ev.get("split", "val")),
        indices=range(int(ev.get("n_episodes", 25))),
        realism=env.get("realism", "field"),
        vehicle=env.get("vehicle", "df2204"),
        progress=False,
    )
    return float(np.nanmean([r["metrics"]["detour_lateral_rmse_cm"] for r in recs]))


def curves_figure(
    runs: Sequence[str | Path], out: str | Path, reference: tuple[str, float] | None = None
) -> dict[str, dict[str, Any]]:
    """The learning curves of ``runs`` on one figure; returns per run label what it plotted
    (``train``: the smoothed (timesteps, reward), the others as read). ``reference``: (agent,
    mean detour RMSE cm on the same evaluation episodes), drawn as a line."""
    plt = _plt()
    runs = [Path(r) for r in runs]
    if not runs:
        raise ValueError("curves needs at least one run directory")
    labels = [r.name for r in runs]
    if len(set(labels)) < len(labels):
        labels = [f"{r.parent.name}/{r.name}" for r in runs]
    data = {lab: read_curves(r) for lab, r in zip(labels, runs)}
    has_rmse = any(d["eval_detour_rmse_cm"].size for d in data.values())
    fig, axes = plt.subplots(3, 1, figsize=(9, 9.5), sharex=True)
    plotted: dict[str, dict[str, Any]] = {}
    for i, (lab, d) in enumerate(data.items()):
        color = f"C{i % 10}"
        p: dict[str, Any] = {}
        if d["train"].size:
            ys, k = _smooth(d["train"][:, 1])
            xs = d["train"][k - 1 :, 0]
            axes[0].plot(xs, ys, color=color, label=lab)
            p["train"] = np.column_stack([xs, ys])
            p["train_window"] = k
        key = "eval_detour_rmse_cm" if has_rmse else "eval_reward"
        if d[key].size:
            axes[1].plot(d[key][:, 0], d[key][:, 1], "o-", color=color, ms=3, label=lab)
            p[key] = d[key]
        if d["eval_success"].size:
            axes[2].plot(
                d["eval_success"][:, 0],
                d["eval_success"][:, 1],
                "s-",
                color=color,
                ms=3,
                label=lab,
            )
            p["eval_success"] = d["eval_success"]
        plotted[lab] = p
    windows = sorted({p.get("train_window", 1) for p in plotted.values()})
    axes[0].set_ylabel(f"training episode reward\n(moving mean of {', '.join(map(str, windows))})")
    if has_rmse:
        axes[1].set_ylabel("evaluation detour RMSE, cm")
        if reference is not None:
            axes[1].axhline(reference[1], color="0.3", ls="--", lw=1.2)
            axes[1].annotate(
                f"{reference[0]} on the same episodes: {reference[1]:.2f} cm",
                (0.01, reference[1]),
                xycoords=("axes fraction", "data"),
                va="bottom",
                fontsize=8,
                color="0.3",
            )
    else:
        axes[1].set_ylabel("evaluation mean reward")
        axes[1].set_title(
            "(the runs did not record the evaluation's detour RMSE: mean episode reward shown)",
            fontsize=9,
        )
    axes[2].set_ylabel("evaluation success rate")
    axes[2].set_ylim(-0.03, 1.03)
    axes[2].set_xlabel("timesteps")
    for a in axes:
        a.grid(alpha=0.3)
    h, lab = axes[0].get_legend_handles_labels()
    if not h:
        h, lab = axes[1].get_legend_handles_labels()
    fig.legend(h, lab, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False, title="run")
    fig.suptitle("learning curves", y=1.0)
    fig.tight_layout()
    _save(fig, Path(out))
    return plotted


# -------------------------------------------------------------------------------------- cli
def _indices(text: str) -> list[int]:
    try:
        out = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"--indices must be a comma list of integers, got {text!r}") from None
    if not out or min(out) < 0:
        raise ValueError(f"--indices must be non-negative integers, got {text!r}")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m baselines.learned_figures", description=__doc__.split("\n")[0]
    )
    sub = p.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("actions", help="look-ahead / speed along a few episodes of a trained run")
    a.add_argument("model", help="a model directory, or a folder of seed*/ model directories")
    a.add_argument("--seed", default=None, help="which seed*/ of a folder (default: the first)")
    a.add_argument("--split", default="test")
    a.add_argument("--indices", default=",".join(map(str, DEFAULT_INDICES)))
    a.add_argument("--realism", default="field")
    a.add_argument("--vehicle", default="df2204")
    a.add_argument("--out", default=str(DEFAULT_ACTIONS_OUT))
    c = sub.add_parser("curves", help="learning curves of several runs on one figure")
    c.add_argument("runs", nargs="+", help="run directories (learning_curve.csv, evaluations.npz)")
    c.add_argument("--out", default=str(DEFAULT_CURVES_OUT))
    c.add_argument(
        "--reference",
        metavar="AGENT",
        help="draw AGENT's mean detour RMSE on the first run's evaluation episodes (e.g. the "
        "residual's base: adaptive-pp, mpc)",
    )
    args = p.parse_args(argv)

    def body() -> int:
        if args.cmd == "curves":
            ref = None
            if args.reference:
                ref = (args.reference, reference_on_eval_episodes(args.runs[0], args.reference))
            curves_figure(args.runs, args.out, reference=ref)
        else:
            model = resolve_model(args.model, args.seed)
            agent = load_model_dir(model, name="learned")
            traces = [
                trace_episode(agent, i, args.split, args.realism, args.vehicle)
                for i in _indices(args.indices)
            ]
            actions_figure(traces, args.out, label=f"{model.parent.name}/{model.name}")
        print(f"wrote {args.out}", file=sys.stderr)
        return 0

    return cli("learned_figures", body)


if __name__ == "__main__":
    sys.exit(main())

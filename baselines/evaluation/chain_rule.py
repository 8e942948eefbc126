"""Fit ``chain-pp``'s look-ahead rule on the oracle's labels (floor 7).

::

    python -m baselines.oracle --split val --episodes 100 --speeds 0.96 --out runs/oracle-val100
    python -m baselines.chain_rule runs/oracle-val100 --overwrite

Least squares of log(the per-scenario best constant look-ahead, in wheelbases, from
``oracle.json``) on the scenario's true steering chain and nominal speed
(:data:`baselines.agents.chain.CHAIN_FEATURES`, read from the env's reset info of each
scenario), with an intercept. The training target is the TRUE chain: the deployed ``chain-pp``
feeds the same coefficients the chain its identifier reports, ``chain-pp-truth`` the true chain,
so the two rows split the gap into the rule's share and the identification's. Besides the fit on
every labelled scenario (``params``) the file holds ``cross_fit``: k fits, fold ``j`` fitted
without the scenarios with ``index % k == j``, which the cross-validation rows
(:class:`baselines.agents.chain.CrossFittedChainAgent`) use on the fold they did not see.

Output: ``configs/agents/chain-pp.yaml`` (atomic; replacing it needs ``--overwrite``) with the
fit's provenance (the oracle's command, split hash and git commit, this command, the date, the
git commit and whether the tree had uncommitted changes) and its diagnostics (R^2 and residual of
log L in sample and cross-validated, unclamped and clamped; how many predictions the clamp moves;
how many labels sit at the grid's edges). ``--score ORACLE_DIR`` scores the shipped rule on
another oracle's labels (e.g. test: scoring, never fitting) and prints the same figures.

Imports: :mod:`baselines.agents`, :mod:`baselines.evaluation.episodes` and ``tractor_gym``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import shlex
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from baselines.agents.base import agent_config_path
from baselines.agents.chain import CHAIN_FEATURES, CONFIG_NAME, ChainPursuitAgent, LookaheadRule
from baselines.evaluation.episodes import effective_config, make_env
from baselines.evaluation.plots import plot_chain_rule
from tractor_gym.limits import read_json_file, read_yaml_file
from tractor_gym.utils import atomic_write_text, git_commit, git_dirty, to_plain

__all__ = ["fit_least_squares", "fit_rule_doc", "main", "rule_fit_stats", "scenario_features", "score_rule"]


def scenario_features(
    split: str, indices: Sequence[int], vehicle: str, realism: Any
) -> np.ndarray:
    """(n, 4) true :data:`CHAIN_FEATURES` of the scenarios ``indices`` (the env's reset info,
    reset as the evaluator resets it: seed = index)."""
    cfg = effective_config(ChainPursuitAgent(), split, vehicle, realism)
    env = make_env(cfg)
    out = np.empty((len(indices), len(CHAIN_FEATURES)))
    try:
        for row, i in enumerate(indices):
            _, info = env.reset(seed=int(i), options={"index": int(i)})
            out[row] = [float(info[f"true_{k}"]) for k in CHAIN_FEATURES[:3]] + [
                float(info["nominal_speed_mps"])
            ]
    finally:
        env.close()
    return out


def fit_least_squares(x: np.ndarray, y: np.ndarray) -> tuple[float, tuple[float, ...]]:
    """(intercept, coefficients) of ``y ~ a + x b`` by least squares (x (n, k), y (n,))."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if x.ndim != 2 or len(x) != len(y) or len(y) <= x.shape[1] + 1:
        raise ValueError(f"need more scenarios than coefficients, got x {x.shape}, y {y.shape}")
    design = np.column_stack([np.ones(len(y)), x])
    sol, *_ = np.linalg.lstsq(design, y, rcond=None)
    return float(sol[0]), tuple(float(v) for v in sol[1:])


def _r2(y: np.ndarray, pred: np.ndarray) -> float:
    ss = float(((y - y.mean()) ** 2).sum())
    return 1.0 - float(((y - pred) ** 2).sum()) / ss if ss > 0 else math.nan


def rule_fit_stats(rule: LookaheadRule, x: np.ndarray, lab: np.ndarray) -> dict[str, Any]:
    """How ``rule`` explains labels ``lab`` (look-ahead, wheelbases) of features ``x`` (n, 4):
    R^2 of log L against the linear form ``a + b . x`` (``r2_unclamped``) and against the
    deployed, clamped rule (``r2_clamped``), how many predictions the clamp moves (below
    ``l_min_wb`` / above ``l_max_wb``) and how many labels sit at the grid's edges (censored: the
    oracle's best may lie beyond them)."""
    y = np.log(np.asarray(lab, float))
    z = rule.log_lookahead_wb(x)
    return {
        "n": len(y),
        "r2_unclamped": _r2(y, z),
        "r2_clamped": _r2(y, np.log(rule.lookahead_wb(x))),
        "predictions_below_l_min": int((z < math.log(rule.l_min_wb)).sum()),
        "predictions_above_l_max": int((z > math.log(rule.l_max_wb)).sum()),
        "labels_at_l_min": int(np.isclose(lab, rule.l_min_wb).sum()),
        "labels_at_l_max": int(np.isclose(lab, rule.l_max_wb).sum()),
    }


def _labels(oracle: Mapping[str, Any]) -> tuple[list[int], np.ndarray, float, list[float]]:
    """(indices, best look-ahead wb, the oracle's one speed ratio, its look-ahead grid)."""
    grid = oracle.get("grid") or {}
    speeds = list(grid.get("speed_ratio") or [])
    looks = sorted(float(v) for v in grid.get("lookahead_wb") or [])
    if len(speeds) != 1:
        raise ValueError(
            f"oracle grid speed_ratio must hold one speed (run the oracle with --speeds 0.96), got {speeds}"
        )
    if len(looks) < 2:
        raise ValueError(f"oracle grid lookahead_wb must hold >= 2 values, got {looks}")
    scen = oracle.get("scenarios")
    if not isinstance(scen, list) or not scen:
        raise ValueError("oracle.json has no 'scenarios'")
    idx: list[int] = []
    labels: list[float] = []
    seen: dict[int, int] = {}
    for k, s in enumerate(scen):
        where = f"oracle.json scenarios[{k}]"
        if not isinstance(s, Mapping):
            raise ValueError(f"{where} must be a mapping, got {type(s).__name__} {s!r:.60}")
        i = s.get("index")
        if isinstance(i, bool) or not isinstance(i, int) or i < 0:
            raise ValueError(f"{where} 'index' must be an integer >= 0, got {i!r}")
        if i in seen:
            raise ValueError(f"{where} 'index' {i} repeats scenarios[{seen[i]}]'s")
        seen[i] = k
        params = s.get("params")
        if not isinstance(params, Mapping):
            raise ValueError(f"{where} (index {i}) 'params' must be a mapping, got {params!r:.60}")
        v = params.get("lookahead_wb")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError(
                f"{where} (index {i}) params.lookahead_wb must be a finite number > 0, got {v!r}"
            )
        idx.append(i)
        labels.append(float(v))
    lab = np.array(labels)
    return idx, lab, float(speeds[0]), looks


def fit_rule_doc(oracle: Mapping[str, Any], folds: int = 5, features: np.ndarray | None = None) -> dict:
    """The YAML document of ``chain-pp`` fitted on an oracle document (``features``: the
    scenarios' :data:`CHAIN_FEATURES` (n, 4); None: read from the env)."""
    split = oracle.get("split")
    if not isinstance(split, str) or not split:
        raise ValueError(f"oracle.json 'split' must be a split name, got {split!r}")
    if split == "test":
        raise ValueError("fitting on the test split is not allowed (held out): run the oracle on val")
    if not 2 <= int(folds) <= 20:
        raise ValueError(f"--folds must lie in [2, 20], got {folds!r}")
    idx, lab, speed_ratio, looks = _labels(oracle)
    x = features if features is not None else scenario_features(
        oracle["split"], idx, oracle.get("vehicle", "df2204"), oracle.get("realism", "field")
    )
    y = np.log(lab)
    a, b = fit_least_squares(x, y)
    rule = LookaheadRule(a, b, looks[0], looks[-1])
    fold_of = np.array(idx) % int(folds)
    fold_fits, cv_pred = [], np.empty(len(y))
    for j in range(int(folds)):
        held = fold_of == j
        if not held.any() or held.all():
            raise ValueError(f"fold {j} of {folds} (index % {folds} == {j}) is empty or everything")
        fa, fb = fit_least_squares(x[~held], y[~held])
        fold_fits.append(LookaheadRule(fa, fb, looks[0], looks[-1]))
        cv_pred[held] = fold_fits[-1].log_lookahead_wb(x[held])
    pred = rule.log_lookahead_wb(x)
    fit_stats = rule_fit_stats(rule, x, lab)
    cv_clamped = np.log(np.clip(np.exp(cv_pred), looks[0], looks[-1]))
    return {
        "agent": CONFIG_NAME,
        "params": {**rule.as_params(), "l_min_wb": looks[0], "l_max_wb": looks[-1],
                   "speed_ratio": speed_ratio},
        "fitting": {
            "rule": "L / wheelbase = clamp(exp(intercept + coef . x), l_min_wb, l_max_wb), x = "
            f"{list(CHAIN_FEATURES)}",
            "target": "log(the per-scenario best constant look-ahead in hindsight, oracle.json)",
            "features": "the scenario's TRUE steering chain and its nominal speed (deployed: "
            "chain-pp feeds the identified chain, chain-pp-truth the true one)",
            "split": oracle["split"],
            "split_hash": oracle.get("split_hash"),
            "realism": oracle.get("realism"),
            "vehicle": oracle.get("vehicle"),
            "n_scenarios": len(idx),
            "oracle_command": oracle.get("command"),
            "oracle_git_commit": oracle.get("git_commit"),
            "oracle_grid": oracle.get("grid"),
            "feature_mean": dict(zip(CHAIN_FEATURES, x.mean(axis=0).tolist())),
            "feature_std": dict(zip(CHAIN_FEATURES, x.std(axis=0).tolist())),
            "r2_log_lookahead": _r2(y, pred),
            "residual_std_log_lookahead": float(np.std(y - pred)),
            "cv_r2_log_lookahead": _r2(y, cv_pred),
            "cv_residual_std_log_lookahead": float(np.std(y - cv_pred)),
            "r2_note": "r2_log_lookahead / cv_r2_log_lookahead: against the unclamped linear "
            "form a + b . x; the *_clamped ones: against the deployed rule (clamped to "
            "[l_min_wb, l_max_wb]); labels at the grid's edges are censored (the best may lie "
            "beyond)",
            "r2_log_lookahead_clamped": fit_stats["r2_clamped"],
            "cv_r2_log_lookahead_clamped": _r2(y, cv_clamped),
            "predictions_below_l_min": fit_stats["predictions_below_l_min"],
            "predictions_above_l_max": fit_stats["predictions_above_l_max"],
            "cv_predictions_below_l_min": int((cv_pred < math.log(looks[0])).sum()),
            "cv_predictions_above_l_max": int((cv_pred > math.log(looks[-1])).sum()),
            "labels_at_l_min": fit_stats["labels_at_l_min"],
            "labels_at_l_max": fit_stats["labels_at_l_max"],
        },
        "cross_fit": {
            "rule": f"fold j = the scenarios with index % {folds} == j; fold j's fit saw every "
            "other scenario",
            "n_folds": int(folds),
            "folds": [f.as_params() for f in fold_fits],
        },
    }


def score_rule(
    oracle: Mapping[str, Any],
    rule: LookaheadRule,
    features: np.ndarray | None = None,
    identified: Mapping[str, Any] | None = None,
    plot: Path | None = None,
) -> dict[str, Any]:
    """:func:`rule_fit_stats` of ``rule`` on an oracle document's labels (any split: scoring, not
    fitting), fed the scenarios' true chain (``features`` (n, 4); None: read from the env) and,
    with ``identified`` (a ``benchmarks/chain_identification.py --out`` document of the same
    split), the chain identified at the first detour window's start. ``plot``: also draw the
    rule against the labels there (:func:`baselines.evaluation.plots.plot_chain_rule`, PNG)."""
    idx, lab, _, _ = _labels(oracle)
    split = oracle.get("split")
    x = features if features is not None else scenario_features(
        str(split), idx, oracle.get("vehicle", "df2204"), oracle.get("realism", "field")
    )
    out: dict[str, Any] = {"split": split, "oracle_git_commit": oracle.get("git_commit"),
                           "true_chain": rule_fit_stats(rule, x, lab)}
    if identified is not None:
        if identified.get("split") != split:
            raise ValueError(f"the identification file's split {identified.get('split')!r} is "
                             f"not the oracle's {split!r}")
        rows = {r.get("index"): r for r in identified.get("rows") or [] if isinstance(r, Mapping)}
        have = [k for k, i in enumerate(idx) if (rows.get(i) or {}).get("at_start")]
        if not have:
            raise ValueError("the identification file holds no row of the oracle's scenarios")
        xi = np.empty((len(have), len(CHAIN_FEATURES)))
        for row, k in enumerate(have):
            r = rows[idx[k]]
            try:
                xi[row] = [*r["at_start"]["chain"], r["nominal_speed_mps"]]
            except (KeyError, TypeError, ValueError) as exc:
                raise ValueError(f"the identification file's row of index {idx[k]} needs "
                                 "at_start.chain (3 numbers) and nominal_speed_mps, got "
                                 f"{r!r:.80} ({type(exc).__name__}: {exc})") from None
        out["identified_at_detour_start"] = rule_fit_stats(rule, xi, lab[have])
    if plot is not None:
        ident_pred = None if identified is None else np.asarray(rule.lookahead_wb(xi))
        plot_chain_rule(lab, x, np.asarray(rule.lookahead_wb(x)), Path(plot), ident_pred,
                        None if identified is None else np.array(have),
                        (rule.l_min_wb, rule.l_max_wb),
                        f"chain-pp's rule on the {split} oracle labels ({len(idx)} scenarios; "
                        f"oracle git {str(oracle.get('git_commit'))[:7]})")
        out["plot"] = str(plot)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(
        prog="python -m baselines.chain_rule",
        description=__doc__.split("\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("oracle", help="an oracle run directory (its oracle.json), e.g. on val with --speeds 0.96")
    p.add_argument("--folds", type=int, default=5, help="cross-fitting folds (fold j: index %% folds == j)")
    p.add_argument("--overwrite", action="store_true", help="replace configs/agents/chain-pp.yaml")
    p.add_argument("--dry-run", action="store_true", help="print the fit, write nothing")
    p.add_argument("--score", action="store_true",
                   help="score the shipped rule on ORACLE's labels (any split, e.g. test): R^2 "
                   "clamped / unclamped, clamp and grid-edge counts; writes nothing")
    p.add_argument("--identified", default=None, metavar="FILE",
                   help="with --score: also feed the chain identified at the detour's start "
                   "(benchmarks/chain_identification.py --out FILE of the same split)")
    p.add_argument("--plot", default=None, metavar="PNG",
                   help="with --score: draw the rule against the labels (and the identified chain's "
                   "rule with --identified) into PNG")
    a = p.parse_args(argv)
    if a.identified is not None and not a.score:
        print("error: --identified needs --score", file=sys.stderr)
        return 2
    if a.plot is not None and not a.score:
        print("error: --plot needs --score", file=sys.stderr)
        return 2
    if a.score:
        try:
            doc = read_yaml_file(agent_config_path(CONFIG_NAME), "chain-pp config", mapping=True)
            prm = doc.get("params") or {}
            rule = LookaheadRule.from_params(prm, prm.get("l_min_wb"), prm.get("l_max_wb"))
            oracle = read_json_file(Path(a.oracle) / "oracle.json", "oracle file", mapping=True)
            ident = (None if a.identified is None
                     else read_json_file(Path(a.identified), "identification file", mapping=True))
            res = score_rule(oracle, rule, identified=ident,
                             plot=None if a.plot is None else Path(a.plot))
        except (ValueError, OSError, TypeError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(json.dumps(res, indent=1))
        return 0
    path = agent_config_path(CONFIG_NAME)
    command = "python -m baselines.chain_rule " + shlex.join(argv)
    try:
        if path.is_file() and not (a.overwrite or a.dry_run):
            raise ValueError(f"{path} exists (fitted parameters, tracked by git): pass --overwrite")
        oracle = read_json_file(Path(a.oracle) / "oracle.json", "oracle file", mapping=True)
        doc = fit_rule_doc(oracle, a.folds)
    except (ValueError, OSError, KeyError, TypeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    now = _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()
    dirty = git_dirty()
    doc["fitting"].update(command=command, date=now, git_commit=git_commit(), git_dirty=dirty)
    text = yaml.safe_dump(to_plain(doc), sort_keys=False, width=100, default_flow_style=None)
    if a.dry_run:
        print(text)
        return 0
    f = doc["fitting"]
    header = (
        "# Fitted look-ahead rule of `chain-pp` / `chain-pp-truth` (baselines/agents/chain.py).\n"
        f"# Written by: {command}\n"
        f"# Date: {now}  (git {f['git_commit']}{' + uncommitted changes' if dirty else ''}, "
        f"{f['n_scenarios']} {f['split']} oracle labels, "
        f"realism {f['realism']}; R^2 of log L unclamped / clamped {f['r2_log_lookahead']:.3f} / "
        f"{f['r2_log_lookahead_clamped']:.3f}, cross-validated {f['cv_r2_log_lookahead']:.3f} / "
        f"{f['cv_r2_log_lookahead_clamped']:.3f})\n"
    )
    atomic_write_text(path, header + text)
    print(text)
    print(f"wrote {path}", file=sys.stderr)
    return 0

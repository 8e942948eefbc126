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
fit's provenance (the oracle's command, split hash and git commit, this command, the date) and
its diagnostics (R^2 and residual of log L in sample and cross-validated).

Imports: :mod:`baselines.agents`, :mod:`baselines.evaluation.episodes` and ``tractor_gym``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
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
from tractor_gym.limits import read_json_file
from tractor_gym.utils import atomic_write_text, git_commit, to_plain

__all__ = ["fit_least_squares", "fit_rule_doc", "main", "scenario_features"]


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
    idx = [int(s["index"]) for s in scen]
    lab = np.array([float(s["params"]["lookahead_wb"]) for s in scen])
    return idx, lab, float(speeds[0]), looks


def fit_rule_doc(oracle: Mapping[str, Any], folds: int = 5, features: np.ndarray | None = None) -> dict:
    """The YAML document of ``chain-pp`` fitted on an oracle document (``features``: the
    scenarios' :data:`CHAIN_FEATURES` (n, 4); None: read from the env)."""
    if oracle.get("split") == "test":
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
        },
        "cross_fit": {
            "rule": f"fold j = the scenarios with index % {folds} == j; fold j's fit saw every "
            "other scenario",
            "n_folds": int(folds),
            "folds": [f.as_params() for f in fold_fits],
        },
    }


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
    a = p.parse_args(argv)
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
    doc["fitting"].update(command=command, date=now, git_commit=git_commit())
    text = yaml.safe_dump(to_plain(doc), sort_keys=False, width=100, default_flow_style=None)
    if a.dry_run:
        print(text)
        return 0
    f = doc["fitting"]
    header = (
        "# Fitted look-ahead rule of `chain-pp` / `chain-pp-truth` (baselines/agents/chain.py).\n"
        f"# Written by: {command}\n"
        f"# Date: {now}  (git {f['git_commit']}, {f['n_scenarios']} {f['split']} oracle labels, "
        f"realism {f['realism']}; R^2 of log L {f['r2_log_lookahead']:.3f}, cross-validated "
        f"{f['cv_r2_log_lookahead']:.3f})\n"
    )
    atomic_write_text(path, header + text)
    print(text)
    print(f"wrote {path}", file=sys.stderr)
    return 0

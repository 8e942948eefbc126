"""Train a student that estimates a truth-fed teacher's privileged inputs (floor 8; issue 22
item 4, RMA-style teacher-student): the deployable form of the ``ppo-truth`` bound.

1. Roll the teacher (a ``ppo-truth`` run in the safe format) out on ``train`` scenarios on the
   batched env through its interface (as training, without the paired replay), deterministic
   actions; record
   per step the student's input (:class:`baselines.agents.student.StudentWindow` over the actor
   part of the teacher's observations: everything but the K truth columns) and the target (the
   K normalised true conditions the teacher reads).
2. Fit a tanh MLP by mean squared error (torch, CPU, one thread, seeded); report R^2 per
   feature on held-out rollouts (the last ``--held-out`` share of the env columns: other
   scenario draws than the fit's).
3. Write OUT: the teacher's safe files and ``config.yaml`` beside ``student.json`` +
   ``student.npz`` (:func:`baselines.agents.student.save_student`) and ``student_fit.json``;
   ``python -m baselines.learned screen OUT`` then evaluates the deployed agent
   (:class:`baselines.agents.learned.StudentAgent`: the teacher's actor fed the estimate).

    nice -n 5 python -m baselines.student runs/s3/truth-paired --out runs/s4/student

Imports: :mod:`baselines.agents` (the student, the safe format, the interface spec),
:mod:`baselines.training.config`, ``gymnasium``, ``tractor_gym``; ``torch`` inside :func:`fit` and
:func:`collect` (an optional heavy dependency).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import baselines.agents.sb3_io as sb3_io
from baselines.agents.base import strip_info
from baselines.agents.interface import InterfaceSpec, InterfaceVectorEnv, residual_action_type
from baselines.agents.interface_spec import Estimates
from baselines.agents.student import (
    STUDENT_JSON,
    STUDENT_NPZ,
    Student,
    StudentWindow,
    check_window,
    is_student_dir,
    save_student,
)
from baselines.training.config import FULL_ENV_ID
from tractor_gym.envs.observation import OBSERVATION_FIELDS
from tractor_gym.limits import read_npz, read_yaml_file
from tractor_gym.utils import atomic_write_text

__all__ = ["collect", "fit", "main", "r2_scores"]

#: the teacher's files copied beside the student (the safe format and the run's config)
TEACHER_FILES = (sb3_io.AGENT_JSON, sb3_io.POLICY_NPZ, sb3_io.VECNORM_NPZ, "config.yaml")


def _teacher_config(teacher: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The teacher run's (env_config, interface) from its ``config.yaml``."""
    cfg = read_yaml_file(teacher / "config.yaml", "teacher config", mapping=True)
    hp = cfg.get("hyperparams") or {}
    iface = dict(hp.get("interface") or {})
    spec = InterfaceSpec.from_config(iface)
    if not spec.privileged:
        raise ValueError(f"{teacher}: the teacher must observe the truth (interface.truth, actor)")
    return dict(hp.get("env_config") or {}), iface


def part_columns(iface: dict[str, Any], env_cfg: dict[str, Any], fields: Sequence[str]) -> np.ndarray:
    """The actor-part columns of ``fields``: observation field names, ``history`` (the whole
    history block: the last ``interface.history`` steps of its fields) and ``base`` (the
    residual base's action)."""
    if env_cfg.get("observation"):
        raise ValueError("student: a teacher with a custom observation is not supported")
    spec = InterfaceSpec.from_config(iface)
    if spec.estimates:
        raise ValueError("student: a teacher with interface.estimates is not supported")
    n_obs, n_hist = len(OBSERVATION_FIELDS), spec.history * len(spec.history_fields)
    n_base = 2 if spec.residual is not None else 0
    cols: list[int] = []
    for f in fields:
        if f == "history":
            cols += range(n_obs, n_obs + n_hist)
        elif f == "base":
            cols += range(n_obs + n_hist, n_obs + n_hist + n_base)
        elif f in OBSERVATION_FIELDS:
            cols.append(OBSERVATION_FIELDS.index(f))
        else:
            raise ValueError(f"student: --fields {f!r} is not an observation field, 'history' or 'base'")
    if not cols:
        raise ValueError("student: --fields selects no column")
    return np.array(cols, np.int64)


def _row_info(info: dict[str, Any], k: int, n: int) -> dict[str, Any]:
    """Row ``k`` of a vector env's info as a scalar env's, without the truth (what an
    unprivileged agent gets, :func:`baselines.agents.base.strip_info`)."""
    row = {
        key: (v[k] if isinstance(v, np.ndarray) and v.shape[:1] == (n,) else v)
        for key, v in info.items()
        if not key.startswith("_") and key not in ("final_obs", "final_info")
    }
    return strip_info(row)


def collect(
    teacher: Path,
    n_envs: int,
    steps: int,
    every: int,
    frames: tuple[int, int, np.ndarray, bool],
    seed: int,
) -> dict[str, np.ndarray]:
    """Teacher rollouts on ``train`` (the batched env through the teacher's interface):
    ``x`` (S, window * D) student inputs, ``y`` (S, K) truth features, ``col`` (S,) the env
    column of each sample (every ``every``-th step of each). ``frames``: (window, stride, the
    actor-part columns of a frame, whether a frame also holds the estimates' features, from
    each row's info without the truth)."""
    import torch  # optional heavy dependency: the teacher's policy is a torch module

    torch.set_num_threads(1)
    window, stride, columns, with_est = frames
    env_cfg, iface = _teacher_config(teacher)
    env_cfg["split"] = "train"
    iface["paired_baseline"] = False  # the base's replay only shapes training rewards
    spec = InterfaceSpec.from_config(iface)
    if spec.residual is not None:
        env_cfg["action_type"] = residual_action_type(spec.residual)
    k = len(spec.truth)
    policy = sb3_io.load_safe(teacher)
    env = gym.make_vec(FULL_ENV_ID, num_envs=n_envs, config=env_cfg, autoreset_mode="same_step")
    venv = InterfaceVectorEnv(env, spec)
    ests = [Estimates() for _ in range(n_envs)] if with_est else []

    def frame(obs: np.ndarray) -> np.ndarray:
        parts = obs[:, :-k][:, columns]
        if not with_est:
            return parts
        return np.concatenate([parts, np.stack([e.features() for e in ests])], axis=1)

    try:
        obs, info = venv.reset(seed=seed)
        for j, e in enumerate(ests):
            e.reset(_row_info(info, j, n_envs))
        win = StudentWindow(n_envs, len(columns) + (Estimates.N if with_est else 0), window, stride)
        win.reset_rows(np.arange(n_envs), frame(obs))
        xs, ys, cols = [], [], []
        for t in range(steps):
            if t % every == 0:
                xs.append(win.features().copy())
                ys.append(obs[:, -k:].copy())
                cols.append(np.arange(n_envs))
            obs, _, term, trunc, info = venv.step(policy.predict(obs))
            done = np.asarray(term) | np.asarray(trunc)
            for j, e in enumerate(ests):  # same-step autoreset: a done row's info is its reset's
                (e.reset if done[j] else e.step)(_row_info(info, j, n_envs))
            win.push(frame(obs))
            if done.any():  # obs is the new episode's first
                win.reset_rows(np.flatnonzero(done), frame(obs)[done])
    finally:
        venv.close()
    return {"x": np.concatenate(xs), "y": np.concatenate(ys), "col": np.concatenate(cols)}


def r2_scores(y: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """R^2 per column: 1 - SSE / SST (NaN for a constant column)."""
    sst = ((y - y.mean(axis=0)) ** 2).sum(axis=0)
    sse = ((y - pred) ** 2).sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(sst > 0, 1.0 - sse / sst, np.nan)


def fit(
    x: np.ndarray,
    y: np.ndarray,
    names: Sequence[str],
    frames: tuple[int, int, int, np.ndarray, bool],
    hidden: Sequence[int] = (128, 128),
    epochs: int = 30,
    lr: float = 1e-3,
    weight_decay: float = 0.0,
    batch: int = 256,
    seed: int = 0,
    fitted: np.ndarray | None = None,
) -> Student:
    """A tanh MLP ``x -> y`` by MSE (AdamW with ``weight_decay``, minibatches, CPU, one thread,
    seeded), inputs standardised by their mean and std (a constant input: std 1); ``frames``:
    (window, stride, part_dim, columns, estimates) of the inputs. ``fitted`` (bool (K,), default
    all): the targets the loss sees; each other one is estimated by its mean over ``y`` (the best
    constant: its output weights zero). None fitted: no epoch runs."""
    import torch  # optional heavy dependency: only when a student is trained

    torch.set_num_threads(1)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    mean = x.mean(axis=0, dtype=np.float64)
    std = x.std(axis=0, dtype=np.float64)
    std = np.where(std > 1e-6, std, 1.0)
    xt = torch.as_tensor(((x - mean) / std).astype(np.float32))
    yt = torch.as_tensor(y.astype(np.float32))
    sizes = [x.shape[1], *hidden, y.shape[1]]
    layers: list[torch.nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(torch.nn.Tanh())
    net = torch.nn.Sequential(*layers)
    fitted = np.ones(y.shape[1], bool) if fitted is None else np.asarray(fitted, bool)
    keep = torch.as_tensor(np.flatnonzero(fitted))
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=weight_decay)
    for _ in range(int(epochs) if fitted.any() else 0):  # nothing fitted: no epoch to run
        order = torch.as_tensor(rng.permutation(len(xt)))
        for i in range(0, len(xt), batch):
            idx = order[i : i + batch]
            loss = torch.nn.functional.mse_loss(net(xt[idx])[:, keep], yt[idx][:, keep])
            opt.zero_grad()
            loss.backward()
            opt.step()
    lins = [m for m in net if isinstance(m, torch.nn.Linear)]
    window, stride, part_dim, columns, with_est = frames
    ws = [m.weight.detach().numpy().T.astype(np.float64) for m in lins]
    bs = [m.bias.detach().numpy().astype(np.float64) for m in lins]
    ws[-1][:, ~fitted] = 0.0
    bs[-1][~fitted] = y.mean(axis=0, dtype=np.float64)[~fitted]
    return Student(
        tuple(names), int(window), int(stride), int(part_dim), np.asarray(columns, np.int64),
        mean, std, tuple(ws), tuple(bs), bool(with_est),
    )


#: the format of a ``--data`` rollout cache (its key's ``format``)
ROLLOUTS_FORMAT_VERSION = 2


def _cached_rollouts(
    cache: Path, key: dict[str, Any], columns: np.ndarray, n_est: int, k: int
) -> dict[str, np.ndarray]:
    """The rollouts of ``cache`` (written by :func:`_rollouts` under ``key``), their frames cut
    down to ``columns``; a ValueError naming the file (and the array) when they do not fit."""
    data = read_npz(cache, "student rollouts")
    try:
        have_key = json.loads(bytes(data.get("key", np.zeros(0, np.uint8))).decode() or "null")
    except (UnicodeDecodeError, json.JSONDecodeError):
        have_key = None
    if not isinstance(have_key, dict) or {**have_key, "columns": None} != {**key, "columns": None}:
        raise ValueError(
            f"{cache} holds rollouts of other settings, another teacher's files or another "
            f"format (use another --data file)"
        )
    have = list(have_key["columns"])
    missing = [int(c) for c in columns if int(c) not in have]
    if missing:
        raise ValueError(f"{cache}: its frames lack the actor-part columns {missing}")
    window, d = key["settings"][4], len(have) + n_est
    x, y, col = data.get("x"), data.get("y"), data.get("col")
    if x is None or x.ndim != 2 or x.shape[1] != window * d:
        raise ValueError(f"{cache}: x must be (S, {window * d}), got {None if x is None else x.shape}")
    n = len(x)
    if y is None or y.shape != (n, k):
        raise ValueError(f"{cache}: y must be ({n}, {k}), got {None if y is None else y.shape}")
    if col is None or col.shape != (n,) or col.dtype.kind not in "iu":
        raise ValueError(f"{cache}: col must be ({n},) integers, got {None if col is None else col.shape}")
    pos = [have.index(int(c)) for c in columns] + list(range(len(have), d))  # + the estimates
    x = x.reshape(n, window, d)[:, :, pos]
    return {"x": x.reshape(n, -1), "y": y, "col": col}


def _rollouts(
    args: argparse.Namespace, teacher: Path, columns: np.ndarray, k: int
) -> tuple[dict[str, np.ndarray], str | None]:
    """The teacher's rollouts for ``args``: collected, or read from ``--data`` when that file
    holds rollouts of the same settings, format and teacher files (:func:`sb3_io.fingerprint`)
    whose frames hold ``columns`` (and more: the inputs are cut down to ``columns``); a fresh
    collection is written there. Also the file reused (None)."""
    cache = Path(args.data) if args.data else None
    rest = [str(teacher), args.envs, args.steps, args.every, args.window, args.stride, args.seed]
    key = {
        "format": ROLLOUTS_FORMAT_VERSION,
        "teacher_sha256_12": sb3_io.fingerprint(teacher),
        "settings": rest,
        "estimates": bool(args.estimates),
        "columns": columns.tolist(),
    }
    n_est = Estimates.N if args.estimates else 0
    if cache is not None and cache.is_file():
        return _cached_rollouts(cache, key, columns, n_est, k), str(cache)
    frames = (args.window, args.stride, columns, args.estimates)
    data = collect(teacher, args.envs, args.steps, args.every, frames, args.seed)
    if cache is not None:
        tmp = cache.with_name(f".{cache.name}.tmp")
        with tmp.open("wb") as fh:
            np.savez(fh, **data, key=np.frombuffer(json.dumps(key).encode(), np.uint8))
        tmp.replace(cache)
    return data, None


def check_out(teacher: Path, out: Path, overwrite: bool) -> None:
    """Refuse (ValueError naming --out and the path) an OUT that is the teacher's directory, or
    that holds any of the teacher's files (or a student) unless it is a student's directory and
    ``overwrite`` is given: nothing overwrites another run."""
    if out.resolve() == teacher.resolve():
        raise ValueError(f"--out {str(out)!r} is the teacher's directory")
    held = [f for f in (*TEACHER_FILES, STUDENT_JSON, STUDENT_NPZ) if (out / f).exists()]
    if not held:
        return
    if not is_student_dir(out):
        raise ValueError(f"--out {str(out)!r} holds {held[0]} of another run (not a student's directory)")
    if not overwrite:
        raise ValueError(f"--out {str(out)!r} already holds a student (--overwrite replaces it)")


def train_student(args: argparse.Namespace) -> dict[str, Any]:
    """Collect, fit, score, write OUT (see the module docstring); returns the fit report."""
    teacher, out = Path(args.teacher), Path(args.out)
    check_out(teacher, out, args.overwrite)
    n_fit_cols = round(args.envs * (1.0 - args.held_out))
    if not 1 <= n_fit_cols < args.envs:
        raise ValueError(
            f"--envs {args.envs} with --held-out {args.held_out} leaves {n_fit_cols} of {args.envs} "
            "env columns to fit: both the fit and the held-out set need at least one"
        )
    env_cfg, iface = _teacher_config(teacher)
    spec = InterfaceSpec.from_config(iface)
    names = spec.truth
    columns = part_columns(iface, env_cfg, args.fields.split(","))
    part_dim = int(sb3_io.read_safe(teacher)[0]["observation_space"]["shape"][0]) - len(names)
    fitted = np.ones(len(names), bool)
    if args.fit_only:
        want = [] if args.fit_only == "none" else args.fit_only.split(",")
        bad = [n for n in want if n not in names]
        if bad:
            raise ValueError(f"--fit-only {bad} are not the teacher's truth features {list(names)}")
        fitted = np.array([n in want for n in names])
    t0, c0 = time.time(), time.process_time()
    data, reused = _rollouts(args, teacher, columns, len(names))
    held = data["col"] >= n_fit_cols
    student = fit(
        data["x"][~held], data["y"][~held], names,
        (args.window, args.stride, part_dim, columns, args.estimates),
        tuple(args.hidden), args.epochs, args.lr, args.weight_decay, seed=args.seed,
        fitted=fitted,
    )
    r2 = r2_scores(data["y"][held], student.predict(data["x"][held]))
    r2_fit = r2_scores(data["y"][~held], student.predict(data["x"][~held]))
    out.mkdir(parents=True, exist_ok=True)
    for fname in TEACHER_FILES:
        if (teacher / fname).is_file():
            shutil.copyfile(teacher / fname, out / fname)
        elif fname == sb3_io.VECNORM_NPZ:  # optional: the teacher may have no VecNormalize
            (out / fname).unlink(missing_ok=True)  # a stale one (--overwrite) must not stay
        else:
            raise ValueError(f"teacher {str(teacher)!r}: no {fname}")
    source = {"teacher": str(teacher), "teacher_sha256_12": sb3_io.fingerprint(teacher)}
    save_student(out, student, source)
    report = {
        "teacher": str(teacher),
        "samples_fit": int((~held).sum()),
        "samples_held_out": int(held.sum()),
        "r2_held_out": {n: round(float(v), 3) for n, v in zip(names, r2)},
        "r2_fit": {n: round(float(v), 3) for n, v in zip(names, r2_fit)},
        "fitted": [n for n, f in zip(names, fitted) if f],
        "settings": {k: v for k, v in vars(args).items() if k not in ("teacher", "out")},
        "rollouts_reused_from": reused,
        "wall_s": round(time.time() - t0, 1),
        "cpu_s": round(time.process_time() - c0, 1),
    }
    atomic_write_text(out / "student_fit.json", json.dumps(report, indent=1) + "\n")
    return report


def _hidden(text: str) -> list[int]:
    try:
        out = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--hidden must be comma-separated integers, got {text!r}") from None
    if not out or min(out) < 1:
        raise argparse.ArgumentTypeError(f"--hidden must be integers >= 1, got {text!r}")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m baselines.student", description=__doc__.split("\n\n")[0])
    p.add_argument("teacher", help="a ppo-truth run directory (safe format)")
    p.add_argument("--out", required=True, help="the deployed agent's directory")
    p.add_argument("--envs", type=int, default=32, help="batched envs (default 32)")
    p.add_argument("--steps", type=int, default=3000, help="steps per env (default 3000)")
    p.add_argument("--every", type=int, default=2, help="record every N-th step (default 2)")
    p.add_argument("--window", type=int, default=8, help="frames in the student's input (default 8)")
    p.add_argument("--stride", type=int, default=8, help="steps between frames (default 8)")
    p.add_argument("--hidden", type=_hidden, default=[128, 128], help="hidden widths (default 128,128)")
    p.add_argument("--epochs", type=int, default=30)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--weight-decay", type=float, default=0.0)
    p.add_argument(
        "--estimates", action="store_true",
        help="each frame also holds the estimator's features (course offset, identified chain)",
    )
    p.add_argument(
        "--fit-only", help="comma list of truth features to fit; the others: their mean (a constant); 'none': all"
    )
    p.add_argument("--data", help="an .npz that caches the rollouts (reused when it exists)")
    p.add_argument(
        "--fields", default="history,base,speed",
        help="a frame's columns: observation fields, 'history', 'base' (default history,base,speed)",
    )
    p.add_argument("--held-out", type=float, default=0.2, help="share of env columns held out")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args(argv)
    for key in ("envs", "steps", "every", "window", "stride", "epochs"):
        if getattr(args, key) < 1:
            print(f"error: --{key} must be >= 1, got {getattr(args, key)}", file=sys.stderr)
            return 2
    try:
        check_window(args.window, args.stride, "--window/--stride")
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not 0.0 < args.held_out < 1.0:
        print(f"error: --held-out must be in (0, 1), got {args.held_out}", file=sys.stderr)
        return 2
    try:
        report = train_student(args)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Train a student that estimates a truth-fed teacher's privileged inputs (floor 8; issue 22
item 4, RMA-style teacher-student): the deployable form of the ``ppo-truth`` bound.

1. Roll the teacher (a ``ppo-truth`` run in the safe format) out on ``train`` scenarios on the
   batched env (the training env, without the paired replay), deterministic actions; record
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

    nice -n 5 python -m baselines.training.student runs/s3/truth-paired --out runs/s4/student

Imports: :mod:`baselines.agents` (the student, the safe format, the interface spec),
:mod:`baselines.training.config` and :mod:`~baselines.training.envs`, ``tractor_gym``; ``torch``
inside :func:`fit` (an optional heavy dependency).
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

import numpy as np

import baselines.agents.sb3_io as sb3_io
from baselines.agents.interface import InterfaceSpec
from baselines.agents.student import Student, StudentWindow, is_student_dir, save_student
from baselines.training.config import ENV_ID
from baselines.training.envs import make_env
from tractor_gym.limits import read_yaml_file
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


def collect(
    teacher: Path, n_envs: int, steps: int, every: int, window: int, stride: int, seed: int
) -> dict[str, np.ndarray]:
    """Teacher rollouts on ``train``: ``x`` (S, window * D) student inputs, ``y`` (S, K) truth
    features, ``col`` (S,) the env column of each sample (every ``every``-th step of each)."""
    env_cfg, iface = _teacher_config(teacher)
    env_cfg["split"] = "train"
    iface["paired_baseline"] = False  # the base's replay only shapes training rewards
    k = len(InterfaceSpec.from_config(iface).truth)
    policy = sb3_io.load_safe(teacher)
    venv = make_env(ENV_ID, n_envs, seed, env_cfg, "batched", None, iface)
    try:
        obs = venv.reset()
        win = StudentWindow(n_envs, obs.shape[1] - k, window, stride)
        win.reset_rows(np.arange(n_envs), obs[:, :-k])
        xs, ys, cols = [], [], []
        for t in range(steps):
            if t % every == 0:
                xs.append(win.features().copy())
                ys.append(obs[:, -k:].copy())
                cols.append(np.arange(n_envs))
            obs, _, dones, _ = venv.step(policy.predict(obs))
            win.push(obs[:, :-k])
            if dones.any():  # same-step autoreset: obs is the new episode's first
                win.reset_rows(np.flatnonzero(dones), obs[dones, :-k])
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
    window: int,
    stride: int,
    hidden: Sequence[int] = (128, 128),
    epochs: int = 30,
    lr: float = 1e-3,
    batch: int = 256,
    seed: int = 0,
) -> Student:
    """A tanh MLP ``x -> y`` by MSE (Adam, minibatches, CPU, one thread, seeded), inputs
    standardised by their mean and std (a constant input: std 1)."""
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
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    for _ in range(int(epochs)):
        order = torch.as_tensor(rng.permutation(len(xt)))
        for i in range(0, len(xt), batch):
            idx = order[i : i + batch]
            loss = torch.nn.functional.mse_loss(net(xt[idx]), yt[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
    lins = [m for m in net if isinstance(m, torch.nn.Linear)]
    return Student(
        tuple(names), int(window), int(stride), mean, std,
        tuple(m.weight.detach().numpy().T.astype(np.float64) for m in lins),
        tuple(m.bias.detach().numpy().astype(np.float64) for m in lins),
    )


def train_student(args: argparse.Namespace) -> dict[str, Any]:
    """Collect, fit, score, write OUT (see the module docstring); returns the fit report."""
    teacher, out = Path(args.teacher), Path(args.out)
    if is_student_dir(out) and not args.overwrite:
        raise ValueError(f"{out} already holds a student (--overwrite replaces it)")
    _, iface = _teacher_config(teacher)
    names = InterfaceSpec.from_config(iface).truth
    t0, c0 = time.time(), time.process_time()
    data = collect(teacher, args.envs, args.steps, args.every, args.window, args.stride, args.seed)
    held = data["col"] >= round(args.envs * (1.0 - args.held_out))
    student = fit(
        data["x"][~held], data["y"][~held], names, args.window, args.stride,
        tuple(args.hidden), args.epochs, args.lr, seed=args.seed,
    )
    r2 = r2_scores(data["y"][held], student.predict(data["x"][held]))
    r2_fit = r2_scores(data["y"][~held], student.predict(data["x"][~held]))
    out.mkdir(parents=True, exist_ok=True)
    for fname in TEACHER_FILES:
        shutil.copyfile(teacher / fname, out / fname)
    source = {"teacher": str(teacher), "teacher_sha256_12": sb3_io.fingerprint(teacher)}
    save_student(out, student, source)
    report = {
        "teacher": str(teacher),
        "samples_fit": int((~held).sum()),
        "samples_held_out": int(held.sum()),
        "r2_held_out": {n: round(float(v), 3) for n, v in zip(names, r2)},
        "r2_fit": {n: round(float(v), 3) for n, v in zip(names, r2_fit)},
        "settings": {k: v for k, v in vars(args).items() if k not in ("teacher", "out")},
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
    p = argparse.ArgumentParser(prog="python -m baselines.training.student", description=__doc__.split("\n\n")[0])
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
    p.add_argument("--held-out", type=float, default=0.2, help="share of env columns held out")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args(argv)
    for key in ("envs", "steps", "every", "window", "stride", "epochs"):
        if getattr(args, key) < 1:
            print(f"error: --{key} must be >= 1, got {getattr(args, key)}", file=sys.stderr)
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

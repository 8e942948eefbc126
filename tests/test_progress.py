"""train_ppo's documented default command (progress bar on) and --no-progress's progress lines."""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.training.progress import ProgressLogger, find_callback, with_progress_lines
from baselines.training.train_ppo import main, train

PROGRESS = re.compile(
    r"^\[progress\] (\d+)/(\d+) timesteps \(([\d.]+) %\) \| (\d+) fps \| \d+ s elapsed, eta"
)
EVAL = re.compile(r"^\[eval\] (\d+) timesteps: reward (\S+) \+- \S+ over (\d+) episodes")


def test_default_command_runs_with_the_progress_bar(tmp_path: Path, capsys) -> None:
    """`python -m baselines.train_ppo --seed 0 --out DIR` with a tiny budget, without
    --no-progress: SB3's progress bar needs tqdm and rich (the `rl` extra)."""
    out = tmp_path / "seed0"
    argv = ["--seed", "0", "--out", str(out), "--timesteps", "1024", "--n-envs", "1"]
    assert main(argv) == 0
    stats = json.loads((out / "train_stats.json").read_text())
    assert stats["timesteps"] == 1024
    assert (out / "model.zip").is_file() and (out / "vecnormalize.pkl").is_file()
    # the bar, not the progress lines
    assert "[progress]" not in capsys.readouterr().out


def test_no_progress_prints_progress_and_eval_lines(tmp_path: Path, capsys) -> None:
    over = {
        "n_steps": 64,
        "batch_size": 64,
        "n_epochs": 1,
        "checkpoint_freq": 0,
        "eval": {"split": "val", "freq": 256, "n_episodes": 1},
    }
    run = train(
        seed=1,
        out=tmp_path / "run",
        timesteps=512,
        n_envs=2,
        overrides=over,
        progress_bar=False,
        argv=["--test"],
    )
    lines = capsys.readouterr().out.splitlines()
    prog = [m for m in map(PROGRESS.match, lines) if m]
    evals = [m for m in map(EVAL.match, lines) if m]
    done = [int(m.group(1)) for m in prog]
    # a line every 512 // 20 = 25 timesteps (2 envs: 26, 52, ...), in order, ending at the total
    assert len(prog) >= 512 // 26
    assert done == sorted(done) and done[-1] == 512
    assert all(int(m.group(2)) == 512 for m in prog)
    assert float(prog[-1].group(3)) == 100.0
    assert all(b - a <= 26 for a, b in itertools.pairwise(done))
    # each evaluation reported once with the numbers it saved
    ev = np.load(run / "evaluations.npz")
    assert [int(m.group(1)) for m in evals] == [int(t) for t in ev["timesteps"]] == [256, 512]
    for m, res in zip(evals, ev["results"]):
        assert float(m.group(2)) == pytest.approx(float(np.mean(res)), rel=1e-2, abs=1e-3)
        assert int(m.group(3)) == len(res) == 1


def test_progress_logger_rejects_bad_budgets() -> None:
    with pytest.raises(ValueError, match="total_timesteps"):
        ProgressLogger(0)
    with pytest.raises(ValueError, match="interval"):
        ProgressLogger(100, interval=-5)
    assert ProgressLogger(100).interval == 5
    assert ProgressLogger(7).interval == 1


def test_with_progress_lines_finds_nested_eval_callback() -> None:
    from stable_baselines3.common.callbacks import CallbackList, EvalCallback
    from stable_baselines3.common.env_util import make_vec_env

    env = make_vec_env("CartPole-v1", n_envs=1)
    ev = EvalCallback(env, eval_freq=10)
    wrapped = with_progress_lines(CallbackList([CallbackList([ev])]), total_timesteps=100)
    logger = wrapped.callbacks[-1]
    assert isinstance(logger, ProgressLogger) and logger.eval_callback is ev
    assert find_callback(None, EvalCallback) is None
    assert with_progress_lines(None, 10).callbacks[-1].eval_callback is None
    env.close()

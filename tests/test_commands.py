"""Every documented command runs as README, docs/ and the Makefile write it: ``--help`` of each
``python -m baselines.<command>`` and console script, and a ``--agents module:Class`` plugin
written against ``baselines.agents.Agent`` through the leaderboard CLI."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
COMMANDS = (
    "leaderboard",
    "train_ppo",
    "oracle",
    "reproduce_paper",
    "learned",
    "sb3_io",
    "tune",
    "ppo_report",
    "learned_figures",
    "zoo",
    "student",
    "chain_rule",
)
SCRIPTS = ("tractor-gym-leaderboard", "tractor-gym-train-ppo")


def _documented() -> set[str]:
    files = [ROOT / "README.md", ROOT / "Makefile", *(ROOT / "docs").glob("*.md")]
    files += [*(ROOT / "configs").rglob("*.yaml"), *(ROOT / "configs").rglob("*.yml")]
    text = "\n".join(p.read_text() for p in files)
    return set(re.findall(r"python -m baselines\.(\w+)", text))


def _run(args: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=300, **kw)


def test_every_documented_command_is_tested() -> None:
    assert _documented() == set(COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_documented_command_help(command: str) -> None:
    proc = _run([sys.executable, "-m", f"baselines.{command}", "--help"])
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"usage: python -m baselines.{command}"), proc.stdout[:200]


@pytest.mark.parametrize("script", SCRIPTS)
def test_console_script_help(script: str) -> None:
    exe = Path(sys.executable).with_name(script)
    if not exe.exists():
        pytest.skip(f"{script} is not installed in this environment")
    proc = _run([str(exe), "--help"])
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: "), proc.stdout[:200]


PLUGIN = '''
import numpy as np

from baselines.agents import Agent, action_mapper_from


class FixedPursuit(Agent):
    """Pure pursuit at 1.5 wheelbases and the nominal speed, written against the interface."""

    name = "my-plugin"
    env_config = {"action_type": "pursuit"}

    def reset(self, info):
        self.codec = action_mapper_from(info)
        self.action = self.codec.to_action(
            1.5 * float(info["wheelbase_m"]), float(info["nominal_speed_mps"])
        )

    def act(self, obs, info):
        return np.asarray(self.action).copy()
'''


def test_plugin_agent_through_the_leaderboard_cli(tmp_path: Path) -> None:
    (tmp_path / "my_plugin.py").write_text(PLUGIN)
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    proc = _run(
        [sys.executable, "-m", "baselines.leaderboard", "--agents", "my_plugin:FixedPursuit",
         "--split", "val", "--episodes", "1", "--out", str(out), "--no-plots", "--no-progress"],
        env=env,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    recs = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert [(r["agent"], r["index"]) for r in recs] == [("my-plugin", 0)]
    assert "error" not in recs[0] and recs[0]["metrics"]["success"] is True

"""Shared by the benchmarks that compare this tree with an older commit (``--ref``): extract the
commit's ``tractor_gym`` and ``configs`` with ``git archive`` and run a benchmark's worker under a
tree in its own process (``PYTHONPATH`` = the tree), so both trees see the same machine."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def extract(ref: str, dest: Path) -> str:
    """Write ``ref``'s ``tractor_gym/`` and ``configs/`` under ``dest``; its short hash."""
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", ref], check=True,
                         capture_output=True, text=True).stdout.strip()
    blob = subprocess.run(["git", "-C", str(ROOT), "archive", ref, "tractor_gym", "configs"],
                          check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        tar.extractall(dest, filter="data")
    return sha


def default_ref() -> str:
    """The merge base of HEAD and main (the commit a branch is measured against)."""
    return subprocess.run(["git", "-C", str(ROOT), "merge-base", "HEAD", "main"], check=True,
                          capture_output=True, text=True).stdout.strip()


def run_worker(script: str | Path, tree: Path, args: list[str]) -> dict:
    """Run ``script --worker ARGS --json FILE`` with ``tree`` on the path; the JSON it wrote."""
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONHASHSEED="0")
    with tempfile.NamedTemporaryFile("r", suffix=".json") as fh:
        subprocess.run([sys.executable, str(Path(script).resolve()), "--worker", *args,
                        "--json", fh.name], check=True, env=env, cwd=tempfile.gettempdir())
        return json.load(open(fh.name))

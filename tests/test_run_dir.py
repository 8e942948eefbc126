"""A run directory is owned by one runner at a time and an existing run is never replaced
without --overwrite (baselines.rundir, the leaderboard and the other baselines CLIs)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from baselines import rundir
from baselines.leaderboard import main, read_records
from baselines.rundir import LOCK_NAME, RunDirBusy, RunLock, claim

ROOT = Path(__file__).resolve().parents[1]
QUICK = ["--resamples", "100", "--no-progress", "--no-plots"]


def _run(out: Path, *extra: str) -> int:
    return main(["--agents", "paper", "--episodes", "2", "--out", str(out), *QUICK, *extra])


@pytest.fixture()
def run2(tmp_path):
    out = tmp_path / "run"
    assert _run(out) == 0
    return out


def _holder(out: Path) -> subprocess.Popen:
    """Another process that holds the lock of ``out`` until killed."""
    code = (
        "import sys, time; from baselines.rundir import RunLock; "
        f"RunLock({str(out)!r}, 'holder').acquire(); print('locked', flush=True); time.sleep(600)"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=env)
    assert p.stdout.readline().strip() == "locked"
    return p


def test_second_runner_fails_at_once_and_first_records_stay(run2, capsys):
    before = (run2 / "episodes.jsonl").read_text()
    holder = _holder(run2)
    try:
        t0 = time.monotonic()
        assert _run(run2, "--resume") == 2
        assert _run(run2, "--overwrite") == 2
        assert time.monotonic() - t0 < 30  # at once: no waiting for the lock
        err = capsys.readouterr().err
        assert "is in use by another run" in err and f"pid {holder.pid}" in err
        assert (run2 / "episodes.jsonl").read_text() == before
    finally:
        holder.kill()
        holder.wait()


def test_stale_lock_after_kill_9_is_taken_over(run2, capsys):
    holder = _holder(run2)
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait()
    assert (run2 / LOCK_NAME).exists()  # a crash leaves the lock behind
    assert _run(run2, "--resume") == 0
    assert "taking over the stale lock" in capsys.readouterr().err
    assert not (run2 / LOCK_NAME).exists()  # released on exit


def test_lock_of_another_host_is_judged_by_its_heartbeat(tmp_path):
    lock = tmp_path / LOCK_NAME
    doc = {"host": "other-node", "pid": 1, "token": "t", "heartbeat": time.time()}
    lock.write_text(json.dumps(doc))
    with pytest.raises(RunDirBusy, match="other-node"):
        RunLock(tmp_path).acquire()
    doc["heartbeat"] = time.time() - rundir.STALE_AFTER_S - 5  # its runner stopped beating
    lock.write_text(json.dumps(doc))
    with RunLock(tmp_path) as held:
        assert json.loads(lock.read_text())["host"] == socket.gethostname()
        assert json.loads(lock.read_text())["pid"] == os.getpid()
        assert held.path == lock
    assert not lock.exists()


def test_heartbeat_is_refreshed_while_running(tmp_path):
    with RunLock(tmp_path, heartbeat_s=0.05):
        first = json.loads((tmp_path / LOCK_NAME).read_text())["heartbeat"]
        deadline = time.monotonic() + 10
        while json.loads((tmp_path / LOCK_NAME).read_text())["heartbeat"] == first:
            assert time.monotonic() < deadline, "heartbeat never refreshed"
            time.sleep(0.05)


def test_existing_run_needs_resume_or_overwrite(run2, capsys):
    before = read_records(run2 / "episodes.jsonl")
    assert _run(run2) == 2  # a plain rerun would drop the records
    assert "already holds a leaderboard run" in capsys.readouterr().err
    assert read_records(run2 / "episodes.jsonl") == before
    assert _run(run2, "--resume") == 0  # nothing to run
    assert len(read_records(run2 / "episodes.jsonl")) == len(before)
    assert _run(run2, "--overwrite") == 0
    assert len(read_records(run2 / "episodes.jsonl")) == len(before)
    assert _run(run2, "--overwrite", "--resume") == 2


def test_resume_that_narrows_the_run_is_explained(run2, capsys):
    argv = ["--agents", "paper", "--episodes", "1", "--out", str(run2), "--resume", *QUICK]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "would drop scenarios" in err and "--episodes 2" in err
    assert main([*argv[: -len(QUICK) - 1], "--split", "val", "--resume", *QUICK]) == 2
    assert "split" in capsys.readouterr().err


def test_claim_same_process_twice_is_busy(tmp_path):
    with claim(tmp_path, marker=("x",)), pytest.raises(RunDirBusy):
        with claim(tmp_path, marker=("x",)):
            pass

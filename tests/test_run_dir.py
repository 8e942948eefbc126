"""A run directory is owned by one runner at a time and an existing run is never replaced
without --overwrite (baselines.evaluation.rundir, the leaderboard and the other baselines CLIs)."""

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

from baselines.evaluation import rundir
from baselines.evaluation.leaderboard import main, read_records
from baselines.evaluation.rundir import LOCK_NAME, RunDirBusy, RunLock, claim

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
        "import sys, time; from baselines.evaluation.rundir import RunLock; "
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


def _age(path: Path, seconds: float) -> None:
    """Set the lock's heartbeat (its modification time) ``seconds`` into the past."""
    t = time.time() - seconds
    os.utime(path, (t, t))


def test_lock_of_another_host_is_judged_by_its_heartbeat(tmp_path):
    lock = tmp_path / LOCK_NAME
    doc = {"host": "other-node", "pid": 1, "token": "t"}
    lock.write_text(json.dumps(doc))
    with pytest.raises(RunDirBusy, match="other-node"):
        RunLock(tmp_path).acquire()
    _age(lock, rundir.STALE_AFTER_S + 5)  # its runner stopped beating
    with RunLock(tmp_path) as held:
        assert json.loads(lock.read_text())["host"] == socket.gethostname()
        assert json.loads(lock.read_text())["pid"] == os.getpid()
        assert held.path == lock
    assert not lock.exists()


def test_a_dead_pid_counts_only_in_the_same_process_space(tmp_path):
    """Same host name but another PID namespace or boot (two containers sharing a volume): the
    PID says nothing there, so a fresh heartbeat keeps the lock; in this process space a dead PID
    makes it stale at once."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    lock = tmp_path / LOCK_NAME
    doc = {"host": socket.gethostname(), "space": "another-boot:1", "pid": dead.pid, "token": "t"}
    lock.write_text(json.dumps(doc))
    assert rundir.process_space() != "another-boot:1"
    with pytest.raises(RunDirBusy, match="in use"):
        RunLock(tmp_path).acquire()
    lock.unlink()
    lock.write_text(json.dumps({**doc, "space": rundir.process_space()}))
    with RunLock(tmp_path) as held:
        assert json.loads(lock.read_text())["space"] == rundir.process_space()
        assert held.owns()


def test_heartbeat_from_the_future_is_stale_after_the_timeout(tmp_path):
    lock = tmp_path / LOCK_NAME
    lock.write_text(json.dumps({"host": "other-node", "pid": 1, "token": "t"}))
    _age(lock, -(rundir.STALE_AFTER_S - 10))  # within the tolerated clock skew: live
    with pytest.raises(RunDirBusy, match="other-node"):
        RunLock(tmp_path).acquire()
    _age(lock, -1e6)  # 11 days ahead: no live runner writes that
    with RunLock(tmp_path):
        assert json.loads(lock.read_text())["pid"] == os.getpid()


def test_heartbeat_is_refreshed_while_running(tmp_path):
    with RunLock(tmp_path, heartbeat_s=0.05):
        lock = tmp_path / LOCK_NAME
        _age(lock, 30)
        first = rundir.read_lock(lock)["heartbeat"]
        deadline = time.monotonic() + 10
        while rundir.read_lock(lock)["heartbeat"] == first:
            assert time.monotonic() < deadline, "heartbeat never refreshed"
            time.sleep(0.05)
        assert abs(rundir.read_lock(lock)["heartbeat"] - time.time()) < 5


def test_no_fork_in_the_middle_of_a_heartbeat(tmp_path, monkeypatch):
    """A --jobs 1 run forks its worker while the heartbeat thread runs: a fork waits for a beat
    in progress (here one slowed to 0.4 s) instead of copying it half done."""
    import threading

    real_utime, in_beat, done_at = os.utime, threading.Event(), []

    def slow_utime(path, *args, **kwargs):
        in_beat.set()
        time.sleep(0.4)
        done_at.append(time.monotonic())
        return real_utime(path, *args, **kwargs)

    monkeypatch.setattr(os, "utime", slow_utime)
    with RunLock(tmp_path, heartbeat_s=0.02):
        assert in_beat.wait(10), "no heartbeat"
        pid = os.fork()
        if pid == 0:  # the child: nothing to do
            os._exit(0)
        forked_at = time.monotonic()
        assert os.waitpid(pid, 0)[1] == 0
        monkeypatch.setattr(os, "utime", real_utime)
    assert done_at and forked_at >= done_at[0], "forked while a beat was in progress"


def _taker(out: str, barrier, results) -> None:
    barrier.wait()
    lock = RunLock(out, "taker")
    try:
        lock.acquire()
    except RunDirBusy:
        results.put(0)
        return
    results.put(1)
    time.sleep(0.3)  # hold it while the others try
    lock.release()


def test_exactly_one_of_many_simultaneous_takers_wins(tmp_path):
    """8 processes released at once on a stale lock, 10 times: exactly one takes it each time."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    winners = []
    for trial in range(10):
        out = tmp_path / f"t{trial}"
        out.mkdir()
        lock = out / LOCK_NAME
        lock.write_text(json.dumps({"host": "gone", "pid": 1, "token": f"old{trial}"}))
        _age(lock, rundir.STALE_AFTER_S + 1)
        barrier, results = ctx.Barrier(8), ctx.Queue()
        procs = [ctx.Process(target=_taker, args=(str(out), barrier, results)) for _ in range(8)]
        for p in procs:
            p.start()
        got = [results.get(timeout=30) for _ in procs]
        for p in procs:
            p.join(30)
        winners.append(sum(got))
        assert not list(out.glob(".lock.claim-*")), "a claim file was left behind"
    assert winners == [1] * 10


def test_runner_that_lost_its_lock_stops_before_writing(tmp_path):
    """A runner stopped past the timeout (SIGSTOP) is taken over; continued, its next ownership
    check raises LockLost, and its release leaves the new owner's lock alone."""
    first = RunLock(tmp_path, "first", heartbeat_s=3600).acquire()
    first.check()
    rundir.check_owner(tmp_path)
    _age(first.path, rundir.STALE_AFTER_S + 1)  # as if stopped for 61 s
    second = RunLock(tmp_path, "second").acquire()
    with pytest.raises(rundir.LockLost, match=r"lost its lock.*'second'"):
        first.check()
    first.release()
    assert json.loads(first.path.read_text())["command"] == "second"
    second.check()
    rundir.check_owner(tmp_path)
    second.release()
    assert not first.path.exists()


def test_takeover_claim_left_by_a_crashed_taker_is_broken(tmp_path):
    lock = tmp_path / LOCK_NAME
    lock.write_text(json.dumps({"host": "gone", "pid": 1, "token": "old"}))
    _age(lock, rundir.STALE_AFTER_S + 1)
    probe = RunLock(tmp_path)
    claim = probe.claim_path("old")
    claim.write_text("crashed taker\n")
    with pytest.raises(RunDirBusy, match="being taken over"):
        RunLock(tmp_path).acquire()  # a live claim: someone is taking it over right now
    _age(claim, rundir.STALE_AFTER_S + 1)
    with RunLock(tmp_path, "after"):
        assert json.loads(lock.read_text())["command"] == "after"
    assert not claim.exists()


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


# ------------------------------------------------------------- the other commands' run dirs
def test_tune_never_replaces_the_tracked_config_by_default(capsys):
    from baselines.agents.base import agent_config_path
    from baselines.evaluation.tune import main as tune_main

    path = agent_config_path("paper")
    before = path.read_text()
    assert tune_main(["paper", "--episodes", "1", "--no-progress"]) == 2
    assert "pass --overwrite" in capsys.readouterr().err
    assert path.read_text() == before
    assert tune_main(["paper", "--episodes", "1000", "--dry-run", "--no-progress"]) == 2


def test_train_ppo_refuses_an_existing_run(tmp_path, capsys):
    from baselines.training.train_ppo import main as train_main

    run = tmp_path / "seed0"
    run.mkdir()
    (run / "config.yaml").write_text("seed: 0\n")
    assert train_main(["--out", str(run), "--timesteps", "64", "--no-progress"]) == 2
    assert "already holds a PPO run" in capsys.readouterr().err
    assert train_main(["--seeds", "0-1", "--out", str(tmp_path), "--no-progress"]) == 2
    assert "seed0" in capsys.readouterr().err
    assert (run / "config.yaml").read_text() == "seed: 0\n"
    assert train_main(["--resume", str(tmp_path / "nothing"), "--no-progress"]) == 2


def test_reproduce_paper_writes_results_not_docs_by_default(tmp_path, monkeypatch, capsys):
    from baselines.paper import reproduce_paper as rp

    monkeypatch.chdir(tmp_path)
    ap_default = rp.DEFAULT_OUT
    assert ap_default == Path("results/reproduction")
    out = tmp_path / "repro"
    out.mkdir()
    (out / "reproduction.md").write_text("an earlier study\n")
    assert rp.main(["--out", str(out), "--settings", "sim-1.5", "--quick", "--no-progress"]) == 2
    assert "pass --resume to continue it, --overwrite" in capsys.readouterr().err
    assert (out / "reproduction.md").read_text() == "an earlier study\n"
    assert rp.main(["--jobs", "0", "--no-progress"]) == 2
    assert not (tmp_path / "docs").exists() and not (tmp_path / "results").exists()


def test_ppo_report_does_not_touch_docs_by_default(tmp_path, capsys):
    from baselines.training import ppo_report

    assert ppo_report.DOCS_PPO == Path("docs/ppo.md")
    assert ppo_report.main([str(tmp_path / "missing")]) == 2
    assert "not a leaderboard run directory" in capsys.readouterr().err
    run = tmp_path / "live"
    run.mkdir()
    (run / "episodes.jsonl").write_text("")
    with RunLock(run):
        assert ppo_report.main([str(run)]) == 2  # a run in progress
    assert "being written by a run" in capsys.readouterr().err


def test_merge_never_replaces_an_existing_run(run2, tmp_path, capsys):
    before = (run2 / "episodes.jsonl").read_text()
    assert main(["merge", str(run2), str(run2), "--no-plots"]) == 2
    assert "already holds a leaderboard run" in capsys.readouterr().err
    assert (run2 / "episodes.jsonl").read_text() == before
    merged = tmp_path / "merged"
    assert main(["merge", str(merged), str(run2), "--no-plots"]) == 0
    assert main(["merge", str(merged), str(run2), "--no-plots", "--overwrite"]) == 0

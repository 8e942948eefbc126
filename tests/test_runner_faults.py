"""Runs survive their own agents and each other (issue 24): agents over their time budget are
stopped and recorded (``phase: "timeout"``) with ``--jobs 1`` and 2; SystemExit and
KeyboardInterrupt raised by an agent are error records while the user's Ctrl-C stops the run
with its summary; no worker outlives a ``kill -9`` of its runner; a runner stopped past the lock
timeout stops when continued instead of writing beside its successor; duplicates never count
and are reported; every input fault is exit 2 with one line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from agents_for_tests import StraightAgent

from baselines.evaluation.episodes import Budget, is_error
from baselines.evaluation.leaderboard import main, read_records
from baselines.evaluation.workers import Task, prepare_run, run_tasks

ROOT = Path(__file__).resolve().parent.parent
QUICK = ["--resamples", "100", "--no-progress", "--no-plots"]


class SleepyAgent(StraightAgent):
    """Sleeps (forever, as far as a run is concerned) from the third step on."""

    name = "sleepy"

    def act(self, obs, info):
        if self.steps >= 2:
            time.sleep(3600)
        return super().act(obs, info)


class StubbornAgent(StraightAgent):
    """Swallows every stop (``except BaseException``) and sleeps on: only a kill ends it."""

    name = "stubborn"

    def act(self, obs, info):
        if self.steps >= 2:
            while True:
                try:
                    time.sleep(3600)
                except BaseException:
                    pass
        return super().act(obs, info)


class SlowEpisodeAgent(StraightAgent):
    """0.15 s a step: within a 1 s step budget, over a 1 s episode budget."""

    name = "slow-episode"

    def act(self, obs, info):
        time.sleep(0.15)
        return super().act(obs, info)


class ExitingAgent(StraightAgent):
    name = "exiting"

    def act(self, obs, info):
        if self.steps >= 2:
            raise SystemExit(0)
        return super().act(obs, info)


class InterruptingAgent(StraightAgent):
    name = "interrupting"

    def reset(self, info):
        super().reset(info)
        raise KeyboardInterrupt  # from the agent's code, not the user's Ctrl-C


class IntNameAgent(StraightAgent):
    name = 5


def _run(agent, budget: Budget, jobs: int, indices=(0, 1)) -> list[dict]:
    run = prepare_run({"k": agent}, "val", "df2204", "field", budget=budget)
    return run_tasks(run, [Task(i, ("k",)) for i in indices], jobs=jobs, progress=False)


@pytest.mark.parametrize("jobs", [1, 2])
@pytest.mark.parametrize("agent", [SleepyAgent, StubbornAgent], ids=["sleeps", "swallows"])
def test_agent_over_step_budget_is_stopped_and_recorded(agent, jobs):
    t0 = time.monotonic()
    recs = _run(agent(), Budget(0.5, 30.0), jobs)
    assert time.monotonic() - t0 < 60  # no hang: 2 episodes, each stopped (killed) in ~3 s
    assert [r["error"]["phase"] for r in recs] == ["timeout", "timeout"]
    assert [r["index"] for r in recs] == [0, 1]  # the run went on to the next episode
    assert all("budget" in r["error"]["message"] for r in recs)


def test_episode_budget_and_a_good_neighbour(monkeypatch):
    Good = StraightAgent
    recs = _run(SlowEpisodeAgent(), Budget(1.0, 1.0), 1, indices=(0,))
    assert recs[0]["error"]["phase"] == "timeout"
    assert "episode budget 1 s" in recs[0]["error"]["message"]
    good = _run(Good(), Budget(1.0, 60.0), 1, indices=(0,))
    assert not is_error(good[0]) and good[0]["steps"] > 50


class SlowLoadAgent(StraightAgent):
    """A one-time load (``prepare``) slower than the step budget, as a learned row's first
    torch and model load on a busy machine; later calls are fast."""

    name = "slow-load"

    def __init__(self, load_s: float = 1.5):
        self.load_s, self.loaded = float(load_s), False

    def prepare(self):
        if not self.loaded:
            time.sleep(self.load_s)
            self.loaded = True


def test_a_slow_one_time_load_counts_against_the_episode_budget_only():
    recs = _run(SlowLoadAgent(1.5), Budget(1.0, 60.0), 1, indices=(0, 1))
    assert [is_error(r) for r in recs] == [False, False]  # 1.5 s load > 1 s step budget: fine
    over = _run(SlowLoadAgent(2.5), Budget(1.0, 2.0), 1, indices=(0,))
    assert over[0]["error"]["phase"] == "timeout"
    assert "episode budget 2 s" in over[0]["error"]["message"]


class PidAgent(StraightAgent):
    """Notes the process each reset runs in (a class attribute: shared within one process)."""

    name = "pid"
    pids: ClassVar[list[int]] = []

    def reset(self, info):
        super().reset(info)
        PidAgent.pids.append(os.getpid())


def test_budgets_off_run_in_this_process(monkeypatch):
    monkeypatch.setattr(PidAgent, "pids", [])
    assert not is_error(_run(PidAgent(), Budget(None, None), 1, indices=(0,))[0])
    assert PidAgent.pids == [os.getpid()]  # in this process: a debugger can step into it
    assert not is_error(_run(PidAgent(), Budget(), 1, indices=(0,))[0])
    assert PidAgent.pids == [os.getpid()]  # with a budget: in a (forked) worker
    with pytest.raises(ValueError, match=r"budget.step_s must be a number of seconds > 0"):
        Budget(0.0, 1.0)
    with pytest.raises(ValueError, match="--episode-budget must be >= 0"):
        Budget.from_cli(1.0, -1.0)


@pytest.mark.parametrize("jobs", [1, 2])
def test_systemexit_and_keyboardinterrupt_from_agents_are_error_records(jobs):
    for agent, phase, what in (
        (ExitingAgent(), "act", "SystemExit"),
        (InterruptingAgent(), "reset", "KeyboardInterrupt"),
    ):
        recs = _run(agent, Budget(), jobs)
        assert [r["error"]["phase"] for r in recs] == [phase, phase]
        assert all(what in r["error"]["message"] for r in recs)


def test_leaderboard_with_exiting_agent_ends_with_summary(tmp_path, capsys):
    out = tmp_path / "o"
    rc = main(["--agents", "paper,test_runner_faults:ExitingAgent", "--episodes", "2",
               "--out", str(out), *QUICK])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 1 and "exiting: 2 episodes failed" in err
    assert len(read_records(out / "episodes.jsonl")) == 4
    assert json.loads((out / "summary.json").read_text())["failed"]["exiting"]["errors"] == 2


def _spawn(args: list[str], **env: str) -> subprocess.Popen:
    e = dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{ROOT / 'tests'}", **env)
    return subprocess.Popen(
        [sys.executable, "-m", "baselines.leaderboard", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=e,
        cwd=ROOT,
    )


def _descendants(pid: int) -> set[int]:
    """Live (not zombie) processes below ``pid``, from /proc."""
    kids: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            kids.setdefault(int(fields[1]), []).append(int(d.name))
    out, todo = set(), [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc")
def test_no_process_outlives_a_kill_9_of_its_runner(tmp_path):
    p = _spawn(["--agents", "test_runner_faults:SleepyAgent,paper", "--episodes", "4",
                "--jobs", "2", "--out", str(tmp_path / "o"), "--step-budget", "600", *QUICK])  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while len(_descendants(p.pid)) < 3:  # the forkserver and its workers
            assert time.monotonic() < deadline and p.poll() is None, "workers never started"
            time.sleep(0.2)
        time.sleep(2.0)
        below = _descendants(p.pid)
        os.kill(p.pid, signal.SIGKILL)
        p.wait(10)
        deadline = time.monotonic() + 15
        while any(_alive(q) for q in below) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert [q for q in below if _alive(q)] == []
    finally:
        if p.poll() is None:
            p.kill()
        p.communicate()


def test_users_ctrl_c_stops_cleanly_with_its_summary(tmp_path):
    out = tmp_path / "o"
    p = _spawn(["--agents", "paper,test_runner_faults:SleepyAgent", "--episodes", "3",
                "--jobs", "1", "--out", str(out), "--step-budget", "600", *QUICK])  # fmt: skip
    deadline = time.monotonic() + 90
    jsonl = out / "episodes.jsonl"
    while not (jsonl.is_file() and jsonl.read_text().count("\n") >= 1):  # paper ran #0
        if time.monotonic() > deadline or p.poll() is not None:
            p.kill()
            pytest.fail(f"no record: {p.communicate()}")
        time.sleep(0.2)
    time.sleep(1.0)  # sleepy sleeps in its episode 0
    below = _descendants(p.pid)
    p.send_signal(signal.SIGINT)  # to the runner only: its workers are its to stop
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "interrupted after 1 of 6 episodes" in err and "--resume" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["agents"]["paper"]["n_episodes"] == 1
    time.sleep(1.0)
    assert [q for q in below if _alive(q)] == []


def test_runner_stopped_past_the_timeout_stops_when_continued(tmp_path):
    """SIGSTOP (a laptop lid, a preempted node) for longer than the lock timeout: a second
    runner takes over; continued, the first stops with a clear message and writes nothing."""
    out = tmp_path / "o"
    env = {"TRACTOR_GYM_LOCK_STALE_S": "3"}
    args = ["--agents", "paper", "--episodes", "6", "--out", str(out), *QUICK]
    a = _spawn([*args, "--jobs", "1"], **env)
    jsonl = out / "episodes.jsonl"
    deadline = time.monotonic() + 90
    while not (jsonl.is_file() and jsonl.read_text().count("\n") >= 1):
        if time.monotonic() > deadline or a.poll() is not None:
            a.kill()
            pytest.fail(f"no record: {a.communicate()}")
        time.sleep(0.1)
    os.kill(a.pid, signal.SIGSTOP)
    try:
        time.sleep(4.0)
        b = _spawn([*args, "--resume"], **env)
        _, err_b = b.communicate(timeout=180)
        assert b.returncode == 0, err_b
        assert "taking over the stale lock" in err_b
    finally:
        os.kill(a.pid, signal.SIGCONT)
    _, err_a = a.communicate(timeout=120)
    assert a.returncode == 2 and "lost its lock to another runner" in err_a, err_a
    recs = read_records(jsonl)
    keys = [(r["agent"], r["index"]) for r in recs]
    assert len(keys) == len(set(keys)) == 6  # nobody wrote beside the new owner
    summary = json.loads((out / "summary.json").read_text())
    assert summary["agents"]["paper"]["n_episodes"] == 6


def test_duplicates_are_dropped_and_reported(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["--agents", "paper", "--episodes", "2", "--out", str(out), *QUICK]) == 0
    jsonl = out / "episodes.jsonl"
    lines = jsonl.read_text().splitlines()
    jsonl.write_text("\n".join([*lines, *lines, lines[0]]) + "\n")  # 3 lines written twice
    capsys.readouterr()
    assert main(["--agents", "paper", "--episodes", "2", "--out", str(out), "--resume", *QUICK]) == 0
    err = capsys.readouterr().err
    assert "dropped 3 duplicate record(s) of 5" in err
    s = json.loads((out / "summary.json").read_text())
    assert s["agents"]["paper"]["n_episodes"] == 2
    merged = tmp_path / "m"
    assert main(["merge", str(merged), str(out), str(out), "--no-plots"]) == 0
    # 3 in each copy of the file + the 2 episodes of the second copy
    assert "dropped 8 duplicate record(s)" in capsys.readouterr().err
    assert len(read_records(merged / "episodes.jsonl")) == 2


def test_resume_with_other_agents_says_what_it_keeps_and_drops(tmp_path, capsys):
    out = tmp_path / "o"
    base = ["--episodes", "1", "--out", str(out), *QUICK]
    assert main(["--agents", "paper,stanley", *base]) == 0
    capsys.readouterr()
    assert main(["--agents", "paper,rpp", *base, "--resume"]) == 0
    err = capsys.readouterr().err
    assert "keeping paper, adding rpp, dropping stanley from the summary" in err


def _one_line_exit_2(argv: list[str], capsys, *words: str) -> None:
    rc = main(argv)
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2, err
    assert len(err) == 1 and all(w in err[0] for w in words), err
    assert "Traceback" not in err[0]


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--agents", "../x:Y"], ("'../x:Y'", "module:Class")),
        (["--agents", "test_runner_faults:IntNameAgent"], ("name must be a string",)),
        (["--resamples", "0"], ("--resamples must be an integer >= 1",)),
        (["--step-budget", "-1"], ("--step-budget must be >= 0",)),
        (["--realism", '{"dead_time_s": 1e9}'], ("realism.dead_time_s", "[0, 5]")),
        (["--realism", "{oops"], ("--realism: not a JSON mapping",)),
    ],
    ids=["path-as-module", "int-name", "resamples-0", "budget", "dead-time", "realism-json"],
)
def test_input_faults_exit_2_with_one_line(tmp_path, capsys, extra, words):
    argv = ["--agents", "paper", "--episodes", "1", "--out", str(tmp_path / "o"), *QUICK]
    _one_line_exit_2([*argv, *extra], capsys, *words)


def test_gallery_on_missing_indices_is_an_error(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["--agents", "paper", "--episodes", "2", "--out", str(out), *QUICK]) == 0
    capsys.readouterr()
    _one_line_exit_2(["gallery", str(out), "--indices", "99999"], capsys, "[99999]", "not among")
    _one_line_exit_2(["gallery", str(out), "--indices", "a,b"], capsys, "comma list of integers")
    (tmp_path / "notrun").mkdir()
    (tmp_path / "notrun" / "run.json").write_text("[1, 2]")
    _one_line_exit_2(["gallery", str(tmp_path / "notrun")], capsys, "top level must be a mapping")


def test_train_ppo_input_faults_exit_2(tmp_path, capsys):
    from baselines.training import train_ppo

    rc = train_ppo.main(["--set", "n_envs=0", "--out", str(tmp_path / "r"), "--timesteps", "10"])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2 and len(err) == 1 and "n_envs must be an integer >= 1, got 0" in err[0], err
    (tmp_path / "x.yaml").write_text("just: text\n")
    rc = train_ppo.main(["--from-run", str(tmp_path / "x.yaml"), "--out", str(tmp_path / "r2")])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2 and len(err) == 1 and "not a training run's config.yaml" in err[0], err
    (tmp_path / "y.yaml").write_text("a: !!python/object/apply:os.system ['true']\n")
    rc = train_ppo.main(["--from-run", str(tmp_path / "y.yaml"), "--out", str(tmp_path / "r3")])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2 and len(err) == 1 and "cannot parse YAML" in err[0], err


def test_fingerprint_of_no_agent_name(monkeypatch):
    """An agent whose name is not a string fails in prepare_run with the agent named."""
    with pytest.raises(ValueError, match="its name must be a non-empty string, got 5"):
        prepare_run({"k": IntNameAgent()}, "val", "df2204", "field")
    assert np.isfinite(Budget().step_s)


PROBES = ROOT / "benchmarks" / "probe_reliability.py"


def _probe_set(*args: str) -> str:
    p = subprocess.run(
        [sys.executable, str(PROBES), *args], capture_output=True, text=True, timeout=1800
    )
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]
    return p.stdout


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="the probes count processes in /proc")
def test_probe_set_fast_part():
    """The fast probes of benchmarks/probe_reliability.py (realism, agent specs, flags,
    scenario files): every one gets its documented exit code and one line."""
    out = _probe_set("--only", "realism/,spec/,flag/,scenario-file/")
    assert "hangs: 0" in out and "wrong exit codes / messages: 0" in out


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="the probes count processes in /proc")
def test_probe_set_meets_the_targets():
    """All ~250 probes (a few minutes): 0 hangs, 0 duplicates counted, 0 silent ends, 0
    orphans, no over-limit read, the documented exit codes."""
    out = _probe_set("--quick")
    for line in ("hangs: 0", "duplicates counted: 0", "silent ends: 0", "orphans: 0",
                 "over-limit reads: 0", "wrong exit codes / messages: 0"):  # fmt: skip
        assert line in out, out[-3000:]

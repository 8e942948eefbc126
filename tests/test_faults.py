"""One bad agent never aborts a leaderboard run: failing episodes become error records, dead
workers are retried once then recorded, ``--resume`` re-runs only the failed episodes, and
bad input gets exit 2 without a traceback (baselines.evaluation, baselines.leaderboard)."""

from __future__ import annotations

import json
import os
from typing import ClassVar

import numpy as np
import pytest
from agents_for_tests import StraightAgent

from baselines.evaluation import leaderboard
from baselines.evaluation.episodes import TIMING_FIELDS, is_error
from baselines.evaluation.leaderboard import main, read_records

QUICK = ["--resamples", "100", "--no-progress", "--no-plots"]


class RaisingAgent(StraightAgent):
    name = "raising"

    def act(self, obs, info):
        if self.steps >= 2:
            raise RuntimeError("boom from act")
        return super().act(obs, info)


class NaNAgent(StraightAgent):
    name = "nan-action"

    def act(self, obs, info):
        super().act(obs, info)
        return np.array([np.nan, np.nan])


class NoneAgent(StraightAgent):
    name = "none-action"

    def act(self, obs, info):
        return None


class ShapeAgent(StraightAgent):
    name = "wrong-shape"

    def act(self, obs, info):
        return np.zeros(5)


class UnpicklableAgent(StraightAgent):
    name = "unpicklable"

    def __init__(self):
        self.hook = lambda x: x  # a lambda cannot be pickled


class ExitingAgent(StraightAgent):
    """Kills its worker process (only ever run with --jobs 2)."""

    name = "exiting"

    def act(self, obs, info):
        os._exit(7)


class FlakyAgent(StraightAgent):
    """Fails on the scenarios in ``fail_on`` (a class attribute the test changes)."""

    name = "flaky"
    fail_on: ClassVar[set[str]] = set()

    def reset(self, info):
        super().reset(info)
        if info.get("scenario_id") in self.fail_on:
            raise RuntimeError(f"flaky on {info.get('scenario_id')}")


def _spec(*names: str) -> str:
    return ",".join(["paper", *(f"test_faults:{n}" for n in names)])


def _core(recs, agent=None):
    return sorted(
        (
            {k: v for k, v in r.items() if k not in TIMING_FIELDS}
            for r in recs
            if agent is None or r["agent"] == agent
        ),
        key=lambda r: (r["agent"], r["index"]),
    )


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """paper alone on 2 scenarios: what its records must be whatever runs beside it."""
    out = tmp_path_factory.mktemp("clean")
    assert main(["--agents", "paper", "--episodes", "2", "--out", str(out), *QUICK]) == 0
    return read_records(out / "episodes.jsonl")


def test_bad_agents_are_recorded_and_the_run_goes_on(clean, tmp_path, capsys):
    out = tmp_path / "bad"
    bad = ("RaisingAgent", "NaNAgent", "NoneAgent", "ShapeAgent", "UnpicklableAgent")
    rc = main(["--agents", _spec(*bad), "--episodes", "2", "--out", str(out), *QUICK])
    assert rc == 1  # something failed
    err = capsys.readouterr().err
    assert "Traceback" not in err
    recs = read_records(out / "episodes.jsonl")
    assert _core(recs, "paper") == _core(clean)
    errors = [r for r in recs if is_error(r)]
    assert sorted((r["agent"], r["index"]) for r in errors) == sorted(
        (n, i)
        for n in ("raising", "nan-action", "none-action", "wrong-shape", "unpicklable")
        for i in (0, 1)
    )
    by = {(r["agent"], r["index"]): r["error"] for r in errors}
    assert by["raising", 0]["phase"] == "act" and "boom from act" in by["raising", 0]["message"]
    for name in ("nan-action", "none-action", "wrong-shape"):
        e = by[name, 1]
        assert e["phase"] == "step"
        assert f"agent {name!r}" in e["message"] and "scenario index 1" in e["message"]
    assert by["unpicklable", 0]["phase"] == "pickle"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["order"] == ["paper"]  # failed agents are not ranked
    assert summary["failed"]["raising"]["errors"] == 2
    assert summary["failed"]["raising"]["episodes_ok"] == 0
    md = (out / "leaderboard.md").read_text()
    assert "FAILED: 2 of 2 episodes" in md and "boom from act" in md


def test_dead_worker_is_retried_once_then_recorded(clean, tmp_path):
    out = tmp_path / "exit"
    argv = ["--agents", _spec("ExitingAgent"), "--episodes", "2", "--jobs", "2", "--out", str(out)]
    rc = main([*argv, *QUICK])
    assert rc == 1
    recs = read_records(out / "episodes.jsonl")
    assert _core(recs, "paper") == _core(clean)  # identical to --jobs 1
    errs = sorted((r["index"], r["error"]["phase"]) for r in recs if is_error(r))
    assert errs == [(0, "worker"), (1, "worker")]
    assert len(recs) == 4  # one record per episode, none twice


def test_resume_reruns_only_the_failed_episodes(tmp_path, monkeypatch):
    out = tmp_path / "flaky"
    argv = ["--agents", _spec("FlakyAgent"), "--episodes", "3", "--out", str(out), *QUICK]
    monkeypatch.setattr(FlakyAgent, "fail_on", {"test/1"})
    assert main(argv) == 1
    first = read_records(out / "episodes.jsonl")
    assert [(r["agent"], r["index"]) for r in first if is_error(r)] == [("flaky", 1)]
    monkeypatch.setattr(FlakyAgent, "fail_on", set())
    assert main([*argv, "--resume"]) == 0
    after = read_records(out / "episodes.jsonl")
    assert after[: len(first)] == first  # kept as they were
    new = after[len(first) :]
    assert [(r["agent"], r["index"], is_error(r)) for r in new] == [("flaky", 1, False)]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed"] == {} and set(summary["order"]) == {"paper", "flaky"}


def test_bounded_inputs_exit_2(tmp_path, capsys):
    for argv, needle in (
        (["--split", "val", "--episodes", "1000"], "has 100 scenarios"),
        (["--episodes", "0"], "episodes must be >= 1"),
        (["--jobs", "0"], "jobs must be an integer >= 1"),
        (["--jobs", "-3"], "jobs must be an integer >= 1"),
    ):
        out = tmp_path / f"o{len(needle)}"
        assert main(["--agents", "paper", "--out", str(out), *argv, *QUICK]) == 2
        err = capsys.readouterr().err
        assert needle in err and "Traceback" not in err
        assert not (out / "episodes.jsonl").exists()  # nothing written


def test_user_errors_exit_2_without_traceback(tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    assert main(["--agents", "paper", "--episodes", "1", "--out", str(a_file), *QUICK]) == 2
    assert "not a directory" in capsys.readouterr().err
    assert main(["--agents", "paper", "--episodes", "1", "--out", str(a_file / "sub"), *QUICK]) == 2
    assert main(["gallery", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert "not a leaderboard run directory" in err and "Traceback" not in err
    assert main(["--agents", "no-such-agent", "--out", str(tmp_path / "x"), *QUICK]) == 2


def test_internal_error_exit_3_names_the_log(tmp_path, monkeypatch, capsys):
    def broken(*a, **k):
        raise KeyError("a bug")

    monkeypatch.setattr(leaderboard, "write_outputs", broken)
    out = tmp_path / "crash"
    assert main(["--agents", "paper", "--episodes", "1", "--out", str(out), *QUICK]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("leaderboard: internal error: KeyError")
    assert str(out / "error.log") in err[-1]
    assert "Traceback" in (out / "error.log").read_text()
    assert not (out / ".lock").exists()  # released on the way out

"""The Ray backend (baselines.evaluation.distributed): same results as a local run, retries, no lost or doubled
episodes, training seeds as Ray tasks. Marked ``ray`` (not in the default suite)::

    pytest -m ray -p no:xdist tests/test_distributed.py
"""

from __future__ import annotations

import json
import os
import pickle
from pathlib import Path

import pytest
import yaml

ray = pytest.importorskip("ray")

from baselines.evaluation import distributed  # noqa: E402
from baselines.evaluation.episodes import TIMING_FIELDS  # noqa: E402
from baselines.evaluation.leaderboard import (  # noqa: E402
    _resolve_agents,
    comparable_summary,
    main,
    merge,
    read_records,
)
from baselines.evaluation.workers import Task, prepare_run, run_tasks  # noqa: E402

pytestmark = pytest.mark.ray

AGENTS = "paper,best-constant"
QUICK = ["--agents", AGENTS, "--resamples", "100", "--no-progress", "--no-plots"]


@pytest.fixture(scope="module")
def ray_local():
    """A local Ray instance with 2 CPUs (never a cluster from RAY_ADDRESS)."""
    mp = pytest.MonkeyPatch()
    mp.delenv("RAY_ADDRESS", raising=False)
    if ray.is_initialized():
        ray.shutdown()
    distributed.init_ray(num_cpus=2)
    yield
    ray.shutdown()
    mp.undo()


def _records(out: Path) -> list[dict]:
    return _strip(read_records(out / "episodes.jsonl"))


def _strip(recs) -> list[dict]:
    return sorted(
        ({k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in recs),
        key=lambda r: (r["agent"], r["member"], r["index"]),
    )


def _summary(out: Path) -> dict:
    return comparable_summary(json.loads((out / "summary.json").read_text()))


@pytest.fixture(scope="module")
def local3(tmp_path_factory) -> Path:
    """The local backend's 3-scenario run: the reference."""
    out = tmp_path_factory.mktemp("local3")
    assert main([*QUICK, "--episodes", "3", "--out", str(out)]) == 0
    return out


# ------------------------------------------------------------------------------ leaderboard
def test_ray_leaderboard_matches_local(ray_local, local3, tmp_path) -> None:
    out = tmp_path / "ray"
    assert main([*QUICK, "--episodes", "3", "--out", str(out), "--backend", "ray"]) == 0
    assert _records(out) == _records(local3)
    assert len(read_records(out / "episodes.jsonl")) == 6
    assert _summary(out) == _summary(local3)
    for name in ("episodes.csv", "summary.json", "leaderboard.md", "run.json"):
        assert (out / name).is_file(), name
    # run.json differs only in the command line
    a = json.loads((out / "run.json").read_text())
    b = json.loads((local3 / "run.json").read_text())
    assert {k: v for k, v in a.items() if k != "command"} == {
        k: v for k, v in b.items() if k != "command"
    }


def test_ray_resume_runs_only_missing_episodes(ray_local, local3, tmp_path) -> None:
    out = tmp_path / "resume"
    out.mkdir()
    kept = (local3 / "episodes.jsonl").read_text().splitlines(keepends=True)[:4]
    (out / "episodes.jsonl").write_text("".join(kept))
    argv = [*QUICK, "--episodes", "3", "--out", str(out), "--backend", "ray", "--resume"]
    assert main(argv) == 0
    recs = read_records(out / "episodes.jsonl")
    assert len(recs) == 6  # 4 kept + the 2 missing, none twice
    assert recs[:4] == [json.loads(line) for line in kept]  # finished episodes were not re-run
    assert _records(out) == _records(local3)
    assert _summary(out) == _summary(local3)


def test_ray_shard_merges_into_local_run(ray_local, local3, tmp_path) -> None:
    s0, s1 = tmp_path / "s0", tmp_path / "s1"
    base = [*QUICK, "--episodes", "3"]
    assert main([*base, "--shard", "0/2", "--out", str(s0), "--backend", "ray"]) == 0
    assert main([*base, "--shard", "1/2", "--out", str(s1)]) == 0  # mixed backends merge
    assert {r["index"] for r in read_records(s0 / "episodes.jsonl")} == {0, 2}
    merged = tmp_path / "merged"
    merge(merged, [s0, s1], plots=False, quiet=True)
    assert _records(merged) == _records(local3)
    assert _summary(merged) == _summary(local3)


# ---------------------------------------------------------------------------- fault injection
@pytest.fixture(scope="module")
def small_run():
    """A prepared run of two agents on 4 scenarios and the local backend's records of it."""
    pairs, _ = _resolve_agents(AGENTS.split(","))
    run = prepare_run(dict(pairs), "test", "df2204", "realistic")
    tasks = [Task(i, tuple(run.agents)) for i in range(4)]
    return run, tasks, _strip(run_tasks(run, tasks, jobs=1, progress=False))


def _flaky(marker_dir: Path, mode: str):
    """A chunk function whose chunk starting at scenario 0 fails on its first attempt, after
    finishing the chunk's first scenario: ``exit`` kills its worker process, ``raise`` raises.
    Every attempt is logged in ``marker_dir``."""
    marker_dir = str(marker_dir)

    def chunk_fn(payload, tasks, cwd=None):
        first = tasks[0].index
        log = Path(marker_dir) / f"attempts_{first}"
        with log.open("a") as fh:
            fh.write(f"{os.getpid()}\n")
        if first == 0 and len(log.read_text().splitlines()) == 1:
            distributed._eval_chunk(payload, tasks[:1], cwd)  # mid-run: one scenario done...
            if mode == "exit":
                os._exit(1)  # ...then the worker dies
            raise RuntimeError("injected failure")
        return distributed._eval_chunk(payload, tasks, cwd)

    return chunk_fn


@pytest.mark.parametrize("mode", ["exit", "raise"])
def test_failed_task_is_retried_and_counted_once(ray_local, small_run, tmp_path, mode) -> None:
    run, tasks, reference = small_run
    seen: list[dict] = []
    recs = distributed.run_episodes_ray(
        run,
        tasks,
        chunk_size=2,
        progress=False,
        on_record=seen.append,
        task_fn=_flaky(tmp_path, mode),
    )
    attempts = (tmp_path / "attempts_0").read_text().splitlines()
    assert len(attempts) == 2  # failed once, retried once
    if mode == "exit":
        assert attempts[0] != attempts[1]  # the retry ran in a new worker process
    assert len((tmp_path / "attempts_2").read_text().splitlines()) == 1
    keys = [distributed.episode_key(r) for r in seen]
    assert len(keys) == len(set(keys)) == 8  # each episode exactly once
    assert _strip(recs) == _strip(seen) == reference


def test_task_failing_every_attempt_raises(ray_local, small_run, tmp_path) -> None:
    run, tasks, _ = small_run
    marker = str(tmp_path)

    def always(payload, chunk, cwd=None):
        with (Path(marker) / "n").open("a") as fh:
            fh.write("x\n")
        raise ValueError("broken agent")

    with pytest.raises(ValueError, match="broken agent"):
        distributed.run_episodes_ray(run, tasks[:1], max_retries=1, progress=False, task_fn=always)
    assert len((tmp_path / "n").read_text().splitlines()) == 2  # 1 try + 1 retry


def test_merge_records_rejects_doubled_and_missing_episodes() -> None:
    def rec(i):
        return {"agent": "a", "member": "", "index": i}

    key = distributed.episode_key
    exp = [("a", "", 0), ("a", "", 1)]
    assert distributed.merge_records([[rec(1)], [rec(0)]], key, exp) == [rec(0), rec(1)]
    with pytest.raises(ValueError, match="twice"):
        distributed.merge_records([[rec(0), rec(1)], [rec(1)]], key, exp)
    with pytest.raises(ValueError, match="missing"):
        distributed.merge_records([[rec(0)]], key, exp)
    with pytest.raises(ValueError, match="unexpected"):
        distributed.merge_records([[rec(0), rec(1), rec(2)]], key, exp)


# ---------------------------------------------------------------------------------- training
def test_two_seed_ray_training(ray_local, tmp_path, monkeypatch) -> None:
    pytest.importorskip("stable_baselines3")
    from baselines.training.config import load_hyperparams
    from baselines.training.train_ppo import main as train_main

    hp = load_hyperparams()
    hp.update(n_steps=64, batch_size=64, n_epochs=2, eval=None, checkpoint_freq=0)
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump({"TractorAvoid-v0": hp}))
    monkeypatch.chdir(tmp_path)  # relative --config and --out, resolved for the workers
    argv = ["--seeds", "0-1", "--backend", "ray", "--out", "runs", "--config", "tiny.yaml"]
    assert train_main([*argv, "--timesteps", "256", "--n-envs", "2", "--no-progress"]) == 0
    root = tmp_path / "runs"
    for s in (0, 1):
        d = root / f"seed{s}"
        for name in ("model.zip", "vecnormalize.pkl", "final_model.zip", "config.yaml"):
            assert (d / name).is_file(), (s, name)
        assert not (d / distributed._MARKER).exists()
        cfg = yaml.safe_load((d / "config.yaml").read_text())
        assert cfg["seed"] == s and cfg["hyperparams"]["n_steps"] == 64
        assert json.loads((d / "train_stats.json").read_text())["timesteps"] == 256
    summary = json.loads((root / "seeds_summary.json").read_text())
    assert summary["seeds"] == [0, 1] and set(summary["runs"]) == {"seed0", "seed1"}


def _tiny_config(path: Path) -> Path:
    from baselines.training.config import load_hyperparams

    hp = load_hyperparams()
    hp.update(n_steps=64, batch_size=64, n_epochs=2, eval=None, checkpoint_freq=128)
    path.write_text(yaml.safe_dump({"TractorAvoid-v0": hp}))
    return path


def test_ray_training_equals_local_and_survives_a_killed_worker(ray_local, tmp_path) -> None:
    """Seed 1 gives the same model as a local run; seed 0's worker dies half-way through its
    first attempt (after 128 of 256 timesteps), and the retry resumes that run to 256."""
    pytest.importorskip("stable_baselines3")
    import numpy as np
    import torch
    from stable_baselines3 import PPO

    from baselines.training.train_ppo import train

    cfg = _tiny_config(tmp_path / "tiny.yaml")
    common = dict(timesteps=256, n_envs=2, config_path=str(cfg), argv=["--test"])
    marker_dir = str(tmp_path)

    def die_once(seed, out, common, token, cwd, train_fn):
        log = Path(marker_dir) / f"train_attempts_{seed}"
        marker = Path(out) / distributed._MARKER
        if marker.is_file():  # a retry: would this job's run be resumed?
            since = marker.stat().st_mtime
            resumable = marker.read_text() == token and distributed._resumable(Path(out), since)
        else:
            resumable = None
        with log.open("a") as fh:
            fh.write(f"{os.getpid()} {resumable}\n")
        if seed == 0 and len(log.read_text().splitlines()) == 1:

            def train_then_die(**kw):
                train_fn(**dict(kw, timesteps=128))
                os._exit(1)  # the worker dies half-way through the run

            return distributed._train_one(seed, out, common, token, cwd, train_then_die)
        return distributed._train_one(seed, out, common, token, cwd, train_fn)

    root = tmp_path / "ray"
    distributed.train_seeds_ray([0, 1], root, common, train, progress=False, task_fn=die_once)
    attempts0 = (tmp_path / "train_attempts_0").read_text().splitlines()
    assert [a.split()[1] for a in attempts0] == ["None", "True"]  # retried, and resumed
    assert len((tmp_path / "train_attempts_1").read_text().splitlines()) == 1
    assert PPO.load(str(root / "seed0" / "final_model.zip")).num_timesteps == 256
    assert json.loads((root / "seed0" / "train_stats.json").read_text())["timesteps"] == 256
    assert not (root / "seed0" / distributed._MARKER).exists()

    local = train(seed=1, out=tmp_path / "local1", progress_bar=False, **common)
    a = PPO.load(str(root / "seed1" / "model.zip")).policy.state_dict()
    b = PPO.load(str(local / "model.zip")).policy.state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    na, nb = (pickle.loads((d / "vecnormalize.pkl").read_bytes()) for d in (root / "seed1", local))
    assert np.array_equal(na.obs_rms.mean, nb.obs_rms.mean)
    assert np.array_equal(na.obs_rms.var, nb.obs_rms.var)

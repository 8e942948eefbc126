"""The on-disk plan store: a warm store plans nothing, changes no episode (scalar and batched,
train included), never uses a stale or foreign record, survives concurrent fillers; and the
``tractor-gym plans fill`` command."""

from __future__ import annotations

import errno
import io
import os
import pickle
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import tractor_gym.envs.plan_store as plan_store_mod
import tractor_gym.planning.planner as planner_mod
from tractor_gym.cli import main as cli_main
from tractor_gym.envs.plan_store import (
    PLAN_STORE_ENV,
    RECORD_GLOBALS,
    PlanRecord,
    PlanStore,
    loads_record,
)
from tractor_gym.envs.tractor_avoid import ENV_REVISION, TractorAvoidEnv
from tractor_gym.envs.vector import TractorAvoidVectorEnv

CFG = {"split": "train", "train_pool_size": 4}
ACTION = np.array([0.1, 0.3], np.float32)


def _episode(env: TractorAvoidEnv, seed: int, index: int | None = None):
    opts = {} if index is None else {"index": index}
    obs, info = env.reset(seed=seed, options=opts)
    trace = [obs]
    while True:
        obs, r, te, tr, i = env.step(ACTION)
        trace.append(np.append(obs, r))
        if te or tr:
            return np.concatenate(trace), i["episode_metrics"], int(info["plan_attempts"])


def _same(a, b) -> None:
    assert np.array_equal(a[0], b[0]) and a[2] == b[2]
    assert a[1].keys() == b[1].keys()
    for k, v in a[1].items():
        assert v == b[1][k] or (v != v and b[1][k] != b[1][k]), k  # NaN == NaN here


def test_a_warm_store_plans_nothing_and_changes_no_episode(tmp_path, monkeypatch):
    store = tmp_path / "plans"
    plain = [_episode(TractorAvoidEnv(config=CFG, plan_store=False), s) for s in (0, 1, 2)]
    cold_env = TractorAvoidEnv(config=CFG, plan_store=store)
    cold = [_episode(cold_env, s) for s in (0, 1, 2)]
    for a, b in zip(plain, cold, strict=True):
        _same(a, b)
    assert cold_env.scenarios.store.hits == 0 and len(list(store.rglob("*.plan"))) >= 1

    def refuse(*args, **kwargs):
        raise AssertionError("planned although the store holds the plan")

    monkeypatch.setattr(planner_mod, "plan", refuse)
    warm_env = TractorAvoidEnv(config=CFG, plan_store=store)
    warm = [_episode(warm_env, s) for s in (0, 1, 2)]
    for a, b in zip(plain, warm, strict=True):
        _same(a, b)
    assert warm_env.scenarios.store.hits >= 1
    assert warm_env.redraw_stats == cold_env.redraw_stats
    # the batched env on the same store, and the environment variable as the default
    monkeypatch.setenv(PLAN_STORE_ENV, str(store))
    envs = TractorAvoidVectorEnv(num_envs=3, config=CFG)
    obs, info = envs.reset(seed=[0, 1, 2])
    assert list(info["plan_attempts"]) == [p[2] for p in plain]
    for k in range(3):
        assert np.array_equal(obs[k], plain[k][0][:29])
    envs.step(np.tile(ACTION, (3, 1)))


def test_stale_foreign_and_broken_records_are_never_used(tmp_path, monkeypatch):
    store = tmp_path / "plans"
    env = TractorAvoidEnv(config={"split": "val"}, plan_store=store)
    ref = _episode(env, 0, index=3)
    pkey = repr(env.env_config.planner_config())
    ps = PlanStore(store, ENV_REVISION)
    path = ps.path("val", 3, "df2204", pkey)
    assert path.is_file()
    # another env revision (a planner change bumps it) is another namespace: nothing found
    assert PlanStore(store, ENV_REVISION + 1).load("val", 3, "df2204", pkey) is None
    rec = ps.load("val", 3, "df2204", pkey)
    assert isinstance(rec, PlanRecord) and rec.index == 3
    # a record for another scenario (its sha does not match): planned again and overwritten
    path.write_bytes(pickle.dumps(PlanRecord("val", 3, rec.attempt, (), "0" * 64, rec.plan)))
    fresh = TractorAvoidEnv(config={"split": "val"}, plan_store=store)
    _same(_episode(fresh, 0, index=3), ref)
    assert fresh.scenarios.store.hits == 0
    assert ps.load("val", 3, "df2204", pkey).scenario_sha == rec.scenario_sha  # rewritten
    # truncated, and a pickle that would run code: refused, planned again
    for bad in (path.read_bytes()[:100], pickle.dumps(os.system)):
        path.write_bytes(bad)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the refusal warns (tested below)
            assert ps.load("val", 3, "df2204", pkey) is None
            fresh = TractorAvoidEnv(config={"split": "val"}, plan_store=store)
            _same(_episode(fresh, 0, index=3), ref)
    with pytest.raises(ValueError, match="plan_store must be a directory path"):
        TractorAvoidEnv(plan_store=True)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="is not a directory"):
        TractorAvoidEnv(plan_store=tmp_path / "file")


class _Reduce:
    """Pickles as the call ``func(*args)`` (what a forged record would hold)."""

    def __init__(self, func, *args) -> None:
        self.func, self.args = func, args

    def __reduce__(self):
        return self.func, self.args


def test_records_load_only_the_allowlisted_globals(tmp_path):
    store = tmp_path / "plans"
    env = TractorAvoidEnv(config={"split": "val"}, plan_store=store)
    ref = _episode(env, 0, index=3)
    pkey = repr(env.env_config.planner_config())
    ps = PlanStore(store, ENV_REVISION)
    path = ps.path("val", 3, "df2204", pkey)
    good = path.read_bytes()
    sha = loads_record(good).scenario_sha
    # the globals a real record references are all allowlisted (the plan classes among them)
    names: set[tuple[str, str]] = set()

    class Recording(pickle.Unpickler):
        def find_class(self, module, name):
            names.add((module, name))
            return super().find_class(module, name)

    Recording(io.BytesIO(good)).load()
    assert ("tractor_gym.planning.plan", "Plan") in names and names <= RECORD_GLOBALS
    assert isinstance(loads_record(good), PlanRecord)
    assert ("numpy", "memmap") not in RECORD_GLOBALS
    target = tmp_path / "created-by-a-record.bin"
    forged = {
        "numpy.memmap": _Reduce(np.memmap, str(target), np.uint8, "w+", 0, (16,)),
        "tractor_gym.envs.plan_store.PlanStore": _Reduce(PlanStore, str(tmp_path / "x"), 1),
        "tractor_gym.envs.tractor_avoid.TractorAvoidEnv": _Reduce(TractorAvoidEnv),
    }
    for name, obj in forged.items():
        data = pickle.dumps(PlanRecord("val", 3, 0, (), "0" * 64, obj))
        with pytest.raises(pickle.UnpicklingError, match=f"refusing to load {name} "):
            loads_record(data)
        path.write_bytes(data)
        with pytest.warns(UserWarning, match=f"refusing to load {name} .* planning it again"):
            assert ps.load("val", 3, "df2204", pkey) is None
        fresh = TractorAvoidEnv(config={"split": "val"}, plan_store=store)
        with pytest.warns(UserWarning, match=f"refusing to load {name} "):
            _same(_episode(fresh, 0, index=3), ref)
        assert fresh.scenarios.store.hits == 0
        assert ps.load("val", 3, "df2204", pkey).scenario_sha == sha  # planned again, rewritten
    assert not target.exists() and not (tmp_path / "x").exists()


def _fill(store: str) -> int:
    env = TractorAvoidEnv(config={"split": "val"}, plan_store=store)
    for index in range(6):
        env.reset(options={"index": index})
    return env.scenarios.store.hits


def test_concurrent_fillers_leave_whole_records(tmp_path):
    store = str(tmp_path / "plans")
    with ProcessPoolExecutor(max_workers=2) as pool:
        list(pool.map(_fill, [store, store]))
    files = sorted(Path(store).rglob("*.plan"))
    assert len(files) == 6 and not list(Path(store).rglob("*.tmp"))
    env = TractorAvoidEnv(config={"split": "val"}, plan_store=store)
    pkey = repr(env.env_config.planner_config())
    ps = PlanStore(store, ENV_REVISION)
    assert all(ps.load("val", i, "df2204", pkey) is not None for i in range(6))


def test_plans_fill_command(tmp_path, capsys):
    store = str(tmp_path / "plans")
    assert cli_main(["plans", "fill", "--split", "val", "--indices", "0:3", "--store", store,
                     "--quiet"]) == 0
    assert "3 planned, 0 already stored" in capsys.readouterr().out
    assert cli_main(["plans", "fill", "--split", "val", "--indices", "1:4", "--store", store,
                     "--quiet"]) == 0
    assert "1 planned, 2 already stored" in capsys.readouterr().out
    for bad, msg in (
        (["--indices", "0:200"], "split val has 100 scenarios"),
        (["--indices", "x"], "--indices must be A:B"),
        (["--indices", "0:2", "--config", "[1]"], "--config must be a JSON object"),
        (["--indices", "0:2", "--config", '{"vehicle": "df204"}'], "df2204"),
    ):
        assert cli_main(["plans", "fill", "--split", "val", "--store", store, *bad]) == 2
        err = capsys.readouterr().err
        assert msg in err and err.count("\n") == 1, err


def _refuse_writes(monkeypatch, exc: BaseException) -> list[Path]:
    """Make every store write raise ``exc`` (root ignores chmod, so a read-only or full store
    is simulated here); returns the paths a write was tried for."""
    tried: list[Path] = []

    def write(path, data, *, fsync=True):
        tried.append(Path(path))
        raise exc

    monkeypatch.setattr(plan_store_mod, "atomic_write_bytes", write)
    return tried


@pytest.mark.parametrize("err", [errno.EROFS, errno.EACCES, errno.ENOSPC])
def test_a_failing_store_write_warns_once_and_changes_no_episode(
    tmp_path, monkeypatch, capsys, err
):
    plain_env = TractorAvoidEnv(config={"split": "val"}, plan_store=False)
    plain = [_episode(plain_env, 0, index=i) for i in (0, 1, 2)]
    tried = _refuse_writes(monkeypatch, OSError(err, os.strerror(err)))
    env = TractorAvoidEnv(config={"split": "val"}, plan_store=tmp_path / "plans")
    with pytest.warns(UserWarning, match="cannot write .*episodes are unchanged") as caught:
        got = [_episode(env, 0, index=i) for i in (0, 1, 2)]
    assert len([w for w in caught if "cannot write" in str(w.message)]) == 1
    for a, b in zip(plain, got, strict=True):
        _same(a, b)
    assert len(tried) == 1 and env.scenarios.store.write_error.errno == err
    assert not list(tmp_path.rglob("*.plan"))
    # filling a store that cannot be written is an error of the command (exit 2, one line)
    with pytest.warns(UserWarning, match="cannot write"):
        assert cli_main(["plans", "fill", "--split", "val", "--indices", "0:2", "--store",
                         str(tmp_path / "other"), "--quiet"]) == 2
    out = capsys.readouterr().err
    assert out == f"tractor-gym plans: error: [Errno {err}] {os.strerror(err)}\n"


def test_a_read_only_store_is_read_without_writing(tmp_path, monkeypatch):
    store = tmp_path / "plans"
    env = TractorAvoidEnv(config={"split": "val"}, plan_store=store)
    ref = [_episode(env, 0, index=i) for i in (0, 1)]
    assert len(list(store.rglob("namespace.json"))) == 1
    tried = _refuse_writes(monkeypatch, AssertionError("a write on the read path"))
    monkeypatch.setattr(planner_mod, "plan", lambda *a, **k: pytest.fail("planned"))
    warm = TractorAvoidEnv(config={"split": "val"}, plan_store=store)
    for i, r in zip((0, 1), ref, strict=True):
        _same(_episode(warm, 0, index=i), r)
    assert warm.scenarios.store.hits == 2 and tried == []
    # a namespace never written (no namespace.json): a miss, still no write on the read path
    pkey = repr(env.env_config.planner_config())
    ps = PlanStore(tmp_path / "empty", ENV_REVISION)
    assert ps.load("val", 0, "df2204", pkey) is None and ps.count("val", "df2204", pkey) == 0
    assert tried == [] and not (tmp_path / "empty").exists()

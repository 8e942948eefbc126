"""Loading a learned agent runs no code from its directory (issue 13 item 5)."""

from __future__ import annotations

import json
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.agents import sb3_io
from baselines.agents.learned import SB3Agent, ppo_members
from baselines.agents.registry import make_agent
from baselines.evaluation.leaderboard import build_parser

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(  # every learned row's shipped seeds
    p
    for row in ("ppo", "ppo-mpc-residual")
    for p in (ROOT / "models" / row / "TractorAvoid-v0").glob("seed*")
    if p.is_dir()
)
# Tolerance for actions recorded on another CPU (see the shipped-models test): float32 kernels
# of torch are not bit-equal across CPUs.
FLOAT32_ACTION_ATOL = 2e-6


class _Marker:
    """A pickle that, when loaded, writes a file (stands for arbitrary code)."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (Path(self.path).write_text, ("pwned",))


def _tiny_legacy(path: Path) -> None:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    venv = VecNormalize(make_vec_env("tractor_gym:TractorAvoid-v0", n_envs=1, seed=0))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    path.mkdir(parents=True)
    model.save(str(path / "model.zip"))
    venv.save(str(path / "vecnormalize.pkl"))
    venv.close()


@pytest.fixture(scope="module")
def legacy_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("sb3") / "run"
    _tiny_legacy(d)
    return d


def _poison_vecnormalize(d: Path, marker: Path) -> None:
    (d / "vecnormalize.pkl").write_bytes(pickle.dumps(_Marker(marker)))


def _poison_model_zip(d: Path, marker: Path) -> None:
    """Replace a cloudpickled item of model.zip's ``data`` JSON with the marker pickle."""
    import base64

    src = d / "model.zip"
    with zipfile.ZipFile(src) as z:
        items = {n: z.read(n) for n in z.namelist()}
    data = json.loads(items["data"])
    data["policy_class"][":serialized:"] = base64.b64encode(pickle.dumps(_Marker(marker))).decode()
    items["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(src, "w") as z:
        for n, b in items.items():
            z.writestr(n, b)


def test_converted_agent_acts_like_the_legacy_load(legacy_dir, tmp_path) -> None:
    d = tmp_path / "run"
    import shutil

    shutil.copytree(legacy_dir, d)
    res = sb3_io.convert_legacy(d, d / "check.npz", n_check=300)
    assert res["n_observations"] == 300 and res["n_actions_differing"] == 0
    legacy = sb3_io.load_legacy(d)
    safe = sb3_io.load_safe(d)
    obs = np.load(d / "check.npz")["obs"]
    a_legacy = np.stack([legacy.predict(o) for o in obs])
    a_safe = np.stack([safe.predict(o) for o in obs])
    assert np.array_equal(a_legacy, a_safe)
    assert np.ptp(a_safe, axis=0).max() > 0  # the observations do exercise the policy
    # the statistics are the trained ones, not defaults
    assert np.array_equal(safe.obs_mean, legacy.vecnorm.obs_rms.mean)
    meta = json.loads((d / "agent.json").read_text())
    assert meta["normalize"]["norm_reward"] is True and meta["normalize"]["clip_obs"] == 10.0
    # after dropping the pickles, sb3:DIR still loads (safely) and acts the same
    (d / "model.zip").unlink()
    (d / "vecnormalize.pkl").unlink()
    agent = make_agent(f"sb3:{d}")
    assert np.array_equal(np.stack([agent.act(o, {}) for o in obs[:50]]), a_legacy[:50])
    clone = pickle.loads(pickle.dumps(agent))
    assert np.array_equal(clone.act(obs[0], {}), a_legacy[0])


@pytest.mark.parametrize("poison", [_poison_vecnormalize, _poison_model_zip])
def test_malicious_legacy_dir_runs_nothing_unless_trusted(legacy_dir, tmp_path, poison) -> None:
    import shutil

    d = tmp_path / "evil"
    shutil.copytree(legacy_dir, d)
    marker = tmp_path / "marker.txt"
    poison(d, marker)
    with pytest.raises(ValueError, match=r"run code when loaded.*--trust-pickles"):
        make_agent(f"sb3:{d}")
    with pytest.raises(ValueError, match="trust-pickles"):
        sb3_io.load_predictor(d)
    (tmp_path / "models").mkdir()
    shutil.copytree(d, tmp_path / "models" / "seed0")
    with pytest.raises(ValueError, match="run code"):
        ppo_members(tmp_path / "models")
    assert not marker.exists()
    # the explicit opt-in does run it: that is what the flag says
    agent = make_agent(f"sb3:{d}", trust_pickles=True)
    obs = np.zeros(29, dtype=np.float32)
    try:
        agent.act(obs, {})
    except Exception:  # the poisoned object is not a VecNormalize / class
        pass
    assert marker.read_text() == "pwned"


def test_safe_dir_with_poisoned_leftovers_never_unpickles(legacy_dir, tmp_path) -> None:
    import shutil

    d = tmp_path / "mixed"
    shutil.copytree(legacy_dir, d)
    sb3_io.convert_legacy(d, n_check=0)
    marker = tmp_path / "marker.txt"
    _poison_vecnormalize(d, marker)
    _poison_model_zip(d, marker)
    agent = make_agent(f"sb3:{d}")
    agent.reset({})
    agent.act(np.zeros(29, dtype=np.float32), {})
    assert not marker.exists()


def test_safe_format_rejects_classes_outside_the_allow_list(legacy_dir, tmp_path) -> None:
    import shutil

    d = tmp_path / "bad"
    shutil.copytree(legacy_dir, d)
    sb3_io.convert_legacy(d, n_check=0)
    meta = json.loads((d / "agent.json").read_text())
    meta["policy_kwargs"]["activation_fn"] = {"class": "os.system"}
    (d / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"os.system.*allow-list"):
        sb3_io.load_safe(d)
    meta["policy_kwargs"]["activation_fn"] = {"class": "torch.nn.Tanh"}
    meta["policy_class"] = "builtins:eval"
    (d / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="policy_class"):
        sb3_io.load_safe(d)
    # an object array (a pickle inside the npz) is refused from its header, never unpickled
    arrays = dict(np.load(d / "policy.npz"))
    arrays["param/evil"] = np.array([_Marker(tmp_path / "m2")], dtype=object)
    np.savez(d / "policy.npz", **arrays)
    meta["policy_class"] = "ActorCriticPolicy"
    (d / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"param/evil.*not numeric"):
        sb3_io.load_safe(d)
    assert not (tmp_path / "m2").exists()


@pytest.mark.skipif(not SHIPPED, reason="no shipped models")
@pytest.mark.parametrize("d", SHIPPED, ids=lambda p: f"{p.parents[1].name}-{p.name}")
def test_shipped_models_are_safe_and_act_as_the_legacy_load_did(d: Path) -> None:
    """The shipped models hold no pickles; the observations and actions recorded by the legacy
    load at conversion (safe_load_check.npz) are reproduced to float32 precision.

    The recorded actions came from another CPU: torch's float32 kernels differ between CPUs
    (Intel vs AMD give actions about 1e-7 apart), so bit equality is not a property of the model
    files. The tolerance, 2e-6 absolute on actions in [-1, 1], is about 16 float32 ulps at 1.0:
    far below any change a different policy would make (a wrong weight moves actions by >1e-3),
    far above the CPU-to-CPU rounding."""
    assert not (d / "model.zip").exists() and not (d / "vecnormalize.pkl").exists()
    assert sb3_io.is_safe_dir(d)
    check = np.load(d / "safe_load_check.npz", allow_pickle=False)
    agent = SB3Agent(d)
    got = np.stack([agent.act(o, {}) for o in check["obs"]])
    assert len(got) >= 300
    assert got.dtype == check["actions"].dtype == np.float32
    np.testing.assert_allclose(got, check["actions"], rtol=0.0, atol=FLOAT32_ACTION_ATOL)


def test_leaderboard_has_trust_pickles_flag() -> None:
    p = build_parser()
    assert p.parse_args([]).trust_pickles is False
    assert p.parse_args(["--trust-pickles"]).trust_pickles is True
    assert "RUNS CODE" in " ".join(p.format_help().split())


# ------------------------------------------------------------------------------ module:Class
class GoodAgent:
    name = "good"

    def reset(self, info):
        pass

    def act(self, obs, info):
        return np.zeros(2, dtype=np.float32)


class NoAct:
    name = "x"

    def reset(self, info):
        pass


class BadSignature:
    name = "x"

    def reset(self):
        pass

    def act(self, obs, info):
        return None


good_instance = GoodAgent()


def test_plugin_accepts_an_agent_class() -> None:
    a = make_agent("tests.test_sb3_io:GoodAgent")
    assert type(a).__name__ == "GoodAgent" and a.name == "good"
    assert np.array_equal(a.act(None, {}), np.zeros(2))


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("os:system", r"os.system is a \w+, not a class"),
        ("builtins:eval", "not a class"),
        ("subprocess:run", "is a function, not a class"),
        ("tests.test_sb3_io:good_instance", "not a class"),
        ("tests.test_sb3_io:NoAct", "lacks act"),
        ("tests.test_sb3_io:BadSignature", r"reset takes 0 argument"),
        ("collections:OrderedDict", "lacks name, reset, act"),
        ("no_such_module_xyz:A", "cannot import"),
        ("os:", "expected 'module:Class'"),
    ],
)
def test_plugin_refuses_anything_but_an_agent_class(spec, match, monkeypatch) -> None:
    import os

    called = []
    monkeypatch.setattr(os, "system", lambda *a: called.append(a))
    with pytest.raises(ValueError, match=match):
        make_agent(spec)
    assert not called


@pytest.mark.parametrize("algo", ["SAC", "TD3", "A2C"])
def test_other_algorithms_round_trip_exactly(tmp_path, algo) -> None:
    import stable_baselines3
    import torch
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    cls = getattr(stable_baselines3, algo)
    venv = make_vec_env("tractor_gym:TractorAvoid-v0", n_envs=1, seed=0)
    kw = {"n_steps": 8} if algo == "A2C" else {"learning_starts": 10, "buffer_size": 1000}
    model = cls("MlpPolicy", venv, seed=0, device="cpu", **kw)
    model.learn(40)
    sb3_io.save_safe(model.policy, tmp_path, algo=algo)
    safe = sb3_io.load_safe(tmp_path)
    assert type(safe.policy) is type(model.policy)
    obs = np.random.default_rng(0).normal(size=(100, 29)).astype(np.float32)
    want = np.stack([model.predict(o, deterministic=True)[0] for o in obs])
    assert np.array_equal(np.stack([safe.predict(o) for o in obs]), want)
    venv.close()


def test_leaderboard_cli_refuses_pickles_unless_trusted(legacy_dir, tmp_path, capsys) -> None:
    import shutil

    from baselines.evaluation.leaderboard import main

    quick = [
        "--episodes",
        "1",
        "--split",
        "val",
        "--resamples",
        "100",
        "--no-progress",
        "--no-plots",
    ]
    evil = tmp_path / "evil"
    shutil.copytree(legacy_dir, evil)
    marker = tmp_path / "marker.txt"
    _poison_vecnormalize(evil, marker)
    assert main(["--agents", f"sb3:{evil}", "--out", str(tmp_path / "lb1"), *quick]) == 2
    err = capsys.readouterr().err
    assert "run code when loaded" in err and "--trust-pickles" in err
    assert not marker.exists()
    # a clean legacy directory runs with the explicit flag
    out = tmp_path / "lb2"
    args = ["--agents", f"sb3:{legacy_dir}", "--out", str(out), "--trust-pickles", *quick]
    assert main(args) == 0
    recs = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(recs) == 1 and recs[0]["agent"] == f"sb3:{legacy_dir.name}"

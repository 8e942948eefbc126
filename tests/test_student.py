"""The teacher-student deployment of a truth-fed policy (issue 22 item 4): the student's window,
its safe save/load round trip, and a deployed agent that never sees the truth."""

from __future__ import annotations

import hashlib
import itertools
import json
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import baselines.agents.sb3_io as sb3_io
import baselines.training.student as training_student
from baselines.agents.base import agent_info, is_privileged
from baselines.agents.interface import truth_features, truth_values
from baselines.agents.learned import StudentAgent, load_model_dir
from baselines.agents.student import (
    STUDENT_JSON,
    Student,
    StudentWindow,
    load_student,
    save_student,
    student_fingerprint,
)
from baselines.evaluation.episodes import run_episode
from baselines.training.student import main as student_main
from tractor_gym import config_dir
from tractor_gym.envs.tractor_avoid import TractorAvoidEnv
from tractor_gym.utils import info_row


def test_the_window_gives_frames_stride_steps_apart_newest_first() -> None:
    w = StudentWindow(2, 1, window=3, stride=2)
    w.reset_rows(np.array([0, 1]), np.array([[0.0], [100.0]]))
    assert w.features().tolist() == [[0, 0, 0], [100, 100, 100]]
    for t in range(1, 6):
        w.push(np.array([[t], [100.0 + t]]))
    assert w.features().tolist() == [[5, 3, 1], [105, 103, 101]]
    w.reset_rows(np.array([1]), np.array([[7.0]]))  # row 1 starts a new episode
    w.push(np.array([[6.0], [8.0]]))
    assert w.features().tolist() == [[6, 4, 2], [8, 7, 7]]


def _student(rng: np.random.Generator, d: int = 5, window: int = 3, k: int = 2) -> Student:
    sizes = [d * window, 4, k]
    return Student(
        ("dead_time_s", "steer_tau_s")[:k], window, 2, d + 3, np.arange(1, d + 1),
        rng.normal(size=d * window), rng.uniform(0.5, 2.0, d * window),
        tuple(rng.normal(size=(a, b)) for a, b in itertools.pairwise(sizes)),
        tuple(rng.normal(size=b) for b in sizes[1:]),
    )


def test_a_student_round_trips_through_its_safe_files(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    s = _student(rng)
    save_student(tmp_path, s, {"teacher": "t"})
    back = load_student(tmp_path)
    x = rng.normal(size=(7, 15))
    assert back.names == s.names and (back.window, back.stride, back.input_dim) == (3, 2, 5)
    np.testing.assert_array_equal(back.predict(x), s.predict(x))
    # the forward pass is the documented tanh MLP on standardised inputs
    h = np.tanh(((x - s.in_mean) / s.in_std) @ s.weights[0] + s.biases[0])
    np.testing.assert_allclose(s.predict(x), h @ s.weights[1] + s.biases[1], rtol=1e-6)
    with np.load(tmp_path / "student.npz", allow_pickle=False) as f:  # no pickle inside
        assert sorted(f.files) == ["b0", "b1", "columns", "in_mean", "in_std", "w0", "w1"]
    np.testing.assert_array_equal(back.columns, np.arange(1, 6))
    np.testing.assert_array_equal(s.frame(np.arange(8.0)[None]), [[1, 2, 3, 4, 5]])
    meta = json.loads((tmp_path / STUDENT_JSON).read_text())
    meta["layers"] = [4, 3]
    (tmp_path / STUDENT_JSON).write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="layer 1"):
        load_student(tmp_path)
    meta["layers"], meta["names"] = [4, 2], ["dead_time_s", "nonsense"]
    (tmp_path / STUDENT_JSON).write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="names"):
        load_student(tmp_path)


def test_a_student_file_out_of_bounds_is_refused_naming_the_field(tmp_path: Path) -> None:
    """A huge stride or window, non-finite weights or statistics, a non-JSON or oversize
    student.json: a ValueError naming the field, before any large allocation."""
    save_student(tmp_path, _student(np.random.default_rng(0)))
    meta = json.loads((tmp_path / STUDENT_JSON).read_text())

    def refused(match: str, **change: object) -> None:
        (tmp_path / STUDENT_JSON).write_text(json.dumps({**meta, **change}))
        with pytest.raises(ValueError, match=match):
            load_student(tmp_path)

    refused(r"stride must be an integer in \[1, 1000\], got 10000000000", stride=10**10)
    refused(r"window must be an integer in \[1, 256\], got 100000", window=100_000)
    refused(r"\(window - 1\) \* stride = 25500 steps", window=256, stride=100)
    refused("stride must be an integer", stride=2.5)
    refused("layers\\[0\\] must be an integer", layers=["4", 2])
    (tmp_path / STUDENT_JSON).write_text("{not json")
    with pytest.raises(ValueError, match="student file"):
        load_student(tmp_path)
    (tmp_path / STUDENT_JSON).write_text(" " * (2 << 20) + "{}")
    with pytest.raises(ValueError, match="max_file_bytes"):
        load_student(tmp_path)
    (tmp_path / STUDENT_JSON).write_text(json.dumps(meta))
    assert load_student(tmp_path).stride == 2
    for key in ("w0", "in_mean", "in_std"):
        with np.load(tmp_path / "student.npz") as f:
            arrays = dict(f)
        good = arrays[key].copy()
        arrays[key].flat[1] = np.nan
        np.savez(tmp_path / "student.npz", **arrays)
        with pytest.raises(ValueError, match=f"{key} holds non-finite values"):
            load_student(tmp_path)
        arrays[key] = good.astype(np.complex128)
        np.savez(tmp_path / "student.npz", **arrays)
        with pytest.raises(ValueError, match=f"{key} must be a float array"):
            load_student(tmp_path)
        arrays[key] = good
        np.savez(tmp_path / "student.npz", **arrays)
    assert load_student(tmp_path).window == 3
    # the fingerprint: the files' bytes hashed in pieces (the digest of the earlier whole reads,
    # so recorded agent versions stay valid), a file past its cap refused before it is read
    raw = b"v" + (tmp_path / STUDENT_JSON).read_bytes() + (tmp_path / "student.npz").read_bytes()
    assert student_fingerprint(tmp_path, hashlib.sha256(b"v")).hexdigest() == hashlib.sha256(raw).hexdigest()
    (tmp_path / STUDENT_JSON).write_text(" " * (2 << 20))
    with pytest.raises(ValueError, match=r"student\.json has 2097152 bytes"):
        student_fingerprint(tmp_path, hashlib.sha256())


def test_the_command_bounds_window_and_stride(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    _refused(capsys, [str(tmp_path / "t"), "--out", str(tmp_path / "o"), "--stride", "5000"],
             "stride", "5000")
    _refused(capsys, [str(tmp_path / "t"), "--out", str(tmp_path / "o"), "--window", "200",
                      "--stride", "500"], "(window - 1) * stride = 99500")


def test_too_few_envs_to_hold_out_a_column_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    _refused(capsys, [str(tmp_path / "t"), "--out", str(tmp_path / "o"), "--envs", "2"],
             "--envs 2 with --held-out 0.2 leaves 2 of 2")
    _refused(capsys, [str(tmp_path / "t"), "--out", str(tmp_path / "o"), "--envs", "1"], "--envs 1")


def test_fit_only_none_runs_no_epoch() -> None:
    """Nothing fitted: the weights are the seeded initialisation (as with 0 epochs) and the
    output is the targets' mean; one target fitted moves the weights."""
    pytest.importorskip("torch")
    rng = np.random.default_rng(1)
    x, y = rng.normal(size=(64, 6)), rng.normal(size=(64, 2))
    frames = (2, 1, 5, np.arange(3), False)
    names = ("dead_time_s", "steer_tau_s")
    none = training_student.fit(x, y, names, frames, (4,), epochs=3, fitted=np.zeros(2, bool))
    zero = training_student.fit(x, y, names, frames, (4,), epochs=0, fitted=np.zeros(2, bool))
    one = training_student.fit(x, y, names, frames, (4,), epochs=3, fitted=np.array([True, False]))
    for a, b in zip(none.weights + none.biases, zero.weights + zero.biases):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(none.predict(x), np.tile(y.mean(axis=0), (64, 1)), rtol=1e-6)
    assert not np.allclose(one.weights[0], none.weights[0])


@pytest.fixture(scope="module")
def teacher(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny ppo-truth teacher (configs/ppo-truth.yaml, 128 steps)."""
    pytest.importorskip("stable_baselines3")
    from baselines.training.train_ppo import train  # SB3 + torch: only for this fixture

    small = {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "eval": None, "checkpoint_freq": 0,
             "n_envs": 2}
    return train(seed=0, out=tmp_path_factory.mktemp("t") / "teacher", timesteps=128,
                 progress_bar=False, config_path=config_dir() / "ppo-truth.yaml",
                 overrides=small, argv=["--t"])


def _deployed(teacher: Path, out: Path, *extra: str) -> Path:
    """A student fitted on the teacher's rollouts (python -m baselines.student, tiny
    settings) beside a copy of the teacher."""
    args = [str(teacher), "--out", str(out), "--envs", "3", "--steps", "40", "--every", "1",
            "--epochs", "1", "--window", "4", "--stride", "3", "--hidden", "16", *extra]
    assert student_main(args) == 0
    fit = json.loads((out / "student_fit.json").read_text())
    assert fit["samples_fit"] == 2 * 40 and fit["samples_held_out"] == 40
    assert student_main(args) == 2  # an existing student is never overwritten silently
    return out


def _smuggled_truth_changes_nothing(run: Path, n_steps: int = 30) -> None:
    """Two deployed agents on one episode, one also handed a (wrong) truth in its info: the
    same actions."""
    a1, a2 = StudentAgent(run), StudentAgent(run)
    env = TractorAvoidEnv(config={**a1.env_config, "split": "val"})
    o, i = env.reset(seed=1, options={"index": 1})
    fake = {"true_conditions": {n: 0.123 for n in a1.spec.truth},
            **{f"true_{n}": 0.123 for n in a1.spec.truth}}
    i_plain = agent_info(i, a1, env)
    assert not any(k.startswith("true_") for k in i_plain)
    a1.reset(i_plain)
    a2.reset({**i_plain, **fake})
    for _ in range(n_steps):
        u1, u2 = a1.act(o, i_plain), a2.act(o, {**i_plain, **fake})
        assert np.array_equal(u1, u2)
        o, _r, te, tr, i = env.step(u1)
        i_plain = agent_info(i, a1)
        if te or tr:
            break


def test_the_deployed_student_agent_never_feeds_the_truth_to_the_actor(
    teacher: Path, tmp_path: Path
) -> None:
    """The agent is not privileged, its info never holds true_* keys, the actor's truth columns
    are exactly the student's estimate from the actor's own past inputs, and a truth smuggled
    into its info changes no action."""
    run = _deployed(teacher, tmp_path / "deployed")
    agent = load_model_dir(run)
    assert isinstance(agent, StudentAgent) and not is_privileged(agent)
    k = len(agent.spec.truth)
    seen_keys, inputs = [], []
    act = agent.act

    def spy(obs, info):
        seen_keys.append(set(info))
        return act(obs, info)

    agent.act = spy
    agent.prepare()
    predict = agent._model.predict

    def spy_predict(pobs):
        inputs.append(np.array(pobs))
        return predict(pobs)

    agent._model.predict = spy_predict
    env = TractorAvoidEnv(config={**agent.env_config, "split": "val"})
    res, _ = run_episode(env, agent, 1)
    assert res["steps"] > 50 and len(inputs) == res["steps"]
    assert not any(k_.startswith("true_") or k_ == "true_conditions" for s in seen_keys for k_ in s)
    # replay the window over the recorded actor parts: the truth columns are the student's
    s = agent.student
    win = StudentWindow(1, s.input_dim, s.window, s.stride)
    for t, pobs in enumerate(inputs):
        part = pobs[:-k][None][:, s.columns]
        if t == 0:
            win.reset_rows(np.array([0]), part)
        else:
            win.push(part)
        np.testing.assert_allclose(pobs[-k:], s.predict(win.features())[0], rtol=1e-6, atol=1e-7)
    _, info0 = TractorAvoidEnv(config={**agent.env_config, "split": "val"}).reset(
        seed=1, options={"index": 1}
    )
    truth = truth_features(truth_values(info0, agent.spec.truth)[None], agent.spec.truth)[0]
    assert not np.allclose(inputs[5][-k:], truth, atol=1e-3)

    _smuggled_truth_changes_nothing(run)


def test_a_student_with_the_estimator_sees_sensed_data_only(teacher: Path, tmp_path: Path) -> None:
    """--estimates: each frame also holds the estimator's features (from the info an
    unprivileged agent gets); the deployed agent steps its own estimator and ignores any truth."""
    run = _deployed(teacher, tmp_path / "est", "--estimates", "--fields", "history")
    s = load_student(run)
    assert s.estimates and s.input_dim == len(s.columns) + 4 and len(s.columns) == 8 * 6
    agent = load_model_dir(run)
    assert isinstance(agent, StudentAgent) and agent.student.estimates
    _smuggled_truth_changes_nothing(run)


def _refused(capsys: pytest.CaptureFixture, args: list[str], *needles: str) -> None:
    """``python -m baselines.student ARGS`` exits 2 with one line naming each of ``needles``."""
    assert student_main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(n in err for n in needles), err


def test_out_never_overwrites_another_run(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """--out refused before any collection: the teacher's own directory, a directory holding a
    file of another run (even with --overwrite), a student's directory without --overwrite."""
    teacher = tmp_path / "teacher"
    teacher.mkdir()
    for f in ("agent.json", "policy.npz", "config.yaml"):
        (teacher / f).write_text("x")
    _refused(capsys, [str(teacher), "--out", str(teacher)], "--out", str(teacher), "teacher")
    _refused(capsys, [str(teacher), "--out", str(tmp_path / "." / "teacher")], "--out", "teacher")
    other = tmp_path / "other"
    other.mkdir()
    (other / "policy.npz").write_text("a run's policy")
    _refused(capsys, [str(teacher), "--out", str(other), "--overwrite"], "--out", str(other), "policy.npz")
    assert (other / "policy.npz").read_text() == "a run's policy"
    stu = tmp_path / "stu"
    stu.mkdir()
    save_student(stu, _student(np.random.default_rng(0)))
    _refused(capsys, [str(teacher), "--out", str(stu)], "--out", str(stu), "--overwrite")


def test_a_teacher_without_vecnormalize_leaves_none_in_out(teacher: Path, tmp_path: Path) -> None:
    """vecnormalize.npz is copied only when the teacher has it; --overwrite removes a stale one."""
    bare = tmp_path / "bare"
    shutil.copytree(teacher, bare)
    (bare / "vecnormalize.npz").unlink()  # and agent.json without normalisation (its reader's rule)
    meta = json.loads((bare / "agent.json").read_text())
    meta["normalize"] = None
    (bare / "agent.json").write_text(json.dumps(meta))
    out = tmp_path / "out"
    args = [str(teacher), "--out", str(out), "--envs", "2", "--steps", "10", "--every", "1",
            "--epochs", "1", "--window", "2", "--stride", "1", "--hidden", "4", "--held-out", "0.5"]
    assert student_main(args) == 0 and (out / "vecnormalize.npz").is_file()
    args[0] = str(bare)
    assert student_main([*args, "--overwrite"]) == 0
    assert not (out / "vecnormalize.npz").exists() and (out / "policy.npz").is_file()


class _Recorder(gym.vector.VectorWrapper):
    """The raw batched env's observations and infos (what an evaluated agent is handed)."""

    def __init__(self, env: gym.vector.VectorEnv):
        super().__init__(env)
        self.steps: list[tuple[np.ndarray, dict]] = []

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        self.steps.append((np.array(obs), info))
        return obs, info

    def step(self, actions):
        obs, r, te, tr, info = self.env.step(actions)
        self.steps.append((np.array(obs), info))
        return obs, r, te, tr, info


def test_the_deployed_estimates_student_builds_the_inputs_it_was_fitted_on(
    teacher: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """--estimates: replay collect's episode (one env, every step) through the deployed
    StudentAgent, its actor's actions forced to the teacher's: at each step t the agent's window
    (actor parts and the Estimates' features, stepped with step t's info) is the recorded x[t]."""
    run = _deployed(teacher, tmp_path / "est", "--estimates", "--fields", "history")
    s = load_student(run)
    rec: list[_Recorder] = []
    make_vec, load_safe = gym.make_vec, sb3_io.load_safe
    us: list[np.ndarray] = []

    def recording_make_vec(*a, **kw):
        rec.append(_Recorder(make_vec(*a, **kw)))
        return rec[-1]

    def recording_load_safe(path):
        policy = load_safe(path)
        predict = policy.predict

        def spy(obs):
            us.append(predict(obs))
            return us[-1]

        policy.predict = spy
        return policy

    monkeypatch.setattr(gym, "make_vec", recording_make_vec)
    monkeypatch.setattr(sb3_io, "load_safe", recording_load_safe)
    n = 40  # steps, within the first episode
    data = training_student.collect(run, 1, n, 1, (s.window, s.stride, s.columns, True), 3)
    monkeypatch.undo()
    assert data["x"].shape == (n, s.window * s.input_dim) and len(rec[0].steps) == n + 1
    agent = StudentAgent(run)
    agent.prepare()
    t_now = [0]
    agent._model.predict = lambda pobs: us[t_now[0]][0]  # the teacher's action of that step
    info0 = rec[0].steps[0][1]
    agent.reset(agent_info(info_row(info0, 0), agent, rec[0].unwrapped.envs[0]))
    est = slice(len(s.columns), s.input_dim)
    for t in range(n):
        obs, info = rec[0].steps[t]
        t_now[0] = t
        agent.act(obs[0], agent_info(info_row(info, 0), agent) if t else agent._reset_info)
        got = agent._window.features()[0].reshape(s.window, s.input_dim)
        want = data["x"][t].reshape(s.window, s.input_dim)
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6, err_msg=f"step {t}")
    x = data["x"].reshape(n, s.window, s.input_dim)
    # the estimates move step by step (a one-step lag in them would show above)
    assert (np.abs(np.diff(x[:, 0, est], axis=0)).max(axis=1) > 1e-6).sum() > n // 2


def test_the_rollout_cache_is_keyed_on_the_teachers_files_and_checked(
    teacher: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """--data: reused for the same settings and teacher files; refused once the teacher's files
    change (same path) or when an array has the wrong shape (naming it)."""
    t = tmp_path / "t"
    shutil.copytree(teacher, t)
    cache = tmp_path / "roll.npz"
    args = [str(t), "--out", str(tmp_path / "o"), "--envs", "2", "--steps", "6", "--every", "1",
            "--epochs", "1", "--window", "2", "--stride", "1", "--hidden", "4", "--held-out", "0.5",
            "--data", str(cache), "--overwrite"]
    assert student_main(args) == 0 and cache.is_file()
    assert student_main(args) == 0
    assert json.loads((tmp_path / "o" / "student_fit.json").read_text())["rollouts_reused_from"] == str(cache)
    with np.load(cache) as f:
        arrays = dict(f)
    assert arrays["x"].shape[0] == arrays["y"].shape[0] == 12
    np.savez(cache, **{**arrays, "y": arrays["y"][:, :1]})
    _refused(capsys, args, str(cache), "y must be (12, ")
    np.savez(cache, **{**arrays, "x": arrays["x"][:, :-1]})
    _refused(capsys, args, str(cache), "x must be (S, ")
    np.savez(cache, **arrays)
    capsys.readouterr()
    meta = json.loads((t / "agent.json").read_text())
    (t / "agent.json").write_text(json.dumps(meta, indent=2))  # the same policy, other bytes
    _refused(capsys, args, str(cache), "another teacher's files")

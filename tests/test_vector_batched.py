"""The batched env's compiled loop (``step_kernel.batch_step``): it is the common path, and the
sub-envs it steps play the scalar env's episodes exactly (collisions, boundary hits, contact
that goes on, both action modes, ``field`` / ``realistic`` / ``ideal``), under every autoreset
mode the env supports."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from tractor_gym import step_kernel as sk
from tractor_gym.envs.scenarios import ScenarioSource
from tractor_gym.envs.tractor_avoid import STEP_INFO_KEYS, TractorAvoidEnv
from tractor_gym.envs.vector import TractorAvoidVectorEnv

_SOURCE = ScenarioSource()  # one plan cache for the module
# sub-env k of the contact cases: val/0 straight (obstacle), val/0 left (boundary), val/4 right
_INDEX = [0, 0, 4, 2]
_BASE = np.array([[0.0, 0.5], [0.15, 0.5], [-0.15, 0.5], [-0.58, 0.0]])
_CASES = [
    # (realism, action type, collision terminal, actions' noise)
    ("ideal", "steering", True, 0.0),
    ("ideal", "steering", False, 0.0),
    ("field", "steering", True, 0.2),
    ("realistic", "pursuit", True, 0.3),
    ("field", "pursuit", False, 0.3),
]


def _vec(n: int, cfg: dict, mode: AutoresetMode) -> TractorAvoidVectorEnv:
    envs = TractorAvoidVectorEnv(num_envs=n, config=cfg, autoreset_mode=mode)
    for env in envs.envs:
        env.scenarios = _SOURCE
    return envs


def _scalar(cfg: dict) -> TractorAvoidEnv:
    env = TractorAvoidEnv(config=cfg)
    env.scenarios = _SOURCE
    return env


def _same_metrics(got: dict, k: int, want: dict) -> None:
    for key, vw in want.items():
        vg = got[key][k]
        vg = vg.item() if isinstance(vg, np.generic) else vg
        if isinstance(vw, float) and math.isnan(vw):
            assert math.isnan(vg), key
        else:
            assert vg == vw, (key, vg, vw)


def _check_step(obs, rew, term, trunc, info, k, scalar_out) -> None:
    o, r, te, tr, i = scalar_out
    assert np.array_equal(obs[k], o), (k, obs[k] - o)  # bit-equal (well within 1e-9)
    assert rew[k] == r and term[k] == te and trunc[k] == tr
    for key in STEP_INFO_KEYS:
        assert np.array_equal(info[key][k], i[key]), (key, info[key][k], i[key])


@pytest.mark.parametrize("mode", list(AutoresetMode))
@pytest.mark.parametrize(("realism", "action_type", "terminal", "noise"), _CASES)
def test_the_compiled_loop_plays_the_scalar_episodes(mode, realism, action_type, terminal, noise):
    """Two whole episodes per sub-env, every step compared with the scalar env's; most sub-env
    steps run in the compiled loop, the rest (pymunk's swept test, new random numbers) in the
    sub-env's own step, and both counts add up to the steps taken."""
    cfg = {"split": "val", "realism": realism, "action_type": action_type,
           "max_lateral_error_m": 50.0, "collision_terminal": terminal,
           "time_limit_factor": 1.3}
    n = len(_INDEX)
    envs = _vec(n, cfg, mode)
    scalars = [_scalar(cfg) for _ in range(n)]
    seeds = [11, 12, 13, 14]
    obs, _ = envs.reset(seed=seeds, options={"index": _INDEX})
    for k, env in enumerate(scalars):
        np.testing.assert_array_equal(obs[k], env.reset(seed=seeds[k],
                                                        options={"index": _INDEX[k]})[0])
    rng = np.random.default_rng(5)
    episodes = [0] * n
    pending = [False] * n  # NEXT_STEP: sub-env k resets at this step
    steps = 0
    ends: set[str] = set()
    contacts = 0
    for _ in range(20_000):
        if min(episodes) >= 2:
            break
        actions = (_BASE + noise * rng.standard_normal(_BASE.shape)).astype(np.float32)
        obs, rew, term, trunc, info = envs.step(actions)
        for k, env in enumerate(scalars):
            if pending[k]:
                pending[k] = False
                np.testing.assert_array_equal(obs[k], env.reset()[0])
                continue
            out = env.step(actions[k])
            steps += 1
            contacts += int(out[4]["collision"])
            if mode == AutoresetMode.SAME_STEP and (out[2] or out[3]):
                np.testing.assert_array_equal(info["final_obs"][k], out[0])
                fin = info["final_info"]
                _same_metrics(fin["episode_metrics"], k, out[4]["episode_metrics"])
                assert fin["t_s"][k] == out[4]["t_s"]
                np.testing.assert_array_equal(obs[k], env.reset()[0])
            else:
                _check_step(obs, rew, term, trunc, info, k, out)
                if out[2] or out[3]:
                    _same_metrics(info["episode_metrics"], k, out[4]["episode_metrics"])
            if out[2] or out[3]:
                ends.add(out[4]["episode_metrics"]["termination"])
                episodes[k] += 1
                pending[k] = mode == AutoresetMode.NEXT_STEP
        if mode == AutoresetMode.DISABLED and (term | trunc).any():
            done = term | trunc
            more = [int(rng.integers(1 << 30)) if d else None for d in done]
            obs, _ = envs.reset(seed=more, options={"reset_mask": done})
            for k in np.flatnonzero(done):
                np.testing.assert_array_equal(obs[k], scalars[k].reset(seed=more[k])[0])
    assert min(episodes) >= 2
    assert envs.batched_steps + envs.python_steps == steps
    assert envs.python_steps > 0  # the swept test near the obstacles and the boundary
    assert envs.batched_steps > 0.6 * steps  # the common path is the compiled loop
    if realism == "ideal":  # the straight and the left sub-envs meet the obstacle, the boundary
        assert "boundary" in ends and contacts > 0
        if terminal:
            assert "collision" in ends


def test_a_sub_env_that_needs_python_is_left_alone():
    """``batch_step`` steps the sub-envs that need no Python and leaves the others as they were
    (``B_PYTHON``): here sub-env 1, whose prefilter is made to ask for the swept test."""
    envs = _vec(3, {"split": "val", "realism": "field"}, AutoresetMode.NEXT_STEP)
    envs.reset(seed=[1, 2, 3])
    envs.step(np.zeros((3, 2), np.float32))  # the random numbers of the next steps are ready
    assert (envs._tv[:, sk.T_READY] > 0).all()
    envs._sv[1, sk.S_SWEEP] = 1.0
    before = (envs._sv.copy(), envs._tv.copy(), envs._ev.copy())
    n = 3
    rows = np.zeros_like(envs._rows)
    obs = np.zeros_like(envs._obs)
    out = np.zeros(n), np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, np.int64)
    done = sk.batch_step(np.ones(n, bool), np.zeros((n, 2)), envs._amap, envs._sv, envs._tv,
                         envs._ev, *envs._lists, obs, rows, *out)
    assert done == 2
    assert out[3].tolist()[1] == sk.B_PYTHON and out[3][0] & sk.B_STEPPED
    for now, then in zip((envs._sv, envs._tv, envs._ev), before, strict=True):
        assert np.array_equal(now[1], then[1], equal_nan=True)
        assert not np.array_equal(now[0], then[0], equal_nan=True)
    assert not rows[1].any() and not obs[1].any() and rows[0].any()


def test_a_pickled_batched_env_goes_on_with_the_same_episodes():
    """The copy's sub-envs are moved back into its own batch arrays (the typed lists rebuilt):
    both go on bit-equal, and stepping one leaves the other as it was."""
    cfg = {"split": "val", "realism": "field", "max_lateral_error_m": 50.0}
    envs = _vec(2, cfg, AutoresetMode.NEXT_STEP)
    envs.reset(seed=[4, 5])
    a = np.array([[0.0, 0.5], [0.1, 0.2]], np.float32)
    for _ in range(5):
        envs.step(a)
    copy = pickle.loads(pickle.dumps(envs))
    assert copy.envs[0].sim.tractor.state_array.base is copy._tv
    for _ in range(60):
        want = envs.step(a)
        got = copy.step(a)
        assert np.array_equal(want[0], got[0]) and np.array_equal(want[1], got[1])
    assert copy.batched_steps > 0


def test_a_sub_env_reset_through_call_is_bound_again():
    """``call("reset", ...)`` gives a sub-env new episode arrays: the batched step moves them in
    (else it would step the old rows) and the sub-env plays the scalar env's episode."""
    cfg = {"split": "val", "realism": "field"}
    envs = _vec(2, cfg, AutoresetMode.NEXT_STEP)
    envs.reset(seed=[1, 2])
    a = np.array([[0.0, 0.2], [0.1, 0.0]], np.float32)
    envs.step(a)
    envs.call("reset", seed=7, options={"index": 3})
    scalar = _scalar(cfg)
    scalar.reset(seed=7, options={"index": 3})
    for k, env in enumerate(envs.envs):
        assert env.holds_state(envs._sv[k], envs._tv[k], envs._ev[k])
    for _ in range(30):
        obs = envs.step(a)[0]
        assert np.array_equal(obs[0], scalar.step(a[0])[0])


def test_a_sub_env_reset_through_envs_itself_is_bound_at_the_next_step():
    """A reset through ``envs.envs[k]`` (not through the vector env) starts a new episode with
    new arrays: the next step binds them (its ``resets`` count moved), drops the old episode's
    autoreset flag, and the sub-env plays the scalar env's episode."""
    cfg = {"split": "val", "realism": "field"}
    envs = _vec(2, cfg, AutoresetMode.NEXT_STEP)
    envs.reset(seed=[1, 2])
    a = np.array([[0.0, 0.2], [0.1, 0.0]], np.float32)
    envs.step(a)
    envs._autoreset[0] = True  # as if its old episode had just ended
    envs.envs[0].reset(seed=7, options={"index": 3})
    scalar = _scalar(cfg)
    scalar.reset(seed=7, options={"index": 3})
    for _ in range(30):
        obs = envs.step(a)[0]
        assert np.array_equal(obs[0], scalar.step(a[0])[0])
    assert envs.envs[0].holds_state(envs._sv[0], envs._tv[0], envs._ev[0])
    assert envs.batched_steps > 0


@pytest.mark.parametrize("route", ["call", "direct"])
def test_a_sub_env_stepped_outside_the_vector_env_is_read_again(route):
    """Steps through ``call("step", ...)`` or ``envs.envs[k].step`` draw new random blocks the
    compiled loop would otherwise read stale (out of bounds): the next vector step reads the
    sub-env's arrays again, and every sub-env goes on bit-equal to a scalar env."""
    cfg = {"split": "val", "realism": "field", "max_lateral_error_m": 50.0}
    envs = _vec(2, cfg, AutoresetMode.NEXT_STEP)
    envs.reset(seed=[3, 4], options={"index": [1, 2]})
    scalars = [_scalar(cfg) for _ in range(2)]
    for k, env in enumerate(scalars):
        env.reset(seed=3 + k, options={"index": 1 + k})
    a = np.array([[0.0, 0.3], [0.05, 0.3]], np.float32)
    for _ in range(40):
        if route == "call":
            envs.call("step", a[0])
        else:
            for env in envs.envs:
                env.step(a[0])
        for env in scalars:
            env.step(a[0])
    before = envs.batched_steps
    for _ in range(40):
        obs = envs.step(a)[0]
        for k, env in enumerate(scalars):
            assert np.array_equal(obs[k], env.step(a[k])[0]), k
    assert envs.batched_steps > before  # the compiled loop took them again


def test_an_episode_ended_outside_the_vector_env_must_be_reset_first():
    cfg = {"split": "val", "realism": "ideal", "max_lateral_error_m": 0.05}
    envs = _vec(2, cfg, AutoresetMode.NEXT_STEP)
    envs.reset(seed=[1, 2])
    sub = envs.envs[0]
    while not sub.episode_ended:
        sub.step(np.array([1.0, 0.5], np.float32))  # steers off the path: ends
    with pytest.raises(RuntimeError, match="sub-env 0's episode was ended by a step outside"):
        envs.step(np.zeros((2, 2), np.float32))
    envs.call("reset", seed=5)
    envs.step(np.zeros((2, 2), np.float32))


def test_sweep_every_step_set_after_reset_takes_the_python_step():
    """``sim.sweep_every_step`` (the check that the prefilter does not matter) is honoured by the
    batched step even when set after the reset: the sub-env takes the scalar env's own step."""
    cfg = {"split": "val", "realism": "field"}
    envs = _vec(2, cfg, AutoresetMode.NEXT_STEP)
    envs.reset(seed=[1, 2])
    envs.envs[1].sim.sweep_every_step = True
    a = np.zeros((2, 2), np.float32)
    envs.step(a)
    python_before = envs.python_steps
    for _ in range(20):
        envs.step(a)
    assert envs.python_steps - python_before >= 20  # sub-env 1 every step


def test_complex_actions_are_refused_before_any_sub_env_moves():
    envs = _vec(2, {"split": "val"}, AutoresetMode.NEXT_STEP)
    envs.reset(seed=[1, 2])
    t = envs._sv.copy()
    with pytest.raises(ValueError, match="real numbers"):
        envs.step(np.zeros((2, 2), np.complex128))
    assert np.array_equal(envs._sv, t)

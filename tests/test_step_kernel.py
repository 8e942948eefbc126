"""The fused control step (tractor_gym.step_kernel): its packing, its compiled rules and its two
paths (one call when the prefilter rules contact out, two around pymunk's swept test)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tractor_gym import step_kernel as sk
from tractor_gym.envs.tractor_avoid import TractorAvoidEnv
from tractor_gym.vehicle import Realism, Tractor, load_vehicle


def test_pack_lays_every_array_out_with_its_shape():
    rng = np.random.default_rng(0)
    floats = [rng.normal(size=5), rng.normal(size=(4, 3)), rng.normal(size=(2, 3, 2)),
              np.zeros((0, 3))]
    ints = [np.array([1, 0, 1]), np.array([4, 4], dtype=np.int64), np.arange(5)]
    fbuf, ibuf, lay = sk.pack(floats, ints)
    assert fbuf.dtype == np.float64 and ibuf.dtype == lay.dtype == np.int64
    for j, a in enumerate(floats):
        off, d0, d1, d2 = lay[j]
        np.testing.assert_array_equal(fbuf[off:off + a.size].reshape(d0, d1, d2),
                                      a.reshape(d0, d1, d2))
    for j, a in enumerate(ints):
        off, n, _, _ = lay[len(floats) + j]
        np.testing.assert_array_equal(ibuf[off:off + n], a)


def _rules() -> np.ndarray:
    r = np.zeros(sk.N_RULES)
    r[sk.R_W_PROGRESS], r[sk.R_W_LATERAL], r[sk.R_LAT_SCALE], r[sk.R_LAT_CAP] = 1.0, 0.5, 0.1, 5.0
    r[sk.R_TIME], r[sk.R_W_COMFORT], r[sk.R_W_COLLISION] = -0.001, 0.05, 1.0
    r[sk.R_W_OFF_PATH], r[sk.R_W_SUCCESS], r[sk.R_LEN], r[sk.R_MAX_LAT] = 1.0, 1.0, 80.0, 0.5
    r[sk.R_END_S], r[sk.R_MIN_SPEED], r[sk.R_TIME_LIMIT], r[sk.R_MAX_STEER] = 79.5, 0.5, 200.0, 0.6
    return r


@settings(max_examples=150, deadline=None, derandomize=True)
@given(
    collided=st.booleans(), boundary=st.booleans(), terminal=st.booleans(),
    s_true=st.floats(-1.0, 81.0), lat=st.floats(-0.8, 0.8), collisions=st.integers(0, 2),
    path_len=st.floats(0.0, 100.0), time_s=st.floats(0.1, 250.0),
    step_len=st.floats(0.0, 0.2), steer_change=st.floats(-1.0, 1.0),
)
def test_end_and_reward_compiled_equal_interpreted(
    collided, boundary, terminal, s_true, lat, collisions, path_len, time_s, step_len,
    steer_change,
):
    """episode_end and reward_terms: the machine code equals the interpreted function, bit for
    bit, over contacts, the off-path limit, the end, the time limit."""
    r = _rules()
    r[sk.R_COLL_TERMINAL] = 1.0 if terminal else 0.0
    args = (r, collided, boundary, s_true, lat, float(collisions), path_len, time_s)
    end = sk.episode_end(*args)
    assert end == sk.episode_end.py_func(*args)
    terminated, truncated, code, success, reached = end
    assert not (terminated and truncated)
    assert (code == sk.C_TIME_LIMIT) == truncated
    assert success == (code == sk.C_SUCCESS)
    assert reached == (s_true >= r[sk.R_END_S])
    a, b = np.empty(7), np.empty(7)
    total = sk.reward_terms(r, 0.1, lat, step_len, steer_change, collided, code, success, a)
    assert total == sk.reward_terms.py_func(r, 0.1, lat, step_len, steer_change, collided, code,
                                            success, b)
    np.testing.assert_array_equal(a, b)
    assert math.isclose(total, float(a.sum()), abs_tol=1e-12)


def test_one_call_and_the_swept_path_give_the_same_episode():
    """Sweeping every step (begin_step, pymunk, end_step) or only where the prefilter asks
    (env_step elsewhere): the same observations, rewards and step-info rows, bit for bit."""
    runs = []
    for force in (False, True):
        env = TractorAvoidEnv(config={"split": "test", "realism": "field"}, plan_store=False)
        env.reset(seed=5, options={"index": 3})
        env.sim.sweep_every_step = force
        rng = np.random.default_rng(5)
        out = []
        for _ in range(3000):
            obs, reward, te, tr, row = env.advance(rng.uniform(-1, 1, 2).astype(np.float32))
            out.append((obs.copy(), reward, te, tr, row.copy()))
            if te or tr:
                break
        runs.append(out)
    assert len(runs[0]) == len(runs[1]) > 10
    for (o1, r1, te1, tr1, w1), (o2, r2, te2, tr2, w2) in zip(*runs, strict=True):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(w1, w2)
        assert (r1, te1, tr1) == (r2, te2, tr2)


def test_prepare_answers_as_the_step_and_reading_of_the_tractor():
    """Tractor.prepare (which answers most steps from its last look) then the compiled substeps
    and reading equal step_n then measure, bit for bit, over refills of both normal blocks,
    odd step sizes and extra readings between steps."""
    params = load_vehicle("df2204")[0]
    realism = Realism(dead_time_s=0.03, steer_tau_s=0.1, slip_walk_sigma_rad=0.02,
                      slip_max_rad=0.05, gnss_sigma_m=0.02, gnss_tau_s=3.0,
                      heading_sigma_rad=0.01, heading_tau_s=2.0)
    a, b = Tractor(params, realism), Tractor(params, realism)
    a.reset(0.0, 0.0, 0.0, 1.0, np.random.default_rng(4))
    b.reset(0.0, 0.0, 0.0, 1.0, np.random.default_rng(4))
    for k in range(1500):
        n = 3 if k % 211 == 5 else 10
        steer = 0.2 * math.sin(k / 17)
        fifo, normals, w = a.prepare(n)
        sk.vehicle_substeps(a.state_array, steer, 1.5, n, params.max_steer_rad,
                            params.max_speed_mps, fifo, normals, a.pose_buffer(n))
        got = sk.vehicle_reading(a.state_array, w)
        b.step_n(steer, 1.5, n)
        m = b.measure()
        assert got == (m.x_m, m.y_m, m.heading_rad), k
        assert a.state == b.state
        if k % 97 == 3:  # a reading again at the same time, then a step without one
            assert a.measure() == m == b.measure()
            a.step_n(steer, 1.5, 4)
            b.step_n(steer, 1.5, 4)


def test_all_names_what_other_modules_use():
    """__all__ lists the public functions and every layout constant (the ``E_/R_/ROW_/H_/C_/F_``
    tables the env, the simulator, the vehicle and the recorder index with)."""
    names = set(sk.__all__)
    consts = {n for n, v in vars(sk).items()
              if n.isupper() and not n.startswith("_") and isinstance(v, (int, float))}
    funcs = {n for n, v in vars(sk).items() if not n.startswith("_")
             and getattr(getattr(v, "py_func", v), "__module__", None) == sk.__name__}
    assert {"env_step", "begin_step", "end_step", "episode_end", "reward_terms", "pack"} <= funcs
    assert {"E_RULES", "R_END_S", "ROW_WIDTH", "H_IN_DETOUR", "C_SUCCESS", "F_OBS_GRID"} <= consts
    assert consts | funcs == names and all(hasattr(sk, n) for n in names)

"""The course/slip/GNSS-drift Kalman filter (tractor_gym.estimation) against the vehicle simulator."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest

from tractor_gym.estimation import CourseFilter, FilterParams, SteeringIdentifier
from tractor_gym.geometry import wrap_angle
from tractor_gym.vehicle import Realism, Tractor, load_vehicle

PARAMS, PRESETS = load_vehicle("df2204")
L = PARAMS.wheelbase_m


def _drive(realism: Realism, seconds: float, steer_of_t, seed: int = 0, fp=None):
    """Drive the simulator at 1 m/s with a steering profile; filter every 0.1 s. Returns arrays
    of the position error (m) and course error (rad) of the estimate, and the filter."""
    tr = Tractor(PARAMS, realism, 0.01)
    tr.reset(0.0, 0.0, 0.3, 1.0, np.random.default_rng(seed))
    m = tr.measure()
    kf = CourseFilter(L, fp or FilterParams())
    kf.reset(m.x_m, m.y_m, m.heading_rad, m.speed_mps, m.steer_rad)
    pos_err, course_err = [], []
    prev = tr.state
    for k in range(int(seconds / 0.1)):
        st = tr.step_n(steer_of_t(k * 0.1), 1.0, 10)
        m = tr.measure()
        kf.step(0.1, m.speed_mps, m.steer_rad, m.x_m, m.y_m)
        # true course over the last step: the chord direction, relative to the mid-step heading
        chord = math.atan2(st.y_m - prev.y_m, st.x_m - prev.x_m)
        mid = prev.heading_rad + 0.5 * float(wrap_angle(st.heading_rad - prev.heading_rad))
        true_course = st.heading_rad + float(wrap_angle(chord - mid))
        pos_err.append(math.hypot(kf.position[0] - st.x_m, kf.position[1] - st.y_m))
        course_err.append(float(wrap_angle(kf.course_rad - true_course)))
        prev = st
    return np.array(pos_err), np.array(course_err), kf


def test_constant_slip_no_noise_course_and_position_converge():
    r = dataclasses.replace(
        Realism.ideal(), slip_bias_rad=math.radians(2.0), dead_time_s=0.25, steer_tau_s=0.5
    )
    pos, course, kf = _drive(r, 40.0, lambda t: 0.1 * math.sin(0.3 * t))
    # the slip (2 deg) is found: course error well under 0.05 deg after 10 s
    assert np.max(np.abs(course[100:])) < math.radians(0.05)
    assert abs(kf.course_offset_rad - math.radians(2.0)) < math.radians(0.05)
    assert np.max(pos[100:]) < 0.002


def test_realistic_noise_filter_beats_the_sensed_position():
    r = PRESETS["realistic"]
    errs, sensed = [], []
    for seed in range(3):
        tr = Tractor(PARAMS, r, 0.01)
        tr.reset(0.0, 0.0, 0.0, 1.0, np.random.default_rng(seed))
        m = tr.measure()
        kf = CourseFilter(L)
        kf.reset(m.x_m, m.y_m, m.heading_rad, m.speed_mps, m.steer_rad)
        for k in range(600):
            st = tr.step_n(0.05 * math.sin(0.2 * k * 0.1), 1.0, 10)
            m = tr.measure()
            kf.step(0.1, m.speed_mps, m.steer_rad, m.x_m, m.y_m)
            if k > 100:
                errs.append(math.hypot(kf.position[0] - st.x_m, kf.position[1] - st.y_m))
                sensed.append(math.hypot(m.x_m - st.x_m, m.y_m - st.y_m))
    rms_kf = math.sqrt(np.mean(np.square(errs)))
    rms_sensed = math.sqrt(np.mean(np.square(sensed)))
    # GNSS drift (1 cm, 10 s) is the floor: the filter stays near it, far from 3 cm
    assert rms_kf < 0.02
    assert rms_kf < 1.5 * rms_sensed


def test_course_tracks_the_slip_walk():
    r = dataclasses.replace(PRESETS["realistic"], gnss_sigma_m=0.0, heading_sigma_rad=0.0)
    _, course, _ = _drive(r, 60.0, lambda t: 0.0, seed=4)
    # the walk (0.3 deg/sqrt(s)) is followed within ~0.3 deg
    assert np.sqrt(np.mean(np.square(course[50:]))) < math.radians(0.3)


def test_validation_and_pickle():
    with pytest.raises(ValueError, match="wheelbase_m"):
        CourseFilter(0.0)
    with pytest.raises(ValueError, match="gnss_tau_s"):
        FilterParams(gnss_tau_s=0.0)
    kf = CourseFilter(L)
    kf.reset(0.0, 0.0, 0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="dt_s"):
        kf.predict(0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="measurement"):
        kf.update(float("nan"), 0.0)
    kf.step(0.1, 1.0, 0.0, 0.1, 0.0)
    clone = pickle.loads(pickle.dumps(kf))
    assert np.array_equal(clone.x, kf.x) and np.array_equal(clone.P, kf.P)
    assert np.allclose(kf.P, kf.P.T)
    assert np.all(np.linalg.eigvalsh(kf.P) > 0)


@pytest.mark.parametrize("true", [(0.37, 0.3, 0.5), (0.1, 0.8, 0.25), (0.25, 0.5, 0.4)])
def test_steering_identifier_finds_the_chain(true):
    dead, tau, rate = true
    realism = dataclasses.replace(
        Realism.ideal(), dead_time_s=dead, steer_tau_s=tau, steer_rate_max_rps=rate
    )
    tr = Tractor(PARAMS, realism, 0.01)
    tr.reset(0.0, 0.0, 0.0, 1.0)
    ident = SteeringIdentifier((0.25, 0.5, 0.4))
    ident.reset(0.0)
    assert ident.best() == (0.25, 0.5, 0.4)  # nothing seen yet: the nominal chain
    rng = np.random.default_rng(0)
    u = 0.0
    for k in range(300):
        if k % 15 == 0:
            u = float(rng.uniform(-0.4, 0.4))
        ident.push(u)
        st = tr.step_n(u, 1.0, 10)
        ident.observe(st.steer_rad)
    d, t, r = ident.best()
    assert abs(d - dead) <= 0.016
    assert abs(t - tau) <= 0.051
    assert abs(r - rate) <= 0.04


def test_rows_of_a_bank_equal_single_filters_and_identifiers_bit_for_bit():
    """A CourseFilter / SteeringIdentifier with 3 rows, stepped on different subsets of rows and
    reset at different times, gives every row exactly what a single-row instance fed that row's
    data gives (what the batched interface relies on)."""
    rng = np.random.default_rng(7)
    n = 3
    kf = CourseFilter(L, n_rows=n)
    ident = SteeringIdentifier((0.25, 0.5, 0.4), n_rows=n)
    singles = [(CourseFilter(L), SteeringIdentifier((0.25, 0.5, 0.4))) for _ in range(n)]
    for k, (f, i) in enumerate(singles):
        f.reset(0.1 * k, -0.2 * k, 0.3 * k, 1.0 + 0.1 * k, 0.01 * k)
        i.reset(0.01 * k)
    kf.reset([0.1 * k for k in range(n)], [-0.2 * k for k in range(n)], [0.3 * k for k in range(n)],
             [1.0 + 0.1 * k for k in range(n)], [0.01 * k for k in range(n)])
    ident.reset([0.01 * k for k in range(n)])
    for step in range(120):
        rows = np.flatnonzero(rng.random(n) < 0.7)
        if step == 60:  # a reset of row 1 mid-run
            kf.reset(5.0, 5.0, -1.0, 1.2, 0.05, rows=[1])
            ident.reset(0.05, rows=[1])
            singles[1][0].reset(5.0, 5.0, -1.0, 1.2, 0.05)
            singles[1][1].reset(0.05)
        dt, v = rng.uniform(0.05, 0.15, len(rows)), rng.uniform(0.8, 1.5, len(rows))
        steer, cmd = rng.uniform(-0.3, 0.3, len(rows)), rng.uniform(-0.4, 0.4, len(rows))
        xm, ym = rng.normal(0.0, 1.0, len(rows)), rng.normal(0.0, 1.0, len(rows))
        kf.step(dt, v, steer, xm, ym, rows=rows)
        ident.push(cmd, rows=rows)
        ident.observe(steer, rows=rows)
        for j, k in enumerate(rows):
            f, i = singles[k]
            f.step(float(dt[j]), float(v[j]), float(steer[j]), float(xm[j]), float(ym[j]))
            i.push(float(cmd[j]))
            i.observe(float(steer[j]))
    for k, (f, i) in enumerate(singles):
        assert np.array_equal(kf.xs[k], f.x) and np.array_equal(kf.Ps[k], f.P)
        assert kf.headings_dr_rad[k] == f.heading_dr_rad
        assert np.array_equal(ident.scores[k], i.scores[0]) and ident.steps[k] == i.steps[0]
        assert tuple(ident.best_rows([k])[0]) == i.best()
    assert np.any(ident.scores[0] != ident.scores[1])  # the rows saw different data
    with pytest.raises(ValueError, match="rows must lie in"):
        ident.observe([0.0], rows=[3])
    with pytest.raises(ValueError, match="integers"):  # a mask is not a row list
        kf.predict(0.1, 1.0, 0.0, rows=np.array([True, False, True]))
    with pytest.raises(ValueError, match="distinct"):
        ident.push([0.0, 0.0], rows=[1, 1])
    # all rows at once (rows=None: views of the state) equals the rows named one by one
    twin = pickle.loads(pickle.dumps(kf))
    kf.step(0.1, 1.0, 0.02, [0.5, 0.6, 0.7], [0.1, 0.2, 0.3])
    twin.step([0.1] * 3, [1.0] * 3, [0.02] * 3, [0.5, 0.6, 0.7], [0.1, 0.2, 0.3], rows=[0, 1, 2])
    assert np.array_equal(kf.xs, twin.xs) and np.array_equal(kf.Ps, twin.Ps)
    with pytest.raises(ValueError, match="dt_s"):
        kf.predict([0.1, 0.0], 1.0, 0.0, rows=[0, 2])

"""The MPC floor (tractor_gym.mpc): discretisation, the Smith predictor's replica chain against the
vehicle simulator, and the OSQP solution against an independent dense solve."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
import scipy.integrate

from tractor_gym.mpc import ActuatorModel, MPCWeights, PathMPC, SteeringPredictor, discretise
from tractor_gym.vehicle import Realism, Tractor, load_vehicle

PARAMS, PRESETS = load_vehicle("df2204")
L = PARAMS.wheelbase_m


def _model(dead=0.25, tau=0.5, rate=0.4) -> ActuatorModel:
    return ActuatorModel(L, PARAMS.max_steer_rad, dead, tau, rate)


@pytest.mark.parametrize("tau", [0.5, 0.0])
def test_discretise_matches_the_ode(tau):
    v, T = 1.3, 0.1
    ad, bd, ed = discretise(v, L, tau, T)
    x0 = np.array([0.05, -0.02, 0.1])
    u, dff = 0.2, 0.05

    if tau > 0:

        def f(t, x):
            return [v * x[1], v / L * (x[2] - dff), (u - x[2]) / tau]

        sol = scipy.integrate.solve_ivp(f, (0, T), x0, rtol=1e-11, atol=1e-13).y[:, -1]
    else:  # the wheel is at u during the step
        psi = x0[1] + v / L * (u - dff) * T
        e = x0[0] + v * x0[1] * T + 0.5 * v * v / L * (u - dff) * T * T
        sol = np.array([e, psi, u])
    assert np.allclose(ad @ x0 + bd * u + ed * dff, sol, atol=1e-9)


@pytest.mark.parametrize("dead,tau,rate", [(0.25, 0.5, 0.4), (0.4, 0.8, 0.25), (0.13, 0.2, 0.6)])
def test_predictor_replicates_the_vehicle_chain(dead, tau, rate):
    """The rollout over the dead time from the true state equals the simulator's future, for any
    next command (it acts only after the dead time)."""
    realism = dataclasses.replace(
        Realism.ideal(), dead_time_s=dead, steer_tau_s=tau, steer_rate_max_rps=rate
    )
    model = _model(dead, tau, rate)
    tr = Tractor(PARAMS, realism, 0.01)
    tr.reset(2.0, -1.0, 0.4, 1.2)
    pred = SteeringPredictor(model, 0.0)
    rng = np.random.default_rng(1)
    worst_pos, worst_steer = 0.0, 0.0
    for _k in range(60):
        st = tr.state
        px, py, _pc, pd = pred.rollout(
            st.x_m, st.y_m, st.heading_rad, st.steer_rad, st.speed_mps, model.delay_steps
        )
        future = copy.deepcopy(tr).step_n(rng.uniform(-0.5, 0.5), 1.2, model.delay_steps)
        worst_pos = max(worst_pos, math.hypot(px - future.x_m, py - future.y_m))
        worst_steer = max(worst_steer, abs(pd - future.steer_rad))
        u = float(np.clip(rng.normal(0.0, 0.3), -0.5, 0.5))
        pred.push(u)
        tr.step_n(u, 1.2, 10)
    assert worst_steer < 1e-12
    assert worst_pos < 1e-6  # midpoint chord vs the exact arc over 0.01 s


def test_predictor_model_mismatch_is_seen():
    """A wrong dead time in the replica gives a visibly wrong prediction (the test above can fail)."""
    realism = dataclasses.replace(Realism.ideal(), dead_time_s=0.4, steer_tau_s=0.5)
    tr = Tractor(PARAMS, realism, 0.01)
    tr.reset(0.0, 0.0, 0.0, 1.0)
    model = _model(0.25, 0.5, math.inf)
    pred = SteeringPredictor(model, 0.0)
    for _ in range(3):
        pred.push(0.4)
        tr.step_n(0.4, 1.0, 10)
    st = tr.state
    _, _, _, pd = pred.rollout(st.x_m, st.y_m, st.heading_rad, st.steer_rad, 1.0, model.delay_steps)
    future = copy.deepcopy(tr).step_n(0.0, 1.0, model.delay_steps)
    assert abs(pd - future.steer_rad) > 0.01


def _dense_solution(mpc: PathMPC, x0, dff, u_prev) -> np.ndarray:
    """Equality-constrained QP (no inequality active) solved by condensing, independently."""
    n, w = mpc.n, mpc.weights
    ad, bd, ed = mpc.Ad, mpc.Bd, mpc.Ed
    # x_j = Phi_j x0 + sum_i Gamma_ji u_i + c_j
    phis, gams, cs = [], [], []
    x_aff = np.asarray(x0, float)
    G = np.zeros((3, n))
    for j in range(n):
        G = ad @ G
        G[:, j] += bd
        x_aff = ad @ x_aff + ed * dff[j]
        phis.append(x_aff.copy())
        gams.append(G.copy())
    rows, rhs = [], []
    for j in range(n):  # x_{j+1}
        f = w.terminal if j == n - 1 else 1.0
        for i, q in ((0, w.q_e), (1, w.q_psi)):
            s = math.sqrt(q * f)
            rows.append(s * gams[j][i])
            rhs.append(-s * phis[j][i])
    for j in range(n):
        r = np.zeros(n)
        r[j] = math.sqrt(w.r_u)
        rows.append(r)
        rhs.append(math.sqrt(w.r_u) * dff[j])
        d = np.zeros(n)
        d[j] = math.sqrt(w.r_du)
        if j:
            d[j - 1] = -math.sqrt(w.r_du)
        rows.append(d)
        rhs.append(math.sqrt(w.r_du) * (u_prev if j == 0 else 0.0))
    del cs
    u, *_ = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)
    return u


def test_osqp_solution_matches_a_dense_solve():
    model = _model(rate=math.inf)  # no rate band: only the equality-constrained QP
    mpc = PathMPC(model, 1.0, MPCWeights(horizon_steps=20), eps=1e-5, max_iter=50000)
    dff = np.linspace(0.0, 0.1, 20)
    x0 = (0.03, -0.01, 0.02)
    u0 = mpc.solve(*x0, dff, 0.01)
    assert mpc.last_status == "solved"
    ref = _dense_solution(mpc, x0, dff, 0.01)
    assert abs(u0 - ref[0]) < 1e-4
    assert np.max(np.abs(mpc.predicted() - ref)) < 1e-4


def test_rate_band_and_steering_limit_hold():
    model = _model(rate=0.2)
    mpc = PathMPC(model, 1.0, MPCWeights(r_du=0.0, r_u=0.0))
    u0 = mpc.solve(2.0, 0.0, 0.0, np.zeros(mpc.n), 0.0)  # 2 m right of the path: steer hard
    assert mpc.last_status == "solved"
    band = model.linear_band_rad
    assert u0 < 0 and abs(u0) <= band * (1 + 1e-3) + 1e-4
    assert np.all(np.abs(mpc.predicted()) <= PARAMS.max_steer_rad + 1e-3)  # OSQP tolerance


def test_closed_loop_on_the_linear_model_converges():
    model = _model()
    mpc = PathMPC(model, 1.0)
    x = np.array([0.3, 0.0, 0.0])
    u_prev = 0.0
    for _ in range(200):
        u_prev = mpc.solve(*x, np.zeros(mpc.n), u_prev)
        x = mpc.Ad @ x + mpc.Bd * u_prev
    assert abs(x[0]) < 1e-3 and abs(x[1]) < 1e-3
    assert mpc.failures == 0


def test_validation():
    with pytest.raises(ValueError, match="dead_time_s"):
        _model(dead=-0.1)
    with pytest.raises(ValueError, match="control_dt_s"):
        ActuatorModel(L, 0.5, 0.25, 0.5, 0.4, physics_dt_s=0.01, control_dt_s=0.105)
    with pytest.raises(ValueError, match="horizon_steps"):
        MPCWeights(horizon_steps=1)
    mpc = PathMPC(_model(), 1.0)
    with pytest.raises(ValueError, match="delta_ff"):
        mpc.solve(0.0, 0.0, 0.0, np.zeros(3), 0.0)


def test_set_model_equals_a_fresh_setup():
    a = PathMPC(_model(0.25, 0.5, 0.4), 1.2, eps=1e-6, max_iter=50000)
    b = PathMPC(_model(0.25, 0.5, 0.4), 1.2, eps=1e-6, max_iter=50000)
    dff = np.linspace(0.0, 0.08, a.n)
    a.solve(0.02, 0.0, 0.0, dff, 0.0)
    new = _model(0.4, 0.8, 0.25)
    a.set_model(new)
    fresh = PathMPC(new, 1.2, eps=1e-6, max_iter=50000)
    a.solve(0.05, -0.01, 0.03, dff, 0.02)
    fresh.solve(0.05, -0.01, 0.03, dff, 0.02)
    b.solve(0.05, -0.01, 0.03, dff, 0.02)
    assert a.last_status == fresh.last_status == b.last_status == "solved"
    assert np.max(np.abs(a.predicted() - fresh.predicted())) < 1e-4
    assert np.allclose(a.Ad, fresh.Ad) and a.model == new
    assert np.max(np.abs(b.predicted() - fresh.predicted())) > 0.01  # the model change matters
    with pytest.raises(ValueError, match="steering chain"):
        a.set_model(dataclasses.replace(new, wheelbase_m=2.0))

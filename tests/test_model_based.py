"""Model-based agents (baselines.agents.model_based): slip rejection on a straight track, stability at the
longest dead time of the field-condition distribution, what they read from info."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest
from agents_for_tests import TruthGuard

from baselines.agents.base import strip_info
from baselines.agents.model_based import (
    MPCAgent,
    PredictivePursuitAgent,
    TruthMPCAgent,
    make_model_based,
    nominal_parameters,
)
from baselines.agents.registry import make_agent
from baselines.evaluation.episodes import effective_config, make_env
from tractor_gym.conditions import DISTRIBUTIONS
from tractor_gym.control import pure_pursuit
from tractor_gym.envs.tractor_avoid import ActionMapper
from tractor_gym.geometry import ReferencePath
from tractor_gym.vehicle import Realism, Tractor, load_vehicle

PARAMS, PRESETS = load_vehicle("df2204")
L = PARAMS.wheelbase_m
V = 1.0
SLIP = math.radians(2.0)


def _straight() -> ReferencePath:
    return ReferencePath.from_polyline([[0.0, 0.0], [200.0, 0.0]], spacing_m=0.05)


def _sine() -> ReferencePath:
    x = np.arange(0.0, 160.0, 0.05)
    y = 1.5 * np.sin(2 * math.pi * x / 40.0) * (x > 20.0)
    return ReferencePath.from_polyline(np.column_stack([x, y]), spacing_m=0.05)


class _PlainPursuit:
    """Pure pursuit from the sensed pose with a fixed look-ahead (what the env's pursuit mode does)."""

    def __init__(self, lookahead_m: float):
        self.ld = lookahead_m

    def reset(self, info):
        self.codec = ActionMapper.from_ranges(info["action_ranges"])
        self.path = ReferencePath.from_dict(dict(info["reference"]))
        self.hint = None

    def act(self, obs, info):
        x, y, h = info["sensed_pose"]
        cmd = pure_pursuit(self.path, x, y, h, self.ld, L, PARAMS.max_steer_rad, self.hint)
        self.hint = cmd.s
        return self.codec.to_action(cmd.steer_rad, V)


def _drive(agent, realism: Realism, path: ReferencePath, seconds: float, y0=0.0, seed=0):
    """A minimal closed loop (the env's step order: command from the last reading, 10 physics
    substeps, then a new reading). Returns times and true lateral errors (m) and the steering."""
    tr = Tractor(PARAMS, realism, 0.01)
    tr.reset(0.0, y0, 0.0, V, np.random.default_rng(seed))
    codec = ActionMapper.from_vehicle(PARAMS, V, "steering")
    m = tr.measure()
    info = {
        "action_ranges": codec.ranges,
        "reference": path.to_dict(),
        "vehicle": "df2204",
        "wheelbase_m": L,
        "max_steer_rad": PARAMS.max_steer_rad,
        "nominal_speed_mps": V,
        "sensed_pose": np.array([m.x_m, m.y_m, m.heading_rad]),
    }
    agent.reset(info)
    ts, es, steer = [], [], []
    hint = None
    for k in range(1, int(seconds / 0.1) + 1):
        delta, v = codec.to_physical(agent.act(None, info))
        st = tr.step_n(delta, v, 10)
        m = tr.measure()
        p = path.project(st.x_m, st.y_m, hint)
        hint = p.s
        ts.append(0.1 * k)
        es.append(p.lateral_error)
        steer.append(st.steer_rad)
        info = dict(
            info,
            t_s=0.1 * k,
            sensed_pose=np.array([m.x_m, m.y_m, m.heading_rad]),
            speed_mps=m.speed_mps,
            steer_rad=m.steer_rad,
        )
    return np.array(ts), np.array(es), np.array(steer)


def _realism(**kw) -> Realism:
    base = dict(dead_time_s=0.25, steer_tau_s=0.5, steer_rate_max_rps=0.4, slip_bias_rad=SLIP)
    base.update(kw)
    return dataclasses.replace(Realism.ideal(), **base)


def test_pure_pursuit_keeps_the_slip_offset_and_mpc_removes_it():
    r = _realism()
    path = _straight()
    ld = 1.0 * L
    t, e_pp, _ = _drive(_PlainPursuit(ld), r, path, 60.0)
    steady_pp = float(np.mean(e_pp[t > 40]))
    expected = ld * math.tan(SLIP)  # ~10.6 cm, on the side the slip pushes
    assert abs(abs(steady_pp) - expected) < 0.2 * expected
    t, e_mpc, _ = _drive(make_model_based("mpc"), r, path, 60.0)
    assert np.max(np.abs(e_mpc[t > 20])) < 0.005  # the known bound: 5 mm without sensor noise
    t, e_pdc, _ = _drive(make_model_based("pp-dc", use_filter=True), r, path, 60.0)
    assert np.max(np.abs(e_pdc[t > 30])) < 0.01  # the filter's course cancels the slip too


def test_mpc_with_gnss_noise_stays_within_the_drift_floor():
    r = _realism(
        slip_walk_sigma_rad=math.radians(0.3),
        slip_max_rad=math.radians(2.0),
        gnss_sigma_m=0.01,
        gnss_tau_s=10.0,
        heading_sigma_rad=math.radians(0.2),
        antenna_offset_m=(1.2, 0.0),
    )
    t, e, _ = _drive(make_model_based("mpc"), r, _straight(), 90.0, seed=3)
    rmse = float(np.sqrt(np.mean(e[t > 20] ** 2)))
    assert rmse < 0.025
    assert np.max(np.abs(e[t > 20])) < 0.08


@pytest.mark.parametrize(
    "tau,rate", [(0.8, DISTRIBUTIONS["steer_rate_max_rps"].low), (0.2, 0.6), (0.5, 0.4)]
)
def test_mpc_stable_at_the_longest_dead_time(tau, rate):
    """Plant dead time 0.4 s (the distribution's maximum) against the nominal 0.25 s, from a
    0.5 m offset and then along a sine: the error settles and the steering does not ring."""
    d_max = DISTRIBUTIONS["dead_time_s"].high
    r = _realism(dead_time_s=d_max, steer_tau_s=tau, steer_rate_max_rps=rate)
    agent = make_model_based("mpc")
    t, e, steer = _drive(agent, r, _sine(), 120.0, y0=0.5)
    assert agent.nominal_model.dead_time_s == pytest.approx(0.25)  # it is told the nominal value
    assert agent.model.dead_time_s == pytest.approx(d_max, abs=0.031)  # and finds the true one
    assert np.max(np.abs(e[(t > 15) & (t < 20)])) < 0.03  # settled on the straight part
    assert np.sqrt(np.mean(e[t > 30] ** 2)) < 0.05  # and follows the sine
    # no limit cycle: the steering's high-frequency content stays small
    ddelta = np.diff(steer[(t > 15) & (t < 20)])
    assert np.max(np.abs(ddelta)) < 0.01
    assert agent.solver_failures == 0


def test_without_identification_the_slowest_chain_is_not_held():
    """The nominal-only MPC loses the slowest chain: what the identification is for."""
    r = _realism(dead_time_s=0.4, steer_tau_s=0.8, steer_rate_max_rps=0.25)
    t, e, _ = _drive(make_model_based("mpc", identify=False), r, _sine(), 60.0, y0=0.5)
    assert np.max(np.abs(e[t > 15])) > 0.3


@pytest.mark.parametrize("tau,rate", [(0.8, 0.4), (0.8, 0.25), (0.2, 0.6)])
def test_pp_dc_stable_at_the_longest_dead_time(tau, rate):
    """Started on the path (as in the env), the shipped look-ahead follows the sine at the
    distribution's longest dead time (0.15 L does not: 0.8 m RMS at lag 0.2 s)."""
    r = _realism(
        dead_time_s=DISTRIBUTIONS["dead_time_s"].high, steer_tau_s=tau, steer_rate_max_rps=rate
    )
    t, e, _ = _drive(make_model_based("pp-dc"), r, _sine(), 120.0)
    assert np.sqrt(np.mean(e[t > 30] ** 2)) < 0.15


@pytest.mark.parametrize("name", ["mpc", "pp-dc"])
def test_non_privileged_agents_never_read_true_keys(name):
    agent = make_agent(name)
    assert agent.privileged is False
    env = make_env(effective_config(agent, "val", "df2204", "realistic"))
    obs, info = env.reset(seed=2)
    info = {**info, **env.rich_info()}  # the rich objects the evaluator adds
    info = dict(info, true_conditions={"dead_time_s": 0.4})
    agent.reset(TruthGuard(info))
    for _ in range(60):
        obs, _, term, trunc, info = env.step(agent.act(obs, TruthGuard(info)))
        assert any(k.startswith("true_") for k in info)  # the bait is there
        if term or trunc:
            break
    # and what the evaluator gives it has none
    assert not any(k.startswith("true_") for k in strip_info(info))


def test_truth_agent_is_privileged_and_uses_the_true_conditions():
    agent = make_agent("mpc-truth")
    assert isinstance(agent, TruthMPCAgent) and agent.privileged is True
    env = make_env(effective_config(agent, "val", "df2204", "realistic"))
    obs, info = env.reset(seed=0)
    info = {**info, **env.rich_info()}  # the rich objects the evaluator adds
    agent.reset(dict(info, true_conditions={"dead_time_s": 0.37, "steer_tau_s": 0.3}))
    assert agent.model.dead_time_s == pytest.approx(0.37)
    assert agent.model.steer_tau_s == pytest.approx(0.3)
    with pytest.raises(ValueError, match="true_pose"):
        obs, _, _, _, info = env.step(agent.act(obs, info))
        agent.act(obs, strip_info(info))


def test_nominal_parameters_come_from_the_preset_or_the_info():
    env = make_env(effective_config(MPCAgent(), "val", "df2204", "realistic"))
    _, info = env.reset(seed=0)
    info = {**info, **env.rich_info()}  # the rich objects the evaluator adds
    model, fp = nominal_parameters(strip_info(info))
    real = PRESETS["realistic"]
    assert (model.dead_time_s, model.steer_tau_s, model.steer_rate_max_rps) == (
        real.dead_time_s,
        real.steer_tau_s,
        real.steer_rate_max_rps,
    )
    assert fp.gnss_tau_s == real.gnss_tau_s
    given = dict(
        info, nominal_actuator={"dead_time_s": 0.3, "steer_tau_s": 0.4, "steer_rate_max_rps": 0.5}
    )
    model, _ = nominal_parameters(given)
    assert (model.dead_time_s, model.steer_tau_s, model.steer_rate_max_rps) == (0.3, 0.4, 0.5)


def test_registry_configs_and_pickle():
    for name, cls in (("pp-dc", PredictivePursuitAgent), ("mpc", MPCAgent)):
        agent = make_agent(name)
        assert isinstance(agent, cls) and agent.env_config == {"action_type": "steering"}
    with pytest.raises(ValueError, match="did you mean 'q_e'"):
        make_model_based("mpc", q_ee=1.0)
    agent = make_agent("mpc")
    env = make_env(effective_config(agent, "val", "df2204", "realistic"))
    obs, info = env.reset(seed=1)
    info = {**info, **env.rich_info()}  # the rich objects the evaluator adds
    agent.reset(strip_info(info))
    agent.act(obs, strip_info(info))
    clone = pickle.loads(pickle.dumps(agent))  # the OSQP workspace is dropped, rebuilt on reset
    assert clone._mpc is None
    clone.reset(strip_info(info))
    fresh = make_agent("mpc")
    fresh.reset(strip_info(info))
    assert np.array_equal(clone.act(obs, strip_info(info)), fresh.act(obs, strip_info(info)))

"""Tests for tractor_gym.vehicle: kinematics, actuators, slip, sensors, presets, validation."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from tractor_gym.vehicle import (
    Footprint,
    Implement,
    Measurement,
    Realism,
    Tractor,
    VehicleParams,
    VehicleState,
    _config_dir,
    load_vehicle,
    realism_from,
    vehicle_names,
)

DT = 0.01


def make_params(wheelbase_m: float = 3.0, max_steer_deg: float = 35.0, **kw) -> VehicleParams:
    base = dict(
        name="test",
        wheelbase_m=wheelbase_m,
        max_steer_rad=math.radians(max_steer_deg),
        body=Footprint(4.0, 2.0, 0.5),
        implement=Implement(1.0, 3.0, 1.0),
        min_speed_mps=0.0,
        max_speed_mps=20.0,
        max_accel_mps2=1.0,
        nominal_speed_mps=1.0,
    )
    base.update(kw)
    return VehicleParams(**base)


def ideal(**kw) -> Realism:
    return dataclasses.replace(Realism.ideal(), **kw)


def drive_circle(wheelbase: float, steer: float, integrator: str, n_steps: int = 2000):
    """Full turn at constant steering; returns (positions (n+1, 2), radius)."""
    p = make_params(wheelbase_m=wheelbase, max_steer_deg=60.0, max_speed_mps=1e3)
    radius = wheelbase / math.tan(steer)  # signed: negative for a right turn
    v = 2 * math.pi * abs(radius) / (n_steps * DT)  # exactly one turn in n_steps
    t = Tractor(p, ideal(integrator=integrator), DT)
    t.reset(0.0, 0.0, 0.0)
    pts = [(0.0, 0.0)]
    for _ in range(n_steps):
        s = t.step(steer, v)
        pts.append((s.x_m, s.y_m))
    return np.array(pts), radius


# ------------------------------------------------------------------ kinematics
def test_circle_exact_full_turn():
    pts, r = drive_circle(3.042, 0.3, "exact")
    dist = np.hypot(pts[:, 0], pts[:, 1] - r)  # centre (0, R) for a left turn from heading 0
    assert np.max(np.abs(dist - r)) < 1e-6
    assert np.hypot(*pts[-1]) < 1e-6


def test_circle_rk4_close():
    pts, r = drive_circle(3.042, 0.3, "rk4")
    dist = np.hypot(pts[:, 0], pts[:, 1] - r)
    assert np.max(np.abs(dist - r)) < 1e-6
    assert np.hypot(*pts[-1]) < 1e-5


@settings(max_examples=15, deadline=None)
@given(
    wheelbase=st.floats(0.5, 5.0),
    steer=st.floats(0.02, 0.9) | st.floats(-0.9, -0.02),
)
def test_circle_radius_property(wheelbase, steer):
    pts, r = drive_circle(wheelbase, steer, "exact", n_steps=500)
    dist = np.hypot(pts[:, 0], pts[:, 1] - r)
    assert np.max(np.abs(dist - abs(r))) < 1e-6 * max(1.0, abs(r))
    assert np.hypot(*pts[-1]) < 1e-6 * max(1.0, abs(r))


def test_straight_line_and_heading_wrap():
    t = Tractor(make_params(), Realism.ideal(), DT)
    t.reset(1.0, 2.0, 3 * math.pi, 0.0)  # wrapped on reset
    assert math.isclose(t.state.heading_rad, -math.pi, abs_tol=1e-12)
    t.reset(0.0, 0.0, math.pi / 2)
    s = t.step_n(0.0, 2.0, 100)
    assert math.isclose(s.y_m, 2.0, abs_tol=1e-12) and abs(s.x_m) < 1e-12
    assert math.isclose(t.time_s, 1.0)


def test_min_turning_radius_reached_at_full_lock():
    p = make_params(wheelbase_m=3.042, max_steer_deg=31.0)
    assert math.isclose(p.min_turning_radius_m, 3.042 / math.tan(math.radians(31)))
    assert math.isclose(p.max_curvature_1pm, 1 / p.min_turning_radius_m)
    t = Tractor(p, Realism.ideal(), DT)
    t.step_n(10.0, 1.0, 1)  # clamped to max steer
    assert t.state.steer_rad == p.max_steer_rad


def test_step_n_equals_repeated_step():
    p, presets = load_vehicle("df2204")
    a, b = Tractor(p, presets["realistic"]), Tractor(p, presets["realistic"])
    a.reset(0, 0, 0.3, 1.0, np.random.default_rng(5))
    b.reset(0, 0, 0.3, 1.0, np.random.default_rng(5))
    for k in range(30):
        cmd = 0.4 * math.sin(0.3 * k)
        poses: list[tuple[float, float, float]] = []
        sa = a.step_n(cmd, 1.5, 10, poses)
        single = []
        for _ in range(10):
            sb = b.step(cmd, 1.5)
            single.append((sb.x_m, sb.y_m, sb.heading_rad))
        assert sa == sb
        assert poses == single


# ------------------------------------------------------------------ actuators
def test_lag_step_response():
    tau = 0.5
    t = Tractor(make_params(), ideal(steer_tau_s=tau), DT)
    u = 0.3
    for k in range(1, 301):
        s = t.step(u, 1.0)
        assert abs(s.steer_rad - u * (1 - math.exp(-k * DT / tau))) < 1e-3 * u
    assert abs(t.state.steer_rad - u * (1 - math.exp(-3.0 / tau))) < 1e-12


def test_speed_lag_and_accel_limit():
    p = make_params(max_accel_mps2=0.5)
    t = Tractor(p, ideal(accel_limit=True), DT)
    speeds = [t.step(0.0, 2.0).speed_mps for _ in range(500)]
    assert np.allclose(np.diff([0.0, *speeds])[:300], 0.5 * DT)  # ramp at max_accel
    assert speeds[-1] == 2.0
    t = Tractor(p, ideal(speed_tau_s=0.8), DT)
    s = t.step_n(0.0, 1.0, 80)
    assert abs(s.speed_mps - (1 - math.exp(-1.0))) < 1e-9
    t.reset(0, 0, 0)
    assert t.step_n(0.0, 99.0, 2000).speed_mps == pytest.approx(p.max_speed_mps)
    assert t.step_n(0.0, -5.0, 3000).speed_mps == pytest.approx(0.0)  # no reverse


@pytest.mark.parametrize("n_delay", [1, 7, 25])
def test_dead_time_shifts_command_exactly(n_delay):
    rng = np.random.default_rng(1)
    cmds = rng.uniform(-0.5, 0.5, 200)
    ref = Tractor(make_params(), Realism.ideal(), DT)
    dly = Tractor(make_params(), ideal(dead_time_s=n_delay * DT), DT)
    ref_steer = [ref.step(c, 1.0).steer_rad for c in cmds]
    dly_steer = [dly.step(c, 1.0).steer_rad for c in cmds]
    assert dly_steer[:n_delay] == [0.0] * n_delay
    assert dly_steer[n_delay:] == ref_steer[:-n_delay]


@settings(max_examples=10, deadline=None)
@given(
    rate=st.floats(0.05, 2.0),
    tau=st.sampled_from([0.0, 0.1, 0.5]),
    seed=st.integers(0, 10_000),
)
def test_rate_limit_holds_every_step(rate, tau, seed):
    real = ideal(steer_rate_max_rps=rate, steer_tau_s=tau, dead_time_s=0.05)
    t = Tractor(make_params(), real, DT)
    rng = np.random.default_rng(seed)
    prev = t.state.steer_rad
    for _ in range(40):
        cmd = float(rng.uniform(-2, 2))
        for _ in range(int(rng.integers(1, 15))):
            s = t.step(cmd, 1.0)
            assert abs(s.steer_rad - prev) <= rate * DT * (1 + 1e-12)
            assert abs(s.steer_rad) <= t.params.max_steer_rad
            prev = s.steer_rad


def test_rate_limit_reaches_target():
    t = Tractor(make_params(), ideal(steer_rate_max_rps=0.4), DT)
    s = t.step_n(0.2, 1.0, 49)
    assert math.isclose(s.steer_rad, 0.196, rel_tol=1e-9)
    assert t.step_n(0.2, 1.0, 5).steer_rad == pytest.approx(0.2, abs=1e-15)


# ------------------------------------------------------------------ slip
@pytest.mark.parametrize("integrator", ["exact", "rk4"])
def test_slip_bias_drifts_at_angle_beta(integrator):
    beta = math.radians(2.0)
    t = Tractor(make_params(), ideal(slip_bias_rad=beta, integrator=integrator), DT)
    t.reset(0.0, 0.0, 0.0)
    s = t.step_n(0.0, 1.5, 1000)
    assert s.heading_rad == 0.0
    assert math.isclose(math.atan2(s.y_m, s.x_m), beta, abs_tol=1e-12)
    assert math.isclose(math.hypot(s.x_m, s.y_m), 15.0, rel_tol=1e-12)
    assert s.slip_rad == beta


def test_slip_walk_is_bounded_and_moves():
    real = ideal(slip_bias_rad=0.01, slip_walk_sigma_rad=0.005, slip_max_rad=0.02)
    t = Tractor(make_params(), real, DT)
    t.reset(0, 0, 0, rng=np.random.default_rng(3))
    slips = np.array([t.step(0.0, 1.0).slip_rad for _ in range(20000)])
    assert np.all(slips <= 0.03 + 1e-15) and np.all(slips >= -0.01 - 1e-15)
    assert slips.max() > 0.025 and slips.min() < -0.005  # explores the whole band
    # increments have std sigma * sqrt(dt) away from the bounds
    inc = np.diff(slips)
    inner = np.abs(slips[:-1] - 0.01) < 0.018
    assert inc[inner].std() == pytest.approx(0.005 * math.sqrt(DT), rel=0.05)


def test_stochastic_realism_needs_rng():
    t = Tractor(make_params(), ideal(slip_walk_sigma_rad=0.01, slip_max_rad=0.02), DT)
    with pytest.raises(RuntimeError, match="rng"):
        t.step(0.0, 1.0)
    t = Tractor(make_params(), ideal(gnss_sigma_m=0.01), DT)
    t.step(0.0, 1.0)
    with pytest.raises(RuntimeError, match="rng"):
        t.measure()


# ------------------------------------------------------------------ sensors
def test_gnss_noise_sigma_and_correlation_time():
    sigma, tau = 0.01, 0.5
    t = Tractor(make_params(), ideal(gnss_sigma_m=sigma, gnss_tau_s=tau), DT)
    t.reset(0.0, 0.0, 0.0, rng=np.random.default_rng(2024))
    n, every = 20_000, 10  # a measurement every 0.1 s over 2000 s (4000 tau)
    e = np.empty((n, 2))
    for k in range(n):
        t.step_n(0.0, 0.0, every)
        m = t.measure()
        e[k] = m.x_m, m.y_m
    assert abs(e.mean()) < 0.1 * sigma
    assert e.std(axis=0) == pytest.approx([sigma, sigma], rel=0.08)
    lag = round(tau / (every * DT))
    for i in range(2):
        z = e[:, i] - e[:, i].mean()
        acf = np.dot(z[:-lag], z[lag:]) / np.dot(z, z)
        assert acf == pytest.approx(math.exp(-1.0), abs=0.06)
        acf1 = np.dot(z[:-1], z[1:]) / np.dot(z, z)  # lag 0.1 s
        assert acf1 == pytest.approx(math.exp(-0.2), abs=0.03)


def test_noise_starts_stationary():
    real = ideal(gnss_sigma_m=0.02, heading_sigma_rad=0.01)
    t = Tractor(make_params(), real, DT)
    first = []
    for seed in range(400):
        t.reset(0.0, 0.0, 0.0, rng=np.random.default_rng(seed))
        m = t.measure()
        first.append((m.x_m, m.heading_rad))
    first = np.array(first)
    assert first.std(axis=0) == pytest.approx([0.02, 0.01], rel=0.12)


def test_heading_noise_and_antenna_offset():
    off = (1.5, 0.3)
    t = Tractor(make_params(), ideal(antenna_offset_m=off), DT)
    t.reset(3.0, -2.0, 0.7)
    m = t.measure()  # noise-free: the offset is removed exactly
    assert m.x_m == pytest.approx(3.0, abs=1e-12) and m.y_m == pytest.approx(-2.0, abs=1e-12)
    # heading error eh moves the estimate by R(eh) applied to the offset, about |off| * eh
    real = ideal(antenna_offset_m=off, heading_sigma_rad=0.01, heading_tau_s=0.0)
    t = Tractor(make_params(), real, DT)
    t.reset(3.0, -2.0, 0.7, rng=np.random.default_rng(0))
    errs = []
    for _ in range(300):
        t.step_n(0.0, 0.0, 1)
        m = t.measure()
        eh = m.heading_rad - 0.7
        err = math.hypot(m.x_m - 3.0, m.y_m + 2.0)
        assert err == pytest.approx(2 * math.hypot(*off) * abs(math.sin(eh / 2)), abs=1e-12)
        errs.append(eh)
    assert np.std(errs) == pytest.approx(0.01, rel=0.15)


def test_measure_is_repeatable_and_reports_steer_speed():
    p, presets = load_vehicle("df2204")
    t = Tractor(p, presets["realistic"])
    t.reset(0, 0, 0, 1.0, np.random.default_rng(1))
    t.step_n(0.2, 1.0, 50)
    m1, m2 = t.measure(), t.measure()
    assert m1 == m2 and isinstance(m1, Measurement)
    s = t.state
    assert m1.steer_rad == s.steer_rad and m1.speed_mps == s.speed_mps
    assert abs(m1.x_m - s.x_m) < 0.1 and abs(m1.heading_rad - s.heading_rad) < 0.05


def test_measurement_noise_never_touches_true_state():
    p, presets = load_vehicle("df2204")
    a, b = Tractor(p, presets["realistic"]), Tractor(p, presets["realistic"])
    a.reset(0, 0, 0, 1.0, np.random.default_rng(9))
    b.reset(0, 0, 0, 1.0, np.random.default_rng(9))
    for k in range(200):
        a.step_n(0.1 * math.sin(k / 10), 1.2, 10)
        b.step_n(0.1 * math.sin(k / 10), 1.2, 10)
        m = a.measure()  # only a is measured
        assert (m.x_m, m.y_m) != (a.state.x_m, a.state.y_m)
        assert a.state == b.state


# ------------------------------------------------------------------ determinism, pickling
def run(t: Tractor, k0: int, k1: int) -> list:
    out = []
    for k in range(k0, k1):
        s = t.step_n(0.3 * math.sin(k / 7), 1.0 + 0.5 * math.cos(k / 5), 10)
        out.append((s, t.measure()))
    return out


@pytest.mark.parametrize("preset", ["df2204", "mobile-platform"])
def test_pickle_mid_run_continues_identically(preset):
    p, presets = load_vehicle(preset)
    t = Tractor(p, presets["realistic"])
    t.reset(1.0, 2.0, 0.5, 0.8, np.random.default_rng(42))
    run(t, 0, 37)  # mid-run: FIFO partly filled, normal buffer partly used
    clone = pickle.loads(pickle.dumps(t))
    twin = copy.deepcopy(t)
    assert run(clone, 37, 300) == run(t, 37, 300) == run(twin, 37, 300)


def test_same_seed_same_trajectory_different_seed_differs():
    p, presets = load_vehicle("df2204")

    def traj(seed):
        t = Tractor(p, presets["realistic"])
        t.reset(0, 0, 0, 1.0, np.random.default_rng(seed))
        return run(t, 0, 100)

    assert traj(7) == traj(7)
    assert traj(7) != traj(8)


# ------------------------------------------------------------------ geometry
def signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def test_polygons():
    body = Footprint(5.817, 2.913, 1.0)
    poly = body.polygon()
    assert poly.shape == (4, 2) and signed_area(poly) == pytest.approx(5.817 * 2.913)
    assert poly[:, 0].min() == -1.0 and poly[:, 0].max() == pytest.approx(4.817)
    assert poly[:, 1].min() == pytest.approx(-1.4565)
    imp = Implement(1.5, 3.0, 1.0)
    ip = imp.polygon()
    assert signed_area(ip) == pytest.approx(4.5)
    assert ip[:, 0].max() == -1.0 and ip[:, 0].min() == -2.5
    wide = imp.polygon(width_m=6.0)
    assert signed_area(wide) == pytest.approx(9.0) and wide[:, 1].max() == 3.0
    with pytest.raises(ValueError, match="width_m"):
        imp.polygon(width_m=0.0)


# ------------------------------------------------------------------ presets
def test_presets_load_with_documented_values():
    assert vehicle_names() == ["df2204", "mobile-platform"]
    p, presets = load_vehicle("df2204")
    assert set(presets) == {"ideal", "realistic"}
    assert presets["ideal"] == Realism.ideal()
    assert p.wheelbase_m == 3.042 and p.body.length_m == 5.817 and p.body.width_m == 2.913
    assert p.min_turning_radius_m == pytest.approx(5.063, abs=1e-3)
    assert p.min_speed_mps == pytest.approx(0.4 / 3.6, abs=1e-4) and p.max_speed_mps == 3.0
    r = presets["realistic"]
    assert r.dead_time_s == 0.25 and r.steer_tau_s == 0.5 and r.steer_rate_max_rps == 0.4
    assert r.gnss_sigma_m == 0.01 and r.gnss_tau_s == 10.0
    assert r.slip_bias_rad == pytest.approx(math.radians(1.0))
    m, mp = load_vehicle("mobile-platform")
    assert m.wheelbase_m == 0.9 and m.body.length_m == 1.608 and m.body.width_m == 0.8
    assert m.max_steer_rad == pytest.approx(math.radians(27))
    assert m.min_turning_radius_m == pytest.approx(1.766, abs=1e-3)
    for realism in (r, mp["realistic"]):
        realism.validate(0.01)  # dead time is a whole number of default physics steps
        assert Tractor(p, realism).realism is realism


def _leaf_keys(d: dict, prefix: str = "") -> list[str]:
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _leaf_keys(v, f"{prefix}{k}.")
        else:
            out.append(prefix + k)
    return out


@pytest.mark.parametrize("name", ["df2204", "mobile-platform"])
def test_every_preset_value_has_a_source(name):
    raw = yaml.safe_load((_config_dir() / f"{name}.yaml").read_text())
    sources = raw["sources"]
    values = {k: v for k, v in raw.items() if k not in ("name", "description", "sources")}
    for key in _leaf_keys(values):
        assert key in sources, key
        assert "Table" in sources[key] or sources[key].startswith(("assumption:", "paper")), key
    assert set(sources) <= set(_leaf_keys(values))


def test_mapping_with_base_overrides():
    p, presets = load_vehicle(
        {
            "base": "df2204",
            "wheelbase_m": 2.5,
            "body": {"width_m": 2.5},
            "realistic": {"dead_time_s": 0.1, "slip_bias_deg": 0.0},
        }
    )
    assert p.wheelbase_m == 2.5 and p.body.width_m == 2.5 and p.body.length_m == 5.817
    assert presets["realistic"].dead_time_s == 0.1 and presets["realistic"].slip_bias_rad == 0.0
    assert presets["realistic"].steer_tau_s == 0.5
    raw = yaml.safe_load((_config_dir() / "mobile-platform.yaml").read_text())
    q, _ = load_vehicle(raw)
    assert q == load_vehicle("mobile-platform")[0]


def test_realism_from_and_with_only():
    _, presets = load_vehicle("df2204")
    real = presets["realistic"]
    assert realism_from("ideal", presets) == Realism.ideal()
    assert realism_from("realistic", presets) is real
    r2 = realism_from({"gnss_sigma_m": 0.05}, presets)
    assert r2.gnss_sigma_m == 0.05 and r2.dead_time_s == real.dead_time_s
    r3 = realism_from({"base": "ideal", "steer_tau_s": 0.3}, presets)
    assert r3 == dataclasses.replace(Realism.ideal(), steer_tau_s=0.3)
    only = real.with_only("dead_time")
    assert only == dataclasses.replace(Realism.ideal(), dead_time_s=0.25)
    slip = real.with_only("slip")
    assert slip.slip_bias_rad == real.slip_bias_rad and slip.slip_max_rad == real.slip_max_rad
    assert slip.steer_tau_s == 0.0 and slip.gnss_sigma_m == 0.0
    gnss = real.with_only("gnss")
    assert gnss.gnss_sigma_m == 0.01 and gnss.heading_sigma_rad > 0
    assert gnss.antenna_offset_m == real.antenna_offset_m and gnss.dead_time_s == 0.0
    assert real.with_only("lag").steer_tau_s == 0.5
    assert real.with_only("rate_limit").steer_rate_max_rps == 0.4
    assert real.with_only("speed").speed_tau_s == 1.0
    assert not Realism.ideal().stochastic and real.stochastic


# ------------------------------------------------------------------ bad input
BAD_VEHICLES = [
    ({"wheelbase_m": 0.0}, "wheelbase_m"),
    ({"wheelbase_m": -1.0}, "wheelbase_m"),
    ({"wheelbase_m": float("nan")}, "wheelbase_m"),
    ({"max_steer_deg": 0.0}, "max_steer_deg"),
    ({"max_steer_deg": 90.0}, "max_steer_deg"),
    ({"body": {"length_m": -5.0}}, "body.length_m"),
    ({"body": {"width_m": float("inf")}}, "body.width_m"),
    ({"body": {"rear_overhang_m": -0.1}}, "rear_overhang_m"),
    ({"implement": {"width_m": 0.0}}, "implement.width_m"),
    ({"implement": {"length_m": float("nan")}}, "implement.length_m"),
    ({"implement": {"mounted": False}}, "implement.mounted"),
    ({"speed": {"min_mps": 4.0, "max_mps": 3.0}}, "min_mps"),
    ({"speed": {"nominal_mps": 5.0}}, "nominal_speed_mps"),
    ({"speed": {"max_accel_mps2": 0.0}}, "max_accel_mps2"),
    ({"wheelbase": 3.0}, "did you mean 'wheelbase_m'"),
    ({"body": {"lenght_m": 3.0}}, "did you mean 'length_m'"),
    ({"realistic": {"dead_time": 0.2}}, "did you mean 'dead_time_s'"),
    ({"realistic": {"steer_tau_s": -0.1}}, "steer_tau_s"),
    ({"realistic": {"gnss_tau_s": -1.0}}, "gnss_tau_s"),
    ({"realistic": {"speed_tau_s": float("nan")}}, "speed_tau_s"),
    ({"realistic": {"integrator": "euler"}}, "integrator"),
    ({"realistic": {"slip_max_deg": 0.0}}, "slip_max_rad"),
    ({"realistic": {"steer_rate_max_rps": 0.0}}, "steer_rate_max_rps"),
    ({"realistic": {"antenna_offset_m": [1.0]}}, "antenna_offset_m"),
    ({"realistic": {"slip_bias_deg": 1.0, "slip_bias_rad": 0.1}}, "slip_bias"),
    ({"base": "df2205"}, "df2204"),
]


@pytest.mark.parametrize(("override", "match"), BAD_VEHICLES)
def test_bad_vehicle_mapping_names_field(override, match):
    with pytest.raises(ValueError, match=match):
        load_vehicle({"base": "df2204", **override})


def test_missing_keys_and_unknown_preset():
    raw = yaml.safe_load((_config_dir() / "df2204.yaml").read_text())
    del raw["wheelbase_m"]
    with pytest.raises(ValueError, match=r"missing required key.*wheelbase_m"):
        load_vehicle(raw)
    raw = yaml.safe_load((_config_dir() / "df2204.yaml").read_text())
    del raw["speed"]["max_mps"]
    with pytest.raises(ValueError, match=r"vehicle\.speed.*max_mps"):
        load_vehicle(raw)
    with pytest.raises(ValueError, match=r"unknown preset 'tractor'.*df2204, mobile-platform"):
        load_vehicle("tractor")
    with pytest.raises(ValueError, match="did you mean 'df2204'"):
        load_vehicle("df204")
    with pytest.raises(ValueError, match="vehicle spec"):
        load_vehicle(42)  # type: ignore[arg-type]


def test_bad_realism_and_commands():
    p = make_params()
    with pytest.raises(ValueError, match=r"dead_time_s.*integer number of physics steps"):
        Tractor(p, ideal(dead_time_s=0.015), 0.01)
    Tractor(p, ideal(dead_time_s=0.015), 0.005)  # fine with a 5 ms step
    with pytest.raises(ValueError, match="physics_dt_s"):
        Tractor(p, Realism.ideal(), 0.0)
    with pytest.raises(ValueError, match="steer_tau_s"):
        Realism(steer_tau_s=-0.2)
    with pytest.raises(ValueError, match="dead_time_s"):
        Realism(dead_time_s=-0.01)
    with pytest.raises(ValueError, match="heading_tau_s"):
        Realism(heading_tau_s=-1.0)
    _, presets = load_vehicle("df2204")
    with pytest.raises(ValueError, match="did you mean 'realistic'"):
        realism_from("realstic", presets)
    with pytest.raises(ValueError, match="did you mean 'gnss_sigma_m'"):
        realism_from({"gnss_sigma": 0.1}, presets)
    with pytest.raises(ValueError, match="did you mean 'rate_limit'"):
        presets["realistic"].with_only("rate_limt")
    t = Tractor(p, Realism.ideal())
    for bad in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(ValueError, match="steer_cmd"):
            t.step(bad, 1.0)
        with pytest.raises(ValueError, match="speed_cmd"):
            t.step_n(0.0, bad, 3)
    with pytest.raises(ValueError, match="step commands"):
        t.step("left", 1.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n must be an integer"):
        t.step_n(0.0, 1.0, 0)
    with pytest.raises(ValueError, match="reset speed"):
        t.reset(0, 0, 0, speed=-1.0)
    with pytest.raises(ValueError, match="reset x"):
        t.reset(float("nan"), 0, 0)
    assert t.state == VehicleState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # untouched by the failures


def test_params_validation_direct():
    with pytest.raises(ValueError, match=r"vehicle\.wheelbase_m must be > 0, got 0\.0"):
        make_params(wheelbase_m=0.0)
    with pytest.raises(ValueError, match="max_steer_rad"):
        make_params(max_steer_rad=math.pi / 2)
    with pytest.raises(ValueError, match="min_speed_mps"):
        make_params(min_speed_mps=5.0, max_speed_mps=2.0)
    with pytest.raises(ValueError, match=r"body\.rear_overhang_m must be < body\.length_m"):
        Footprint(2.0, 1.0, 2.5)


def test_measurement_keeps_what_the_fast_per_step_reading_relies_on():
    """Tractor.measure fills a Measurement's ``__dict__`` directly instead of calling the frozen
    dataclass's ``__init__`` (vehicle._measurement), which is the same instance only while the
    dataclass has no ``__post_init__``, no ``__slots__``, no defaults and exactly the fields the
    fast path fills, in order: a change to Measurement that breaks this fails here."""
    assert dataclasses.is_dataclass(Measurement)
    assert Measurement.__dataclass_params__.frozen and Measurement.__dataclass_params__.init
    assert not hasattr(Measurement, "__post_init__")
    assert "__slots__" not in vars(Measurement)
    fields = dataclasses.fields(Measurement)
    assert all(f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
               and f.init for f in fields)
    params = load_vehicle("df2204")[0]
    tr = Tractor(params, Realism(gnss_sigma_m=0.02, heading_sigma_rad=0.01))
    tr.reset(1.0, 2.0, 0.3, 1.5, np.random.default_rng(0))
    tr.step_n(0.1, 1.5, 10)
    m = tr.measure()
    assert list(vars(m)) == [f.name for f in fields]
    assert m == Measurement(*vars(m).values())

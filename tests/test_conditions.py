"""Field conditions (tractor_gym.conditions): a pure, independent draw per (split, index)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tractor_gym import generator
from tractor_gym.conditions import (
    CONDITIONS_TAG,
    DISTRIBUTIONS,
    LEVELS,
    FieldConditions,
    conditions_seed,
    draw_conditions,
)
from tractor_gym.vehicle import Realism, Tractor, load_vehicle, realism_from

FIELDS = [f.name for f in dataclasses.fields(FieldConditions)]


def test_every_field_has_a_documented_distribution_and_levels():
    assert list(DISTRIBUTIONS) == FIELDS
    assert list(LEVELS) == FIELDS
    for name, dist in DISTRIBUTIONS.items():
        assert dist.source.startswith("assumption:") or "paper" in dist.source, name
        assert len(dist.source) > 40, name


def test_deterministic_per_split_and_index():
    a = draw_conditions("val", 7)
    b = draw_conditions("val", 7)
    assert a == b
    assert draw_conditions("val", 8) != a
    assert draw_conditions("test", 7) != a
    assert draw_conditions("train", 7) != a


def test_independent_of_global_state_and_other_streams():
    ref = draw_conditions("test", 3)
    np.random.seed(123)  # noqa: NPY002 - the legacy global state must not matter
    np.random.random(1000)  # noqa: NPY002
    # consuming the geometry and noise streams of the same scenario changes nothing
    generator.generate("test", 3)
    np.random.default_rng(generator.noise_seed("test", 3)).random(100)
    assert draw_conditions("test", 3) == ref
    # its own stream: not the noise seed, and the tag is part of the entropy
    ss = conditions_seed("test", 3)
    assert list(ss.entropy) == [generator.SPLIT_CODE["test"], 3, CONDITIONS_TAG]
    assert int(ss.generate_state(1, dtype=np.uint64)[0]) != generator.noise_seed("test", 3)


def test_spread_covers_the_ranges_over_a_split():
    draws = [draw_conditions("test", i) for i in range(200)]
    for name, dist in DISTRIBUTIONS.items():
        vals = np.array([getattr(c, name) for c in draws])
        mags = np.abs(vals) if dist.signed else vals
        assert mags.min() >= dist.low and mags.max() <= dist.high, name
        width = dist.high - dist.low
        # 200 uniform draws: the extremes lie within 5 % of the ends (fails with p < 1e-4)
        assert mags.min() < dist.low + 0.05 * width, name
        assert mags.max() > dist.high - 0.05 * width, name
        if dist.signed:
            frac_pos = float(np.mean(vals > 0))
            assert 0.35 < frac_pos < 0.65, name
    # the conditions are not correlated with each other (independent uniform draws)
    m = np.array([[abs(getattr(c, n)) for n in FIELDS] for c in draws])
    corr = np.corrcoef(m.T)
    off = corr[~np.eye(len(FIELDS), dtype=bool)]
    assert np.max(np.abs(off)) < 0.3
    # every level of every condition occurs
    seen = {n: {c.levels()[n] for c in draws} for n in FIELDS}
    for name, bins in LEVELS.items():
        assert seen[name] == {label for label, _ in bins}, name


@given(st.integers(0, 99))
def test_values_within_their_distribution(index):
    c = draw_conditions("val", index)
    for name, dist in DISTRIBUTIONS.items():
        v = abs(getattr(c, name)) if dist.signed else getattr(c, name)
        assert dist.low <= v <= dist.high


def test_realism_overrides_are_the_vehicle_representation():
    params, presets = load_vehicle("df2204")
    c = draw_conditions("val", 11)
    over = c.realism_overrides(0.01)
    assert set(over) <= {f.name for f in dataclasses.fields(Realism)}
    assert "nominal_speed_mps" not in over
    # dead time rounded to a whole number of physics steps; the rest exact
    steps = over["dead_time_s"] / 0.01
    assert abs(steps - round(steps)) < 1e-9
    assert abs(over["dead_time_s"] - c.dead_time_s) <= 0.005 + 1e-12
    assert over["slip_bias_rad"] == c.slip_bias_rad
    # what the env's realism config accepts, equal to FieldConditions.realism over the preset
    via_env = realism_from({"base": "realistic", **over}, presets)
    direct = c.realism(presets["realistic"], 0.01)
    assert via_env == direct
    assert direct.steer_tau_s == c.steer_tau_s
    assert direct.gnss_tau_s == c.gnss_tau_s
    # untouched fields stay the preset's
    assert direct.heading_sigma_rad == presets["realistic"].heading_sigma_rad
    assert direct.antenna_offset_m == presets["realistic"].antenna_offset_m
    Tractor(params, direct, 0.01)  # a valid vehicle realism


def test_levels_bin_at_the_documented_boundaries():
    base = draw_conditions("val", 0)
    assert dataclasses.replace(base, dead_time_s=0.15).levels()["dead_time_s"] == "short"
    assert dataclasses.replace(base, dead_time_s=0.25).levels()["dead_time_s"] == "medium"
    assert dataclasses.replace(base, dead_time_s=0.35).levels()["dead_time_s"] == "long"
    lo = dataclasses.replace(base, slip_bias_rad=math.radians(-2.5)).levels()
    assert lo["slip_bias_rad"] == "high"  # by magnitude
    assert dataclasses.replace(base, nominal_speed_mps=0.7).levels()["nominal_speed_mps"] == "slow"
    assert dataclasses.replace(base, gnss_sigma_m=0.019).levels()["gnss_sigma_m"] == "poor"


def test_round_trip_and_validation():
    c = draw_conditions("test", 5)
    assert FieldConditions.from_mapping(c.to_dict()) == c
    bad = c.to_dict()
    bad["dead_time"] = bad.pop("dead_time_s")
    with pytest.raises(ValueError, match="did you mean 'dead_time_s'"):
        FieldConditions.from_mapping(bad)
    with pytest.raises(ValueError, match="steer_tau_s"):
        dataclasses.replace(c, steer_tau_s=-0.1)
    with pytest.raises(ValueError, match="nominal_speed_mps"):
        dataclasses.replace(c, nominal_speed_mps=0.0)
    with pytest.raises(ValueError, match="index"):
        draw_conditions("val", 100)
    with pytest.raises(ValueError, match="split"):
        draw_conditions("vall", 1)
    with pytest.raises(ValueError, match="physics_dt_s"):
        c.realism_overrides(0.0)

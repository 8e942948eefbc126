"""Leaderboard statistics (baselines.evaluation.stats) against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

from baselines.evaluation import stats


def test_wilson_k3_n10_matches_closed_form():
    k, n, z = 3, 10, 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo, hi = stats.wilson_interval(k, n)
    assert lo == pytest.approx(centre - half, abs=1e-12)
    assert hi == pytest.approx(centre + half, abs=1e-12)
    assert (round(lo, 4), round(hi, 4)) == (0.1078, 0.6032)  # published value for 3/10


def test_wilson_edges():
    lo, hi = stats.wilson_interval(0, 200)
    assert lo == 0.0 and hi == pytest.approx(0.01884, abs=1e-4)  # "rule of three" ~ 3/n
    lo, hi = stats.wilson_interval(200, 200)
    assert hi == 1.0 and lo == pytest.approx(1 - 0.01884, abs=1e-4)
    assert all(math.isnan(v) for v in stats.wilson_interval(0, 0))
    with pytest.raises(ValueError, match="0 <= k <= n"):
        stats.wilson_interval(5, 3)


def test_iqm_known_arrays():
    assert stats.iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert stats.iqm([1, 2, 3, 4, 100]) == pytest.approx(3.0)  # one trimmed each side
    assert stats.iqm([7.0]) == 7.0
    assert stats.iqm([1.0, np.nan, 3.0]) == pytest.approx(2.0)  # NaN dropped
    assert math.isnan(stats.iqm([np.nan]))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=60))
def test_iqm_equals_scipy_trim_mean(xs):
    assert stats.iqm(xs) == pytest.approx(float(sps.trim_mean(xs, 0.25)), rel=1e-9, abs=1e-9)


def test_bootstrap_reproducible_and_contains_mean():
    rng = np.random.default_rng(1)
    x = rng.normal(10.0, 2.0, 80)
    strata = ["a"] * 30 + ["b"] * 50
    ci1 = stats.bootstrap_ci(x, "mean", strata, resamples=500, seed=3)
    ci2 = stats.bootstrap_ci(x, "mean", strata, resamples=500, seed=3)
    assert ci1 == ci2
    assert ci1[0] < x.mean() < ci1[1]
    ci_iqm = stats.bootstrap_ci(x, "iqm", None, resamples=500, seed=3)
    assert ci_iqm[0] < stats.iqm(x) < ci_iqm[1]
    # ~ 2 standard errors either side
    se = x.std(ddof=1) / math.sqrt(x.size)
    assert (ci1[1] - ci1[0]) == pytest.approx(2 * 1.96 * se, rel=0.25)


def test_stratified_indices_keep_stratum_sizes():
    rng = np.random.default_rng(0)
    labels = ["easy"] * 3 + ["hard"] * 5
    idx = stats.stratified_indices(labels, 8, 50, rng)
    lab = np.array(labels)[idx]
    assert ((lab == "easy").sum(axis=1) == 3).all()
    assert ((lab == "hard").sum(axis=1) == 5).all()


def test_paired_diff():
    rng = np.random.default_rng(2)
    b = rng.normal(5.0, 3.0, 60)
    res = stats.paired_bootstrap_diff(b + 1.0, b, "mean", resamples=300, seed=0)
    assert res["diff"] == pytest.approx(1.0)
    assert res["ci95"] == pytest.approx([1.0, 1.0])  # a constant shift has no spread
    noise = rng.normal(0.0, 0.1, 60)
    res = stats.paired_bootstrap_diff(b + noise, b, "mean", resamples=300, seed=0)
    assert res["diff"] == pytest.approx(noise.mean())
    assert res["ci95"][0] < noise.mean() < res["ci95"][1]
    same = stats.paired_bootstrap_diff(b, b, "iqm", resamples=100)
    assert same["diff"] == 0.0 and same["ci95"] == [0.0, 0.0]
    with pytest.raises(ValueError, match="same episodes"):
        stats.paired_bootstrap_diff(b, b[:-1])


def test_probability_of_improvement():
    a = np.array([1.0, 2.0, 3.0, 4.0])
    assert stats.probability_of_improvement(a, a + 1)["value"] == 1.0
    assert stats.probability_of_improvement(a + 1, a)["value"] == 0.0
    assert stats.probability_of_improvement(a, a)["value"] == 0.5
    b = np.array([2.0, 1.0, 3.0, 5.0])  # better, worse, equal, better
    assert stats.probability_of_improvement(a, b)["value"] == pytest.approx((1 + 0 + 0.5 + 1) / 4)


def test_members_are_pooled():
    x = np.array([[1.0, 3.0], [5.0, 7.0]])  # 2 scenarios x 2 seeds
    lo, hi = stats.bootstrap_ci(x, "mean", resamples=200, seed=0)
    assert lo <= 4.0 <= hi
    res = stats.paired_bootstrap_diff(x, np.array([1.0, 5.0]), "mean", resamples=100)
    assert res["diff"] == pytest.approx(1.0)


def test_performance_profile():
    v = np.array([1.0, 2.0, 3.0, np.nan])
    prof = stats.performance_profile(v, [0.5, 1.5, 3.5])
    assert prof.tolist() == [0.0, 0.25, 0.75]  # the NaN episode never counts as below

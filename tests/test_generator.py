"""Tests of tractor_gym.generator: purity, split bookkeeping, disjointness, content, strata."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from tractor_gym import generator as gen
from tractor_gym.scenario import Scenario, scenario_from_mapping
from tractor_gym.vehicle import load_vehicle

DF, _ = load_vehicle("df2204")
MP, _ = load_vehicle("mobile-platform")


@pytest.fixture(scope="module")
def val() -> list[Scenario]:
    return list(gen.iter_split("val"))


@pytest.fixture(scope="module")
def test_split() -> list[Scenario]:
    return list(gen.iter_split("test"))


def _geometry(s: Scenario) -> str:
    d = s.to_dict()
    d.pop("name")
    d.pop("metadata")
    return json.dumps(d, sort_keys=True)


def _frame(s: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    a, b = s.track.start, s.track.end
    t = (b - a) / np.linalg.norm(b - a)
    return a, t, np.array([-t[1], t[0]]), float(np.linalg.norm(b - a))


def _ofc(s: Scenario, params) -> list[tuple[float, float, float, float]]:
    """(s along track, lateral offset d, enclosing radius r, OFC outer radius R) per obstacle."""
    a, t, n, _ = _frame(s)
    half = max(s.work_width, params.body.width_m) / 2
    out = []
    for o in s.obstacles:
        c = o.enclosing_circle
        rel = np.asarray(c.center) - a
        out.append((float(rel @ t), float(rel @ n), c.radius, c.radius + half + s.safety_margin))
    return out


# --------------------------------------------------------------------------------------------------
def test_splits_and_sizes() -> None:
    assert dict(gen.SPLITS) == {"train": None, "val": 100, "test": 200}
    assert gen.split_size("train") is None
    assert gen.split_size("val") == 100
    assert gen.split_size("test") == 200
    assert len(set(gen.SPLIT_CODE.values())) == 3


def test_generate_is_pure() -> None:
    for split, i in [("train", 0), ("train", 12345), ("val", 7), ("test", 199)]:
        a, b = gen.generate(split, i), gen.generate(split, i)
        assert a == b
        assert a.to_dict() == b.to_dict()
    assert _geometry(gen.generate("val", 3)) != _geometry(gen.generate("val", 3, attempt=1))
    s = gen.generate("test", 17)
    assert s.metadata["scenario_id"] == "test/17"
    assert s.name == "test-17"
    assert gen.generate("test", 17, attempt=2).metadata["scenario_id"] == "test/17"


def test_errors() -> None:
    with pytest.raises(ValueError, match=r"'val'.*0\.\.99"):
        gen.generate("val", 100)
    with pytest.raises(ValueError, match=r"200.*'test'.*0\.\.199"):
        gen.generate("test", 200)
    with pytest.raises(ValueError, match="must be >= 0, got -1"):
        gen.generate("train", -1)
    with pytest.raises(ValueError, match="did you mean 'test'"):
        gen.generate("tset", 0)
    with pytest.raises(ValueError, match="did you mean 'val'"):
        gen.split_size("vall")
    with pytest.raises(ValueError, match="integer"):
        gen.generate("val", 1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="attempt"):
        gen.generate("val", 1, attempt=-1)
    with pytest.raises(ValueError, match="unknown preset"):
        gen.generate("val", 1, vehicle="df2205")
    with pytest.raises(ValueError, match="unbounded"):
        gen.split_hash("train")
    with pytest.raises(ValueError, match=r"'val'.*0\.\.99"):
        gen.noise_seed("val", 100)


def test_noise_seed() -> None:
    a = gen.noise_seed("test", 5)
    assert a == gen.noise_seed("test", 5)
    assert isinstance(a, int)
    seeds = {gen.noise_seed(sp, i) for sp in ("train", "val", "test") for i in range(100)}
    assert len(seeds) == 300
    # separate from the geometry stream
    geom = np.random.SeedSequence([gen.SPLIT_CODE["test"], 5, 0, gen.GEOM_TAG])
    assert a != int(geom.generate_state(1, dtype=np.uint64)[0])
    np.random.default_rng(a)  # usable as a seed


def test_splits_disjoint(val, test_split) -> None:
    train = {_geometry(gen.generate("train", i)) for i in range(500)}
    v = {_geometry(s) for s in val}
    t = {_geometry(s) for s in test_split}
    assert len(train) == 500 and len(v) == 100 and len(t) == 200
    assert not (train & v) and not (train & t) and not (v & t)


@pytest.mark.parametrize("which", ["val", "test"])
def test_content_valid_and_conflicting(which, val, test_split) -> None:
    scenarios = val if which == "val" else test_split
    for s in scenarios:
        assert scenario_from_mapping(s.to_dict()) == s  # round trip re-validates
        a, t, n, length = _frame(s)
        assert 40.0 - 1e-6 <= length <= 120.0 + 1e-6
        assert np.linalg.norm(a) <= 5 * math.sqrt(2) + 1e-6
        assert s.work_width == 3.0 and s.speed == 1.0 and s.safety_margin == 0.5
        md = s.metadata
        assert 1 <= len(s.obstacles) == md["n_obstacles"] <= 3
        ofc = _ofc(s, DF)
        conflicting = [abs(d) < R for (_, d, _, R) in ofc]
        assert conflicting[md["primary_obstacle"]], s.name
        assert sum(conflicting) == md["n_conflicting"] >= 1
        for sp, _d, r, _R in ofc:
            assert 20.0 - 1e-6 <= sp <= length - 20.0 + 1e-6
            assert r <= 3.5 + 1e-6
        for (s1, _, _, R1), (s2, _, _, R2) in itertools.combinations(ofc, 2):
            assert abs(s1 - s2) >= R1 + R2 - 1e-5  # OFCs separated along the track
        if s.boundary is not None:
            rel = (s.boundary - a) @ np.column_stack([t, n])
            left, right = rel[:, 1].max(), -rel[:, 1].min()
            assert rel[:, 0].min() < -2.5 and rel[:, 0].max() > length + 4.817
            for _, d, r, _ in ofc:  # obstacles inside the field
                assert d + r < left and -d + r < right


def test_boundary_placement_blocks_one_side(test_split) -> None:
    """One side is too narrow for the detour (it would pass on a circle of radius
    max(R_ofc, R_min)); the other leaves room for the detour, its corridor and the footprint."""
    from tractor_gym.vehicle import load_vehicle

    params, _ = load_vehicle("df2204")
    r_min = params.min_turning_radius_m
    half = 1.5
    reach = float(np.max(np.hypot(*np.vstack(
        [params.body.polygon(), params.implement.polygon(3.0)]).T)))
    n_boundary = 0
    for s in test_split:
        if s.metadata["placement"] != "boundary":
            continue
        n_boundary += 1
        a, t, n, _ = _frame(s)
        rel = (s.boundary - a) @ np.column_stack([t, n])
        extent = {1.0: rel[:, 1].max(), -1.0: -rel[:, 1].min()}
        _, d, _, R = _ofc(s, DF)[s.metadata["primary_obstacle"]]
        blocked = [sgn for sgn in (1.0, -1.0) if extent[sgn] < sgn * d + max(R, r_min) + half]
        assert len(blocked) == 1, s.name  # exactly one side is too narrow for the detour
        open_side = -blocked[0]
        for _, di, _, Ri in _ofc(s, DF):
            need = open_side * di + max(Ri, r_min) + 1.5 + reach
            assert extent[open_side] >= need + 1.0 - 1e-6
        # the nose swing of the open-side detour clears the blocked side (> 3 m for the DF2204)
        assert extent[blocked[0]] >= 3.0
    assert n_boundary >= 20


def test_strata(test_split, val) -> None:
    allowed = {"n_obstacles": {"1", "2", "3"}, "placement": set(gen.PLACEMENTS),
               "size": set(gen.SIZES), "shape": set(gen.SHAPES),
               "difficulty": set(gen.DIFFICULTIES)}
    seen: dict[str, set[str]] = {k: set() for k in allowed}
    for s in test_split:
        st = gen.strata(s)
        assert set(st) == set(gen.STRATA_KEYS)
        for k, v in st.items():
            assert isinstance(v, str) and v in allowed[k]
            seen[k].add(v)
        # the size stratum matches the primary obstacle's enclosing radius
        r = s.obstacles[s.metadata["primary_obstacle"]].enclosing_circle.radius
        lo, hi = gen._SIZE_RANGES_M[st["size"]]
        assert lo - 1e-5 <= r <= hi + 1e-5
        assert s.obstacles[s.metadata["primary_obstacle"]].kind == st["shape"]
    assert seen == allowed  # every stratum value occurs in the test split
    plain = s.to_dict()
    plain.pop("metadata")
    with pytest.raises(ValueError, match="no strata"):
        gen.strata(scenario_from_mapping(plain))
    assert any(o.kind == "polygon" and not _convex(o.vertices)
               for s in val for o in s.obstacles)


def _convex(v: np.ndarray) -> bool:
    e = np.roll(v, -1, axis=0) - v
    cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    return bool(np.all(cross >= -1e-12))


def test_split_hash() -> None:
    h_val = gen.split_hash("val")
    assert h_val == gen.split_hash("val")
    assert len(h_val) == 64
    assert h_val != gen.split_hash("test")
    h1 = gen.split_hash("val", extra={"a": 1, "b": [1.5, 2]})
    assert h1 != h_val
    assert h1 == gen.split_hash("val", extra={"b": [1.5, 2], "a": np.int64(1)})
    with pytest.raises(ValueError, match="non-finite"):
        gen.split_hash("val", extra={"a": float("nan")})


def test_mobile_platform_scaling() -> None:
    k = MP.wheelbase_m / 3.042
    r_df, r_mp = [], []
    for i in range(60):
        s = gen.generate("val", i, vehicle="mobile-platform")
        assert s.vehicle == "mobile-platform"
        assert s.work_width == MP.implement.width_m == 0.8
        assert s.speed == MP.nominal_speed_mps == 0.8
        assert s.safety_margin == 0.2
        _, _, _, length = _frame(s)
        assert 40 * k - 1e-6 <= length <= 120 * k + 1e-6
        ofc = _ofc(s, MP)
        assert abs(ofc[s.metadata["primary_obstacle"]][1]) < ofc[s.metadata["primary_obstacle"]][3]
        for sp, _, r, _ in ofc:
            assert r <= 3.5 * k + 1e-6
            assert 20 * k - 1e-6 <= sp <= length - 20 * k + 1e-6
        r_mp.append(max(o.enclosing_circle.radius for o in s.obstacles))
        r_df.append(max(o.enclosing_circle.radius
                        for o in gen.generate("val", i).obstacles))
    # same stream, same draws: obstacle sizes scale by k exactly (up to the 1e-6 m rounding)
    assert np.allclose(np.array(r_mp), k * np.array(r_df), atol=1e-5)


def test_iter_split_train_is_endless() -> None:
    first = list(itertools.islice(gen.iter_split("train"), 3))
    assert [s.metadata["index"] for s in first] == [0, 1, 2]

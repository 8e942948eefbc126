"""Held-out scenario splits: procedurally generated obstacle-avoidance jobs (floor 3).

Imports only :mod:`tractor_gym.geometry`, :mod:`tractor_gym.vehicle` and :mod:`tractor_gym.scenario`.

Splits
------
``SPLITS = {"train": None, "val": 100, "test": 200}``: ``train`` is unbounded, ``val`` and ``test``
are fixed, numbered sets. :func:`generate` is a *pure* function of ``(split, index, vehicle,
attempt)``: the geometry is drawn from::

    np.random.default_rng(np.random.SeedSequence([SPLIT_CODE[split], index, attempt, GEOM_TAG]))

Why no train index can produce a val or test scenario: a ``SeedSequence`` hashes its whole
entropy word list into the generator's 128-bit state, so different word lists (the first word
differs between splits) give statistically independent streams; two scenarios of different
splits coincide only if two continuous-valued draws coincide (probability zero in practice).
Every scenario also records ``metadata["scenario_id"] = "test/17"`` (and ``name = "test-17"``),
and the test-suite checks that no geometry of the first 500 train scenarios equals any val or
test geometry. The sensor/slip noise of an episode comes from a *separate* stream,
:func:`noise_seed` (tag ``NOISE_TAG``, no ``attempt``), so that every agent meets the same noise on
a given scenario even if the environment had to redraw its geometry.

All generated coordinates are rounded to 1e-6 m, so that :func:`split_hash` does not depend on
last-ulp differences of ``sin``/``cos`` between platforms.

Content (lengths for the DF2204; see *Scaling*)
-----------------------------------------------
- Track: straight, length uniform in [40, 120] m, heading uniform in [0, 2 pi), start within
  +-5 m of the origin; ``speed`` = the vehicle's nominal speed (DF2204 1.0 m/s, platform 0.8 m/s);
  ``work_width`` = the implement's default width (DF2204 3.0 m, platform 0.8 m; a wider
  implement would make the DF2204's detours with R_min ~ 5 m much longer, and the implement
  polygon is the work width); ``worked_side`` uniform in {left, right}.
- Obstacles: 1-3. The *primary* obstacle always conflicts: its OFC outer radius
  ``R_ofc = r_enc + max(work_width, body width)/2 + safety_margin`` exceeds the distance of its
  enclosing circle's centre from the track line (so the outer OFC layer cuts the track itself,
  and a fortiori the swept strip). Further obstacles get a lateral offset uniform in
  ``[-(R_ofc + w), R_ofc + w]`` and so may or may not conflict (``metadata["n_conflicting"]``).
  An obstacle's arc-length position ``s`` keeps ``s_room = max(20 m, R_ofc + approach(D) + 2 m)``
  from both ends, where ``D = R_ofc + |d|`` is the lateral shift of the far-side detour and
  ``approach(D) = sqrt(4 R_min D - D^2)`` (two tangent arcs of radius R_min; ``2 R_min + (D - 2
  R_min)`` when D > 2 R_min) is the length an S-curve needs to shift by D. The OFC outer circles
  of any two obstacles are separated along the track (``|s_i - s_j| >= R_ofc_i + R_ofc_j``), and
  enclosing circles never overlap.
- Field boundary: a rectangle aligned with the track, present in every "boundary" scenario and
  in 40 % of the others (then with generous margins: every detour - on a circle of radius
  max(R_ofc, R_min), with its corridor and the footprint's reach - has at least 1 m to spare).
  In "boundary" scenarios the blocked side still clears the nose swing of the open-side detour
  (generator version 2: version 1 made 24 % of val scenarios infeasible, all of them here).

Strata (in ``scenario.metadata``, and as strings via :func:`strata`)
--------------------------------------------------------------------
``placement``, ``size`` and ``shape`` describe the primary obstacle; ``d`` is its enclosing
centre's signed lateral offset from the track, ``w`` the work width, ``r`` the enclosing radius.

- ``n_obstacles``: 1, 2 or 3 (probabilities 0.4 / 0.35 / 0.25).
- ``placement``: ``centre`` (|d| <= 0.1 w), ``offset`` (0.1 w < |d| <= 0.5 w: centre inside the
  working track), ``edge`` (0.5 w < |d| <= 0.5 w + r: the obstacle straddles the track's edge),
  ``boundary`` (|d| <= 0.5 w, and the field boundary on one side - the side the obstacle leans to
  - lies closer than that side's detour needs, but leaves the other side open: the planner must
  pick the open side).
- ``size`` (enclosing radius r): ``pole`` [0.1, 0.3] m, ``small`` (0.3, 1], ``medium`` (1, 2],
  ``large`` (2, 3.5] (a tree).
- ``shape``: ``circle`` or ``polygon`` (a rectangular bale stack, the convex hull of random
  points, or a random star-shaped, generally non-convex, polygon; all validated simple).
- ``difficulty``: from the integer ``difficulty_score`` = size points (pole/small 0, medium 1,
  large 2) + (n_obstacles - 1) + obstacle proximity (smallest longitudinal gap between two OFC
  outer circles < 2 R_min: 2, < 4 R_min: 1) + boundary proximity ("boundary" placement: 2; a
  boundary whose spare lateral room is < 3 m: 1). Score <= 1: ``easy``; 2-4: ``medium``;
  >= 5: ``hard`` (about 29 / 44 / 27 % of scenarios).

Scaling for other vehicles
--------------------------
All lengths (track length, start jitter, obstacle sizes, the 20 m end room, margins) are
multiplied by ``k = wheelbase / 3.042`` (the DF2204's wheelbase), which is 0.296 for the mobile
platform (tracks 11.8-35.5 m, poles <= 0.089 m, large obstacles <= 1.04 m). The work width is the
vehicle's implement width (platform 0.8 m, i.e. ~0.27 of 3.0 m, close to k), the detour room uses
the vehicle's own R_min, the speed its nominal speed, and ``safety_margin = max(0.5 k, 0.2)`` m
(0.5 m for the DF2204, 0.2 m for the platform: 0.148 m seemed too thin for 1 cm RTK plus slip).
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
from collections.abc import Iterator, Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from tractor_gym.geometry import min_enclosing_circle, polygon_is_simple
from tractor_gym.scenario import Scenario, scenario_from_mapping
from tractor_gym.utils import did_you_mean, to_plain
from tractor_gym.vehicle import VehicleParams, load_vehicle

__all__ = [
    "DIFFICULTIES",
    "GENERATOR_VERSION",
    "PLACEMENTS",
    "SHAPES",
    "SIZES",
    "SPLITS",
    "SPLIT_CODE",
    "STRATA_KEYS",
    "check_index",
    "generate",
    "iter_split",
    "noise_seed",
    "split_hash",
    "split_size",
    "strata",
]

GENERATOR_VERSION = "2"
SPLITS: Mapping[str, int | None] = MappingProxyType({"train": None, "val": 100, "test": 200})
# Distinct first entropy words per split (ASCII of the name): independent SeedSequence streams.
SPLIT_CODE: Mapping[str, int] = MappingProxyType(
    {"train": 0x747261696E, "val": 0x76616C, "test": 0x74657374}
)
GEOM_TAG = 0x47454F4D  # "GEOM"
NOISE_TAG = 0x4E4F495345  # "NOISE"

PLACEMENTS = ("centre", "offset", "edge", "boundary")
SIZES = ("pole", "small", "medium", "large")
SHAPES = ("circle", "polygon")
DIFFICULTIES = ("easy", "medium", "hard")
STRATA_KEYS = ("n_obstacles", "placement", "size", "shape", "difficulty")

_REF_WHEELBASE_M = 3.042  # DF2204: lengths are defined for it and scaled by wheelbase ratio
_N_PROBS = (0.4, 0.35, 0.25)
_PLACEMENT_PROBS = (0.3, 0.25, 0.2, 0.25)
_SIZE_PROBS = (0.2, 0.3, 0.3, 0.2)
_SIZE_RANGES_M = {"pole": (0.1, 0.3), "small": (0.3, 1.0), "medium": (1.0, 2.0),
                  "large": (2.0, 3.5)}
_SIZE_POINTS = {"pole": 0, "small": 0, "medium": 1, "large": 2}
_BOUNDARY_FRACTION = 0.4  # boundary present in this fraction of non-"boundary" scenarios
_ROUND = 6  # decimals (1e-6 m) of every generated coordinate


# --------------------------------------------------------------------------------------------------
# split bookkeeping
# --------------------------------------------------------------------------------------------------
def _check_split(split: Any) -> str:
    if not isinstance(split, str) or split not in SPLITS:
        hint = did_you_mean(split, SPLITS, cutoff=0.0)
        raise ValueError(f"split must be one of {list(SPLITS)}, got {split!r}{hint}")
    return split


def split_size(split: str) -> int | None:
    """Number of scenarios of a split (None for the unbounded ``train`` split)."""
    return SPLITS[_check_split(split)]


def check_index(split: str, index: Any, name: str = "index") -> int:
    """``index`` as an int if it is a valid scenario index of ``split``; else a ValueError naming
    ``name`` (e.g. ``"seed"``) and the valid range."""
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {index!r}")
    index = int(index)
    size = SPLITS[split]
    if index < 0:
        valid = "0 or more" if size is None else f"0..{size - 1}"
        raise ValueError(f"{name} must be >= 0, got {index} (split {split!r}: valid {valid})")
    if size is not None and index >= size:
        raise ValueError(f"{name} {index} is out of range for split {split!r}: valid range is "
                         f"0..{size - 1} ({size} scenarios)")
    return index


def noise_seed(split: str, index: int) -> int:
    """Seed (a 64-bit int) of the slip/sensor-noise stream of scenario ``(split, index)``.

    Independent of the geometry stream and of ``attempt``: every agent meets the same noise on a
    given scenario. Use as ``np.random.default_rng(noise_seed(split, index))``.
    """
    split = _check_split(split)
    index = check_index(split, index)
    ss = np.random.SeedSequence([SPLIT_CODE[split], index, NOISE_TAG])
    return int(ss.generate_state(1, dtype=np.uint64)[0])


@functools.lru_cache(maxsize=16)
def _vehicle(vehicle: str) -> VehicleParams:
    if not isinstance(vehicle, str):
        raise ValueError(f"vehicle must be a preset name (str), got {vehicle!r}")
    return _preset_params(vehicle)


@functools.lru_cache(maxsize=32)
def _preset_params(vehicle: str) -> VehicleParams:
    """A preset's VehicleParams (frozen), parsed once per process (errors are not cached)."""
    return load_vehicle(vehicle)[0]


# --------------------------------------------------------------------------------------------------
# shapes
# --------------------------------------------------------------------------------------------------
def _unit_polygon(rng: np.random.Generator, size: str) -> np.ndarray:
    """A simple polygon of arbitrary scale (CCW); scaled to the enclosing radius later."""
    kind = "rect" if size == "pole" else ("rect", "hull", "star")[int(rng.integers(3))]
    if kind == "rect":  # a bale stack (a square post for a pole)
        aspect = rng.uniform(1.0, 1.5) if size == "pole" else rng.uniform(1.5, 4.0)
        a, b = aspect, 1.0
        pts = np.array([[-a, -b], [a, -b], [a, b], [-a, b]], dtype=float)
    elif kind == "hull":  # a random convex polygon
        for _ in range(20):
            t = np.sort(rng.uniform(0.0, 2.0 * math.pi, int(rng.integers(5, 9))))
            pts = np.column_stack([np.cos(t), np.sin(t)]) * rng.uniform(0.6, 1.0, (len(t), 1))
            hull = _convex_hull(pts)
            if len(hull) >= 4:
                pts = hull
                break
    else:  # star-shaped about the origin: simple by construction, generally non-convex
        n = int(rng.integers(5, 10))
        t = (np.arange(n) + rng.uniform(-0.3, 0.3, n)) * (2.0 * math.pi / n)
        r = rng.uniform(0.45, 1.0, n)
        pts = np.column_stack([r * np.cos(t), r * np.sin(t)])
    phi = rng.uniform(0.0, 2.0 * math.pi)
    c, s = math.cos(phi), math.sin(phi)
    return pts @ np.array([[c, s], [-s, c]])


def _convex_hull(pts: np.ndarray) -> np.ndarray:
    """Andrew's monotone chain, CCW, without collinear points."""
    p = sorted(map(tuple, pts.tolist()))

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for q in p:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 1e-12:
            lower.pop()
        lower.append(q)
    upper: list = []
    for q in reversed(p):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 1e-12:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def _draw_size(rng: np.random.Generator, size: str, k: float) -> float:
    lo, hi = _SIZE_RANGES_M[size]
    return float(rng.uniform(lo, hi)) * k


def _obstacle_dict(rng: np.random.Generator, shape: str, size: str, r: float,
                   center: np.ndarray) -> dict:
    """Obstacle mapping whose minimum enclosing circle has radius ``r`` and centre ``center``."""
    if shape == "circle":
        return {"circle": {"center": _rpt(center), "radius": round(r, _ROUND)}}
    for _ in range(20):
        unit = _unit_polygon(rng, size)
        enc = min_enclosing_circle(unit)
        verts = (unit - np.asarray(enc.center)) * (r / enc.radius) + center
        verts = np.round(verts, _ROUND)
        if polygon_is_simple(verts):
            return {"polygon": verts.tolist()}
    raise RuntimeError("could not draw a simple polygon in 20 tries")  # pragma: no cover


def _rpt(p: np.ndarray) -> list[float]:
    return [round(float(p[0]), _ROUND), round(float(p[1]), _ROUND)]


def _approach_m(lateral_m: float, r_min: float) -> float:
    """Longitudinal length of an S-curve of two R_min arcs that shifts by ``lateral_m``."""
    d = max(lateral_m, 0.0)
    if d <= 2.0 * r_min:
        return math.sqrt(max(4.0 * r_min * d - d * d, 0.0))
    return 2.0 * r_min + (d - 2.0 * r_min)


# --------------------------------------------------------------------------------------------------
# the generator
# --------------------------------------------------------------------------------------------------
def generate(split: str, index: int, vehicle: str = "df2204", attempt: int = 0) -> Scenario:
    """Scenario ``index`` of ``split`` for ``vehicle`` (a preset name).

    A pure function of its arguments; ``attempt`` (>= 0) draws a fresh geometry for the same
    ``(split, index)`` (e.g. if a planner cannot solve it) while keeping the same noise stream.
    Raises ``ValueError`` for an unknown split (suggesting the nearest), a negative or
    out-of-range index (naming the valid range), a negative attempt or an unknown vehicle.
    """
    split = _check_split(split)
    index = check_index(split, index)
    if isinstance(attempt, bool) or not isinstance(attempt, (int, np.integer)) or attempt < 0:
        raise ValueError(f"attempt must be an integer >= 0, got {attempt!r}")
    attempt = int(attempt)
    params = _vehicle(vehicle)
    rng = np.random.default_rng(
        np.random.SeedSequence([SPLIT_CODE[split], index, attempt, GEOM_TAG]))
    data = _draw(rng, params, vehicle)
    data["name"] = f"{split}-{index}" + (f"-a{attempt}" if attempt else "")
    data["metadata"] = {"scenario_id": f"{split}/{index}", "split": split, "index": index,
                        "attempt": attempt, "generator_version": GENERATOR_VERSION,
                        **data["metadata"]}
    return scenario_from_mapping(data)


def _draw(rng: np.random.Generator, params: VehicleParams, vehicle: str) -> dict[str, Any]:
    k = params.wheelbase_m / _REF_WHEELBASE_M
    r_min = params.min_turning_radius_m
    w = float(params.implement.width_m)
    half = max(w, params.body.width_m) / 2.0  # half of the swept strip
    margin = max(0.5 * k, 0.2)

    n = int(rng.choice(3, p=_N_PROBS)) + 1
    placement = PLACEMENTS[int(rng.choice(4, p=_PLACEMENT_PROBS))]
    heading = float(rng.uniform(0.0, 2.0 * math.pi))
    start = rng.uniform(-5.0, 5.0, 2) * k
    worked_side = ("left", "right")[int(rng.integers(2))]

    # -- obstacles: (shape, size, r_enc, lateral offset d (left +)) ------------------------------
    sizes = [SIZES[int(rng.choice(4, p=_SIZE_PROBS))] for _ in range(n)]
    shapes = [SHAPES[int(rng.integers(2))] for _ in range(n)]
    radii = [_draw_size(rng, sz, k) for sz in sizes]
    ofc = [r + half + margin for r in radii]
    side = 1.0 if rng.integers(2) else -1.0  # side the primary leans to (and the blocked side)
    r0 = radii[0]
    if placement == "centre":
        d0 = rng.uniform(-0.1, 0.1) * w
    elif placement in ("offset", "boundary"):
        lo = 0.1 if placement == "offset" else 0.0
        d0 = side * rng.uniform(lo, 0.5) * w
    else:  # edge
        d0 = side * (0.5 * w + rng.uniform(0.0, 1.0) * r0)
    offsets = [float(d0)]

    blocked_b = None  # lateral distance of the blocking boundary (on `side`)
    if placement == "boundary":
        d_s = side * d0  # >= 0
        # The open-side detour swings the tractor's nose towards the blocked side when it turns
        # back onto the track (on the R_min arc tangent at I): keep the boundary beyond that swing.
        xf = float(np.max(params.body.polygon()[:, 0]))
        yw = half + 0.5 * k
        th = np.linspace(0.0, 0.5 * math.pi, 91)
        swing = float(np.max(xf * np.sin(th) + yw * np.cos(th) - r_min * (1.0 - np.cos(th))))
        lo = max(swing + 0.3 * k, d_s + r0 + 0.3 * k)
        # the detour on this side would need d_s + max(R_ofc, R_min) + half: block it
        hi = max(d_s + max(ofc[0], r_min) + half - 0.5 * k, lo)
        blocked_b = float(rng.uniform(lo, hi))
    for i in range(1, n):
        lim = ofc[i] + w
        d = float(rng.uniform(-lim, lim))
        if blocked_b is not None:  # keep inside the field and off the open side's detour
            d_s = min(side * d, blocked_b - radii[i] - 0.3 * k)
            d_s = max(d_s, -(ofc[i] - 0.1 * k))
            d = side * d_s
        offsets.append(d)

    # -- longitudinal positions ---------------------------------------------------------------
    room = [max(20.0 * k, ofc[i] + _approach_m(ofc[i] + abs(offsets[i]), r_min) + 2.0 * k)
            for i in range(n)]
    order = [int(i) for i in rng.permutation(n)]
    base = room[order[0]] + room[order[-1]] + sum(
        ofc[a] + ofc[b] for a, b in itertools.pairwise(order))
    length = float(rng.uniform(max(40.0 * k, base), max(120.0 * k, base)))
    slack = length - base
    gaps = rng.dirichlet(np.ones(n + 1)) * slack
    s_pos = [0.0] * n
    s = room[order[0]] + gaps[0]
    for j, i in enumerate(order):
        if j > 0:
            s += ofc[order[j - 1]] + ofc[i] + gaps[j]
        s_pos[i] = float(s)

    # -- world coordinates ----------------------------------------------------------------------
    t = np.array([math.cos(heading), math.sin(heading)])
    nrm = np.array([-t[1], t[0]])  # left normal
    end = start + length * t
    by_s = sorted(range(n), key=lambda i: s_pos[i])  # obstacles listed along the track
    obstacles = [_obstacle_dict(rng, shapes[i], sizes[i], radii[i],
                                start + s_pos[i] * t + offsets[i] * nrm) for i in by_s]
    primary = by_s.index(0)

    # -- field boundary -------------------------------------------------------------------------
    boundary = None
    spare_min = math.inf
    if blocked_b is not None or rng.uniform() < _BOUNDARY_FRACTION:
        extent = {}
        # Room a detour on side `sgn` needs: the planner passes on a circle of radius
        # max(R_ofc, R_min) (concentric rounding), its corridor adds 0.5 m and retries that
        # inflate an OFC up to ~1 m more (scaled), and while
        # turning the footprint's far corners reach up to `reach` from the rear axle.
        reach = float(np.max(np.hypot(*np.vstack(
            [params.body.polygon(), params.implement.polygon(w)]).T)))
        for sgn in (1.0, -1.0):
            need = max([half] + [max(ofc[i], r_min) + 1.5 * k + sgn * offsets[i] + reach
                                 for i in range(n)])
            extent[sgn] = need + float(rng.uniform(1.0, 8.0)) * k
            spare_min = min(spare_min, extent[sgn] - need)
        if blocked_b is not None:
            extent[side] = blocked_b
        back = float(rng.uniform(6.0, 12.0)) * k
        front = float(rng.uniform(8.0, 15.0)) * k
        corners = [(-back, -extent[-1.0]), (length + front, -extent[-1.0]),
                   (length + front, extent[1.0]), (-back, extent[1.0])]
        boundary = [_rpt(start + u * t + v * nrm) for u, v in corners]

    # -- strata -------------------------------------------------------------------------------
    n_conflicting = sum(abs(offsets[i]) < ofc[i] for i in range(n))
    prox = 0
    if n > 1:
        gap = min(abs(s_pos[a] - s_pos[b]) - ofc[a] - ofc[b]
                  for a, b in itertools.combinations(range(n), 2))
        prox = 2 if gap < 2.0 * r_min else (1 if gap < 4.0 * r_min else 0)
    if blocked_b is not None:
        bprox, field_kind = 2, "blocking"
    elif boundary is not None:
        near = spare_min < 3.0 * k
        bprox, field_kind = int(near), ("near" if near else "far")
    else:
        bprox, field_kind = 0, "none"
    score = _SIZE_POINTS[sizes[0]] + (n - 1) + prox + bprox
    difficulty = "easy" if score <= 1 else ("medium" if score <= 4 else "hard")

    data: dict[str, Any] = {
        "track": {"start": _rpt(start), "end": _rpt(end)},
        "obstacles": obstacles,
        "work_width": w,
        "worked_side": worked_side,
        "safety_margin": round(margin, _ROUND),
        "vehicle": vehicle,
        "speed": float(params.nominal_speed_mps),
        "metadata": {
            "vehicle": vehicle,
            "n_obstacles": n,
            "placement": placement,
            "size": sizes[0],
            "shape": shapes[0],
            "difficulty": difficulty,
            "difficulty_score": int(score),
            "n_conflicting": int(n_conflicting),
            "primary_obstacle": int(primary),
            "field": field_kind,
        },
    }
    if boundary is not None:
        data["boundary"] = boundary
    return data


def strata(scenario: Scenario) -> dict[str, str]:
    """The strata of a generated scenario as strings: ``n_obstacles``, ``placement``, ``size``,
    ``shape``, ``difficulty``. Raises ``ValueError`` if the scenario was not generated here."""
    md = scenario.metadata or {}
    missing = [key for key in STRATA_KEYS if key not in md]
    if missing:
        raise ValueError(f"scenario {scenario.name!r} has no strata (metadata lacks {missing}); "
                         "only scenarios from tractor_gym.generator.generate have them")
    return {key: str(md[key]) for key in STRATA_KEYS}


def iter_split(split: str, vehicle: str = "df2204") -> Iterator[Scenario]:
    """Scenarios 0, 1, ... of a split (endless for ``train``: slice it with itertools.islice)."""
    split = _check_split(split)
    size = SPLITS[split]
    indices = itertools.count() if size is None else range(size)
    for i in indices:
        yield generate(split, i, vehicle)


def _canonical(obj: Any) -> Any:
    return to_plain(obj, nonfinite="raise", where="split_hash extra")


def split_hash(split: str, vehicle: str = "df2204", extra: Mapping | None = None) -> str:
    """sha256 (hex) of the canonical JSON of every scenario of a bounded split plus ``extra``
    (e.g. the environment's default config): the content hash a leaderboard records.

    Cached per process for each distinct (split, vehicle, extra).
    """
    split = _check_split(split)
    if SPLITS[split] is None:
        raise ValueError(f"split {split!r} is unbounded; split_hash needs one of "
                         f"{[s for s, n in SPLITS.items() if n is not None]}")
    extra_json = json.dumps(_canonical(extra or {}), sort_keys=True, separators=(",", ":"))
    return _split_hash(split, vehicle, extra_json)


@functools.lru_cache(maxsize=32)
def _split_hash(split: str, vehicle: str, extra_json: str) -> str:
    h = hashlib.sha256()
    h.update(f"tractor_gym.generator v{GENERATOR_VERSION} {split} {vehicle}\n".encode())
    for scen in iter_split(split, vehicle):
        h.update(json.dumps(scen.to_dict(), sort_keys=True, separators=(",", ":")).encode())
        h.update(b"\n")
    h.update(extra_json.encode())
    return h.hexdigest()

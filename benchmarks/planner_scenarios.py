"""The benchmark's fixed, seeded set of random planner scenarios (issue 14).

``scenario_set(n=500, seed=SEED)`` returns ``n`` plain scenario mappings: a 60 m straight track
(random heading, start within 5 m of the origin), 1-4 circles or polygons near it (radius 0.1-3 m,
lateral offset up to 6 m, along-track 15-45 m), both vehicle presets (the mobile platform's
obstacle sizes, offsets and margins scaled by its wheelbase ratio 0.296), a rectangular field
boundary in 30 % of them (1.9-12 m from the track on each side, scaled). Results may be ok or
infeasible: the set measures latency and success rate, not a guarantee.

It only uses ``tractor_gym.scenario.scenario_from_mapping``'s file schema, so the same set runs on
the current tree and on an older commit (``bench_planner.py --ref``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

SEED = 1414
TRACK_LENGTH_M = 60.0
_PRESETS = {"df2204": (1.0, 3.0, 0.5), "mobile-platform": (0.296, 0.8, 0.2)}  # k, width, safety


def _polygon(rng: np.random.Generator, r: float) -> list[list[float]]:
    """A convex polygon (hull of 5-8 random points) of enclosing radius about r, or a box."""
    if rng.uniform() < 0.3:
        a, b = r * rng.uniform(0.5, 1.0), r * rng.uniform(0.3, 1.0)
        th = rng.uniform(0, math.pi)
        c, s = math.cos(th), math.sin(th)
        return [[c * x - s * y, s * x + c * y] for x, y in ((-a, -b), (a, -b), (a, b), (-a, b))]
    ang = np.sort(rng.uniform(0, 2 * math.pi, int(rng.integers(5, 9))))
    rad = r * rng.uniform(0.6, 1.0, len(ang))
    pts = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
    # convex hull (monotone chain) keeps the polygon simple
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def half(points: np.ndarray) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for p in points:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 1e-12:
                out.pop()
            out.append(p)
        return out

    hull = half(pts)[:-1] + half(pts[::-1])[:-1]
    if len(hull) < 3:
        return _polygon(rng, r)
    return [[float(x), float(y)] for x, y in hull]


def scenario_set(n: int = 500, seed: int = SEED) -> list[dict[str, Any]]:
    """``n`` scenario mappings, a pure function of ``(n, seed)`` (prefixes agree)."""
    out = []
    for i in range(n):
        rng = np.random.default_rng(np.random.SeedSequence([seed, i]))
        vehicle = ("df2204", "mobile-platform")[int(rng.integers(2))]
        k, width, safety = _PRESETS[vehicle]
        heading = float(rng.uniform(0, 2 * math.pi))
        a = rng.uniform(-5, 5, 2)
        t = np.array([math.cos(heading), math.sin(heading)])
        nrm = np.array([-t[1], t[0]])
        obstacles = []
        n_obs = int(rng.integers(1, 5))
        s_pos = np.sort(rng.uniform(15.0, 45.0, n_obs))
        placed: list[tuple[np.ndarray, float]] = []
        for s in s_pos:
            r = float(rng.uniform(0.1, 3.0)) * k
            d = float(rng.uniform(-6.0, 6.0)) * k
            c = a + s * t + d * nrm
            if any(np.hypot(*(c - c2)) < r + r2 + 0.05 for c2, r2 in placed):
                continue  # keep obstacles apart (no overlapping shapes)
            if abs(d) < r + 0.1 and s < 1.0:
                continue
            placed.append((c, r))
            if rng.uniform() < 0.5:
                obstacles.append({"circle": {"center": [float(c[0]), float(c[1])], "radius": r}})
            else:
                obstacles.append({"polygon": [[float(c[0] + p[0]), float(c[1] + p[1])]
                                              for p in _polygon(rng, r)]})
        data: dict[str, Any] = {
            "name": f"bench-{seed}-{i}",
            "track": {"start": [float(a[0]), float(a[1])],
                      "end": [float(v) for v in a + TRACK_LENGTH_M * t]},
            "work_width": width,
            "worked_side": ("left", "right")[int(rng.integers(2))],
            "safety_margin": safety,
            "obstacles": obstacles,
            "vehicle": vehicle,
            "speed": 1.0,
        }
        if rng.uniform() < 0.3:
            left, right = (float(v) * k for v in rng.uniform(1.9, 12.0, 2))
            back, front = 8.0 * k, 8.0 * k
            corners = [(-back, -right), (TRACK_LENGTH_M + front, -right),
                       (TRACK_LENGTH_M + front, left), (-back, left)]
            data["boundary"] = [[float(v) for v in a + u * t + w * nrm] for u, w in corners]
        out.append(data)
    return out

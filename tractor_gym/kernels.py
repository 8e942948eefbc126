"""Compiled per-step kernels (numba, ``cache=True``): the one copy of the hot loops.

Floor 0: numpy, math and numba only. :mod:`tractor_gym.vehicle` (the bicycle, actuator and slip
substeps) and :mod:`tractor_gym.geometry` (the hinted per-step path projection) call these
functions and hold no second copy of their equations, so the scalar env, every sub-env of the
batched env and the model-based agents' copies of the vehicle all step through the same machine
code.

Equality with the pure-Python formulas they replaced is kept bit for bit: no ``fastmath``
(numba's default: no reassociation, no fused multiply-add contraction), and every expression in
the operation order of the Python it replaced (``math.sin``/``cos``/``tan`` compile to the same
libm calls). ``cache=True`` writes the machine code next to this file (``__pycache__``), so only
the first import on a machine pays the compile (see ``docs/env.md``, "Compiled kernels").
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "N_OBS_PARAMS",
    "N_PHYSICS_PARAMS",
    "O_AGENT_LEN",
    "O_DETOUR_RANGE",
    "O_GRID",
    "O_MAX_LAT",
    "O_MAX_STEER",
    "O_N_OBS",
    "O_OBS_RANGE",
    "O_V_MAX",
    "P_ACCEL_STEP",
    "P_BIAS",
    "P_DT",
    "P_INV_L",
    "P_N_DELAY",
    "P_RK4",
    "P_SPEED_GAIN",
    "P_STEER_GAIN",
    "P_STEER_STEP",
    "P_WALK_MAX",
    "P_WALK_STEP",
    "box_point_distance",
    "circle_clearance",
    "encode_observation",
    "physics_substeps",
    "project_near",
    "wrap_angle",
]

_TWO_PI = 2.0 * math.pi

# layout of the physics-constants vector (float64) that physics_substeps reads
P_DT = 0  # physics step, s
P_INV_L = 1  # 1 / wheelbase, 1/m
P_N_DELAY = 2  # steering dead time in physics steps (length of the FIFO)
P_STEER_GAIN = 3  # first-order steering lag gain per step (1 = no lag)
P_STEER_STEP = 4  # steering rate limit per step, rad (may be inf)
P_SPEED_GAIN = 5  # first-order speed lag gain per step (1 = no lag)
P_ACCEL_STEP = 6  # acceleration limit per step, m/s (may be inf)
P_WALK_STEP = 7  # slip-walk standard deviation per step, rad (0 = no walk)
P_WALK_MAX = 8  # reflecting bound of the walk, rad (may be inf)
P_BIAS = 9  # constant side-slip angle, rad
P_RK4 = 10  # 1.0: classical RK4, 0.0: exact arc
N_PHYSICS_PARAMS = 11


@njit(cache=True)
def physics_substeps(
    x: float, y: float, phi: float, d: float, v: float, walk: float, fi: int, ni: int,
    sc: float, vc: float, n: int, p: np.ndarray, fifo: np.ndarray, normals: np.ndarray,
    poses: np.ndarray,
) -> tuple[float, float, float, float, float, float, int, int]:
    """``n`` physics steps of the rear-axle bicycle with the clamped commands ``sc`` (rad) and
    ``vc`` (m/s) held (see :mod:`tractor_gym.vehicle` for the model and the order of the
    effects). ``p`` holds the constants (``P_*`` layout), ``fifo`` the dead-time FIFO (written
    in place, next slot ``fi``), ``normals`` the slip walk's standard normals (next one ``ni``;
    the caller guarantees ``n`` of them when the walk is on); row ``k`` of ``poses`` (n, 3) gets
    the true (x, y, heading) after step ``k``. Returns the new (x, y, phi, delta, v, walk, fi,
    ni)."""
    dt = p[P_DT]
    half_dt = 0.5 * dt
    inv_L = p[P_INV_L]
    nd = int(p[P_N_DELAY])
    sg = p[P_STEER_GAIN]
    lag = sg != 1.0
    rstep = p[P_STEER_STEP]
    vg = p[P_SPEED_GAIN]
    vlag = vg != 1.0
    astep = p[P_ACCEL_STEP]
    wstep = p[P_WALK_STEP]
    wmax = p[P_WALK_MAX]
    bias = p[P_BIAS]
    rk4 = p[P_RK4] != 0.0
    pi = math.pi
    for k in range(n):
        # steering: dead time -> lag -> rate limit (command already clamped)
        if nd:
            u = fifo[fi]
            fifo[fi] = sc
            fi += 1
            if fi == nd:
                fi = 0
        else:
            u = sc
        target = d + (u - d) * sg if lag else u
        dd = target - d
        if dd > rstep:
            d += rstep
        elif dd < -rstep:
            d -= rstep
        else:
            d = target
        # speed: lag -> acceleration limit
        target = v + (vc - v) * vg if vlag else vc
        dv = target - v
        if dv > astep:
            v += astep
        elif dv < -astep:
            v -= astep
        else:
            v = target
        # slip: bounded (reflected) random walk around the bias
        if wstep:
            walk += wstep * normals[ni]
            ni += 1
            if walk > wmax:
                walk = 2.0 * wmax - walk
                if walk < -wmax:
                    walk = -wmax
            elif walk < -wmax:
                walk = -2.0 * wmax - walk
                if walk > wmax:
                    walk = wmax
        th = phi + bias + walk
        h = v * math.tan(d) * inv_L * half_dt  # half the heading change over the step
        if rk4:  # classical RK4; phi' is constant over the step, so k2 == k3
            c = v * dt / 6.0
            cm, sm = math.cos(th + h), math.sin(th + h)
            x += c * (math.cos(th) + 4.0 * cm + math.cos(th + 2.0 * h))
            y += c * (math.sin(th) + 4.0 * sm + math.sin(th + 2.0 * h))
        else:  # exact arc: chord of length 2 R sin(h) along the mid-step direction
            chord = v * dt * (math.sin(h) / h if (h > 1e-4 or h < -1e-4) else 1.0 - h * h / 6.0)
            x += chord * math.cos(th + h)
            y += chord * math.sin(th + h)
        phi += 2.0 * h
        if phi >= pi:  # keep heading in [-pi, pi) at every step
            phi -= _TWO_PI
        elif phi < -pi:
            phi += _TWO_PI
        poses[k, 0] = x
        poses[k, 1] = y
        poses[k, 2] = phi
    return x, y, phi, d, v, walk, fi, ni


@njit(cache=True)
def _seg_d2(x: float, y: float, seg: np.ndarray, j: int) -> float:
    """Squared distance from (x, y) to segment ``j`` (rows x, y, unit tangent x, y, length)."""
    px, py = x - seg[j, 0], y - seg[j, 1]
    tx, ty, lj = seg[j, 2], seg[j, 3], seg[j, 4]
    t = px * tx + py * ty
    t = 0.0 if t < 0.0 else (lj if t > lj else t)
    ex, ey = px - t * tx, py - t * ty
    return ex * ex + ey * ey


@njit(cache=True)
def project_near(
    x: float, y: float, index_hint: int, window: int, seg: np.ndarray, s_arr: np.ndarray,
    heading: np.ndarray, curvature: np.ndarray,
) -> tuple[float, float, float, float, int]:
    """Projection of (x, y) on a polyline searched around segment ``index_hint``: ``window``
    segments either side, extended while the minimum sits at the window's edge. ``seg`` (n, 5)
    rows: start x, start y, unit tangent x, y, length of each segment; ``s_arr``, ``heading``,
    ``curvature`` per sample (n + 1). Returns (s, lateral error, path heading, curvature,
    segment index); see :meth:`tractor_gym.geometry.ReferencePath.project_near`."""
    n = seg.shape[0]
    lo = index_hint - window if index_hint > window else 0
    hi = index_hint + window + 1
    if hi > n:
        hi = n
    best = math.inf
    bj = lo
    for j in range(lo, hi):
        d2 = _seg_d2(x, y, seg, j)
        if d2 < best:
            best, bj = d2, j
    while bj == hi - 1 and hi < n:  # minimum at the forward edge: keep going
        d2 = _seg_d2(x, y, seg, hi)
        hi += 1
        if d2 < best:
            best, bj = d2, hi - 1
    while bj == lo and lo > 0:  # ... or at the backward edge
        d2 = _seg_d2(x, y, seg, lo - 1)
        lo -= 1
        if d2 <= best:
            best, bj = d2, lo
        else:
            break
    i = bj
    px, py = x - seg[i, 0], y - seg[i, 1]
    along = px * seg[i, 2] + py * seg[i, 3]
    lj = seg[i, 4]
    if (i == 0 and along < 0.0) or (i == n - 1 and along > lj):
        tj = along
    else:
        tj = 0.0 if along < 0.0 else (lj if along > lj else along)
    s = s_arr[i] + tj
    lateral = seg[i, 2] * py - seg[i, 3] * px
    frac = tj / lj
    frac = 0.0 if frac < 0.0 else (1.0 if frac > 1.0 else frac)
    hd = heading[i] + frac * (heading[i + 1] - heading[i])
    curv = curvature[i] + frac * (curvature[i + 1] - curvature[i])
    if s < 0.0 or s > s_arr[n]:
        curv = 0.0
    return s, lateral, hd, curv, i


@njit(cache=True)
def box_point_distance(qx: float, qy: float, x0: float, x1: float, y0: float, y1: float) -> float:
    """Distance (m) from point (qx, qy) to the axis-aligned box [x0, x1] x [y0, y1], 0 inside
    (the scalar case of :func:`tractor_gym.geometry.box_point_distance`)."""
    ex = x0 - qx if qx < x0 else (qx - x1 if qx > x1 else 0.0)
    ey = y0 - qy if qy < y0 else (qy - y1 if qy > y1 else 0.0)
    return math.sqrt(ex * ex + ey * ey)


@njit(cache=True)
def circle_clearance(
    x: float, y: float, c: float, s: float, circles: np.ndarray, is_circle: np.ndarray,
    rects: np.ndarray, best: float,
) -> tuple[float, float, bool]:
    """The closed-form part of
    :meth:`tractor_gym.collision.CollisionWorld.obstacle_clearance` at pose (x, y) with heading
    cosine and sine (c, s): for every obstacle's enclosing circle (rows cx, cy, r of
    ``circles``), its least distance to the vehicle parts' boxes (rows x0, x1, y0, y1 of
    ``rects``, rear-axle frame). Returns (clearance: ``best`` lowered by the circle obstacles,
    gap: the least such distance of all obstacles, True when a polygon obstacle's circle comes
    within the clearance and needs the exact distance)."""
    gap_lb = math.inf
    need_world = False
    for j in range(circles.shape[0]):
        dx, dy = circles[j, 0] - x, circles[j, 1] - y
        lx, ly = c * dx + s * dy, c * dy - s * dx
        d = math.inf
        for k in range(rects.shape[0]):
            dd = box_point_distance(lx, ly, rects[k, 0], rects[k, 1], rects[k, 2], rects[k, 3])
            if dd < d:
                d = dd
        d -= circles[j, 2]
        if d < gap_lb:
            gap_lb = d
        if is_circle[j]:
            if d < best:
                best = d if d > 0.0 else 0.0
        elif d < best:
            need_world = True
    return best, gap_lb, need_world


@njit(cache=True)
def wrap_angle(angle: float) -> float:
    """Wrap an angle (rad) to [-pi, pi) (Python's float modulo: the scalar case of
    :func:`tractor_gym.geometry.wrap_angle`)."""
    return (angle + math.pi) % _TWO_PI - math.pi


# layout of the observation constants (float64) that encode_observation reads
O_MAX_LAT = 0  # max_lateral_error_m
O_V_MAX = 1  # vehicle max speed, m/s
O_MAX_STEER = 2  # vehicle max steering angle, rad
O_AGENT_LEN = 3  # length of the agent's (unextended) reference, m
O_OBS_RANGE = 4  # obstacle range, m
O_DETOUR_RANGE = 5  # detour-window range, m
O_N_OBS = 6  # obstacle slots
O_GRID = 7  # spacing of the curvature table, m
N_OBS_PARAMS = 8


@njit(cache=True)
def encode_observation(  # the fields of tractor_gym.envs.observation.observation_fields
    s: float, lat: float, path_h: float, x: float, y: float, hd: float, speed: float,
    steer: float, steer_cmd: float, a0: float, a1: float, p: np.ndarray, grid: np.ndarray,
    offsets: np.ndarray, obstacles: np.ndarray, windows: np.ndarray, low: np.ndarray,
    high: np.ndarray,
) -> np.ndarray:
    """The observation vector (float32, clipped to [low, high]) of
    :class:`tractor_gym.envs.observation.ObservationEncoder` from the sensed pose (x, y, hd),
    its projection (s, lat, path_h) on the agent's reference, speed, steering, the last
    steering command and the last (clipped) action. ``p``: constants (``O_*`` layout);
    ``grid``: curvature table; ``offsets``: curvature look-ahead distances, m; ``obstacles``
    (M, 3): enclosing circles cx, cy, r; ``windows`` (W, 2): detour windows in arc length."""
    max_steer = p[O_MAX_STEER]
    n_off = offsets.shape[0]
    n_obs = int(p[O_N_OBS])
    vals = np.empty(7 + n_off + 4 * n_obs + 3)
    vals[0] = lat / p[O_MAX_LAT]
    vals[1] = wrap_angle(hd - path_h) / (0.5 * math.pi)
    vals[2] = speed / p[O_V_MAX]
    vals[3] = steer / max_steer
    vals[4] = steer_cmd / max_steer
    vals[5] = a0
    vals[6] = a1
    k = 7
    ng = grid.shape[0] - 1
    length = p[O_AGENT_LEN]
    step = p[O_GRID]
    for j in range(n_off):
        sd = s + offsets[j]
        if sd <= length:
            i = int(sd / step + 0.5)
            vals[k] = grid[0 if i < 0 else (ng if i > ng else i)]
        else:
            vals[k] = 0.0
        k += 1
    if n_obs:
        c, sn = math.cos(hd), math.sin(hd)
        rng = p[O_OBS_RANGE]
        m = obstacles.shape[0]
        near = np.empty((m, 4))  # (gap, local x, local y, radius), sorted by rows
        nn = 0
        for j in range(m):
            dx, dy = obstacles[j, 0] - x, obstacles[j, 1] - y
            r = obstacles[j, 2]
            gap = math.hypot(dx, dy) - r
            if gap <= rng:
                row0, row1, row2, row3 = gap, c * dx + sn * dy, c * dy - sn * dx, r
                q = nn  # insertion in lexicographic row order (Python's tuple sort)
                while q > 0 and _row_less(row0, row1, row2, row3, near, q - 1):
                    near[q, :] = near[q - 1, :]
                    q -= 1
                near[q, 0], near[q, 1], near[q, 2], near[q, 3] = row0, row1, row2, row3
                nn += 1
        for i in range(n_obs):
            if i < nn:
                vals[k] = near[i, 1] / rng
                vals[k + 1] = near[i, 2] / rng
                vals[k + 2] = near[i, 3] / rng
                vals[k + 3] = 1.0
            else:
                vals[k] = vals[k + 1] = vals[k + 2] = vals[k + 3] = 0.0
            k += 4
    d0, d1 = 1.0, 1.0
    dr = p[O_DETOUR_RANGE]
    for j in range(windows.shape[0]):
        a, b = windows[j, 0], windows[j, 1]
        if b > s:
            v = a - s
            if 0.0 > v:  # max(a - s, 0.0) as Python evaluates it
                v = 0.0
            d0 = v / dr
            d1 = (b - s) / dr
            break
    vals[k] = d0
    vals[k + 1] = d1
    vals[k + 2] = s / length
    out = np.empty(vals.shape[0], dtype=np.float32)
    for i in range(vals.shape[0]):  # clipping after the float32 cast (bounds exact in float32)
        f = np.float32(vals[i])
        if f < low[i]:
            f = low[i]
        if f > high[i]:
            f = high[i]
        out[i] = f
    return out


@njit(cache=True)
def _row_less(r0: float, r1: float, r2: float, r3: float, rows: np.ndarray, q: int) -> bool:
    """(r0, r1, r2, r3) < rows[q] in lexicographic order."""
    if r0 != rows[q, 0]:
        return r0 < rows[q, 0]
    if r1 != rows[q, 1]:
        return r1 < rows[q, 1]
    if r2 != rows[q, 2]:
        return r2 < rows[q, 2]
    return r3 < rows[q, 3]

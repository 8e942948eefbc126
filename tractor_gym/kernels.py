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
import sys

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
    "convex_distance",
    "convex_overlap",
    "could_touch",
    "encode_observation",
    "exact_obstacle_distance",
    "filter_add_noise",
    "filter_predict_rows",
    "goal_point_near",
    "identifier_observe",
    "physics_substeps",
    "project_near",
    "pure_pursuit_steer",
    "pursuit_command",
    "py_hypot",
    "sensed_pose",
    "step_clearance",
    "truth_step",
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
            gap = py_hypot(dx, dy) - r  # CPython's math.hypot, as the Python it replaced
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


# --------------------------------------------------------------------------------------------------
# CPython's math.hypot, bit for bit
# --------------------------------------------------------------------------------------------------
_SPLIT = 134217729.0  # 2**27 + 1: Veltkamp's splitter for binary64
_DBL_MIN = 2.2250738585072014e-308
# CPython < 3.12 treats a subnormal maximum by division (3.12: rescaling by DBL_MIN)
_PY_LT_312 = sys.version_info < (3, 12)


@njit(cache=True)
def _two_product(x: float, y: float) -> tuple[float, float]:
    """(x * y rounded, its exact rounding error): Dekker's product on Veltkamp halves (equal to
    ``fma(x, y, -x * y)`` for the scaled operands of :func:`py_hypot`, which cannot overflow)."""
    z = x * y
    cx = _SPLIT * x
    xh = cx - (cx - x)
    xl = x - xh
    cy = _SPLIT * y
    yh = cy - (cy - y)
    yl = y - yh
    zz = ((xh * yh - z) + xh * yl + xl * yh) + xl * yl
    return z, zz


@njit(cache=True)
def _norm2(a: float, b: float, mx: float) -> float:
    """CPython's ``vector_norm`` of the two non-negative finite values (a, b) with maximum
    ``mx`` > 0 and normal: scaled to [0.5, 1), squared and summed error-free, one differential
    correction of the square root (Objects/mathmodule.c, 3.10+)."""
    max_e = math.frexp(mx)[1]
    scale = math.ldexp(1.0, -max_e)
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    for v in (a, b):
        x = v * scale
        hi, lo = _two_product(x, x)
        sm = csum + hi
        frac1 += lo
        frac2 += (csum - sm) + hi
        csum = sm
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _two_product(-h, h)
    sm = csum + hi
    frac1 += lo
    frac2 += (csum - sm) + hi
    csum = sm
    x = csum - 1.0 + (frac1 + frac2)
    h += x / (2.0 * h)
    return h / scale


@njit(cache=True)
def _norm2_tiny(a: float, b: float, mx: float) -> float:
    """CPython 3.11's ``vector_norm`` branch for a maximum below 2**-1024 (``ldexp(1.0, -max_e)``
    would overflow): the values divided by the maximum, squared and summed compensated."""
    csum = 1.0
    frac = 0.0
    for v in (a, b):
        x = v / mx
        x = x * x
        old = csum
        csum += x
        frac += (old - csum) + x
    return mx * math.sqrt(csum - 1.0 + frac)


@njit(cache=True)
def py_hypot(x: float, y: float) -> float:
    """``math.hypot(x, y)`` exactly as CPython computes it (not libm's ``hypot``, which numba's
    ``math.hypot`` calls and which differs from it in the last bit for some inputs)."""
    a = abs(x)
    b = abs(y)
    found_nan = a != a or b != b
    mx = 0.0
    if a > mx:
        mx = a
    if b > mx:
        mx = b
    if math.isinf(mx):
        return mx
    if found_nan:
        return math.nan
    if mx == 0.0:
        return mx
    if math.frexp(mx)[1] < -1023:  # ldexp(1.0, -max_e) would overflow
        if _PY_LT_312:
            return _norm2_tiny(a, b, mx)
        return _DBL_MIN * _norm2(a / _DBL_MIN, b / _DBL_MIN, mx / _DBL_MIN)
    return _norm2(a, b, mx)


# --------------------------------------------------------------------------------------------------
# convex polygon distance (geometry.convex_distance) and the per-step exact obstacle distance
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def _n_edges(n: int) -> int:
    """Edges of an n-vertex list: a polygon's n, a segment's 1, a point's 0."""
    return n if n > 2 else (n - 1 if n == 2 else 0)


@njit(cache=True)
def _separated(a: np.ndarray, na: int, b: np.ndarray, nb: int, nx: float, ny: float) -> bool:
    """True when the axis (nx, ny) separates a[:na] and b[:nb] (touching is not separated)."""
    if nx == 0.0 and ny == 0.0:
        return False
    amin = amax = a[0, 0] * nx + a[0, 1] * ny
    for i in range(1, na):
        v = a[i, 0] * nx + a[i, 1] * ny
        amin = v if v < amin else amin
        amax = v if v > amax else amax
    bmin = bmax = b[0, 0] * nx + b[0, 1] * ny
    for i in range(1, nb):
        v = b[i, 0] * nx + b[i, 1] * ny
        bmin = v if v < bmin else bmin
        bmax = v if v > bmax else bmax
    return amax < bmin or bmax < amin


@njit(cache=True)
def convex_overlap(a: np.ndarray, na: int, b: np.ndarray, nb: int) -> bool:
    """True unless an edge normal of a[:na] or b[:nb] (rows x, y; a segment also along its own
    direction) separates the two convex sets; touching counts as overlap. Two points overlap
    when equal. The axes in the order of :func:`tractor_gym.geometry.convex_distance`'s."""
    if na < 2 and nb < 2:
        return a[0, 0] == b[0, 0] and a[0, 1] == b[0, 1]
    for side in range(2):
        p, n = (a, na) if side == 0 else (b, nb)
        for i in range(n if n > 2 else n - 1):
            j = i + 1 if i + 1 < n else 0
            ax, ay, bx, by = p[i, 0], p[i, 1], p[j, 0], p[j, 1]
            if _separated(a, na, b, nb, ay - by, bx - ax):
                return False
            if n == 2 and _separated(a, na, b, nb, bx - ax, by - ay):
                return False
    return True


@njit(cache=True)
def _vertex_edge_min(p: np.ndarray, np_: int, q: np.ndarray, nq: int, best: float) -> float:
    """``best`` lowered by the distance of every vertex of p[:np_] to every edge of q[:nq]."""
    ne = _n_edges(nq)
    for k in range(np_):
        px, py = p[k, 0], p[k, 1]
        for i in range(ne):
            j = i + 1 if i + 1 < nq else 0
            ax, ay = q[i, 0], q[i, 1]
            dx, dy = q[j, 0] - ax, q[j, 1] - ay
            l2 = dx * dx + dy * dy
            t = 0.0 if l2 <= 0.0 else ((px - ax) * dx + (py - ay) * dy) / l2
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            d = py_hypot(ax + t * dx - px, ay + t * dy - py)
            if d < best:
                best = d
    return best


@njit(cache=True)
def convex_distance(a: np.ndarray, na: int, b: np.ndarray, nb: int) -> float:
    """Distance (m) between the convex polygons a[:na] and b[:nb] (rows x, y, either winding; 2
    rows a segment, 1 a point), 0 when they touch or overlap: the separating-axis test, else the
    least vertex-to-edge distance either way (the formulas of
    :func:`tractor_gym.geometry.convex_distance`, which calls this)."""
    if convex_overlap(a, na, b, nb):
        return 0.0
    best = _vertex_edge_min(a, na, b, nb, math.inf)
    best = _vertex_edge_min(b, nb, a, na, best)
    if best == math.inf:  # two points
        best = py_hypot(b[0, 0] - a[0, 0], b[0, 1] - a[0, 1])
    return best


@njit(cache=True)
def exact_obstacle_distance(
    x: float, y: float, c: float, s: float, best: float, parts: np.ndarray, n_part: np.ndarray,
    rects: np.ndarray, shapes: np.ndarray, n_shape: np.ndarray, circ: np.ndarray,
    radius: np.ndarray, margin: float,
) -> float:
    """``best`` lowered by the exact distance from the vehicle parts at pose (x, y) with heading
    cosine and sine (c, s) to every obstacle shape whose prefilter circle lies within ``best +
    margin`` of the part's bounding box (the loop of
    :meth:`tractor_gym.collision.CollisionWorld._exact_obstacle_distance`). ``parts`` (P, V, 2):
    part polygons in the rear-axle frame (``n_part`` vertices each), ``rects`` (P, 4) their boxes
    x0, x1, y0, y1; ``shapes`` (M, K, 2): obstacle shapes' points (``n_shape`` each), ``circ``
    (M, 3) their prefilter circles, ``radius`` (M,) the circle's radius (NaN: a polygon)."""
    world = np.empty((parts.shape[1], 2))
    for k in range(parts.shape[0]):
        x0, x1, y0, y1 = rects[k, 0], rects[k, 1], rects[k, 2], rects[k, 3]
        nv = n_part[k]
        placed = False
        for j in range(shapes.shape[0]):
            dx, dy = circ[j, 0] - x, circ[j, 1] - y
            if box_point_distance(c * dx + s * dy, c * dy - s * dx, x0, x1, y0, y1) - circ[
                    j, 2] > best + margin:
                continue
            if not placed:
                for i in range(nv):
                    px, py = parts[k, i, 0], parts[k, i, 1]
                    world[i, 0] = x + c * px - s * py
                    world[i, 1] = y + s * px + c * py
                placed = True
            d = convex_distance(world, nv, shapes[j], n_shape[j])
            r = radius[j]
            if r == r:  # a circle: the distance to its centre minus the radius, >= 0
                d = d - r
                if 0.0 > d:
                    d = 0.0
            if d < best:
                best = d
    return best


# --------------------------------------------------------------------------------------------------
# the Euclidean pure-pursuit goal point (geometry.ReferencePath.goal_point_near)
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def _bisect_right(a: np.ndarray, v: float, lo: int) -> int:
    """Python's ``bisect.bisect_right(a, v, lo)`` on a sorted float64 array."""
    hi = a.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if v < a[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


@njit(cache=True)
def _bisect_left(a: np.ndarray, v: float, lo: int) -> int:
    """Python's ``bisect.bisect_left(a, v, lo)`` on a sorted float64 array."""
    hi = a.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True)
def _position(
    s: float, X: np.ndarray, Y: np.ndarray, S: np.ndarray, H: np.ndarray
) -> tuple[float, float]:
    """(x, y) at arc length s of the sampled path: linear between samples, straight beyond the
    ends."""
    n = S.shape[0]
    length = S[n - 1]
    if s <= 0.0:
        h = H[0]
        return X[0] + s * math.cos(h), Y[0] + s * math.sin(h)
    if s >= length:
        h = H[n - 1]
        d = s - length
        return X[n - 1] + d * math.cos(h), Y[n - 1] + d * math.sin(h)
    j = _bisect_right(S, s, 0) - 1
    f = (s - S[j]) / (S[j + 1] - S[j])
    return X[j] + f * (X[j + 1] - X[j]), Y[j] + f * (Y[j + 1] - Y[j])


@njit(cache=True)
def _circle_segment_exit(
    vx: float, vy: float, ax: float, ay: float, bx: float, by: float, L2: float
) -> float:
    """Parameter t in [0, 1] where segment a->b leaves the circle |p - v|^2 = L2 (a inside);
    -1.0 when it does not."""
    dx, dy = bx - ax, by - ay
    wx, wy = ax - vx, ay - vy
    a = dx * dx + dy * dy
    if a <= 0.0:
        return -1.0
    b = wx * dx + wy * dy
    c = wx * wx + wy * wy - L2
    disc = b * b - a * c
    if disc < 0.0:
        return -1.0
    t = (-b + math.sqrt(disc)) / a
    if 0.0 > t:  # min(max(t, 0.0), 1.0) as Python evaluates it
        t = 0.0
    if 1.0 < t:
        t = 1.0
    return t


@njit(cache=True)
def _extension_exit(
    ex: float, ey: float, eh: float, base: float, vx: float, vy: float, L2: float
) -> tuple[float, float, float]:
    """Where the straight extension of a path (end pose (ex, ey, eh)), from ``base`` m beyond the
    end, leaves the circle |p - v|^2 = L2: (x, y, t) with t >= 0 the distance along it, else
    (0, 0, -1). The larger root of |a + t u - v|^2 = L2."""
    ux, uy = math.cos(eh), math.sin(eh)
    ax, ay = ex + base * ux, ey + base * uy
    wx, wy = ax - vx, ay - vy
    b = wx * ux + wy * uy
    c = wx * wx + wy * wy - L2
    disc = b * b - c
    if disc >= 0.0:
        t = -b + math.sqrt(disc)
        if t >= 0.0:
            return ax + t * ux, ay + t * uy, t
    return 0.0, 0.0, -1.0


@njit(cache=True)
def goal_point_near(
    s: float, ld: float, vx: float, vy: float, X: np.ndarray, Y: np.ndarray, S: np.ndarray,
    H: np.ndarray,
) -> tuple[float, float]:
    """(x, y) of the Euclidean pure-pursuit goal point ``ld`` (m) ahead of arc length ``s`` seen
    from the vehicle at (vx, vy) on the sampled path (X, Y, S, H), straight beyond its end; see
    :meth:`tractor_gym.geometry.ReferencePath.goal_point_near` (the distance to the point at
    ``s`` is CPython's ``math.hypot``, :func:`py_hypot`, as in the Python it replaced)."""
    n = S.shape[0]
    length = S[n - 1]
    L2 = ld * ld
    px, py = _position(s, X, Y, S, H)
    d0 = py_hypot(px - vx, py - vy)
    if d0 * d0 >= L2:
        return _position(s + ld, X, Y, S, H)
    s0 = s if s > 0.0 else 0.0
    i0 = _bisect_right(S, s0, 0)
    i1 = _bisect_right(S, s + 3.0 * ld, 0)
    # samples with s_j - s < ld - d0 are strictly inside the circle: skip them
    skip = _bisect_left(S, s + (ld - d0) - 1e-9, i0) - 1
    j = skip if skip > i0 else i0
    last = i1 if i1 < n - 1 else n - 1
    while j <= last:
        dx, dy = X[j] - vx, Y[j] - vy
        if dx * dx + dy * dy >= L2:
            if j == i0:
                ax, ay = _position(s0, X, Y, S, H)
            else:
                ax, ay = X[j - 1], Y[j - 1]
            bx, by = X[j], Y[j]
            t = _circle_segment_exit(vx, vy, ax, ay, bx, by, L2)
            if t >= 0.0:
                return ax + t * (bx - ax), ay + t * (by - ay)
            break
        j += 1
    # beyond the sampled end: the straight extension, from `base` m past the end
    base = (s if s > length else length) - length
    gx, gy, t = _extension_exit(X[n - 1], Y[n - 1], H[n - 1], base, vx, vy, L2)
    if t >= 0.0:
        return gx, gy
    return _position(s + ld, X, Y, S, H)


# --------------------------------------------------------------------------------------------------
# pure pursuit (control.pure_pursuit_steer) and the env's pursuit command
# --------------------------------------------------------------------------------------------------
_HALF_PI = 0.5 * math.pi


@njit(cache=True)
def pure_pursuit_steer(
    x: float, y: float, heading: float, goal_x: float, goal_y: float, wheelbase_m: float,
    max_steer_rad: float,
) -> tuple[float, float, float]:
    """(delta rad, chord m, alpha rad) of pure pursuit from the rear axle at (x, y, heading) to
    the goal point (paper eq. 22-23, the actual chord; a goal behind gives full lock); see
    :func:`tractor_gym.control.pure_pursuit_steer`, which calls this."""
    dx, dy = goal_x - x, goal_y - y
    chord = py_hypot(dx, dy)
    if chord < 1e-9:
        return 0.0, 0.0, 0.0
    alpha = wrap_angle(math.atan2(dy, dx) - heading)
    if abs(alpha) >= _HALF_PI:
        delta = math.copysign(max_steer_rad, alpha)
    else:
        delta = math.atan2(2.0 * wheelbase_m * math.sin(alpha), chord)
    if delta > max_steer_rad:
        delta = max_steer_rad
    elif delta < -max_steer_rad:
        delta = -max_steer_rad
    return delta, chord, alpha


@njit(cache=True)
def pursuit_command(
    s: float, lookahead_m: float, x: float, y: float, heading: float, X: np.ndarray,
    Y: np.ndarray, S: np.ndarray, H: np.ndarray, wheelbase_m: float, max_steer_rad: float,
) -> tuple[float, float, float]:
    """(steering command rad, goal x, goal y): :func:`pure_pursuit_steer` from the sensed pose
    (x, y, heading) to :func:`goal_point_near` ``lookahead_m`` ahead of arc length ``s`` on the
    sampled path (X, Y, S, H): the env's pursuit step in one call."""
    gx, gy = goal_point_near(s, lookahead_m, x, y, X, Y, S, H)
    return pure_pursuit_steer(x, y, heading, gx, gy, wheelbase_m, max_steer_rad)[0], gx, gy


# --------------------------------------------------------------------------------------------------
# the per-step contact prefilter and clearance (collision.CollisionWorld.could_touch,
# obstacle_clearance) in one call
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def could_touch(
    x: float, y: float, heading: float, move_m: float, obstacle_gap_m: float,
    edges: np.ndarray, corners: np.ndarray, vehicle_radius_m: float,
) -> bool:
    """False only if no contact is possible while every vehicle point moves at most ``move_m``
    from pose (x, y, heading): see :meth:`tractor_gym.collision.CollisionWorld.could_touch`.
    ``edges`` (E, 6): boundary edges a x, a y, b x, b y, inward unit normal x, y; ``corners``
    (C, 2): the parts' corners in the rear-axle frame."""
    D = move_m
    if obstacle_gap_m <= D:
        return True
    placed = False
    wc = np.empty((corners.shape[0], 2))
    reach = vehicle_radius_m + D
    for e in range(edges.shape[0]):
        ax, ay, bx, by, nx, ny = (edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3],
                                  edges[e, 4], edges[e, 5])
        ex, ey = bx - ax, by - ay
        t = ((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey)
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        dx, dy = ax + t * ex - x, ay + t * ey - y
        if dx * dx + dy * dy > reach * reach:
            continue
        if not placed:
            c, s = math.cos(heading), math.sin(heading)
            for i in range(corners.shape[0]):
                px, py = corners[i, 0], corners[i, 1]
                wc[i, 0] = x + c * px - s * py
                wc[i, 1] = y + s * px + c * py
            placed = True
        lo = math.inf
        hi = -math.inf
        for i in range(corners.shape[0]):
            sd = (wc[i, 0] - ax) * nx + (wc[i, 1] - ay) * ny
            if sd < lo:
                lo = sd
            if sd > hi:
                hi = sd
        if lo > D or hi < -D:
            continue
        return True
    return False


@njit(cache=True)
def step_clearance(
    x: float, y: float, heading: float, collided: bool, move_m: float, range_m: float,
    circles: np.ndarray, is_circle: np.ndarray, rects: np.ndarray, parts: np.ndarray,
    n_part: np.ndarray, shapes: np.ndarray, n_shape: np.ndarray, shape_circles: np.ndarray,
    shape_radius: np.ndarray, margin: float, edges: np.ndarray, corners: np.ndarray,
    vehicle_radius_m: float,
) -> tuple[float, bool, bool]:
    """The end of a control step at pose (x, y, heading): (clearance m, whether the next step
    could touch anything, whether the exact polygon distance was needed). The clearance is
    :func:`circle_clearance` lowered by :func:`exact_obstacle_distance` (0 after a contact,
    ``collided``), the prefilter :func:`could_touch` with its gap (0 after a contact)."""
    if collided:
        best, gap, need = 0.0, 0.0, False
    else:
        c, s = math.cos(heading), math.sin(heading)
        best, gap, need = circle_clearance(x, y, c, s, circles, is_circle, rects, range_m)
        if need:
            best = exact_obstacle_distance(x, y, c, s, best, parts, n_part, rects, shapes,
                                           n_shape, shape_circles, shape_radius, margin)
    touch = could_touch(x, y, heading, move_m, gap, edges, corners, vehicle_radius_m)
    return best, touch, need


# --------------------------------------------------------------------------------------------------
# the truth of a control step (envs.simulator.EpisodeSimulator.step)
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def truth_step(
    x: float, y: float, heading: float, x0: float, y0: float, index_hint: int, window: int,
    seg: np.ndarray, s_arr: np.ndarray, path_heading: np.ndarray, curvature: np.ndarray,
    length_m: float, s_prev: float,
) -> tuple[float, float, float, float, float, float, int]:
    """The truth after a control step that moved the rear axle from (x0, y0) to (x, y, heading):
    (straight-line step length, arc length s on the verified path (unclamped), signed lateral
    error, heading error (wrapped), s clamped to [0, ``length_m``], its change from ``s_prev``,
    segment index) with :func:`project_near` (its path arguments) around ``index_hint``."""
    step_len = py_hypot(x - x0, y - y0)
    s, lat, ph, _, idx = project_near(x, y, index_hint, window, seg, s_arr, path_heading,
                                      curvature)
    he = wrap_angle(heading - ph)
    s_new = s
    if 0.0 > s_new:  # min(max(s, 0.0), length_m) as Python evaluates it
        s_new = 0.0
    if length_m < s_new:
        s_new = length_m
    return step_len, s, lat, he, s_new, s_new - s_prev, idx


# --------------------------------------------------------------------------------------------------
# the sensed pose (vehicle.Tractor.measure)
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def sensed_pose(
    x: float, y: float, phi: float, ox: float, oy: float, ex: float, ey: float, eh: float
) -> tuple[float, float, float]:
    """(x, y, heading) that the sensors report for the rear axle at (x, y, phi): the antenna at
    offset (ox, oy) (rear-axle frame, m) read with position errors (ex, ey) (m) and heading
    error eh (rad), mapped back to the rear axle with the noisy heading, heading wrapped to
    [-pi, pi) (see :meth:`tractor_gym.vehicle.Tractor.measure`)."""
    c, s = math.cos(phi), math.sin(phi)
    ax = x + c * ox - s * oy + ex  # noisy antenna position
    ay = y + s * ox + c * oy + ey
    ph = phi + eh  # noisy heading
    cn, sn = math.cos(ph), math.sin(ph)
    return ax - (cn * ox - sn * oy), ay - (sn * ox + cn * oy), wrap_angle(ph)


# --------------------------------------------------------------------------------------------------
# the steering-chain identifier's candidate bank (estimation.SteeringIdentifier.observe)
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def identifier_observe(
    rows: np.ndarray,
    cmds: np.ndarray,
    delta: np.ndarray,
    steer: np.ndarray,
    input_index: np.ndarray,
    gain: np.ndarray,
    rate_step: np.ndarray,
    scores: np.ndarray,
    forgetting: float,
) -> None:
    """One control step of every candidate chain for the identifier rows ``rows``: candidate c
    starts at the last reading ``delta[k]`` (rad) and runs the substeps ``j`` of the lag and rate
    limit, ``d += clamp((u - d) gain_c, -rate_step_c, rate_step_c)`` with ``u = cmds[k,
    input_index[j, c]]`` (its dead time's command, rad); its squared error against the reading
    ``steer[r]`` (row ``rows[r]``) joins the exponentially forgotten score, and ``delta[k]``
    becomes the reading. In place; the operation order of the numpy version it replaced."""
    n_sub, n_cand = input_index.shape
    for r in range(rows.shape[0]):
        k = rows[r]
        d0 = delta[k]
        y = steer[r]
        for c in range(n_cand):
            d = d0
            g = gain[c]
            hi = rate_step[c]
            lo = -hi
            for j in range(n_sub):
                t = (cmds[k, input_index[j, c]] - d) * g
                if t < lo:  # np.maximum(t, -rate_step): NaN stays NaN
                    t = lo
                if t > hi:  # np.minimum(t, rate_step)
                    t = hi
                d = d + t
            e = y - d
            scores[k, c] = forgetting * scores[k, c] + e * e
        delta[k] = y


# --------------------------------------------------------------------------------------------------
# the course filter's process model (estimation.CourseFilter.predict), per row
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def filter_predict_rows(
    rows: np.ndarray,
    dt: np.ndarray,
    speed: np.ndarray,
    steer: np.ndarray,
    xs: np.ndarray,
    heading: np.ndarray,
    v_prev: np.ndarray,
    tan_prev: np.ndarray,
    wheelbase_m: float,
    gnss_tau_s: float,
    f02: np.ndarray,
    f12: np.ndarray,
    decay: np.ndarray,
    gnss_var_m2: float,
    walk_var_rad2_s: float,
    q_gnss: np.ndarray,
    q_course: np.ndarray,
) -> None:
    """The state part of one prediction step of the rows ``rows`` (``dt[r]`` s, the new speed
    m/s and steering rad readings of row ``rows[r]``): the dead-reckoned heading advanced by the
    trapezoidal ``v tan(delta) / L``, the position by the chord along the mid-step course, the
    GNSS drift decayed; in place in ``xs`` (n, 5), ``heading``, ``v_prev``, ``tan_prev``. Out,
    per row: the Jacobian's entries ``f02``, ``f12``, the drift decay ``decay`` and the process
    noise of the drift (``gnss_var_m2 (1 - decay^2)``) and of the course offset
    (``walk_var_rad2_s dt``); the caller propagates the covariance (numpy's ``matmul``, then
    :func:`filter_add_noise`). The operation order of the Python it replaced."""
    for r in range(rows.shape[0]):
        k = rows[r]
        v1 = speed[r]
        t1 = math.tan(steer[r])
        v0 = v_prev[k]
        t0 = tan_prev[k]
        dphi = 0.5 * dt[r] * (v0 * t0 + v1 * t1) / wheelbase_m
        dist = 0.5 * dt[r] * (v0 + v1)
        phi_mid = heading[k] + 0.5 * dphi
        # chord of the arc: length 2 R sin(dphi / 2) ~ dist (1 - dphi^2 / 24)
        chord = dist * (1.0 - dphi * dphi / 24.0)
        ang = phi_mid + xs[k, 2]
        ca = math.cos(ang)
        sa = math.sin(ang)
        a = math.exp(-dt[r] / gnss_tau_s)
        xs[k, 0] += chord * ca
        xs[k, 1] += chord * sa
        xs[k, 3] *= a
        xs[k, 4] *= a
        f02[r] = -chord * sa
        f12[r] = chord * ca
        decay[r] = a
        q_gnss[r] = gnss_var_m2 * (1.0 - a * a)
        q_course[r] = walk_var_rad2_s * dt[r]
        heading[k] = wrap_angle(heading[k] + dphi)
        v_prev[k] = v1
        tan_prev[k] = t1


@njit(cache=True)
def filter_add_noise(P: np.ndarray, q_course: np.ndarray, q_gnss: np.ndarray) -> None:
    """``P[r]`` (n, 5, 5) plus the process noise of :func:`filter_predict_rows` on its diagonal
    (course offset, then the two drift axes), in place."""
    for r in range(P.shape[0]):
        P[r, 2, 2] += q_course[r]
        P[r, 3, 3] += q_gnss[r]
        P[r, 4, 4] += q_gnss[r]

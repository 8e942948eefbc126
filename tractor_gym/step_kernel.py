"""The control step in one compiled call (numba, ``cache=True``): issue 21's fused step.

Floor 0b: numpy, numba and :mod:`tractor_gym.kernels` only. It composes the kernels' functions
(the physics substeps, the truth projection, the Gauss-Markov sensor errors and the sensed pose,
the hinted projection, the clearance and the sweep prefilter) into one call, so that a control
step costs one dispatch instead of ~6 and no Python between them; every formula still lives
once, in :mod:`tractor_gym.kernels` or here (the sensor-error update), and the step that pymunk
must check (the prefilter could not rule a contact out) runs the same functions in two calls
around the swept test (:func:`vehicle_substeps`, :func:`finish_step`).

State lives in small float64 arrays the callers hold: the vehicle's (``T_*`` layout,
:class:`tractor_gym.vehicle.Tractor`), the episode simulator's (``S_*`` layout,
:class:`tractor_gym.envs.simulator.EpisodeSimulator`); the episode's constant arrays (paths,
collision shapes) travel packed in one float64 and one int64 buffer with a layout table
(:func:`pack`), since every array argument costs ~0.2 us of dispatch. Integers (counters,
indices) are exact in float64.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

from tractor_gym import kernels

__all__ = [
    "N_SIM_STATE",
    "N_TRACTOR",
    "S_CLEARANCE",
    "S_CONTROL_DT",
    "S_MARGIN",
    "S_MEAS_H",
    "S_MEAS_X",
    "S_MEAS_Y",
    "S_RANGE",
    "S_REACH",
    "S_SENSED",
    "S_STEPS",
    "S_SWEEP",
    "S_S_PROGRESS",
    "S_TIME",
    "S_TRUE_IDX",
    "S_TRUE_LEN",
    "S_VEHICLE_RADIUS",
    "T_AG",
    "T_AH",
    "T_BG",
    "T_BH",
    "T_COEF_ELAPSED",
    "T_DELTA",
    "T_EH",
    "T_EX",
    "T_EY",
    "T_FI",
    "T_K",
    "T_KP",
    "T_NI",
    "T_NK",
    "T_NOISE",
    "T_OX",
    "T_OY",
    "T_PHI",
    "T_SI",
    "T_V",
    "T_WALK",
    "T_X",
    "T_Y",
    "finish_step",
    "free_step",
    "pack",
    "vehicle_reading",
    "vehicle_substeps",
]

# ---- the vehicle's state (Tractor._tv): true state, sensor errors, their coefficients, constants
T_X, T_Y, T_PHI, T_DELTA, T_V, T_WALK = 0, 1, 2, 3, 4, 5  # m, m, rad, rad, m/s, rad
T_FI = 6  # next dead-time FIFO slot
T_NI = 7  # next slip-walk normal
T_K = 8  # physics steps since reset
T_EX, T_EY, T_EH = 9, 10, 11  # Gauss-Markov GNSS (m) and heading (rad) errors
T_NK = 12  # physics step of the last reading
T_SI = 13  # next sensor normal
T_COEF_ELAPSED = 14  # reading interval (s) of the coefficients below (-1: none yet)
T_AG, T_AH, T_BG, T_BH = 15, 16, 17, 18  # e <- a e + b w per interval (GNSS, heading)
T_OX, T_OY = 19, 20  # antenna offset in the rear-axle frame, m
T_NOISE = 21  # 1: the sensors have noise
T_KP = 22  # the physics constants (kernels.P_* layout) follow
N_TRACTOR = T_KP + kernels.N_PHYSICS_PARAMS

# ---- the episode simulator's state and constants (EpisodeSimulator._sv)
S_STEPS = 0  # control steps since reset
S_TIME = 1  # s
S_TRUE_IDX = 2  # segment hint of the true projection
S_S_PROGRESS = 3  # clamped arc length on the verified path, m
S_SENSED = 4  # 5 values: s, lateral error, path heading, curvature, segment index (agent ref)
S_MEAS_X, S_MEAS_Y, S_MEAS_H = 9, 10, 11  # the last reading's rear-axle pose, m, m, rad
S_CLEARANCE = 12  # m
S_SWEEP = 13  # 1: the next step could touch something (sweep it)
S_NSUB = 14  # physics substeps per control step
S_CONTROL_DT = 15  # s
S_TRUE_LEN = 16  # length of the verified path, m
S_REACH = 17  # the most any vehicle point moves in a control step (+ slack), m
S_RANGE = 18  # clearance range, m
S_MARGIN = 19  # prune margin of the exact distance, m
S_VEHICLE_RADIUS = 20  # m
S_TRUE_WINDOW = 21  # search window of the true projection, segments
S_AGENT_WINDOW = 22  # search window of the sensed projection, segments
N_SIM_STATE = 23

# ---- the packed constant arrays of an episode (indices into the layout table)
F_TRUE_SEG, F_TRUE_S, F_TRUE_H, F_TRUE_K = 0, 1, 2, 3
F_AGENT_SEG, F_AGENT_S, F_AGENT_H, F_AGENT_K = 4, 5, 6, 7
F_CIRCLES, F_RECTS, F_PARTS, F_SHAPES, F_SHAPE_CIRCLES, F_SHAPE_RADIUS = 8, 9, 10, 11, 12, 13
F_EDGES, F_CORNERS = 14, 15
N_FLOAT_ARRAYS = 16
I_IS_CIRCLE, I_N_PART, I_N_SHAPE = 0, 1, 2
N_INT_ARRAYS = 3


def pack(
    floats: Sequence[np.ndarray], ints: Sequence[np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(float64 buffer, int64 buffer, layout (k, 4): offset, d0, d1, d2) of the arrays
    ``floats`` (1-3 dimensions, float64) then ``ints`` (1 dimension, as int64), in order; the
    compiled step reads each back as a view of its buffer with its shape."""
    lay = np.zeros((len(floats) + len(ints), 4), dtype=np.int64)
    off = 0
    for j, a in enumerate(floats):
        shape = tuple(a.shape) + (1,) * (3 - a.ndim)
        lay[j] = (off, *shape)
        off += a.size
    fbuf = np.concatenate([np.ascontiguousarray(a, dtype=np.float64).ravel() for a in floats])
    off = 0
    for j, a in enumerate(ints):
        lay[len(floats) + j] = (off, a.size, 1, 1)
        off += a.size
    ibuf = np.concatenate([np.asarray(a, dtype=np.int64).ravel() for a in ints])
    return fbuf, ibuf, lay


@njit(cache=True)
def _f1(buf: np.ndarray, lay: np.ndarray, j: int) -> np.ndarray:
    o = lay[j, 0]
    return buf[o:o + lay[j, 1]]


@njit(cache=True)
def _f2(buf: np.ndarray, lay: np.ndarray, j: int) -> np.ndarray:
    o, a, b = lay[j, 0], lay[j, 1], lay[j, 2]
    return buf[o:o + a * b].reshape((a, b))


@njit(cache=True)
def _f3(buf: np.ndarray, lay: np.ndarray, j: int) -> np.ndarray:
    o, a, b, c = lay[j, 0], lay[j, 1], lay[j, 2], lay[j, 3]
    return buf[o:o + a * b * c].reshape((a, b, c))


@njit(cache=True)
def _i1(buf: np.ndarray, lay: np.ndarray, j: int) -> np.ndarray:
    o = lay[N_FLOAT_ARRAYS + j, 0]
    return buf[o:o + lay[N_FLOAT_ARRAYS + j, 1]]


# --------------------------------------------------------------------------------------------------
# the vehicle (vehicle.Tractor)
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def vehicle_substeps(
    tv: np.ndarray, steer_cmd: float, speed_cmd: float, n: int, max_steer_rad: float,
    max_speed_mps: float, fifo: np.ndarray, normals: np.ndarray, poses: np.ndarray,
) -> None:
    """``n`` physics steps of the vehicle state ``tv`` (``T_*``) with the commands saturated to
    +-``max_steer_rad`` and [0, ``max_speed_mps``] and held
    (:func:`~tractor_gym.kernels.physics_substeps`); ``poses`` rows get the substep poses."""
    sc = steer_cmd
    if sc > max_steer_rad:
        sc = max_steer_rad
    elif sc < -max_steer_rad:
        sc = -max_steer_rad
    vc = speed_cmd
    if vc < 0.0:
        vc = 0.0
    elif vc > max_speed_mps:
        vc = max_speed_mps
    x, y, phi, d, v, walk, fi, ni = kernels.physics_substeps(
        tv[T_X], tv[T_Y], tv[T_PHI], tv[T_DELTA], tv[T_V], tv[T_WALK], int(tv[T_FI]),
        int(tv[T_NI]), sc, vc, n, tv[T_KP:], fifo, normals, poses,
    )
    tv[T_X], tv[T_Y], tv[T_PHI], tv[T_DELTA], tv[T_V], tv[T_WALK] = x, y, phi, d, v, walk
    tv[T_FI] = fi
    tv[T_NI] = ni
    tv[T_K] += n


@njit(cache=True)
def vehicle_reading(tv: np.ndarray, w: np.ndarray) -> tuple[float, float, float]:
    """The sensed rear-axle (x, y, heading) now (:func:`~tractor_gym.kernels.sensed_pose`),
    first advancing the Gauss-Markov errors over the interval since the last reading when the
    sensors are noisy and time has passed (the normals ``w`` from slot ``T_SI``, the
    interval's coefficients ``T_AG``.. set by the caller)."""
    if tv[T_NOISE] != 0.0 and tv[T_NK] != tv[T_K]:
        i = int(tv[T_SI])
        ag, ah, bg, bh = tv[T_AG], tv[T_AH], tv[T_BG], tv[T_BH]
        tv[T_EX] = ag * tv[T_EX] + bg * w[i]
        tv[T_EY] = ag * tv[T_EY] + bg * w[i + 1]
        tv[T_EH] = ah * tv[T_EH] + bh * w[i + 2]
        tv[T_SI] = i + 3
        tv[T_NK] = tv[T_K]
    return kernels.sensed_pose(tv[T_X], tv[T_Y], tv[T_PHI], tv[T_OX], tv[T_OY], tv[T_EX],
                               tv[T_EY], tv[T_EH])


# --------------------------------------------------------------------------------------------------
# the control step (envs.simulator.EpisodeSimulator.step)
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def finish_step(
    sv: np.ndarray, tv: np.ndarray, fbuf: np.ndarray, ibuf: np.ndarray, lay: np.ndarray,
    w: np.ndarray, x0: float, y0: float, collided: bool,
) -> tuple[float, float, float, float, float, bool]:
    """The end of a control step whose substeps moved the rear axle from (x0, y0) to the pose
    in ``tv`` (``collided``: the swept test found a contact): the step count and time, the truth
    on the verified path (:func:`~tractor_gym.kernels.truth_step`), the reading and its hinted
    projection on the agent's reference, the clearance and the next step's prefilter
    (:func:`~tractor_gym.kernels.step_clearance`), all written to ``sv`` (``S_*``). Returns
    (step length m, s on the verified path m (unclamped), lateral error m, heading error rad,
    progress m, whether the exact polygon distance was needed)."""
    steps = sv[S_STEPS] + 1.0
    sv[S_STEPS] = steps
    sv[S_TIME] = steps * sv[S_CONTROL_DT]
    x, y, h = tv[T_X], tv[T_Y], tv[T_PHI]
    step_len, s_true, e_true, he_true, s_prog, ds, tidx = kernels.truth_step(
        x, y, h, x0, y0, int(sv[S_TRUE_IDX]), int(sv[S_TRUE_WINDOW]),
        _f2(fbuf, lay, F_TRUE_SEG), _f1(fbuf, lay, F_TRUE_S), _f1(fbuf, lay, F_TRUE_H),
        _f1(fbuf, lay, F_TRUE_K), sv[S_TRUE_LEN], sv[S_S_PROGRESS],
    )
    sv[S_S_PROGRESS] = s_prog
    sv[S_TRUE_IDX] = tidx
    mx, my, mh = vehicle_reading(tv, w)
    sv[S_MEAS_X], sv[S_MEAS_Y], sv[S_MEAS_H] = mx, my, mh
    ps, pl, ph, pk, pidx = kernels.project_near(
        mx, my, int(sv[S_SENSED + 4]), int(sv[S_AGENT_WINDOW]), _f2(fbuf, lay, F_AGENT_SEG),
        _f1(fbuf, lay, F_AGENT_S), _f1(fbuf, lay, F_AGENT_H), _f1(fbuf, lay, F_AGENT_K),
    )
    sv[S_SENSED], sv[S_SENSED + 1], sv[S_SENSED + 2], sv[S_SENSED + 3] = ps, pl, ph, pk
    sv[S_SENSED + 4] = pidx
    clearance, touch, need = kernels.step_clearance(
        x, y, h, collided, sv[S_REACH], sv[S_RANGE], _f2(fbuf, lay, F_CIRCLES),
        _i1(ibuf, lay, I_IS_CIRCLE), _f2(fbuf, lay, F_RECTS), _f3(fbuf, lay, F_PARTS),
        _i1(ibuf, lay, I_N_PART), _f3(fbuf, lay, F_SHAPES), _i1(ibuf, lay, I_N_SHAPE),
        _f2(fbuf, lay, F_SHAPE_CIRCLES), _f1(fbuf, lay, F_SHAPE_RADIUS), sv[S_MARGIN],
        _f2(fbuf, lay, F_EDGES), _f2(fbuf, lay, F_CORNERS), sv[S_VEHICLE_RADIUS],
    )
    sv[S_CLEARANCE] = clearance
    sv[S_SWEEP] = 1.0 if touch else 0.0
    return step_len, s_true, e_true, he_true, ds, need


@njit(cache=True)
def free_step(
    sv: np.ndarray, tv: np.ndarray, fbuf: np.ndarray, ibuf: np.ndarray, lay: np.ndarray,
    steer_cmd: float, speed_cmd: float, max_steer_rad: float, max_speed_mps: float,
    fifo: np.ndarray, normals: np.ndarray, w: np.ndarray, poses: np.ndarray,
) -> tuple[float, float, float, float, float, bool]:
    """A control step that the prefilter ruled contact out of: :func:`vehicle_substeps` then
    :func:`finish_step` (no contact), in one call; returns :func:`finish_step`'s values."""
    x0, y0 = tv[T_X], tv[T_Y]
    vehicle_substeps(tv, steer_cmd, speed_cmd, int(sv[S_NSUB]), max_steer_rad, max_speed_mps,
                     fifo, normals, poses)
    return finish_step(sv, tv, fbuf, ibuf, lay, w, x0, y0, False)

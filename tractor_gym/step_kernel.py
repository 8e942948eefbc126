"""The control step in one compiled call (numba, cached on disk): issue 21's fused step.

Floor 0b: numpy, numba, :mod:`tractor_gym.kernels` and :mod:`tractor_gym.numba_cache` only
(the cache is stamped with ``kernels.py`` too). It composes the kernels' functions (the physics
substeps, the truth projection, the Gauss-Markov sensor errors and the sensed pose,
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
from numba.typed import List

from tractor_gym import kernels, numba_cache

__all__ = [
    "B_ENDED",
    "B_NEED",
    "B_PYTHON",
    "B_SKIPPED",
    "B_STEPPED",
    "C_BOUNDARY",
    "C_COLLISION",
    "C_END_FAILED",
    "C_NONE",
    "C_OFF_PATH",
    "C_SUCCESS",
    "C_TIME_LIMIT",
    "E_A0",
    "E_A1",
    "E_CLIPPED",
    "E_COLLISIONS",
    "E_FIRST_COLL_T",
    "E_GX",
    "E_GY",
    "E_MAX_SPEED",
    "E_MAX_STEER",
    "E_MIN_CLEAR",
    "E_OBS",
    "E_PATH_LEN",
    "E_PURSUIT",
    "E_REACHED_END",
    "E_ROWS",
    "E_RULES",
    "E_STEER_CMD",
    "E_WHEELBASE",
    "F_AGENT_H",
    "F_AGENT_HH",
    "F_AGENT_K",
    "F_AGENT_S",
    "F_AGENT_SEG",
    "F_AGENT_SS",
    "F_AGENT_X",
    "F_AGENT_Y",
    "F_CIRCLES",
    "F_CORNERS",
    "F_EDGES",
    "F_OBS_GRID",
    "F_OBS_HIGH",
    "F_OBS_LOW",
    "F_OBS_OBSTACLES",
    "F_OBS_OFFSETS",
    "F_OBS_WINDOWS",
    "F_PARTS",
    "F_RECTS",
    "F_SHAPES",
    "F_SHAPE_CIRCLES",
    "F_SHAPE_RADIUS",
    "F_TRUE_H",
    "F_TRUE_K",
    "F_TRUE_S",
    "F_TRUE_SEG",
    "F_WINDOWS_TRUE",
    "H_HEADING",
    "H_HEADING_ERR",
    "H_IN_DETOUR",
    "H_LAT",
    "H_STEER",
    "H_T",
    "H_X",
    "H_Y",
    "I_IS_CIRCLE",
    "I_N_PART",
    "I_N_SHAPE",
    "N_ENV",
    "N_ENV_FLOAT_ARRAYS",
    "N_INT_ARRAYS",
    "N_RULES",
    "N_SERIES",
    "N_SIM_STATE",
    "N_TRACTOR",
    "ROW_BOUNDARY",
    "ROW_CLEARANCE",
    "ROW_CLIPPED",
    "ROW_COLLISION",
    "ROW_COLLISION_INDEX",
    "ROW_COLLISION_T",
    "ROW_COST",
    "ROW_LOOKAHEAD",
    "ROW_LOOKAHEAD_POINT",
    "ROW_PROGRESS",
    "ROW_REWARDS",
    "ROW_SENSED_POSE",
    "ROW_SPEED",
    "ROW_STEER",
    "ROW_STEER_CMD",
    "ROW_SUCCESS",
    "ROW_T",
    "ROW_TARGET_SPEED",
    "ROW_TERMINATION",
    "ROW_TRUE_HEADING",
    "ROW_TRUE_LAT",
    "ROW_TRUE_POSE",
    "ROW_WIDTH",
    "R_COLL_TERMINAL",
    "R_END_S",
    "R_LAT_CAP",
    "R_LAT_SCALE",
    "R_LEN",
    "R_MAX_LAT",
    "R_MAX_STEER",
    "R_MIN_SPEED",
    "R_TIME",
    "R_TIME_LIMIT",
    "R_W_COLLISION",
    "R_W_COMFORT",
    "R_W_LATERAL",
    "R_W_OFF_PATH",
    "R_W_PROGRESS",
    "R_W_SUCCESS",
    "S_AGENT_WINDOW",
    "S_CLEARANCE",
    "S_CONTROL_DT",
    "S_FORCE",
    "S_MARGIN",
    "S_MEAS_H",
    "S_MEAS_X",
    "S_MEAS_Y",
    "S_NSUB",
    "S_RANGE",
    "S_REACH",
    "S_SENSED",
    "S_STEPS",
    "S_SWEEP",
    "S_S_PROGRESS",
    "S_TIME",
    "S_TRUE_IDX",
    "S_TRUE_LEN",
    "S_TRUE_WINDOW",
    "S_VEHICLE_RADIUS",
    "TIME_EPS_S",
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
    "T_READY",
    "T_SI",
    "T_V",
    "T_WALK",
    "T_X",
    "T_Y",
    "batch_step",
    "begin_step",
    "end_step",
    "env_step",
    "episode_end",
    "finish_step",
    "free_step",
    "in_windows",
    "list_filled",
    "list_set",
    "observe",
    "pack",
    "reward_terms",
    "vehicle_reading",
    "vehicle_substeps",
]

# This file's cached machine code inlines kernels.py's: stamp its cache with kernels.py too, so an
# edit of kernels.py recompiles it (numba alone checks only this file); False: compile uncached.
_CACHED = numba_cache.register_dependencies(__file__, kernels.__file__)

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
T_READY = 22  # control steps that Tractor.prepare may answer from its last answer
T_KP = 23  # the physics constants (kernels.P_* layout) follow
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
S_FORCE = 23  # 1: sweep every step whatever the prefilter says (EpisodeSimulator.sweep_every_step)
N_SIM_STATE = 24

# ---- the packed constant arrays of an episode (indices into the layout table)
F_TRUE_SEG, F_TRUE_S, F_TRUE_H, F_TRUE_K = 0, 1, 2, 3
F_AGENT_SEG, F_AGENT_S, F_AGENT_H, F_AGENT_K = 4, 5, 6, 7
F_CIRCLES, F_RECTS, F_PARTS, F_SHAPES, F_SHAPE_CIRCLES, F_SHAPE_RADIUS = 8, 9, 10, 11, 12, 13
F_EDGES, F_CORNERS = 14, 15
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
    if len(ints) != N_INT_ARRAYS:
        raise ValueError(f"pack needs the {N_INT_ARRAYS} int arrays I_*, got {len(ints)}")
    ibuf = np.concatenate([np.asarray(a, dtype=np.int64).ravel() for a in ints])
    return fbuf, ibuf, lay


@njit(cache=_CACHED)
def _f1(buf: np.ndarray, lay: np.ndarray, j: int) -> np.ndarray:
    o = lay[j, 0]
    return buf[o:o + lay[j, 1]]


@njit(cache=_CACHED)
def _f2(buf: np.ndarray, lay: np.ndarray, j: int) -> np.ndarray:
    o, a, b = lay[j, 0], lay[j, 1], lay[j, 2]
    return buf[o:o + a * b].reshape((a, b))


@njit(cache=_CACHED)
def _f3(buf: np.ndarray, lay: np.ndarray, j: int) -> np.ndarray:
    o, a, b, c = lay[j, 0], lay[j, 1], lay[j, 2], lay[j, 3]
    return buf[o:o + a * b * c].reshape((a, b, c))


@njit(cache=_CACHED)
def _i1(buf: np.ndarray, lay: np.ndarray, j: int) -> np.ndarray:
    q = lay.shape[0] - N_INT_ARRAYS + j  # the int arrays' rows come last
    o = lay[q, 0]
    return buf[o:o + lay[q, 1]]


# --------------------------------------------------------------------------------------------------
# the vehicle (vehicle.Tractor)
# --------------------------------------------------------------------------------------------------
@njit(cache=_CACHED)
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


@njit(cache=_CACHED)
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
@njit(cache=_CACHED)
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


@njit(cache=_CACHED)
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


# --------------------------------------------------------------------------------------------------
# the env's step around the simulator's (envs.tractor_avoid.TractorAvoidEnv.advance)
# --------------------------------------------------------------------------------------------------
# ---- the episode rules' constants (EpisodeRules.params; envs.rewards)
R_W_PROGRESS, R_W_LATERAL, R_LAT_SCALE, R_LAT_CAP, R_TIME = 0, 1, 2, 3, 4
R_W_COMFORT, R_W_COLLISION, R_W_OFF_PATH, R_W_SUCCESS = 5, 6, 7, 8
R_LEN = 9  # length of the verified path, m
R_MAX_LAT = 10  # off-path limit, m
R_END_S = 11  # arc length that counts as the end, m
R_COLL_TERMINAL = 12  # 1: an obstacle contact ends the episode
R_MIN_SPEED = 13  # least mean speed of a success, m/s
R_TIME_LIMIT = 14  # s
R_MAX_STEER = 15  # rad
N_RULES = 16
TIME_EPS_S = 1e-9  # a step ends past the time limit only if later by more than float drift

# termination codes: the index into envs.rewards.TERMINATIONS
C_NONE, C_SUCCESS, C_END_FAILED, C_COLLISION, C_BOUNDARY, C_OFF_PATH, C_TIME_LIMIT = range(7)

# ---- the env's episode state and constants (TractorAvoidEnv's array)
E_STEER_CMD = 0  # the last steering command, rad
E_A0, E_A1 = 1, 2  # the last (clipped) action
E_PATH_LEN = 3  # path length so far, m
E_COLLISIONS = 4  # contacts so far
E_MIN_CLEAR = 5  # least clearance so far, m
E_FIRST_COLL_T = 6  # time of the first contact, s (NaN: none)
E_PURSUIT = 7  # 1: the action's first component is a look-ahead distance
E_WHEELBASE = 8  # m
E_MAX_STEER = 9  # rad
E_MAX_SPEED = 10  # m/s
E_GX, E_GY = 11, 12  # the last pursuit goal point, m
E_REACHED_END = 13  # 1: the last step's true arc length reached the end (R_END_S)
E_ROWS = 14  # the recorder's series rows (the initial row and one per control step)
E_CLIPPED = 15  # actions clipped to [-1, 1] this episode
E_RULES = 16  # the rules' constants (R_* layout) follow
E_OBS = E_RULES + N_RULES  # then the observation's (kernels.O_* layout)
N_ENV = E_OBS + kernels.N_OBS_PARAMS

# ---- the step-info row (envs.tractor_avoid.STEP_INFO_LAYOUT, checked there)
ROW_T, ROW_TRUE_POSE, ROW_TRUE_LAT, ROW_TRUE_HEADING, ROW_SENSED_POSE = 0, 1, 4, 5, 6
ROW_SPEED, ROW_STEER, ROW_STEER_CMD, ROW_TARGET_SPEED, ROW_LOOKAHEAD = 9, 10, 11, 12, 13
ROW_LOOKAHEAD_POINT, ROW_PROGRESS, ROW_CLEARANCE, ROW_COLLISION, ROW_COST = 14, 16, 17, 18, 19
ROW_COLLISION_T, ROW_BOUNDARY, ROW_COLLISION_INDEX, ROW_SUCCESS, ROW_REWARDS = 20, 21, 22, 23, 24
ROW_CLIPPED = ROW_REWARDS + 7
ROW_TERMINATION = ROW_CLIPPED + 1
ROW_WIDTH = ROW_TERMINATION + 1

# ---- the recorder's series (envs.metrics.EpisodeRecorder.series), one row per control step
H_T, H_X, H_Y, H_HEADING, H_LAT, H_HEADING_ERR, H_STEER, H_IN_DETOUR = range(8)
N_SERIES = 8

# ---- the env's packed arrays after the simulator's (indices into the layout table)
F_AGENT_X, F_AGENT_Y, F_AGENT_SS, F_AGENT_HH = 16, 17, 18, 19  # the agent's sampled path
F_OBS_GRID, F_OBS_OFFSETS, F_OBS_OBSTACLES, F_OBS_WINDOWS = 20, 21, 22, 23
F_OBS_LOW, F_OBS_HIGH = 24, 25
F_WINDOWS_TRUE = 26  # detour windows on the verified path (W, 2), m
N_ENV_FLOAT_ARRAYS = 27


@njit(cache=_CACHED)
def episode_end(
    r: np.ndarray, collided: bool, boundary: bool, s_true: float, lat: float,
    collisions: float, path_len: float, time_s: float,
) -> tuple[bool, bool, int, bool, bool]:
    """(terminated, truncated, termination code ``C_*``, success, end reached) of a step with
    the rules' constants ``r`` (``R_*``): contact ends the episode (the boundary always,
    obstacles when collision-terminal), then off path, then the end reached; past the time limit
    it is truncated. Success = end reached, no contact this episode (``collisions``, this step's
    included), mean speed ``path_len / time_s`` fast enough."""
    terminated = False
    code = C_NONE
    reached_end = s_true >= r[R_END_S]
    if collided and (boundary or r[R_COLL_TERMINAL] != 0.0):
        terminated = True
        code = C_BOUNDARY if boundary else C_COLLISION
    elif abs(lat) > r[R_MAX_LAT]:
        terminated = True
        code = C_OFF_PATH
    elif reached_end:
        terminated = True
    success = (reached_end and code == C_NONE and collisions == 0.0
               and path_len / time_s >= r[R_MIN_SPEED])
    if reached_end and code == C_NONE:
        code = C_SUCCESS if success else C_END_FAILED
    truncated = time_s > r[R_TIME_LIMIT] + TIME_EPS_S and not terminated
    if truncated:
        code = C_TIME_LIMIT
    return terminated, truncated, code, success, reached_end


@njit(cache=_CACHED)
def reward_terms(
    r: np.ndarray, progress_m: float, lat: float, step_len: float, steer_change: float,
    collided: bool, code: int, success: bool, out: np.ndarray,
) -> float:
    """The reward of a step: its terms progress, lateral, time, comfort, collision, off path,
    success (``envs.rewards.REWARD_TERMS`` order) written to ``out[:7]``; returns their sum."""
    r_prog = r[R_W_PROGRESS] * progress_m / r[R_LEN]
    la = abs(lat) / r[R_LAT_SCALE]
    cap = r[R_LAT_CAP]
    r_lat = -r[R_W_LATERAL] * (la if la < cap else cap) * step_len / r[R_LEN]
    r_time = r[R_TIME]
    r_comf = -r[R_W_COMFORT] * abs(steer_change) / r[R_MAX_STEER]
    r_coll = -r[R_W_COLLISION] if collided else 0.0
    r_off = -r[R_W_OFF_PATH] if code == C_OFF_PATH else 0.0
    r_succ = r[R_W_SUCCESS] if success else 0.0
    out[0], out[1], out[2], out[3] = r_prog, r_lat, r_time, r_comf
    out[4], out[5], out[6] = r_coll, r_off, r_succ
    return r_prog + r_lat + r_time + r_comf + r_coll + r_off + r_succ


@njit(cache=_CACHED)
def in_windows(s: float, windows: np.ndarray) -> bool:
    """Whether arc length ``s`` lies in one of the closed ``windows`` (rows a, b)."""
    for j in range(windows.shape[0]):
        if windows[j, 0] <= s <= windows[j, 1]:
            return True
    return False


@njit(cache=_CACHED)
def observe(
    sv: np.ndarray, tv: np.ndarray, ev: np.ndarray, fbuf: np.ndarray, lay: np.ndarray,
) -> np.ndarray:
    """The observation now (:func:`~tractor_gym.kernels.encode_observation` of the last
    reading, its projection, the last command and action)."""
    return kernels.encode_observation(
        sv[S_SENSED], sv[S_SENSED + 1], sv[S_SENSED + 2], sv[S_MEAS_X], sv[S_MEAS_Y],
        sv[S_MEAS_H], tv[T_V], tv[T_DELTA], ev[E_STEER_CMD], ev[E_A0], ev[E_A1], ev[E_OBS:],
        _f1(fbuf, lay, F_OBS_GRID), _f1(fbuf, lay, F_OBS_OFFSETS),
        _f2(fbuf, lay, F_OBS_OBSTACLES), _f2(fbuf, lay, F_OBS_WINDOWS),
        _f1(fbuf, lay, F_OBS_LOW), _f1(fbuf, lay, F_OBS_HIGH),
    )


@njit(cache=_CACHED)
def begin_step(
    sv: np.ndarray, tv: np.ndarray, ev: np.ndarray, fbuf: np.ndarray, lay: np.ndarray,
    first: float, v_cmd: float, fifo: np.ndarray, normals: np.ndarray, poses: np.ndarray,
) -> tuple[float, float, float]:
    """The start of the env's step: the steering command (pure pursuit from the last reading
    to the goal point ``first`` m ahead, or ``first`` rad itself), then the physics substeps
    with it and ``v_cmd`` m/s (``poses`` rows: the substep poses). Returns (steering command
    rad, goal x, goal y; 0 without pursuit)."""
    gx = gy = 0.0
    if ev[E_PURSUIT] != 0.0:
        steer, gx, gy = kernels.pursuit_command(
            sv[S_SENSED], first, sv[S_MEAS_X], sv[S_MEAS_Y], sv[S_MEAS_H],
            _f1(fbuf, lay, F_AGENT_X), _f1(fbuf, lay, F_AGENT_Y), _f1(fbuf, lay, F_AGENT_SS),
            _f1(fbuf, lay, F_AGENT_HH), ev[E_WHEELBASE], ev[E_MAX_STEER],
        )
    else:
        steer = first
    vehicle_substeps(tv, steer, v_cmd, int(sv[S_NSUB]), ev[E_MAX_STEER], ev[E_MAX_SPEED], fifo,
                     normals, poses)
    return steer, gx, gy


@njit(cache=_CACHED)
def end_step(
    sv: np.ndarray, tv: np.ndarray, ev: np.ndarray, fbuf: np.ndarray, ibuf: np.ndarray,
    lay: np.ndarray, w: np.ndarray, series: np.ndarray, x0: float, y0: float, steer: float,
    gx: float, gy: float, first: float, v_cmd: float, a0: float, a1: float, clipped: bool,
    collided: bool, boundary: bool, contact_t: float, contact_index: int,
) -> tuple[np.ndarray, np.ndarray, float, bool, bool, bool]:
    """The end of the env's step after the substeps (and, when the prefilter asked for it,
    pymunk's swept test: ``collided``, ``boundary``, ``contact_t`` s, ``contact_index``, -1
    where none): :func:`finish_step`, the recorder's counters and its series row (``series``
    row ``steps``; ``E_ROWS`` and ``E_CLIPPED`` count it and a clipped action at the end),
    :func:`episode_end`, :func:`reward_terms`, the step-info row (``ROW_*``)
    and :func:`observe`. Returns (observation, row, reward, terminated, truncated, whether
    the exact polygon distance was needed)."""
    row = np.empty(ROW_WIDTH)
    obs, reward, terminated, truncated, need = _end_into(
        sv, tv, ev, fbuf, ibuf, lay, w, series, x0, y0, steer, gx, gy, first, v_cmd, a0, a1,
        clipped, collided, boundary, contact_t, contact_index, row)
    return obs, row, reward, terminated, truncated, need


@njit(cache=_CACHED)
def _end_into(
    sv: np.ndarray, tv: np.ndarray, ev: np.ndarray, fbuf: np.ndarray, ibuf: np.ndarray,
    lay: np.ndarray, w: np.ndarray, series: np.ndarray, x0: float, y0: float, steer: float,
    gx: float, gy: float, first: float, v_cmd: float, a0: float, a1: float, clipped: bool,
    collided: bool, boundary: bool, contact_t: float, contact_index: int, row: np.ndarray,
) -> tuple[np.ndarray, float, bool, bool, bool]:
    """:func:`end_step` writing the step-info row into ``row``; returns (observation, reward,
    terminated, truncated, whether the exact polygon distance was needed)."""
    prev = ev[E_STEER_CMD]
    ev[E_STEER_CMD] = steer
    ev[E_A0], ev[E_A1] = a0, a1
    ev[E_GX], ev[E_GY] = gx, gy
    step_len, s_true, lat, he, ds, need = finish_step(sv, tv, fbuf, ibuf, lay, w, x0, y0,
                                                      collided)
    t = sv[S_TIME]
    clearance = sv[S_CLEARANCE]
    # the recorder's counters and series
    ev[E_PATH_LEN] += step_len
    if collided:
        ev[E_COLLISIONS] += 1.0
        if ev[E_FIRST_COLL_T] != ev[E_FIRST_COLL_T]:
            ev[E_FIRST_COLL_T] = contact_t
    if clearance < ev[E_MIN_CLEAR]:
        ev[E_MIN_CLEAR] = clearance
    k = int(sv[S_STEPS])
    series[k, H_T], series[k, H_X], series[k, H_Y] = t, tv[T_X], tv[T_Y]
    series[k, H_HEADING], series[k, H_LAT], series[k, H_HEADING_ERR] = tv[T_PHI], lat, he
    series[k, H_STEER] = tv[T_DELTA]
    series[k, H_IN_DETOUR] = 1.0 if in_windows(s_true, _f2(fbuf, lay, F_WINDOWS_TRUE)) else 0.0
    r = ev[E_RULES:E_OBS]
    terminated, truncated, code, success, reached_end = episode_end(
        r, collided, boundary, s_true, lat, ev[E_COLLISIONS], ev[E_PATH_LEN], t)
    ev[E_REACHED_END] = 1.0 if reached_end else 0.0
    reward = reward_terms(r, ds, lat, step_len, steer - prev, collided, code, success,
                          row[ROW_REWARDS:ROW_CLIPPED])
    row[ROW_T] = t
    row[ROW_TRUE_POSE], row[ROW_TRUE_POSE + 1], row[ROW_TRUE_POSE + 2] = (
        tv[T_X], tv[T_Y], tv[T_PHI])
    row[ROW_TRUE_LAT], row[ROW_TRUE_HEADING] = lat, he
    row[ROW_SENSED_POSE], row[ROW_SENSED_POSE + 1], row[ROW_SENSED_POSE + 2] = (
        sv[S_MEAS_X], sv[S_MEAS_Y], sv[S_MEAS_H])
    row[ROW_SPEED], row[ROW_STEER] = tv[T_V], tv[T_DELTA]
    row[ROW_STEER_CMD], row[ROW_TARGET_SPEED] = steer, v_cmd
    row[ROW_LOOKAHEAD] = first if ev[E_PURSUIT] != 0.0 else 0.0
    row[ROW_LOOKAHEAD_POINT], row[ROW_LOOKAHEAD_POINT + 1] = gx, gy
    row[ROW_PROGRESS] = sv[S_S_PROGRESS] / r[R_LEN]
    row[ROW_CLEARANCE] = clearance
    cost = 1.0 if collided else 0.0
    row[ROW_COLLISION] = row[ROW_COST] = cost
    row[ROW_COLLISION_T] = contact_t if collided else -1.0
    row[ROW_BOUNDARY] = 1.0 if collided and boundary else 0.0
    row[ROW_COLLISION_INDEX] = float(contact_index) if collided else -1.0
    row[ROW_SUCCESS] = 1.0 if success else 0.0
    row[ROW_CLIPPED] = 1.0 if clipped else 0.0
    row[ROW_TERMINATION] = float(code) if terminated or truncated else 0.0
    obs = observe(sv, tv, ev, fbuf, lay)
    ev[E_ROWS] += 1.0  # the recorder's row and clip count, once the step has succeeded
    if clipped:
        ev[E_CLIPPED] += 1.0
    return obs, reward, terminated, truncated, need


@njit(cache=_CACHED)
def env_step(
    sv: np.ndarray, tv: np.ndarray, ev: np.ndarray, fbuf: np.ndarray, ibuf: np.ndarray,
    lay: np.ndarray, fifo: np.ndarray, normals: np.ndarray, w: np.ndarray, poses: np.ndarray,
    series: np.ndarray, first: float, v_cmd: float, a0: float, a1: float, clipped: bool,
) -> tuple[np.ndarray, np.ndarray, float, bool, bool, bool]:
    """The env's whole step when the prefilter ruled contact out (``sv[S_SWEEP]`` 0):
    :func:`begin_step` then :func:`end_step` without contact, in one call."""
    x0, y0 = tv[T_X], tv[T_Y]
    steer, gx, gy = begin_step(sv, tv, ev, fbuf, lay, first, v_cmd, fifo, normals, poses)
    return end_step(sv, tv, ev, fbuf, ibuf, lay, w, series, x0, y0, steer, gx, gy, first,
                    v_cmd, a0, a1, clipped, False, False, -1.0, -1)


# --------------------------------------------------------------------------------------------------
# the batched env's step (envs.vector.TractorAvoidVectorEnv.step)
# --------------------------------------------------------------------------------------------------
# what batch_step did with each sub-env (bits of its status)
B_SKIPPED = 0  # not asked to step (inactive)
B_STEPPED = 1  # stepped here, outputs written
B_PYTHON = 2  # not stepped: it needs Python (pymunk's swept test, new random numbers, a grown
# series buffer); the caller steps it with the scalar env's own step
B_NEED = 4  # stepped, and the exact polygon distance moved the world's pose (set it back)
B_ENDED = 8  # stepped, and the episode ended (terminated or truncated)


@njit(cache=_CACHED)
def list_filled(arr: np.ndarray, n: int) -> List:
    """A typed list of ``n`` references to ``arr`` (for :func:`batch_step`; compiled and cached
    here, where numba's own typed-list methods would compile anew in every process)."""
    out = List()
    for _ in range(n):
        out.append(arr)
    return out


@njit(cache=_CACHED)
def list_set(lst: List, k: int, arr: np.ndarray) -> None:
    """``lst[k] = arr`` for a typed list of :func:`list_filled` (compiled and cached here)."""
    lst[k] = arr


@njit(cache=_CACHED)
def batch_step(
    active: np.ndarray, acts: np.ndarray, amap: np.ndarray, sv: np.ndarray, tv: np.ndarray,
    ev: np.ndarray, fbufs: List, ibufs: List, lays: List, fifos: List, normals: List, ws: List,
    poses: List, series: List,
    obs_out: np.ndarray, rows_out: np.ndarray, rewards: np.ndarray, terminated: np.ndarray,
    truncated: np.ndarray, status: np.ndarray,
) -> int:
    """One env step of every ``active`` sub-env that needs no Python, in one call: sub-env
    ``k``'s state is row ``k`` of ``sv`` / ``tv`` / ``ev`` (``S_*``, ``T_*``, ``E_*``), its
    episode's arrays entry ``k`` of the typed lists, its raw action ``acts[k]`` (float64),
    mapped with ``amap[k]`` (first low, first high, speed low m/s, speed high m/s; as
    ``envs.actions.ActionMapper.map_unit``). A sub-env whose prefilter cannot rule contact out
    (``S_SWEEP``) or that sweeps every step (``S_FORCE``), whose random numbers are used up (``T_READY`` 0) or whose series buffer is
    full gets ``B_PYTHON`` and is left as it was; the others run :func:`begin_step` and the end
    of :func:`end_step` (the scalar env's :func:`env_step`) and write the observation, the step-info row, the reward and the
    flags into row ``k`` of the outputs. ``status[k]``: ``B_*`` bits. Returns the count stepped."""
    done = 0
    for k in range(active.shape[0]):
        if not active[k]:
            status[k] = B_SKIPPED
            continue
        s, t, e = sv[k], tv[k], ev[k]
        ser = series[k]
        if (s[S_SWEEP] != 0.0 or s[S_FORCE] != 0.0 or t[T_READY] <= 0.0
                or e[E_ROWS] + 1.0 > ser.shape[0]):
            status[k] = B_PYTHON
            continue
        t[T_READY] -= 1.0  # Tractor.prepare's answer from its last one
        a0, a1 = acts[k, 0], acts[k, 1]
        c0 = -1.0 if a0 < -1.0 else (1.0 if a0 > 1.0 else a0)
        c1 = -1.0 if a1 < -1.0 else (1.0 if a1 > 1.0 else a1)
        clipped = c0 != a0 or c1 != a1
        m = amap[k]
        first = m[0] + 0.5 * (c0 + 1.0) * (m[1] - m[0])
        v_cmd = m[2] + 0.5 * (c1 + 1.0) * (m[3] - m[2])
        fbuf, lay = fbufs[k], lays[k]
        x0, y0 = t[T_X], t[T_Y]
        steer, gx, gy = begin_step(s, t, e, fbuf, lay, first, v_cmd, fifos[k], normals[k],
                                   poses[k])
        obs, reward, te, tr, need = _end_into(
            s, t, e, fbuf, ibufs[k], lay, ws[k], ser, x0, y0, steer, gx, gy, first, v_cmd, c0,
            c1, clipped, False, False, -1.0, -1, rows_out[k])
        for j in range(obs.shape[0]):
            obs_out[k, j] = obs[j]
        rewards[k] = reward
        terminated[k] = te
        truncated[k] = tr
        status[k] = B_STEPPED | (B_NEED if need else 0) | (B_ENDED if te or tr else 0)
        done += 1
    return done

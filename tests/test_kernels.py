"""The compiled kernels give, bit for bit, the numbers of the same code run by the Python
interpreter (``py_func``): no fastmath, no fused multiply-add, libm's sin/cos/tan."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tractor_gym import kernels
from tractor_gym.envs.tractor_avoid import TractorAvoidEnv
from tractor_gym.geometry import ReferencePath, wrap_angle
from tractor_gym.vehicle import Realism, Tractor, load_vehicle


def _params(rk4: bool, nd: int, rate: float, walk: float) -> np.ndarray:
    p = np.empty(kernels.N_PHYSICS_PARAMS)
    p[kernels.P_DT] = 0.01
    p[kernels.P_INV_L] = 1.0 / 2.3
    p[kernels.P_N_DELAY] = nd
    p[kernels.P_STEER_GAIN] = 1.0 - math.exp(-0.01 / 0.15)
    p[kernels.P_STEER_STEP] = rate * 0.01
    p[kernels.P_SPEED_GAIN] = 1.0 - math.exp(-0.01 / 0.5)
    p[kernels.P_ACCEL_STEP] = 0.8 * 0.01
    p[kernels.P_WALK_STEP] = walk * 0.1
    p[kernels.P_WALK_MAX] = 0.03
    p[kernels.P_BIAS] = 0.01
    p[kernels.P_RK4] = 1.0 if rk4 else 0.0
    return p


@settings(max_examples=30, deadline=None, derandomize=True)
@given(
    rk4=st.booleans(), nd=st.integers(0, 4), rate=st.sampled_from([0.3, 2.0, math.inf]),
    walk=st.sampled_from([0.0, 0.02]), seed=st.integers(0, 2**32),
)
def test_physics_substeps_compiled_equals_interpreted(rk4, nd, rate, walk, seed):
    rng = np.random.default_rng(seed)
    p = _params(rk4, nd, rate, walk)
    normals = rng.standard_normal(400)
    fifo_a, fifo_b = np.zeros(nd), np.zeros(nd)
    poses_a, poses_b = np.empty((10, 3)), np.empty((10, 3))
    sa = sb = (1.0, -2.0, 3.1, 0.0, 0.5, 0.0, 0, 0)
    for _ in range(40):
        sc, vc = float(rng.uniform(-0.6, 0.6)), float(rng.uniform(0.0, 3.0))
        sa = kernels.physics_substeps(*sa, sc, vc, 10, p, fifo_a, normals, poses_a)
        sb = kernels.physics_substeps.py_func(*sb, sc, vc, 10, p, fifo_b, normals, poses_b)
        assert tuple(map(float, sa)) == tuple(map(float, sb))
        np.testing.assert_array_equal(poses_a, poses_b)
        np.testing.assert_array_equal(fifo_a, fifo_b)
        assert -math.pi <= sa[2] < math.pi


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32))
def test_project_near_compiled_equals_interpreted(seed):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 3.0 * math.pi, 400)
    path = ReferencePath.from_samples(8.0 * t, 5.0 * np.sin(t))
    args = path._kernel_args()
    hint = 0
    for x in np.linspace(-5.0, 80.0, 60):
        y = float(rng.uniform(-8.0, 8.0))
        a = kernels.project_near(float(x), y, hint, 3, *args)
        b = kernels.project_near.py_func(float(x), y, hint, 3, *args)
        assert tuple(map(float, a)) == tuple(map(float, b))
        full = path.project(float(x), y)
        if a[4] == full.index:  # the same segment: the same projection as the full search
            assert a[0] == full.s and a[1] == full.lateral_error
        hint = a[4]


def test_tractor_refills_slip_normals_in_sequence():
    """Normals drawn ahead in blocks (the kernel needs n of them at once) follow the generator's
    one sequence: a run in steps of 7 equals a run in steps of 1."""
    params = load_vehicle("df2204")[0]
    realism = Realism(
        dead_time_s=0.03, steer_tau_s=0.1, slip_walk_sigma_rad=0.02, slip_max_rad=0.05
    )
    a, b = Tractor(params, realism), Tractor(params, realism)
    a.reset(0.0, 0.0, 0.0, 1.0, np.random.default_rng(3))
    b.reset(0.0, 0.0, 0.0, 1.0, np.random.default_rng(3))
    for k in range(600):
        a.step_n(0.1 * math.sin(k / 9), 1.5, 7)
        for _ in range(7):
            b.step_n(0.1 * math.sin(k / 9), 1.5, 1)
    assert a.state == b.state


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32), m=st.integers(0, 6))
def test_circle_clearance_compiled_equals_interpreted(seed, m):
    rng = np.random.default_rng(seed)
    circles = np.column_stack([rng.uniform(-20, 20, (m, 2)), rng.uniform(0.2, 3.0, m)])
    is_circle = rng.uniform(size=m) < 0.5
    rects = np.array([[-1.0, 4.8, -1.45, 1.45], [-3.5, -2.0, -1.5, 1.5]])
    for _ in range(30):
        x, y, h = (float(v) for v in rng.uniform(-15, 15, 3))
        c, s = math.cos(h), math.sin(h)
        a = kernels.circle_clearance(x, y, c, s, circles, is_circle, rects, 5.0)
        b = kernels.circle_clearance.py_func(x, y, c, s, circles, is_circle, rects, 5.0)
        assert a == b
        qx, qy = (float(v) for v in rng.uniform(-6, 6, 2))
        assert kernels.box_point_distance(qx, qy, -1.0, 4.8, -1.45, 1.45) == (
            kernels.box_point_distance.py_func(qx, qy, -1.0, 4.8, -1.45, 1.45)
        )


def test_wrap_angle_equals_geometry_bit_for_bit():
    rng = np.random.default_rng(5)
    vals = [*rng.uniform(-12.0, 12.0, 3000).tolist(), math.pi, -math.pi, 0.0, -0.0, 3 * math.pi]
    for a in vals:
        w = kernels.wrap_angle(a)
        assert math.copysign(1.0, w) == math.copysign(1.0, wrap_angle(a)) and w == wrap_angle(a)


@settings(max_examples=6, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32), action_type=st.sampled_from(["pursuit", "steering"]))
def test_encode_observation_compiled_equals_interpreted(seed, action_type):
    """The observation of whole episodes (random actions: obstacles near and far, detour
    windows ahead and behind) is the interpreted kernel's, bit for bit."""
    env = TractorAvoidEnv(config={"split": "test", "action_type": action_type}, plan_store=False)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed, options={"index": seed % 20})
    enc = env._encoder
    for _ in range(300):
        obs, _, te, tr, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        sim, m = env.sim, env.sim.measurement
        args = (
            sim.sensed[0], sim.sensed[1], sim.sensed[2], m.x_m, m.y_m, m.heading_rad,
            m.speed_mps, m.steer_rad, env._steer_cmd, *env._last_action, enc._kparams,
            enc._curv_grid, enc._curv_offsets, enc._obstacles, enc._windows, enc._low, enc._high,
        )
        a = kernels.encode_observation(*args)
        b = kernels.encode_observation.py_func(*args)
        np.testing.assert_array_equal(a, obs)
        np.testing.assert_array_equal(a, b)
        assert a.dtype == b.dtype == np.float32
        if te or tr:
            break


def test_all_names_every_public_kernel_and_constant():
    tree = ast.parse(Path(kernels.__file__).read_text())
    public = {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}
    public |= {t.id for node in tree.body if isinstance(node, ast.Assign)
               for t in node.targets if isinstance(t, ast.Name)}
    public = {n for n in public if not n.startswith("_")}
    assert {"encode_observation", "wrap_angle", "O_GRID", "N_OBS_PARAMS"} <= public
    assert sorted(kernels.__all__) == sorted(public)

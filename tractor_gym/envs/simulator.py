"""One TractorAvoid-v0 episode's physics: the vehicle, the collision world and the truth.

:class:`EpisodeSimulator` advances the :class:`~tractor_gym.vehicle.Tractor` through the physics
substeps of one control step, checks them for contact (swept, with a conservative prefilter
that skips steps far from everything), projects the true pose on the verified path and the
sensed pose on the agent's reference, each step in one or two compiled calls
(:mod:`tractor_gym.step_kernel`): :meth:`EpisodeSimulator.step` for the physics alone,
:meth:`EpisodeSimulator.env_step` for the env's whole step, whose reward and observation
constants the env passes in (their formulas live in the step kernel). Picklable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tractor_gym import kernels
from tractor_gym import step_kernel as sk
from tractor_gym.collision import CollisionWorld
from tractor_gym.geometry import ReferencePath
from tractor_gym.vehicle import (
    Measurement,
    Realism,
    Tractor,
    VehicleParams,
    VehicleState,
    step_commands,
)

__all__ = ["EpisodeSimulator", "StepOutcome", "episode_pack"]

# Slack (m) added to the most any vehicle point can move in a control step, so that rounding in
# the pose and distance arithmetic cannot make the sweep prefilter skip a contact.
_SWEEP_MARGIN_M = 0.05
# the env's arrays of env_step follow the simulator's 20 in the pack (step_kernel.F_OBS_GRID..)
_N_ENV_ARRAYS = sk.N_ENV_FLOAT_ARRAYS - sk.F_OBS_GRID


@dataclass(slots=True)
class StepOutcome:
    """What one control step did (true state, contact, truth on the verified path); read-only by
    convention (slots, not frozen: it is built every step)."""

    state: VehicleState
    step_length_m: float  # straight-line distance of the rear axle over the step
    collided: bool
    boundary_hit: bool
    contact_time_s: float | None
    contact_index: int | None  # obstacle / edge index when collision_terminal (else None)
    s_true_m: float  # arc length of the true pose on the verified path (unclamped)
    lateral_error_m: float  # true signed lateral error on the verified path
    heading_error_rad: float  # true heading - path heading, wrapped
    progress_m: float  # change of the clamped arc length over the step
    clearance_m: float  # min distance to the obstacles after the step (0 on contact)


class EpisodeSimulator:
    """The vehicle on one scenario: physics substeps, swept contact test, truth projection.

    ``true_ref`` is the verified path (progress, lateral error, termination); ``agent_ref`` the
    agent's reference extended past its end (sensed projection, pure pursuit). ``env_arrays``:
    the env's constant arrays for :meth:`env_step` (``step_kernel.F_OBS_GRID``.. order).
    ``pack``: :func:`episode_pack` of these same parts, where the caller keeps it (the env: in
    its scenario cache entry, beside ``env_arrays``); built here when None.
    """

    def __init__(
        self,
        params: VehicleParams,
        realism: Realism,
        world: CollisionWorld,
        true_ref: ReferencePath,
        agent_ref: ReferencePath,
        start: tuple[float, float, float],
        speed_mps: float,
        physics_hz: int,
        control_hz: int,
        collision_terminal: bool,
        noise_rng: np.random.Generator,
        env_arrays: tuple[np.ndarray, ...] | None = None,
        pack: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self.params = params
        self.world = world
        self.true_ref = true_ref
        self.agent_ref = agent_ref
        self.collision_terminal = collision_terminal
        self.physics_dt_s = 1.0 / physics_hz
        self.n_substeps = physics_hz // control_hz
        self.control_dt_s = self.n_substeps * self.physics_dt_s
        self._L = params.wheelbase_m
        self._max_steer = params.max_steer_rad
        self._true_len = true_ref.length
        self._agent_path = agent_ref.sampled_arrays()  # (x, y, s, heading) for pursuit_command
        self._true_proj = true_ref.projection_args()  # for truth_step
        # Sweep prefilter: in one control step every vehicle point moves at most
        # v_max T (1 + r_veh tan(max_steer) / L) (translation plus rotation about the rear axle),
        # so a step that starts farther than that from everything cannot touch anything.
        self.step_reach_m = (
            params.max_speed_mps
            * self.control_dt_s
            * (1.0 + world.vehicle_radius_m * math.tan(self._max_steer) / self._L)
            + _SWEEP_MARGIN_M
        )

        x0, y0, h0 = start
        self.tractor = Tractor(params, realism, self.physics_dt_s)
        self.tractor.reset(x0, y0, h0, speed_mps, noise_rng)
        world.set_pose(x0, y0, h0)
        self._in_contact: tuple[str, int] | None = None
        if env_arrays is not None and len(env_arrays) != _N_ENV_ARRAYS:
            raise ValueError(f"env_arrays must be {_N_ENV_ARRAYS} arrays (step_kernel.F_OBS_GRID"
                             f".. order), got {len(env_arrays)}")
        self._has_env_arrays = env_arrays is not None
        self._poses = np.empty((self.n_substeps, 3))  # env_step's substep poses
        self._pack = (pack if pack is not None
                      else episode_pack(world, true_ref, agent_ref, env_arrays))
        sv = self._sv = np.zeros(sk.N_SIM_STATE)
        sv[sk.S_NSUB] = self.n_substeps
        sv[sk.S_CONTROL_DT] = self.control_dt_s
        sv[sk.S_TRUE_LEN] = self._true_len
        sv[sk.S_REACH] = self.step_reach_m
        sv[sk.S_RANGE] = world.clearance_range_m
        sv[sk.S_MARGIN] = world.step_arrays()[2]
        sv[sk.S_VEHICLE_RADIUS] = world.vehicle_radius_m
        sv[sk.S_TRUE_WINDOW] = true_ref.projection_args()[0]
        sv[sk.S_AGENT_WINDOW] = agent_ref.projection_args()[0]
        m = self.tractor.measure()
        sv[sk.S_MEAS_X], sv[sk.S_MEAS_Y], sv[sk.S_MEAS_H] = m.x_m, m.y_m, m.heading_rad
        p = agent_ref.project(m.x_m, m.y_m)
        sv[sk.S_SENSED:sk.S_SENSED + 5] = (p.s, p.lateral_error, p.path_heading, p.curvature,
                                           p.index)
        st = self.tractor.state
        tp = true_ref.project(st.x_m, st.y_m)
        self.initial_truth = tp
        sv[sk.S_TRUE_IDX] = tp.index
        sv[sk.S_S_PROGRESS] = min(max(tp.s, 0.0), self._true_len)
        clearance, gap = world.obstacle_clearance(st.x_m, st.y_m, st.heading_rad)
        sv[sk.S_CLEARANCE] = clearance
        sv[sk.S_SWEEP] = world.could_touch(st.x_m, st.y_m, st.heading_rad, self.step_reach_m, gap)

    # ------------------------------------------------------------------------------- state
    @property
    def steps(self) -> int:
        """Control steps since reset."""
        return int(self._sv[sk.S_STEPS])

    @property
    def time_s(self) -> float:
        """Simulated time since reset, s."""
        return float(self._sv[sk.S_TIME])

    @property
    def pose(self) -> tuple[float, float, float]:
        """The true (x m, y m, heading rad) of the rear axle."""
        return self.tractor.pose

    @property
    def s_progress_m(self) -> float:
        """Arc length of the true pose on the verified path, clamped to [0, length], m."""
        return float(self._sv[sk.S_S_PROGRESS])

    @property
    def clearance_m(self) -> float:
        """Least distance to the obstacles at the last step's end (0 on contact), m."""
        return float(self._sv[sk.S_CLEARANCE])

    @property
    def measurement(self) -> Measurement:
        """The last sensor reading (the sensed rear-axle pose; speed and steering exact)."""
        sv, tv = self._sv, self.tractor.state_array
        return Measurement(float(sv[sk.S_MEAS_X]), float(sv[sk.S_MEAS_Y]),
                           float(sv[sk.S_MEAS_H]), float(tv[sk.T_V]), float(tv[sk.T_DELTA]))

    @property
    def sensed(self) -> tuple[float, float, float, float, int]:
        """(s, lateral error, path heading, curvature, segment index) of the sensed pose on the
        agent's reference."""
        s, lat, ph, k, idx = self._sv[sk.S_SENSED:sk.S_SENSED + 5].tolist()
        return s, lat, ph, k, int(idx)

    @property
    def sweep_every_step(self) -> bool:
        """True: sweep every substep (the check that the prefilter does not matter). Kept in the
        state (``S_FORCE``), so the batched env's compiled step sees it too; False at reset."""
        return bool(self._sv[sk.S_FORCE])

    @sweep_every_step.setter
    def sweep_every_step(self, on: bool) -> None:
        self._sv[sk.S_FORCE] = 1.0 if on else 0.0

    def adopt_state(self, sv_out: np.ndarray, tv_out: np.ndarray) -> None:
        """Move the simulator's state (``S_*``) and the vehicle's (``T_*``) into ``sv_out`` and
        ``tv_out`` (e.g. rows of a batched env's arrays) and keep them there."""
        sv_out[:] = self._sv
        self._sv = sv_out
        self.tractor.adopt_state(tv_out)

    def holds_state(self, sv: np.ndarray, tv: np.ndarray) -> bool:
        """Whether the state arrays are stored in ``sv`` and ``tv`` (the same memory;
        :meth:`adopt_state`)."""
        return (self._sv.ctypes.data == sv.ctypes.data
                and self.tractor.state_array.ctypes.data == tv.ctypes.data)

    @property
    def kernel_arrays(self) -> tuple[np.ndarray, ...]:
        """(float buffer, int buffer, layout, FIFO, slip normals, sensor normals, substep poses):
        the arrays :func:`~tractor_gym.step_kernel.env_step` reads now (the normals change when
        :meth:`Tractor.prepare` draws more)."""
        return (*self._pack, *self.tractor.random_arrays, self._poses)

    def after_free_steps(self) -> None:
        """What a step the prefilter ruled contact out of leaves behind (no contact in progress),
        for a caller that stepped :func:`~tractor_gym.step_kernel.env_step` itself."""
        self._in_contact = None

    def place_world(self) -> None:
        """Put the collision world back at the vehicle's pose (after a compiled step that needed
        the exact polygon distance, as :meth:`env_step` does)."""
        self.world.set_pose(*self.tractor.pose)

    # ------------------------------------------------------------------------------- commands
    def pursuit_steer(self, lookahead_m: float) -> tuple[float, float, float]:
        """(steering command rad, goal x, goal y): pure pursuit from the sensed pose to the
        Euclidean goal point ``lookahead_m`` ahead on the agent's reference (one compiled call,
        :func:`~tractor_gym.kernels.pursuit_command`: :meth:`ReferencePath.goal_point_near` and
        :func:`~tractor_gym.control.pure_pursuit_steer`)."""
        sv = self._sv
        return kernels.pursuit_command(
            float(sv[sk.S_SENSED]), lookahead_m, float(sv[sk.S_MEAS_X]), float(sv[sk.S_MEAS_Y]),
            float(sv[sk.S_MEAS_H]), *self._agent_path, self._L, self._max_steer,
        )

    # ------------------------------------------------------------------------------- physics
    def _contact(self, poses: np.ndarray, t0: float) -> tuple[bool, bool, float | None, int | None]:
        """The swept contact test of the substep poses (rows x, y, heading) of the control step
        that started at ``t0`` s: (collided, boundary, contact time, contact index)."""
        dt = self.physics_dt_s
        world = self.world
        if self.collision_terminal:
            hit = world.sweep(poses)
            if hit is None:
                return False, False, None, None
            c = world.last_contact
            boundary = c is not None and c.target == "boundary"
            return True, boundary, t0 + (hit + 1) * dt, None if c is None else int(c.index)
        collided = False
        contact_t = None
        for i, (px, py, ph) in enumerate(poses.tolist()):
            world.set_pose(px, py, ph)
            c = world.query()
            if c is None:
                self._in_contact = None
                continue
            ident = (c.target, c.index)
            if c.target == "boundary":
                return True, True, t0 + (i + 1) * dt, None
            if ident != self._in_contact:
                self._in_contact = ident
                if not collided:
                    collided = True
                    contact_t = t0 + (i + 1) * dt
        return collided, False, contact_t, None

    def step(self, steer_cmd: float, speed_cmd: float) -> StepOutcome:
        """Hold ``steer_cmd`` (rad) and ``speed_cmd`` (m/s) for one control step (saturated as
        :meth:`Tractor.step_n` does; a non-number or non-finite command is a ValueError)."""
        steer_cmd, speed_cmd = step_commands(steer_cmd, speed_cmd)
        tr = self.tractor
        n = self.n_substeps
        fifo, normals, w = tr.prepare(n)
        sv, tv = self._sv, tr.state_array
        fbuf, ibuf, lay = self._pack
        poses = tr.pose_buffer(n)
        p = self.params
        if sv[sk.S_SWEEP] or sv[sk.S_FORCE]:
            x0, y0 = float(tv[sk.T_X]), float(tv[sk.T_Y])
            t0 = float(sv[sk.S_TIME])
            sk.vehicle_substeps(tv, steer_cmd, speed_cmd, n, p.max_steer_rad, p.max_speed_mps,
                                fifo, normals, poses)
            collided, boundary, contact_t, contact_index = self._contact(poses[:n], t0)
            step_len, s_true, e_true, he_true, ds, need = sk.finish_step(
                sv, tv, fbuf, ibuf, lay, w, x0, y0, collided
            )
        else:  # no contact is possible during this step
            self._in_contact = None
            collided = boundary = False
            contact_t = contact_index = None
            step_len, s_true, e_true, he_true, ds, need = sk.free_step(
                sv, tv, fbuf, ibuf, lay, steer_cmd, speed_cmd, p.max_steer_rad,
                p.max_speed_mps, fifo, normals, w, poses,
            )
        if need:  # where CollisionWorld.obstacle_clearance leaves the world
            self.world.set_pose(*tr.pose)
        return StepOutcome(
            tr.state, step_len, collided, boundary, contact_t, contact_index,
            s_true, e_true, he_true, ds, float(sv[sk.S_CLEARANCE]),
        )

    def env_step(
        self, ev: np.ndarray, series: np.ndarray, first: float, v_cmd: float, a0: float,
        a1: float, clipped: bool,
    ) -> tuple[np.ndarray, np.ndarray, float, bool, bool]:
        """The env's whole step (:func:`tractor_gym.step_kernel.env_step`, or, when the
        prefilter cannot rule contact out, :func:`~tractor_gym.step_kernel.begin_step`, the swept
        test and :func:`~tractor_gym.step_kernel.end_step`) with the env's episode array ``ev``
        (its rules and observation constants), the recorder's ``series``, the mapped action
        (``first``: look-ahead m or steering rad, ``v_cmd`` m/s) and the clipped action (a0, a1,
        ``clipped``). Needs the pack with the env's arrays (``env_arrays`` at construction).
        Returns (observation, step-info row, reward, terminated, truncated)."""
        if not self._has_env_arrays:
            raise RuntimeError("env_step needs the env's arrays: pass env_arrays to the simulator")
        tr = self.tractor
        n = self.n_substeps
        fifo, normals, w = tr.prepare(n)
        sv, tv = self._sv, tr.state_array
        fbuf, ibuf, lay = self._pack
        poses = self._poses
        if sv[sk.S_SWEEP] or sv[sk.S_FORCE]:
            x0, y0 = float(tv[sk.T_X]), float(tv[sk.T_Y])
            t0 = float(sv[sk.S_TIME])
            steer, gx, gy = sk.begin_step(sv, tv, ev, fbuf, lay, first, v_cmd, fifo, normals,
                                          poses)
            collided, boundary, contact_t, contact_index = self._contact(poses[:n], t0)
            obs, row, reward, terminated, truncated, need = sk.end_step(
                sv, tv, ev, fbuf, ibuf, lay, w, series, x0, y0, steer, gx, gy, first, v_cmd,
                a0, a1, clipped, collided, boundary, -1.0 if contact_t is None else contact_t,
                -1 if contact_index is None else contact_index,
            )
        else:  # no contact is possible during this step
            self._in_contact = None
            obs, row, reward, terminated, truncated, need = sk.env_step(
                sv, tv, ev, fbuf, ibuf, lay, fifo, normals, w, poses, series, first, v_cmd, a0,
                a1, clipped,
            )
        if need:  # where CollisionWorld.obstacle_clearance leaves the world
            self.place_world()
        return obs, row, reward, terminated, truncated


def episode_pack(
    world: CollisionWorld, true_ref: ReferencePath, agent_ref: ReferencePath,
    env_arrays: tuple[np.ndarray, ...] | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The packed constant arrays of :mod:`tractor_gym.step_kernel` for an episode on these
    (shared, immutable) parts (``F_*`` order: the paths, the collision shapes, the agent's
    sampled path, then ``env_arrays``, if given; ~0.2 MB)."""
    floats, ints, _ = world.step_arrays()
    floats = [*true_ref.projection_args()[1:], *agent_ref.projection_args()[1:], *floats,
              *agent_ref.sampled_arrays()]
    if env_arrays is not None:
        floats += env_arrays
    return sk.pack(floats, ints)

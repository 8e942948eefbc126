"""One TractorAvoid-v0 episode's physics: the vehicle, the collision world and the truth.

:class:`EpisodeSimulator` advances the :class:`~tractor_gym.vehicle.Tractor` through the physics
substeps of one control step, checks them for contact (swept, with a conservative prefilter
that skips steps far from everything), projects the true pose on the verified path and the
sensed pose on the agent's reference. It holds no reward or observation logic. Picklable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tractor_gym import kernels
from tractor_gym.collision import CollisionWorld
from tractor_gym.geometry import ReferencePath
from tractor_gym.vehicle import Measurement, Realism, Tractor, VehicleParams, VehicleState

__all__ = ["EpisodeSimulator", "StepOutcome"]

# Slack (m) added to the most any vehicle point can move in a control step, so that rounding in
# the pose and distance arithmetic cannot make the sweep prefilter skip a contact.
_SWEEP_MARGIN_M = 0.05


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
    agent's reference extended past its end (sensed projection, pure pursuit).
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
        self.sweep_every_step = False  # True: sweep every substep (the prefilter must not matter)

        x0, y0, h0 = start
        self.tractor = Tractor(params, realism, self.physics_dt_s)
        self.tractor.reset(x0, y0, h0, speed_mps, noise_rng)
        world.set_pose(x0, y0, h0)
        self.steps = 0
        self.time_s = 0.0
        self._in_contact: tuple[str, int] | None = None
        self.measurement: Measurement = self.tractor.measure()
        m = self.measurement
        p = agent_ref.project(m.x_m, m.y_m)
        #: (s, lateral error, path heading, curvature, index) of the sensed pose on agent_ref
        self.sensed = (p.s, p.lateral_error, p.path_heading, p.curvature, p.index)
        st = self.tractor.state
        self.pose = (st.x_m, st.y_m, st.heading_rad)
        tp = true_ref.project(st.x_m, st.y_m)
        self.initial_truth = tp
        self._true_idx = tp.index
        self.s_progress_m = min(max(tp.s, 0.0), self._true_len)
        self.clearance_m, gap = world.obstacle_clearance(st.x_m, st.y_m, st.heading_rad)
        self._sweep_next = world.could_touch(st.x_m, st.y_m, st.heading_rad, self.step_reach_m, gap)

    # ------------------------------------------------------------------------------- commands
    def pursuit_steer(self, lookahead_m: float) -> tuple[float, float, float]:
        """(steering command rad, goal x, goal y): pure pursuit from the sensed pose to the
        Euclidean goal point ``lookahead_m`` ahead on the agent's reference (one compiled call,
        :func:`~tractor_gym.kernels.pursuit_command`: :meth:`ReferencePath.goal_point_near` and
        :func:`~tractor_gym.control.pure_pursuit_steer`)."""
        m = self.measurement
        return kernels.pursuit_command(
            self.sensed[0], lookahead_m, m.x_m, m.y_m, m.heading_rad, *self._agent_path,
            self._L, self._max_steer,
        )

    # ------------------------------------------------------------------------------- physics
    def _swept_substeps(
        self, steer_cmd: float, speed_cmd: float
    ) -> tuple[VehicleState, bool, bool, float | None, int | None]:
        """The substeps of one control step, each checked for contact: (last state, collided,
        boundary, contact time, contact index)."""
        tr = self.tractor
        t0 = self.time_s
        dt = self.physics_dt_s
        poses: list[tuple[float, float, float]] = []
        st = tr.step_n(steer_cmd, speed_cmd, self.n_substeps, poses)
        world = self.world
        if self.collision_terminal:
            hit = world.sweep(poses)
            if hit is None:
                return st, False, False, None, None
            c = world.last_contact
            boundary = c is not None and c.target == "boundary"
            return st, True, boundary, t0 + (hit + 1) * dt, None if c is None else int(c.index)
        collided = False
        contact_t = None
        for i, (px, py, ph) in enumerate(poses):
            world.set_pose(px, py, ph)
            c = world.query()
            if c is None:
                self._in_contact = None
                continue
            ident = (c.target, c.index)
            if c.target == "boundary":
                return st, True, True, t0 + (i + 1) * dt, None
            if ident != self._in_contact:
                self._in_contact = ident
                if not collided:
                    collided = True
                    contact_t = t0 + (i + 1) * dt
        return st, collided, False, contact_t, None

    def step(self, steer_cmd: float, speed_cmd: float) -> StepOutcome:
        """Hold ``steer_cmd`` (rad) and ``speed_cmd`` (m/s) for one control step."""
        x0, y0, _ = self.pose
        if self._sweep_next or self.sweep_every_step:
            st, collided, boundary, contact_t, contact_index = self._swept_substeps(
                steer_cmd, speed_cmd
            )
        else:  # no contact is possible during this step
            self._in_contact = None
            st = self.tractor.step_n(steer_cmd, speed_cmd, self.n_substeps)
            collided = boundary = False
            contact_t = contact_index = None
        self.steps += 1
        self.time_s = self.steps * self.control_dt_s
        x, y, h = st.x_m, st.y_m, st.heading_rad
        self.pose = (x, y, h)

        # truth on the verified path (one compiled call: step length, projection, clamped s)
        step_len, s_true, e_true, he_true, self.s_progress_m, ds, self._true_idx = (
            kernels.truth_step(
                x, y, h, x0, y0, self._true_idx, *self._true_proj, self._true_len,
                self.s_progress_m,
            )
        )

        # sensors on the agent's reference
        meas = self.tractor.measure()
        self.measurement = meas
        self.sensed = self.agent_ref.project_near(meas.x_m, meas.y_m, self.sensed[4])

        clearance, self._sweep_next = self.world.step_clearance(
            x, y, h, self.step_reach_m, collided
        )
        self.clearance_m = clearance
        return StepOutcome(
            st, step_len, collided, boundary, contact_t, contact_index,
            s_true, e_true, he_true, ds, clearance,
        )

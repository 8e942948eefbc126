"""State estimation for model-based trackers (floor 3): position, course offset (slip) and GNSS drift.

What a tractor's controller receives: the rear-axle position and heading from RTK-GNSS (both with
slowly drifting, Gauss-Markov errors), and the steering angle and speed (exact). The heading error
(0.2 deg) fed into a high-gain law is worse than no heading at all, so :class:`CourseFilter`
dead-reckons the heading from the exactly sensed steering angle and speed
(``phi' = v tan(delta) / L``, the kinematics of :mod:`tractor_gym.vehicle`, trapezoidal over one
control step) and estimates, with an extended Kalman filter, the state

    [x_m, y_m, c_rad, gx_m, gy_m]

where ``c`` is the *course offset*: the direction of travel is ``phi_dr + c``, so ``c`` holds the
side-slip angle plus the dead-reckoned heading's own offset (a constant slip is just a constant
``c``, and path tracking only needs the course), modelled as a random walk; ``(gx, gy)`` is the
GNSS error of the sensed position, first-order Gauss-Markov with the receiver's correlation time.
Measurement: the sensed rear-axle position ``(x + gx, y + gy)`` plus white noise (the part of the
error that comes from recovering the rear axle with the noisy heading). Process model over one
control step ``T``: the chord along the mid-step course ``(x, y) += v T (cos, sin)(phi_mid + c)``.

The filter knows only nominal noise parameters (:class:`FilterParams`), never the truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tractor_gym.geometry import wrap_angle

__all__ = ["CourseFilter", "FilterParams", "SteeringIdentifier"]


@dataclass(frozen=True)
class FilterParams:
    """Noise model of :class:`CourseFilter` (SI units).

    ``walk_sigma_rad``: course-offset random walk, rad/sqrt(s) (the slip walk plus dead-reckoning
    drift); ``gnss_sigma_m`` / ``gnss_tau_s``: stationary std and correlation time of the GNSS
    drift per axis; ``meas_sigma_m``: white measurement noise per axis; ``c0_sigma_rad``: prior
    std of the course offset (the slip bias is unknown); ``pos0_sigma_m``: prior std of the
    position beyond the GNSS drift.
    """

    walk_sigma_rad: float = math.radians(0.3)
    gnss_sigma_m: float = 0.01
    gnss_tau_s: float = 10.0
    meas_sigma_m: float = 0.004
    c0_sigma_rad: float = math.radians(3.0)
    pos0_sigma_m: float = 0.002

    def __post_init__(self) -> None:
        for name in (
            "walk_sigma_rad",
            "gnss_sigma_m",
            "gnss_tau_s",
            "meas_sigma_m",
            "c0_sigma_rad",
            "pos0_sigma_m",
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"filter.{name} must be a finite number, got {v!r}")
            if v <= 0.0:
                raise ValueError(f"filter.{name} must be > 0, got {v!r}")


class CourseFilter:
    """Extended Kalman filter on ``[x, y, c, gx, gy]`` with a dead-reckoned heading (see the
    module docstring). Mutable, picklable; one instance per episode (call :meth:`reset`)."""

    def __init__(self, wheelbase_m: float, params: FilterParams | None = None):
        if not (math.isfinite(wheelbase_m) and wheelbase_m > 0):
            raise ValueError(f"wheelbase_m must be finite and > 0, got {wheelbase_m!r}")
        self.wheelbase_m = float(wheelbase_m)
        self.params = params if params is not None else FilterParams()
        if not isinstance(self.params, FilterParams):
            raise ValueError(f"params must be FilterParams, got {self.params!r}")
        self._H = np.array([[1.0, 0.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 0.0, 1.0]])
        self._R = np.eye(2) * self.params.meas_sigma_m**2
        self._eye = np.eye(5)
        self.x = np.zeros(5)
        self.P = np.eye(5)
        self.heading_dr_rad = 0.0
        self._v = 0.0
        self._tan_d = 0.0

    # ------------------------------------------------------------------------------------ state
    def reset(
        self, x_m: float, y_m: float, heading_rad: float, speed_mps: float, steer_rad: float
    ) -> None:
        """Start at the sensed pose (heading dead-reckoned from here), course offset 0."""
        p = self.params
        for name, v in (
            ("x_m", x_m),
            ("y_m", y_m),
            ("heading_rad", heading_rad),
            ("speed_mps", speed_mps),
            ("steer_rad", steer_rad),
        ):
            if not math.isfinite(v):
                raise ValueError(f"filter reset {name} must be finite, got {v!r}")
        self.x = np.array([x_m, y_m, 0.0, 0.0, 0.0])
        self.P = np.diag(
            [
                p.pos0_sigma_m**2,
                p.pos0_sigma_m**2,
                p.c0_sigma_rad**2,
                p.gnss_sigma_m**2,
                p.gnss_sigma_m**2,
            ]
        )
        # the position prior is the measurement minus an unknown drift: correlated with g
        self.P[0, 3] = self.P[3, 0] = -(p.gnss_sigma_m**2)
        self.P[1, 4] = self.P[4, 1] = -(p.gnss_sigma_m**2)
        self.P[0, 0] += p.gnss_sigma_m**2
        self.P[1, 1] += p.gnss_sigma_m**2
        self.heading_dr_rad = float(heading_rad)
        self._v = float(speed_mps)
        self._tan_d = math.tan(float(steer_rad))

    @property
    def position(self) -> tuple[float, float]:
        """Estimated rear-axle position (m)."""
        return float(self.x[0]), float(self.x[1])

    @property
    def course_offset_rad(self) -> float:
        """Estimated course offset ``c`` (slip plus the dead-reckoned heading's offset)."""
        return float(self.x[2])

    @property
    def course_rad(self) -> float:
        """Estimated direction of travel now: dead-reckoned heading + course offset."""
        return float(wrap_angle(self.heading_dr_rad + self.x[2]))

    @property
    def drift(self) -> tuple[float, float]:
        """Estimated GNSS error of the sensed position (m)."""
        return float(self.x[3]), float(self.x[4])

    # ------------------------------------------------------------------------------------ steps
    def predict(self, dt_s: float, speed_mps: float, steer_rad: float) -> None:
        """Advance ``dt_s`` to the time of the new steering/speed reading (trapezoidal in
        ``v tan(delta)`` and ``v`` between the previous reading and this one)."""
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"filter predict dt_s must be finite and > 0, got {dt_s!r}")
        p = self.params
        v1 = float(speed_mps)
        t1 = math.tan(float(steer_rad))
        v0, t0 = self._v, self._tan_d
        dphi = 0.5 * dt_s * (v0 * t0 + v1 * t1) / self.wheelbase_m
        dist = 0.5 * dt_s * (v0 + v1)
        phi_mid = self.heading_dr_rad + 0.5 * dphi
        # chord of the arc: length 2 R sin(dphi / 2) ~ dist (1 - dphi^2 / 24)
        chord = dist * (1.0 - dphi * dphi / 24.0)
        xs = self.x
        ang = phi_mid + xs[2]
        ca, sa = math.cos(ang), math.sin(ang)
        a = math.exp(-dt_s / p.gnss_tau_s)
        xs[0] += chord * ca
        xs[1] += chord * sa
        xs[3] *= a
        xs[4] *= a
        F = self._eye.copy()
        F[0, 2] = -chord * sa
        F[1, 2] = chord * ca
        F[3, 3] = F[4, 4] = a
        q_g = p.gnss_sigma_m**2 * (1.0 - a * a)
        q_c = p.walk_sigma_rad**2 * dt_s
        P = F @ self.P @ F.T
        P[2, 2] += q_c
        P[3, 3] += q_g
        P[4, 4] += q_g
        self.P = P
        self.heading_dr_rad = float(wrap_angle(self.heading_dr_rad + dphi))
        self._v, self._tan_d = v1, t1

    def update(self, x_meas_m: float, y_meas_m: float) -> None:
        """Correct with a sensed rear-axle position."""
        if not (math.isfinite(x_meas_m) and math.isfinite(y_meas_m)):
            raise ValueError(f"filter measurement must be finite, got ({x_meas_m}, {y_meas_m})")
        H = self._H
        P = self.P
        innov = np.array([x_meas_m - self.x[0] - self.x[3], y_meas_m - self.x[1] - self.x[4]])
        PHt = P @ H.T
        S = H @ PHt + self._R
        K = PHt @ np.linalg.inv(S)
        self.x = self.x + K @ innov
        IKH = self._eye - K @ H
        self.P = IKH @ P @ IKH.T + K @ self._R @ K.T  # Joseph form: stays symmetric PSD

    def step(
        self, dt_s: float, speed_mps: float, steer_rad: float, x_meas_m: float, y_meas_m: float
    ) -> None:
        """:meth:`predict` then :meth:`update`."""
        self.predict(dt_s, speed_mps, steer_rad)
        self.update(x_meas_m, y_meas_m)


class SteeringIdentifier:
    """Identifies the steering chain (dead time, lag, rate limit) from the exactly sensed steering
    angle: a bank of candidate chains on a grid, each predicting the angle one control step ahead
    from the last reading and the commands already sent (the chain's only state is the angle and
    its dead-time FIFO of commands, both known), scored by the exponentially forgotten sum of
    squared prediction errors.

    :meth:`best` returns the nominal parameters until the steering has moved enough to tell the
    candidates apart (``min_score_rad2``) and a candidate explains it clearly better than the
    nominal one (``ratio``); ties go to the candidate nearest the nominal values.
    """

    def __init__(
        self,
        nominal: tuple[float, float, float],
        physics_dt_s: float = 0.01,
        control_dt_s: float = 0.1,
        dead_times_s: tuple[float, ...] = (
            0.1,
            0.13,
            0.16,
            0.19,
            0.22,
            0.25,
            0.28,
            0.31,
            0.34,
            0.37,
            0.4,
        ),
        taus_s: tuple[float, ...] = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8),
        rates_rps: tuple[float, ...] = (0.25, 0.32, 0.4, 0.5, 0.6),
        forgetting: float = 0.995,
        ratio: float = 0.5,
        min_score_rad2: float = 1e-6,
    ):
        if not (0.0 < forgetting <= 1.0):
            raise ValueError(f"forgetting must be in (0, 1], got {forgetting!r}")
        self.physics_dt_s = float(physics_dt_s)
        self.substeps = round(control_dt_s / physics_dt_s)
        d0, t0, r0 = (float(v) for v in nominal)
        grid = [
            (d, t, r)
            for d in sorted({*dead_times_s, d0})
            for t in sorted({*taus_s, t0})
            for r in sorted({*rates_rps, r0})
        ]
        arr = np.array(grid)
        self.candidates = arr
        self._nd = np.rint(arr[:, 0] / physics_dt_s).astype(int)
        self._nd_values = np.unique(self._nd)
        tau = arr[:, 1]
        self._g = np.where(tau > 0, 1.0 - np.exp(-physics_dt_s / np.maximum(tau, 1e-12)), 1.0)
        self._rs = arr[:, 2] * physics_dt_s
        self._nominal_i = int(
            np.flatnonzero((arr[:, 0] == d0) & (arr[:, 1] == t0) & (arr[:, 2] == r0))[0]
        )
        span = np.ptp(arr, axis=0)
        span[span == 0] = 1.0
        self._dist = np.sqrt((((arr - arr[self._nominal_i]) / span) ** 2).sum(axis=1))
        self.forgetting = float(forgetting)
        self.ratio = float(ratio)
        self.min_score_rad2 = float(min_score_rad2)
        n_hist = int(np.ceil(self._nd_values.max() / self.substeps)) + 2
        self._n_hist = n_hist
        # lag input of substep j for a dead time of nd physics steps: the command sent
        # -floor((j - nd) / ns) control steps before the last one (0 = the last one)
        ns = self.substeps
        back = np.array([[-((j - int(nd)) // ns) for j in range(ns)] for nd in self._nd])
        self._input_index = np.ascontiguousarray(np.maximum(n_hist - 1 - back, 0).T)
        self._neg_rs = -self._rs
        self.reset(0.0)

    def reset(self, steer_rad: float) -> None:
        """Start of an episode: the FIFO holds the reset steering angle."""
        self._cmds: list[float] = [float(steer_rad)] * self._n_hist  # oldest first
        self._delta = float(steer_rad)
        self.scores = np.zeros(len(self.candidates))
        self.steps = 0

    def push(self, command_rad: float) -> None:
        """The command sent this control step (before the plant applies it)."""
        self._cmds.append(float(command_rad))
        del self._cmds[0]

    def observe(self, steer_rad: float) -> None:
        """The steering angle read one control step after the last :meth:`push`."""
        d = np.full(len(self.candidates), self._delta)
        u = np.asarray(self._cmds)[self._input_index]  # (substeps, candidates)
        g, rs, neg = self._g, self._rs, self._neg_rs
        for j in range(self.substeps):
            d += np.minimum(np.maximum((u[j] - d) * g, neg), rs)
        err = float(steer_rad) - d
        self.scores = self.forgetting * self.scores + err * err
        self._delta = float(steer_rad)
        self.steps += 1

    def best(self) -> tuple[float, float, float]:
        """(dead time s, lag s, rate limit rad/s) that explain the readings best (see above)."""
        nom = self.scores[self._nominal_i]
        if nom < self.min_score_rad2:
            return tuple(float(v) for v in self.candidates[self._nominal_i])  # type: ignore[return-value]
        i = int(np.argmin(self.scores * (1.0 + 1e-3 * self._dist)))
        if self.scores[i] > self.ratio * nom:
            i = self._nominal_i
        return tuple(float(v) for v in self.candidates[i])  # type: ignore[return-value]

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
from typing import Any

import numpy as np

from tractor_gym.geometry import wrap_angle
from tractor_gym.kernels import identifier_observe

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
    module docstring), for ``n_rows`` independent tractors at once (one row per sub-env of a
    batched env; the scalar use is ``n_rows = 1``). Mutable, picklable; call :meth:`reset` per
    episode.

    Every method takes ``rows`` (indices; ``None``: all rows) and per-row values (scalars are
    broadcast). The rows' state: ``xs`` (n, 5), ``Ps`` (n, 5, 5), ``headings_dr_rad`` (n,);
    :attr:`x`, :attr:`P`, :attr:`heading_dr_rad` and the properties below are row 0's. The
    arithmetic is the same for one row and many (numpy's stacked ``matmul`` and ``inv`` give each
    row what the 2-D calls give it; the trigonometry is ``math``'s per value), so a row of a batch
    equals a filter of its own bit for bit."""

    def __init__(self, wheelbase_m: float, params: FilterParams | None = None, n_rows: int = 1):
        if not (math.isfinite(wheelbase_m) and wheelbase_m > 0):
            raise ValueError(f"wheelbase_m must be finite and > 0, got {wheelbase_m!r}")
        if isinstance(n_rows, bool) or not isinstance(n_rows, int) or n_rows < 1:
            raise ValueError(f"n_rows must be an int >= 1, got {n_rows!r}")
        self.wheelbase_m = float(wheelbase_m)
        self.params = params if params is not None else FilterParams()
        if not isinstance(self.params, FilterParams):
            raise ValueError(f"params must be FilterParams, got {self.params!r}")
        self.n_rows = n_rows
        self._H = np.array([[1.0, 0.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 0.0, 1.0]])
        self._R = np.eye(2) * self.params.meas_sigma_m**2
        self._eye = np.eye(5)
        self.xs = np.zeros((n_rows, 5))
        self.Ps = np.tile(np.eye(5), (n_rows, 1, 1))
        self.headings_dr_rad = np.zeros(n_rows)
        self._v = np.zeros(n_rows)
        self._tan_d = np.zeros(n_rows)

    def _rows(self, rows: Any) -> np.ndarray:
        if rows is None:
            return np.arange(self.n_rows)
        idx = np.asarray(rows, dtype=np.intp).reshape(-1)
        if idx.size and (idx.min() < 0 or idx.max() >= self.n_rows):
            raise ValueError(f"filter rows must lie in [0, {self.n_rows}), got {idx.tolist()}")
        return idx

    # ------------------------------------------------------------------------------------ state
    def reset(
        self,
        x_m: Any,
        y_m: Any,
        heading_rad: Any,
        speed_mps: Any,
        steer_rad: Any,
        rows: Any = None,
    ) -> None:
        """Start the rows at the sensed pose (heading dead-reckoned from here), course offset 0."""
        p = self.params
        idx = self._rows(rows)
        n = len(idx)
        vals = {}
        for name, v in (
            ("x_m", x_m),
            ("y_m", y_m),
            ("heading_rad", heading_rad),
            ("speed_mps", speed_mps),
            ("steer_rad", steer_rad),
        ):
            a = np.broadcast_to(np.asarray(v, dtype=float), (n,))
            if not np.all(np.isfinite(a)):
                raise ValueError(f"filter reset {name} must be finite, got {v!r}")
            vals[name] = a
        self.xs[idx] = 0.0
        self.xs[idx, 0] = vals["x_m"]
        self.xs[idx, 1] = vals["y_m"]
        P = np.diag(
            [
                p.pos0_sigma_m**2,
                p.pos0_sigma_m**2,
                p.c0_sigma_rad**2,
                p.gnss_sigma_m**2,
                p.gnss_sigma_m**2,
            ]
        )
        # the position prior is the measurement minus an unknown drift: correlated with g
        P[0, 3] = P[3, 0] = -(p.gnss_sigma_m**2)
        P[1, 4] = P[4, 1] = -(p.gnss_sigma_m**2)
        P[0, 0] += p.gnss_sigma_m**2
        P[1, 1] += p.gnss_sigma_m**2
        self.Ps[idx] = P
        self.headings_dr_rad[idx] = vals["heading_rad"]
        self._v[idx] = vals["speed_mps"]
        self._tan_d[idx] = [math.tan(v) for v in vals["steer_rad"].tolist()]

    @property
    def x(self) -> np.ndarray:
        """Row 0's state ``[x, y, c, gx, gy]`` (a view)."""
        return self.xs[0]

    @property
    def P(self) -> np.ndarray:
        """Row 0's covariance (a view)."""
        return self.Ps[0]

    @property
    def heading_dr_rad(self) -> float:
        """Row 0's dead-reckoned heading (rad)."""
        return float(self.headings_dr_rad[0])

    @property
    def position(self) -> tuple[float, float]:
        """Estimated rear-axle position (m) of row 0."""
        return float(self.xs[0, 0]), float(self.xs[0, 1])

    @property
    def course_offset_rad(self) -> float:
        """Estimated course offset ``c`` (slip plus the dead-reckoned heading's offset), row 0."""
        return float(self.xs[0, 2])

    @property
    def course_rad(self) -> float:
        """Estimated direction of travel now of row 0: dead-reckoned heading + course offset."""
        return float(wrap_angle(float(self.headings_dr_rad[0]) + float(self.xs[0, 2])))

    @property
    def drift(self) -> tuple[float, float]:
        """Estimated GNSS error of the sensed position (m) of row 0."""
        return float(self.xs[0, 3]), float(self.xs[0, 4])

    # ------------------------------------------------------------------------------------ steps
    def predict(self, dt_s: Any, speed_mps: Any, steer_rad: Any, rows: Any = None) -> None:
        """Advance the rows ``dt_s`` to the time of the new steering/speed reading (trapezoidal
        in ``v tan(delta)`` and ``v`` between the previous reading and this one)."""
        idx = self._rows(rows)
        n = len(idx)
        dt = np.broadcast_to(np.asarray(dt_s, dtype=float), (n,))
        if not np.all(np.isfinite(dt) & (dt > 0)):
            raise ValueError(f"filter predict dt_s must be finite and > 0, got {dt_s!r}")
        p = self.params
        v1 = np.broadcast_to(np.asarray(speed_mps, dtype=float), (n,))
        t1 = np.array([math.tan(v) for v in np.broadcast_to(np.asarray(steer_rad, dtype=float), (n,)).tolist()])
        v0, t0 = self._v[idx], self._tan_d[idx]
        dphi = 0.5 * dt * (v0 * t0 + v1 * t1) / self.wheelbase_m
        dist = 0.5 * dt * (v0 + v1)
        phi_mid = self.headings_dr_rad[idx] + 0.5 * dphi
        # chord of the arc: length 2 R sin(dphi / 2) ~ dist (1 - dphi^2 / 24)
        chord = dist * (1.0 - dphi * dphi / 24.0)
        xs = self.xs[idx]
        ang = (phi_mid + xs[:, 2]).tolist()
        ca = np.array([math.cos(v) for v in ang])
        sa = np.array([math.sin(v) for v in ang])
        a = np.array([math.exp(v) for v in (-dt / p.gnss_tau_s).tolist()])
        xs[:, 0] += chord * ca
        xs[:, 1] += chord * sa
        xs[:, 3] *= a
        xs[:, 4] *= a
        F = np.tile(self._eye, (n, 1, 1))
        F[:, 0, 2] = -chord * sa
        F[:, 1, 2] = chord * ca
        F[:, 3, 3] = F[:, 4, 4] = a
        q_g = p.gnss_sigma_m**2 * (1.0 - a * a)
        q_c = p.walk_sigma_rad**2 * dt
        P = np.matmul(np.matmul(F, self.Ps[idx]), F.transpose(0, 2, 1))
        P[:, 2, 2] += q_c
        P[:, 3, 3] += q_g
        P[:, 4, 4] += q_g
        self.xs[idx] = xs
        self.Ps[idx] = P
        self.headings_dr_rad[idx] = wrap_angle(self.headings_dr_rad[idx] + dphi)
        self._v[idx], self._tan_d[idx] = v1, t1

    def update(self, x_meas_m: Any, y_meas_m: Any, rows: Any = None) -> None:
        """Correct the rows with a sensed rear-axle position each."""
        idx = self._rows(rows)
        n = len(idx)
        xm = np.broadcast_to(np.asarray(x_meas_m, dtype=float), (n,))
        ym = np.broadcast_to(np.asarray(y_meas_m, dtype=float), (n,))
        if not (np.all(np.isfinite(xm)) and np.all(np.isfinite(ym))):
            raise ValueError(f"filter measurement must be finite, got ({x_meas_m}, {y_meas_m})")
        H = self._H
        P = self.Ps[idx]
        x = self.xs[idx]
        innov = np.stack([xm - x[:, 0] - x[:, 3], ym - x[:, 1] - x[:, 4]], axis=-1)
        PHt = np.matmul(P, H.T)
        S = np.matmul(H, PHt) + self._R
        K = np.matmul(PHt, np.linalg.inv(S))
        self.xs[idx] = x + np.matmul(K, innov[:, :, None])[:, :, 0]
        IKH = self._eye - np.matmul(K, H)
        # Joseph form: stays symmetric PSD
        self.Ps[idx] = np.matmul(np.matmul(IKH, P), IKH.transpose(0, 2, 1)) + np.matmul(
            np.matmul(K, self._R), K.transpose(0, 2, 1)
        )

    def step(
        self,
        dt_s: Any,
        speed_mps: Any,
        steer_rad: Any,
        x_meas_m: Any,
        y_meas_m: Any,
        rows: Any = None,
    ) -> None:
        """:meth:`predict` then :meth:`update`."""
        self.predict(dt_s, speed_mps, steer_rad, rows)
        self.update(x_meas_m, y_meas_m, rows)


class SteeringIdentifier:
    """Identifies the steering chain (dead time, lag, rate limit) from the exactly sensed steering
    angle: a bank of candidate chains on a grid, each predicting the angle one control step ahead
    from the last reading and the commands already sent (the chain's only state is the angle and
    its dead-time FIFO of commands, both known), scored by the exponentially forgotten sum of
    squared prediction errors.

    :meth:`best` returns the nominal parameters until the steering has moved enough to tell the
    candidates apart (``min_score_rad2``) and a candidate explains it clearly better than the
    nominal one (``ratio``); ties go to the candidate nearest the nominal values.

    ``n_rows`` independent steering chains share the grid (one row per sub-env of a batched env;
    the scalar use is ``n_rows = 1``): :meth:`reset`, :meth:`push` and :meth:`observe` take
    ``rows`` (indices; ``None``: all), :meth:`best` one row, :meth:`best_rows` many. The
    candidates' substeps run in one compiled loop (:func:`tractor_gym.kernels.identifier_observe`),
    the same for one row and many.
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
        n_rows: int = 1,
    ):
        if not (0.0 < forgetting <= 1.0):
            raise ValueError(f"forgetting must be in (0, 1], got {forgetting!r}")
        if isinstance(n_rows, bool) or not isinstance(n_rows, int) or n_rows < 1:
            raise ValueError(f"n_rows must be an int >= 1, got {n_rows!r}")
        self.n_rows = n_rows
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
        self._tie_weight = 1.0 + 1e-3 * self._dist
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
        # per row: the FIFO of commands (oldest first), the last reading, the scores
        self._cmds = np.zeros((n_rows, n_hist))
        self._delta = np.zeros(n_rows)
        self.scores = np.zeros((n_rows, len(arr)))
        self.steps = np.zeros(n_rows, dtype=np.int64)
        self.reset(0.0)

    def _rows(self, rows: Any) -> np.ndarray:
        if rows is None:
            return np.arange(self.n_rows)
        idx = np.asarray(rows, dtype=np.intp).reshape(-1)
        if idx.size and (idx.min() < 0 or idx.max() >= self.n_rows):
            raise ValueError(f"identifier rows must lie in [0, {self.n_rows}), got {idx.tolist()}")
        return idx

    def reset(self, steer_rad: Any, rows: Any = None) -> None:
        """Start of an episode for the rows: the FIFO holds the reset steering angle."""
        idx = self._rows(rows)
        steer = np.broadcast_to(np.asarray(steer_rad, dtype=float), (len(idx),))
        self._cmds[idx] = steer[:, None]
        self._delta[idx] = steer
        self.scores[idx] = 0.0
        self.steps[idx] = 0

    def push(self, command_rad: Any, rows: Any = None) -> None:
        """The command sent this control step (before the plant applies it), per row."""
        idx = self._rows(rows)
        cmd = np.broadcast_to(np.asarray(command_rad, dtype=float), (len(idx),))
        self._cmds[idx, :-1] = self._cmds[idx, 1:]
        self._cmds[idx, -1] = cmd

    def observe(self, steer_rad: Any, rows: Any = None) -> None:
        """The steering angle read one control step after the last :meth:`push`, per row."""
        idx = self._rows(rows)
        steer = np.ascontiguousarray(np.broadcast_to(np.asarray(steer_rad, dtype=float), (len(idx),)))
        identifier_observe(idx, self._cmds, self._delta, steer, self._input_index, self._g,
                           self._rs, self.scores, self.forgetting)
        self.steps[idx] += 1

    def best_rows(self, rows: Any = None) -> np.ndarray:
        """(len(rows), 3): per row (dead time s, lag s, rate limit rad/s) that explain its
        readings best (see the class docstring)."""
        idx = self._rows(rows)
        sc = self.scores[idx]
        nom = sc[:, self._nominal_i]
        i = np.argmin(sc * self._tie_weight, axis=1)
        keep_nominal = (nom < self.min_score_rad2) | (sc[np.arange(len(idx)), i] > self.ratio * nom)
        i = np.where(keep_nominal, self._nominal_i, i)
        return self.candidates[i]

    def best(self, row: int = 0) -> tuple[float, float, float]:
        """(dead time s, lag s, rate limit rad/s) that explain row ``row``'s readings best."""
        return tuple(float(v) for v in self.best_rows([row])[0])  # type: ignore[return-value]

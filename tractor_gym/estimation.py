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
from tractor_gym.kernels import filter_add_noise, filter_predict_rows, identifier_observe

__all__ = ["CourseFilter", "FilterParams", "SteeringIdentifier", "check_n_rows", "row_index", "row_selection"]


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


def row_index(rows: Any, n_rows: int, what: str) -> np.ndarray:
    """The row indices ``rows`` (``None``: all ``n_rows``) as an int array; a ValueError naming
    ``what`` when one lies outside [0, n_rows)."""
    if rows is None:
        return np.arange(n_rows)
    raw = np.asarray(rows)
    if raw.size and not np.issubdtype(raw.dtype, np.integer):  # a mask or floats: a caller's slip
        raise ValueError(f"{what} rows must be row indices (integers), got {raw.dtype}: {rows!r}")
    idx = raw.astype(np.intp, copy=False).reshape(-1)
    if idx.size:
        v = idx.tolist()
        lo, hi = (min(v), max(v)) if idx.size <= 32 else (int(idx.min()), int(idx.max()))
        if lo < 0 or hi >= n_rows:
            raise ValueError(f"{what} rows must lie in [0, {n_rows}), got {v}")
        if len(set(v)) != len(v):
            raise ValueError(f"{what} rows must be distinct, got {v}")
    return idx


def row_selection(rows: Any, n_rows: int, what: str) -> tuple[np.ndarray, Any]:
    """(the row indices, what indexes the rows' state arrays): for ``rows=None`` all rows and a
    slice (reads and writes are views), else :func:`row_index` and those indices."""
    if rows is None:
        return np.arange(n_rows), slice(None)
    idx = row_index(rows, n_rows, what)
    return idx, idx


def check_n_rows(n_rows: Any, what: str) -> int:
    """``n_rows`` if it is an int >= 1, else a ValueError naming ``what``."""
    if isinstance(n_rows, bool) or not isinstance(n_rows, int) or n_rows < 1:
        raise ValueError(f"{what} n_rows must be an int >= 1, got {n_rows!r}")
    return n_rows


def _per_row(value: Any, n: int, name: str) -> np.ndarray:
    """``value`` (a number, or one per row) as a contiguous float64 array of the ``n`` rows."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.size != n:
        raise ValueError(f"{name} needs one value per row ({n}), got {a.size}: {value!r}")
    return np.ascontiguousarray(a.reshape(n))


def _all_finite(a: np.ndarray) -> bool:
    return math.isfinite(a[0]) if a.size == 1 else bool(np.isfinite(a).all())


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
        self.n_rows = check_n_rows(n_rows, "filter")
        self.wheelbase_m = float(wheelbase_m)
        self.params = params if params is not None else FilterParams()
        if not isinstance(self.params, FilterParams):
            raise ValueError(f"params must be FilterParams, got {self.params!r}")
        self._H = np.array([[1.0, 0.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 0.0, 1.0]])
        self._R = np.eye(2) * self.params.meas_sigma_m**2
        self._eye = np.eye(5)
        self.xs = np.zeros((n_rows, 5))
        self.Ps = np.eye(5)[None].repeat(n_rows, axis=0)
        self.headings_dr_rad = np.zeros(n_rows)
        self._v = np.zeros(n_rows)
        self._tan_d = np.zeros(n_rows)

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
        idx = row_index(rows, self.n_rows, "filter")
        n = len(idx)
        vals = {}
        for name, v in (
            ("x_m", x_m),
            ("y_m", y_m),
            ("heading_rad", heading_rad),
            ("speed_mps", speed_mps),
            ("steer_rad", steer_rad),
        ):
            a = _per_row(v, n, f"filter reset {name}")
            if not _all_finite(a):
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
        idx, sel = row_selection(rows, self.n_rows, "filter")
        n = len(idx)
        if not n:
            return
        dt = _per_row(dt_s, n, "filter predict dt_s")
        if not (_all_finite(dt) and dt.min() > 0):
            raise ValueError(f"filter predict dt_s must be finite and > 0, got {dt_s!r}")
        p = self.params
        v1 = _per_row(speed_mps, n, "filter predict speed_mps")
        steer = _per_row(steer_rad, n, "filter predict steer_rad")
        f02, f12, a, q_g, q_c = (np.empty(n) for _ in range(5))
        filter_predict_rows(idx, dt, v1, steer, self.xs, self.headings_dr_rad, self._v,
                            self._tan_d, self.wheelbase_m, p.gnss_tau_s, f02, f12, a,
                            p.gnss_sigma_m**2, p.walk_sigma_rad**2, q_g, q_c)
        F = self._eye[None].repeat(n, axis=0)
        F[:, 0, 2] = f02
        F[:, 1, 2] = f12
        F[:, 3, 3] = F[:, 4, 4] = a
        P = np.matmul(np.matmul(F, self.Ps[sel]), F.transpose(0, 2, 1))
        filter_add_noise(P, q_c, q_g)
        self.Ps[sel] = P

    def update(self, x_meas_m: Any, y_meas_m: Any, rows: Any = None) -> None:
        """Correct the rows with a sensed rear-axle position each."""
        idx, sel = row_selection(rows, self.n_rows, "filter")
        n = len(idx)
        if not n:
            return
        xm = _per_row(x_meas_m, n, "filter measurement x")
        ym = _per_row(y_meas_m, n, "filter measurement y")
        if not (_all_finite(xm) and _all_finite(ym)):
            raise ValueError(f"filter measurement must be finite, got ({x_meas_m}, {y_meas_m})")
        H = self._H
        P = self.Ps[sel]
        x = self.xs[sel]
        innov = np.empty((n, 2, 1))
        innov[:, 0, 0] = xm - x[:, 0] - x[:, 3]
        innov[:, 1, 0] = ym - x[:, 1] - x[:, 4]
        PHt = np.matmul(P, H.T)
        S = np.matmul(H, PHt) + self._R
        K = np.matmul(PHt, np.linalg.inv(S))
        self.xs[sel] = x + np.matmul(K, innov)[:, :, 0]
        IKH = self._eye - np.matmul(K, H)
        # Joseph form: stays symmetric PSD
        self.Ps[sel] = np.matmul(np.matmul(IKH, P), IKH.transpose(0, 2, 1)) + np.matmul(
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
        self.n_rows = check_n_rows(n_rows, "identifier")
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
        # ties go to the candidate nearest the nominal one (its distance in grid spans)
        self._tie_weight = 1.0 + 1e-3 * np.sqrt((((arr - arr[self._nominal_i]) / span) ** 2).sum(axis=1))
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

    def reset(self, steer_rad: Any, rows: Any = None) -> None:
        """Start of an episode for the rows: the FIFO holds the reset steering angle."""
        idx = row_index(rows, self.n_rows, "identifier")
        steer = _per_row(steer_rad, len(idx), "identifier reset steer_rad")
        self._cmds[idx] = steer[:, None]
        self._delta[idx] = steer
        self.scores[idx] = 0.0
        self.steps[idx] = 0

    def push(self, command_rad: Any, rows: Any = None) -> None:
        """The command sent this control step (before the plant applies it), per row."""
        idx, sel = row_selection(rows, self.n_rows, "identifier")
        cmd = _per_row(command_rad, len(idx), "identifier push command_rad")
        self._cmds[sel, :-1] = self._cmds[sel, 1:]
        self._cmds[sel, -1] = cmd

    def observe(self, steer_rad: Any, rows: Any = None) -> None:
        """The steering angle read one control step after the last :meth:`push`, per row."""
        idx, sel = row_selection(rows, self.n_rows, "identifier")
        steer = _per_row(steer_rad, len(idx), "identifier observe steer_rad")
        identifier_observe(idx, self._cmds, self._delta, steer, self._input_index, self._g,
                           self._rs, self.scores, self.forgetting)
        self.steps[sel] += 1

    def best_rows(self, rows: Any = None) -> np.ndarray:
        """(len(rows), 3): per row (dead time s, lag s, rate limit rad/s) that explain its
        readings best (see the class docstring)."""
        idx = row_index(rows, self.n_rows, "identifier")
        sc = self.scores[idx]
        nom = sc[:, self._nominal_i]
        i = np.argmin(sc * self._tie_weight, axis=1)
        keep_nominal = (nom < self.min_score_rad2) | (sc[np.arange(len(idx)), i] > self.ratio * nom)
        i = np.where(keep_nominal, self._nominal_i, i)
        return self.candidates[i]

    def best(self, row: int = 0) -> tuple[float, float, float]:
        """(dead time s, lag s, rate limit rad/s) that explain row ``row``'s readings best."""
        return tuple(float(v) for v in self.best_rows([row])[0])  # type: ignore[return-value]

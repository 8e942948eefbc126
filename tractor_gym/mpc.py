"""Linear model-predictive path tracking with a Smith predictor (floor 3).

The plant (:mod:`tractor_gym.vehicle`): a steering command passes a dead time ``D``, a first-order
lag ``tau`` and a rate limit before it turns the front wheels; the rear axle moves along its
*course* ``chi`` (heading + side slip) with ``chi' = v tan(delta) / L``. The controller's model,
with *nominal* actuator parameters (:class:`ActuatorModel`):

- :class:`SteeringPredictor` (Smith predictor): replicates the actuator chain at the physics step
  on the commands already sent, and rolls the pose forward over the dead time, so the optimiser
  starts from the state at ``t + D``, where the command chosen now begins to act;
- :class:`PathMPC`: a linear MPC on OSQP (sparse, set up once per episode; per control step only
  the vectors change, so OSQP updates and warm-starts without refactoring) over the path-frame
  error dynamics, exactly discretised over the control step ``T`` (zero-order hold)::

      e' = v psi,   psi' = (v / L) (delta - delta_ff(s)),   delta' = (u - delta) / tau

  with ``e`` the lateral error (left +), ``psi`` the course error, ``delta_ff = atan(L kappa(s))``
  the reference curvature's feed-forward steering previewed along the horizon, and the rate limit
  as ``|u_j - delta_j| <= rate dt / (1 - exp(-dt / tau))`` (the lag then never asks for a faster
  wheel than the rate limit allows, so the chain stays linear), ``|u_j| <= max_steer``.

Cost: ``sum_j q_e e_j^2 + q_psi psi_j^2 + r_u (u_j - delta_ff_j)^2 + r_du (u_j - u_{j-1})^2``
(the last stage x ``terminal``). A solver status other than "solved" is counted in
:attr:`PathMPC.failures` and the previous plan's next input is used instead.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.linalg
import scipy.sparse as sp

from tractor_gym.geometry import wrap_angle

__all__ = ["ActuatorModel", "MPCWeights", "PathMPC", "SteeringPredictor", "discretise"]

_STATE_SCALE = (0.01, 0.01, 0.1)  # OSQP's units of (e m, psi rad, delta rad)
_INPUT_SCALE = 0.1  # and of the steering command (rad)


def _pos(name: str, v: float, allow_zero: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
        raise ValueError(f"{name} must be a number, got {v!r}")
    f = float(v)
    if not math.isfinite(f) or f < 0.0 or (f == 0.0 and not allow_zero):
        raise ValueError(f"{name} must be finite and {'>=' if allow_zero else '>'} 0, got {v!r}")
    return f


@dataclass(frozen=True)
class ActuatorModel:
    """The controller's model of the steering chain and the vehicle (SI units).

    ``dead_time_s`` is rounded to whole physics steps (as the vehicle's FIFO does);
    ``steer_tau_s`` may be 0 (no lag); ``steer_rate_max_rps`` may be ``inf``.
    """

    wheelbase_m: float
    max_steer_rad: float
    dead_time_s: float
    steer_tau_s: float
    steer_rate_max_rps: float
    physics_dt_s: float = 0.01
    control_dt_s: float = 0.1

    def __post_init__(self) -> None:
        _pos("actuator.wheelbase_m", self.wheelbase_m)
        _pos("actuator.max_steer_rad", self.max_steer_rad)
        _pos("actuator.dead_time_s", self.dead_time_s, allow_zero=True)
        _pos("actuator.steer_tau_s", self.steer_tau_s, allow_zero=True)
        if not self.steer_rate_max_rps > 0:
            raise ValueError(
                f"actuator.steer_rate_max_rps must be > 0, got {self.steer_rate_max_rps!r}"
            )
        _pos("actuator.physics_dt_s", self.physics_dt_s)
        _pos("actuator.control_dt_s", self.control_dt_s)
        ratio = self.control_dt_s / self.physics_dt_s
        if abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"actuator.control_dt_s must be a whole number of physics steps "
                f"({self.physics_dt_s}), got {self.control_dt_s!r}"
            )

    @property
    def delay_steps(self) -> int:
        """Dead time in physics steps."""
        return round(self.dead_time_s / self.physics_dt_s)

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return round(self.control_dt_s / self.physics_dt_s)

    @property
    def lag_gain(self) -> float:
        """Per-physics-step gain of the lag, ``1 - exp(-dt / tau)`` (1 without lag)."""
        if self.steer_tau_s <= 0:
            return 1.0
        return 1.0 - math.exp(-self.physics_dt_s / self.steer_tau_s)

    @property
    def linear_band_rad(self) -> float:
        """Largest ``|command - delta|`` for which the lag stays within the rate limit."""
        return self.steer_rate_max_rps * self.physics_dt_s / self.lag_gain


# ==================================================================================== predictor
class SteeringPredictor:
    """Replica of the steering chain on the commands already sent (Smith predictor).

    :meth:`push` records each control step's command (before the plant applies it); the dead-time
    FIFO starts filled with the reset steering angle, like the vehicle's.
    """

    def __init__(self, model: ActuatorModel, steer0_rad: float = 0.0):
        self.model = model
        n_cmd = math.ceil(model.delay_steps / model.substeps) + 1
        self._cmds: deque[float] = deque([float(steer0_rad)] * n_cmd, maxlen=n_cmd)

    def push(self, command_rad: float) -> None:
        """Record the command sent at this control step."""
        self._cmds.append(float(command_rad))

    def retarget(self, model: ActuatorModel) -> SteeringPredictor:
        """A predictor for another model that keeps the commands already sent."""
        out = SteeringPredictor(model, self._cmds[0])
        for u in self._cmds:
            out.push(u)
        return out

    def last_command(self) -> float:
        return self._cmds[-1]

    def lag_inputs(self, n_steps: int) -> list[float]:
        """The lag's input over the next ``n_steps`` physics steps, where known: the commands
        sent ``D`` earlier (beyond the dead time the last command is held)."""
        m = self.model
        nd, ns = m.delay_steps, m.substeps
        cmds = self._cmds
        n_c = len(cmds)
        out = []
        for i in range(n_steps):
            j = i - nd  # physics step (relative to now) at which this input was sent
            if j >= 0:
                out.append(cmds[-1])
            else:
                back = -((j) // ns)  # control steps back: j in [-ns, -1] -> 1 (the last one)
                out.append(cmds[n_c - back] if back <= n_c else cmds[0])
        return out

    def rollout(
        self,
        x_m: float,
        y_m: float,
        course_rad: float,
        steer_rad: float,
        speed_mps: float,
        n_steps: int,
    ) -> tuple[float, float, float, float]:
        """Pose (x, y, course) and steering angle after ``n_steps`` physics steps at constant
        speed, the steering following the replica chain (see :meth:`lag_inputs`)."""
        m = self.model
        dt = m.physics_dt_s
        g = m.lag_gain
        rstep = m.steer_rate_max_rps * dt
        k = speed_mps * dt / m.wheelbase_m
        vdt = speed_mps * dt
        d = steer_rad
        x, y, chi = x_m, y_m, course_rad
        cos, sin, tan = math.cos, math.sin, math.tan
        for u in self.lag_inputs(n_steps):
            dd = (u - d) * g
            if dd > rstep:
                dd = rstep
            elif dd < -rstep:
                dd = -rstep
            d += dd
            h = 0.5 * k * tan(d)
            x += vdt * cos(chi + h)
            y += vdt * sin(chi + h)
            chi += 2.0 * h
        return x, y, float(wrap_angle(chi)), d


# ========================================================================================== MPC
@dataclass(frozen=True)
class MPCWeights:
    """Cost weights (per m^2 / rad^2 of the named quantity) and the horizon."""

    q_e: float = 1.0e4
    q_psi: float = 1.0e3
    r_u: float = 10.0
    r_du: float = 2.0e3
    terminal: float = 10.0
    horizon_steps: int = 30
    rate_margin: float = 1.0  # fraction of the nominal linear band allowed for |u - delta|

    def __post_init__(self) -> None:
        for name in ("q_e", "q_psi", "r_u", "r_du", "terminal"):
            _pos(f"mpc.{name}", getattr(self, name), allow_zero=True)
        if not isinstance(self.horizon_steps, int) or self.horizon_steps < 2:
            raise ValueError(
                f"mpc.horizon_steps must be an integer >= 2, got {self.horizon_steps!r}"
            )
        _pos("mpc.rate_margin", self.rate_margin)


def discretise(
    speed_mps: float, wheelbase_m: float, steer_tau_s: float, dt_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of the error dynamics (module docstring) over
    ``dt_s``: returns ``(Ad (3,3), Bd (3,), Ed (3,))`` for ``x+ = Ad x + Bd u + Ed delta_ff``.
    Without lag (``steer_tau_s == 0``) the wheel follows the command within the step."""
    v, L = float(speed_mps), float(wheelbase_m)
    if steer_tau_s > 0:
        a = np.zeros((5, 5))
        a[0, 1] = v
        a[1, 2] = v / L
        a[1, 4] = -v / L
        a[2, 2] = -1.0 / steer_tau_s
        a[2, 3] = 1.0 / steer_tau_s
        m = scipy.linalg.expm(a * dt_s)
        return m[:3, :3].copy(), m[:3, 3].copy(), m[:3, 4].copy()
    # no lag: delta = u over the step; psi' = (v/L)(u - dff), e' = v psi
    ad = np.array([[1.0, v * dt_s, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    c = v / L
    bd = np.array([v * c * dt_s**2 / 2, c * dt_s, 1.0])
    ed = np.array([-v * c * dt_s**2 / 2, -c * dt_s, 0.0])
    return ad, bd, ed


class PathMPC:
    """The OSQP problem of one episode (see the module docstring). Variables
    ``[x_0 .. x_N (3 each), u_0 .. u_{N-1}]``; rows: ``x_0 = x_init`` (3), the dynamics (3N),
    ``|u_j - delta_j| <= band`` (N), ``|u_j| <= max_steer`` (N)."""

    def __init__(
        self,
        model: ActuatorModel,
        speed_mps: float,
        weights: MPCWeights | None = None,
        eps: float = 1e-2,
        max_iter: int = 1000,
    ):
        self.model = model
        self.weights = w = weights if weights is not None else MPCWeights()
        self.speed_mps = _pos("mpc speed_mps", speed_mps)
        n = self.n = w.horizon_steps
        T = model.control_dt_s
        self.Ad, self.Bd, self.Ed = discretise(speed_mps, model.wheelbase_m, model.steer_tau_s, T)
        # OSQP works in scaled units (1 cm, 0.01 rad, 0.1 rad) so that a centimetre-level
        # solution is well inside its tolerances: x = S x_s, u = s_u u_s
        sx = np.array(_STATE_SCALE)
        su = _INPUT_SCALE
        self._sx, self._su = sx, su
        ad = self.Ad * sx[None, :] / sx[:, None]
        bd = self.Bd * su / sx
        self._ed_s = self.Ed / sx
        nx = 3 * (n + 1)
        self._nx = nx
        nz = nx + n
        self._iu = nx  # index of u_0
        # ---- cost
        diag = np.zeros(nz)
        for j in range(1, n + 1):
            f = w.terminal if j == n else 1.0
            diag[3 * j] = 2.0 * w.q_e * f * sx[0] ** 2
            diag[3 * j + 1] = 2.0 * w.q_psi * f * sx[1] ** 2
        ru, rdu = w.r_u * su**2, w.r_du * su**2
        self._ru_s, self._rdu_s = ru, rdu
        diag[nx:] = 2.0 * (ru + 2.0 * rdu)
        diag[nx + n - 1] -= 2.0 * rdu  # the last input has one difference term only
        rows = list(range(nz))
        cols = list(range(nz))
        vals = list(diag)
        for j in range(1, n):  # -2 r_du u_j u_{j-1} (upper triangle)
            rows.append(nx + j - 1)
            cols.append(nx + j)
            vals.append(-2.0 * rdu)
        self._P = sp.csc_matrix((vals, (rows, cols)), shape=(nz, nz))
        # ---- constraints
        self._r_rate = 3 + 3 * n
        self._r_box = self._r_rate + n
        m_rows = self._r_box + n
        self._A = self._constraints(ad, bd)
        self._l = np.zeros(m_rows)
        self._u = np.zeros(m_rows)
        self._set_band(model)
        self._l[self._r_box :] = -model.max_steer_rad
        self._u[self._r_box :] = model.max_steer_rad
        self._q = np.zeros(nz)
        self._solver = osqp.OSQP()
        self._solver.setup(
            self._P,
            self._q,
            self._A,
            self._l,
            self._u,
            verbose=False,
            eps_abs=eps,
            eps_rel=eps,
            max_iter=max_iter,
            polishing=False,
            warm_starting=True,
        )
        self._eps, self._max_iter = eps, max_iter
        self.failures = 0
        self.failed_statuses: dict[str, int] = {}  # status -> count, for reports
        self.solves = 0
        self.last_status = ""
        self._plan: np.ndarray | None = None
        self._plan_i = 0

    def _constraints(self, ad: np.ndarray, bd: np.ndarray) -> sp.csc_matrix:
        """The constraint matrix for the scaled dynamics ``(ad, bd)`` (fixed sparsity)."""
        n, nx = self.n, self._nx
        sx, su = self._sx, self._su
        a_rows, a_cols, a_vals = [], [], []

        def put(r: int, c: int, v: float) -> None:
            if v != 0.0:
                a_rows.append(r)
                a_cols.append(c)
                a_vals.append(float(v))

        for i in range(3):
            put(i, i, 1.0)
        for j in range(n):
            r0 = 3 + 3 * j
            for i in range(3):
                put(r0 + i, 3 * (j + 1) + i, 1.0)
                for k in range(3):
                    put(r0 + i, 3 * j + k, -ad[i, k])
                put(r0 + i, nx + j, -bd[i])
        for j in range(n):
            put(self._r_rate + j, nx + j, su)
            put(self._r_rate + j, 3 * j + 2, -sx[2])
        for j in range(n):
            put(self._r_box + j, nx + j, su)
        return sp.csc_matrix((a_vals, (a_rows, a_cols)), shape=(self._r_box + n, nx + n))

    def _set_band(self, model: ActuatorModel) -> None:
        band = model.linear_band_rad * self.weights.rate_margin
        self._l[self._r_rate : self._r_box] = -band
        self._u[self._r_rate : self._r_box] = band

    def set_model(self, model: ActuatorModel) -> None:
        """Switch to another steering model (lag and rate limit; the dead time is the
        predictor's): the matrix values are updated in place (one refactorisation, no setup)."""
        if (model.wheelbase_m, model.max_steer_rad, model.control_dt_s) != (
            self.model.wheelbase_m,
            self.model.max_steer_rad,
            self.model.control_dt_s,
        ):
            raise ValueError("set_model may change only the steering chain, not the vehicle")
        Ad, Bd, Ed = discretise(
            self.speed_mps, model.wheelbase_m, model.steer_tau_s, model.control_dt_s
        )
        sx, su = self._sx, self._su
        A = self._constraints(Ad * sx[None, :] / sx[:, None], Bd * su / sx)
        same = np.array_equal(A.indptr, self._A.indptr) and np.array_equal(
            A.indices, self._A.indices
        )
        if not same:  # a lag of 0 changes the sparsity: rebuild from scratch
            self.__init__(model, self.speed_mps, self.weights, self._eps, self._max_iter)
            return
        self.model = model
        self.Ad, self.Bd, self.Ed = Ad, Bd, Ed
        self._ed_s = Ed / sx
        self._A = A
        self._set_band(model)
        self._solver.update(Ax=A.data, l=self._l, u=self._u)

    def solve(
        self, e_m: float, psi_rad: float, steer_rad: float, delta_ff: np.ndarray, u_prev: float
    ) -> float:
        """The command for the first interval, from the state ``(e, psi, delta)`` at the start of
        that interval, the feed-forward steering of every interval (``(N,)``) and the command of
        the previous interval (for the ``r_du`` term)."""
        n = self.n
        dff = np.asarray(delta_ff, dtype=float)
        if dff.shape != (n,):
            raise ValueError(f"delta_ff must have shape ({n},), got {dff.shape}")
        nx = self._nx
        q = self._q
        su = self._su
        q[nx:] = (-2.0 * self._ru_s / su) * dff
        q[nx] += (-2.0 * self._rdu_s / su) * u_prev
        lo, hi = self._l, self._u
        x0 = np.array((e_m, psi_rad, steer_rad)) / self._sx
        lo[0:3] = x0
        hi[0:3] = x0
        dyn = np.outer(dff, self._ed_s).reshape(-1)
        lo[3 : 3 + 3 * n] = dyn
        hi[3 : 3 + 3 * n] = dyn
        self._solver.update(q=q, l=lo, u=hi)
        res = self._solver.solve(raise_error=False)
        self.solves += 1
        self.last_status = str(res.info.status)
        if self.last_status != "solved":
            self.failures += 1
            self.failed_statuses[self.last_status] = (
                self.failed_statuses.get(self.last_status, 0) + 1
            )
            if self._plan is not None and self._plan_i + 1 < n:
                self._plan_i += 1
                return float(self._plan[self._plan_i])
            return float(np.clip(dff[0], -self.model.max_steer_rad, self.model.max_steer_rad))
        self._plan = res.x[nx:] * self._su
        self._plan_i = 0
        return float(self._plan[0])

    def predicted(self) -> np.ndarray | None:
        """The last solved plan's inputs ``(N,)`` (None before the first solve)."""
        return None if self._plan is None else self._plan.copy()

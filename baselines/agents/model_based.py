"""Model-based trackers (floor 6): ``pp-dc``, ``mpc`` and the privileged bound ``mpc-truth``.

All three drive the ``steering`` action mode at a constant ``speed_ratio`` x the scenario's
nominal speed and know the vehicle only through its *nominal* data-sheet parameters
(:func:`nominal_parameters`: dead time, steering lag, rate limit, GNSS noise):

- ``pp-dc``: pure pursuit from the pose predicted over the dead time and steering lag (the
  replica actuator chain of :class:`tractor_gym.mpc.SteeringPredictor`, nominal until identified)
  on the sensed pose, or (``use_filter: true``) on the Kalman filter's position and course;
- ``mpc``: :class:`tractor_gym.estimation.CourseFilter` (position, course offset = slip, GNSS
  drift) + the Smith predictor + :class:`tractor_gym.mpc.PathMPC` (OSQP);
- ``mpc-truth``: the same MPC fed the true pose (``info["true_pose"]``), the true course (from
  successive true poses) and, where the info has them, the true conditions
  (``info["true_conditions"]``). ``privileged = True``: an evaluator must give ``true_*`` keys
  only to such an agent, and a table must label its row as seeing the truth. A bound, not an
  agent.

Parameters: ``configs/agents/<name>.yaml`` (``mpc-truth`` reads ``mpc.yaml``'s).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from baselines.agents.base import Agent, action_mapper_from, load_agent_params
from tractor_gym.conditions import REALISM_FIELDS
from tractor_gym.control import pure_pursuit
from tractor_gym.estimation import CourseFilter, FilterParams, SteeringIdentifier
from tractor_gym.geometry import ReferencePath, wrap_angle
from tractor_gym.mpc import ActuatorModel, MPCWeights, PathMPC, SteeringPredictor
from tractor_gym.utils import did_you_mean
from tractor_gym.vehicle import load_vehicle

__all__ = [
    "MODEL_BASED_AGENTS",
    "MPCAgent",
    "PredictivePursuitAgent",
    "TruthMPCAgent",
    "make_model_based",
    "nominal_parameters",
]

PHYSICS_DT_S = 0.01  # the env's default physics_hz = 100 (for an info without physics_dt_s)
CONTROL_DT_S = 0.1  # the env's default control_hz = 10 (for an info without control_dt_s)


def nominal_parameters(info: Mapping[str, Any]) -> tuple[ActuatorModel, FilterParams]:
    """The vehicle's nominal actuator model and the filter's noise model, from the reset info.

    The one place that knows where they come from: the env's flat reset keys
    ``nominal_dead_time_s``, ``nominal_steer_tau_s``, ``nominal_steer_rate_max_rps``,
    ``nominal_gnss_sigma_m``, ``nominal_gnss_tau_s``, ``nominal_slip_walk_sigma_rad`` (the
    vehicle's data sheet: its ``realistic`` preset) and ``physics_dt_s`` / ``control_dt_s``; a
    mapping ``info["nominal_actuator"]`` (``dead_time_s``, ``steer_tau_s``,
    ``steer_rate_max_rps``, optionally the noise keys) overrides them; for an info without them, the ``realistic`` preset of the vehicle the scenario names and the
    default step sizes. Never the episode's conditions.
    """
    keys = ("dead_time_s", "steer_tau_s", "steer_rate_max_rps", "gnss_sigma_m", "gnss_tau_s",
            "slip_walk_sigma_rad")
    given = info.get("nominal_actuator")
    if isinstance(given, Mapping):  # an explicit override (tests, other envs)
        src = dict(given)
    elif all(f"nominal_{k}" in info for k in keys):
        src = {k: float(info[f"nominal_{k}"]) for k in keys}
    else:
        scen = info.get("scenario")
        spec = getattr(scen, "vehicle", None) or info.get("vehicle")
        if spec is None:
            raise ValueError("reset info names no vehicle ('scenario' or 'vehicle')")
        realistic = load_vehicle(spec)[1]["realistic"]
        src = {k: getattr(realistic, k) for k in keys}
    model = ActuatorModel(
        wheelbase_m=float(info["wheelbase_m"]),
        max_steer_rad=float(info["max_steer_rad"]),
        dead_time_s=float(src["dead_time_s"]),
        steer_tau_s=float(src["steer_tau_s"]),
        steer_rate_max_rps=float(src["steer_rate_max_rps"]),
        physics_dt_s=float(info.get("physics_dt_s", PHYSICS_DT_S)),
        control_dt_s=float(info.get("control_dt_s", CONTROL_DT_S)),
    )
    fp = FilterParams(
        walk_sigma_rad=max(float(src.get("slip_walk_sigma_rad", math.radians(0.3))), 1e-4),
        gnss_sigma_m=max(float(src.get("gnss_sigma_m", 0.01)), 1e-4),
        gnss_tau_s=max(float(src.get("gnss_tau_s", 10.0)), 1e-2),
    )
    return model, fp


def _true_conditions(info: Mapping[str, Any]) -> Mapping[str, Any] | None:
    """A privileged agent's true conditions: ``info["true_conditions"]``, else the env's flat
    ``true_<condition>`` keys (None when the info has neither)."""
    true = info.get("true_conditions")
    if isinstance(true, Mapping):
        return true
    flat = {k[len("true_"):]: v for k, v in info.items()
            if str(k).startswith("true_") and k[len("true_"):] in REALISM_FIELDS}
    return flat or None


def _reference(info: Mapping[str, Any]) -> ReferencePath:
    ref = info["reference"]
    return ref if isinstance(ref, ReferencePath) else ReferencePath.from_dict(ref)


class _SteeringBase(Agent):
    """Shared episode state: the action mapper, the reference, the nominal model, the replica
    chain, the filter, the steering-chain identifier and the sensed readings of the step.

    With ``identify`` the replica chain (and the MPC) switch, at most every ``reidentify_s``, to
    the dead time, lag and rate limit that :class:`SteeringIdentifier` finds in the exactly
    sensed steering angle (the nominal values until the steering has moved enough)."""

    uses_map = True
    env_config: ClassVar[dict[str, Any]] = {"action_type": "steering"}
    privileged: ClassVar[bool] = False

    def __init__(
        self,
        speed_ratio: float = 1.0,
        filter_meas_sigma_m: float = 0.004,
        identify: bool = True,
        reidentify_s: float = 1.0,
    ):
        self.speed_ratio = float(speed_ratio)
        self.filter_meas_sigma_m = float(filter_meas_sigma_m)
        self.identify = bool(identify)
        self.reidentify_s = float(reidentify_s)
        if not (math.isfinite(self.speed_ratio) and self.speed_ratio > 0):
            raise ValueError(f"speed_ratio must be finite and > 0, got {speed_ratio!r}")
        if not (math.isfinite(self.reidentify_s) and self.reidentify_s > 0):
            raise ValueError(f"reidentify_s must be finite and > 0, got {reidentify_s!r}")

    def _base_params(self) -> dict[str, Any]:
        return {
            "speed_ratio": self.speed_ratio,
            "filter_meas_sigma_m": self.filter_meas_sigma_m,
            "identify": self.identify,
            "reidentify_s": self.reidentify_s,
        }

    def reset(self, info: dict) -> None:
        self.codec = action_mapper_from(info)
        if self.codec.kind != "steering":
            raise ValueError(f"{self.name} needs action_type 'steering', got {self.codec.kind!r}")
        self.path = _reference(info)
        self.model, fp = self._model_for(info)
        self.nominal_model = self.model
        fp = FilterParams(
            walk_sigma_rad=fp.walk_sigma_rad,
            gnss_sigma_m=fp.gnss_sigma_m,
            gnss_tau_s=fp.gnss_tau_s,
            meas_sigma_m=self.filter_meas_sigma_m,
        )
        self.nominal = float(info["nominal_speed_mps"])
        self.v_cmd = self.speed_ratio * self.nominal
        self.speed = float(info.get("speed_mps", self.nominal))
        self.steer = float(info.get("steer_rad", 0.0))
        self.predictor = SteeringPredictor(self.model, self.steer)
        self.kf = CourseFilter(self.model.wheelbase_m, fp)
        x, y, h = (float(v) for v in info["sensed_pose"])
        self.kf.reset(x, y, h, self.speed, self.steer)
        self.sensed = (x, y, h)
        self.t_prev = 0.0
        self.k = 0
        self.s_hint: float | None = None
        m = self.model
        self.ident: SteeringIdentifier | None = None
        if self._identifies(info):
            self.ident = SteeringIdentifier(
                (m.dead_time_s, m.steer_tau_s, m.steer_rate_max_rps),
                m.physics_dt_s,
                m.control_dt_s,
            )
            self.ident.reset(self.steer)
        self._every = max(1, round(self.reidentify_s / m.control_dt_s))
        self.model_changes = 0

    def _model_for(self, info: Mapping[str, Any]) -> tuple[ActuatorModel, FilterParams]:
        return nominal_parameters(info)

    def _identifies(self, info: Mapping[str, Any]) -> bool:
        return self.identify

    def _observe(self, info: Mapping[str, Any]) -> None:
        """Read this step's sensed pose, speed and steering; advance the filter and the
        identifier."""
        if self.k > 0:
            self.speed = float(info["speed_mps"])
            self.steer = float(info["steer_rad"])
            p = info["sensed_pose"]
            self.sensed = (float(p[0]), float(p[1]), float(p[2]))
            t = float(info["t_s"])
            dt = t - self.t_prev
            self.t_prev = t
            self.kf.step(dt, self.speed, self.steer, self.sensed[0], self.sensed[1])
        self._after_observe()
        self.k += 1

    def _after_observe(self) -> None:
        ident = self.ident
        if ident is None:
            return
        if self.k > 0:
            ident.observe(self.steer)
        if self.k == 0 or self.k % self._every:
            return
        d, tau, rate = ident.best()
        m = self.model
        if (d, tau, rate) == (m.dead_time_s, m.steer_tau_s, m.steer_rate_max_rps):
            return
        self.model = dataclasses.replace(m, dead_time_s=d, steer_tau_s=tau, steer_rate_max_rps=rate)
        self.predictor = self.predictor.retarget(self.model)
        self._on_model_change()
        self.model_changes += 1

    def _on_model_change(self) -> None:
        """Hook: the steering model changed (the MPC rebuilds its QP)."""

    def _state(self) -> tuple[float, float, float]:
        """Position and course the controller starts from."""
        x, y = self.kf.position
        return x, y, self.kf.course_rad

    def _send(self, steer_cmd: float) -> np.ndarray:
        m = self.model.max_steer_rad
        u = min(max(float(steer_cmd), -m), m)
        self.predictor.push(u)
        if self.ident is not None:
            self.ident.push(u)
        return self.codec.to_action(u, self.v_cmd)


class PredictivePursuitAgent(_SteeringBase):
    """``pp-dc``: pure pursuit from the pose predicted over the dead time + lag."""

    name = "pp-dc"
    version = "1"

    def __init__(
        self,
        lookahead_wb: float = 0.25,
        speed_ratio: float = 1.0,
        use_filter: bool = False,
        filter_meas_sigma_m: float = 0.004,
        identify: bool = True,
        reidentify_s: float = 1.0,
    ):
        super().__init__(speed_ratio, filter_meas_sigma_m, identify, reidentify_s)
        self.lookahead_wb = float(lookahead_wb)
        self.use_filter = bool(use_filter)
        if not (math.isfinite(self.lookahead_wb) and self.lookahead_wb > 0):
            raise ValueError(f"lookahead_wb must be finite and > 0, got {lookahead_wb!r}")

    def params(self) -> dict[str, Any]:
        return {
            "lookahead_wb": self.lookahead_wb,
            "use_filter": self.use_filter,
            **self._base_params(),
        }

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        self._observe(info)
        if self.use_filter:
            x, y, h = self._state()
        else:
            x, y, h = self.sensed
        m = self.model
        n = m.delay_steps + round(m.steer_tau_s / m.physics_dt_s)
        px, py, ph, _ = self.predictor.rollout(x, y, h, self.steer, self.speed, n)
        cmd = pure_pursuit(
            self.path,
            px,
            py,
            ph,
            self.lookahead_wb * m.wheelbase_m,
            m.wheelbase_m,
            m.max_steer_rad,
            s_hint=self.s_hint,
        )
        self.s_hint = cmd.s
        return self._send(cmd.steer_rad)


class MPCAgent(_SteeringBase):
    """``mpc``: Kalman filter + steering identification + Smith predictor + linear MPC (OSQP)."""

    name = "mpc"
    version = "1"

    def __init__(
        self,
        speed_ratio: float = 1.0,
        q_e: float = 1.0e4,
        q_psi: float = 1.0e3,
        r_u: float = 10.0,
        r_du: float = 2.0e3,
        terminal: float = 10.0,
        horizon_steps: int = 30,
        rate_margin: float = 1.0,
        filter_meas_sigma_m: float = 0.004,
        identify: bool = True,
        reidentify_s: float = 1.0,
    ):
        super().__init__(speed_ratio, filter_meas_sigma_m, identify, reidentify_s)
        self.weights = MPCWeights(
            q_e=float(q_e),
            q_psi=float(q_psi),
            r_u=float(r_u),
            r_du=float(r_du),
            terminal=float(terminal),
            horizon_steps=int(horizon_steps),
            rate_margin=float(rate_margin),
        )
        self._mpc: PathMPC | None = None

    def params(self) -> dict[str, Any]:
        w = self.weights
        return {
            "q_e": w.q_e,
            "q_psi": w.q_psi,
            "r_u": w.r_u,
            "r_du": w.r_du,
            "terminal": w.terminal,
            "horizon_steps": w.horizon_steps,
            "rate_margin": w.rate_margin,
            **self._base_params(),
        }

    def reset(self, info: dict) -> None:
        super().reset(info)
        self._mpc = PathMPC(self.model, self.v_cmd, self.weights)
        n = self.weights.horizon_steps
        self._offsets = self.v_cmd * self.model.control_dt_s * (np.arange(n) + 0.5)
        self._ref_s = np.asarray(self.path.s)
        self._ref_k = np.asarray(self.path.curvature)
        self._failures_before = 0

    def _on_model_change(self) -> None:
        mpc = self._mpc
        assert mpc is not None
        m, old = self.model, mpc.model
        if (m.steer_tau_s, m.steer_rate_max_rps) != (old.steer_tau_s, old.steer_rate_max_rps):
            self._failures_before += mpc.failures
            mpc.set_model(m)  # in place; a dead-time change is the predictor's alone
            self._failures_before -= mpc.failures

    @property
    def solver_failures(self) -> int:
        """Control steps of this episode whose OSQP status was not "solved"."""
        return 0 if self._mpc is None else self._failures_before + self._mpc.failures

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        self._observe(info)
        x, y, chi = self._state()
        m = self.model
        px, py, pchi, pd = self.predictor.rollout(x, y, chi, self.steer, self.speed, m.delay_steps)
        proj = self.path.project(px, py, self.s_hint)
        self.s_hint = proj.s
        psi = float(wrap_angle(pchi - proj.path_heading))
        kap = np.interp(proj.s + self._offsets, self._ref_s, self._ref_k, left=0.0, right=0.0)
        dff = np.arctan(m.wheelbase_m * kap)
        assert self._mpc is not None
        u = self._mpc.solve(proj.lateral_error, psi, pd, dff, self.predictor.last_command())
        return self._send(u)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_mpc"] = None  # the OSQP workspace is rebuilt at the next reset
        return state


class TruthMPCAgent(MPCAgent):
    """``mpc-truth``: the MPC on the true state (privileged; a bound, not an agent)."""

    name = "mpc-truth"
    version = "1"
    privileged: ClassVar[bool] = True

    def _model_for(self, info: Mapping[str, Any]) -> tuple[ActuatorModel, FilterParams]:
        model, fp = nominal_parameters(info)
        true = _true_conditions(info)
        if isinstance(true, Mapping):
            model = ActuatorModel(
                wheelbase_m=model.wheelbase_m,
                max_steer_rad=model.max_steer_rad,
                dead_time_s=float(true.get("dead_time_s", model.dead_time_s)),
                steer_tau_s=float(true.get("steer_tau_s", model.steer_tau_s)),
                steer_rate_max_rps=float(true.get("steer_rate_max_rps", model.steer_rate_max_rps)),
                physics_dt_s=model.physics_dt_s,
                control_dt_s=model.control_dt_s,
            )
        return model, fp

    def _identifies(self, info: Mapping[str, Any]) -> bool:
        return self.identify and _true_conditions(info) is None

    def reset(self, info: dict) -> None:
        super().reset(info)
        scen = info["scenario"]
        x0, y0 = (float(v) for v in scen.track.start)
        self.true_pose = (x0, y0, float(scen.track.start_heading()))
        true = _true_conditions(info)
        self.course_offset = (
            float(true.get("slip_bias_rad", 0.0)) if isinstance(true, Mapping) else 0.0
        )

    def _observe(self, info: Mapping[str, Any]) -> None:
        if self.k > 0:
            self.speed = float(info["speed_mps"])
            self.steer = float(info["steer_rad"])
            if "true_pose" not in info:
                raise ValueError("mpc-truth is privileged: its info must hold 'true_pose'")
            p = info["true_pose"]
            x1, y1, h1 = float(p[0]), float(p[1]), float(p[2])
            x0, y0, h0 = self.true_pose
            if math.hypot(x1 - x0, y1 - y0) > 1e-6:  # chord direction = mid-step course
                mid = h0 + 0.5 * float(wrap_angle(h1 - h0))
                self.course_offset = float(wrap_angle(math.atan2(y1 - y0, x1 - x0) - mid))
            self.true_pose = (x1, y1, h1)
        self._after_observe()
        self.k += 1

    def _state(self) -> tuple[float, float, float]:
        x, y, h = self.true_pose
        return x, y, float(wrap_angle(h + self.course_offset))


# -------------------------------------------------------------------------------------- factory
_CLASSES: dict[str, type[_SteeringBase]] = {
    "pp-dc": PredictivePursuitAgent,
    "mpc": MPCAgent,
    "mpc-truth": TruthMPCAgent,
}
_CONFIG_OF = {"pp-dc": "pp-dc", "mpc": "mpc", "mpc-truth": "mpc"}
MODEL_BASED_AGENTS = tuple(_CLASSES)


def _defaults(cls: type) -> dict[str, Any]:
    import inspect

    sig = inspect.signature(cls.__init__)
    return {k: p.default for k, p in sig.parameters.items() if k != "self"}


def make_model_based(name: str, **overrides: Any) -> _SteeringBase:
    """``pp-dc``, ``mpc`` or ``mpc-truth`` with the parameters of its YAML file, then
    ``overrides``."""
    if name not in _CLASSES:
        raise ValueError(
            f"unknown model-based agent {name!r}{did_you_mean(name, _CLASSES)}; "
            f"valid: {', '.join(_CLASSES)}"
        )
    cls = _CLASSES[name]
    params = load_agent_params(_CONFIG_OF[name], _defaults(cls))
    for key in overrides:
        if key not in params:
            raise ValueError(f"{name}: unknown parameter {key!r}{did_you_mean(key, params)}")
    params.update(overrides)
    return cls(**params)

"""Vehicle floor: rear-axle kinematic bicycle, steering/speed actuators, slip, sensors, presets.

Model (paper eq. 18-21, with the typo in eq. 21 fixed), integrated for the rear-axle point::

    x' = v cos(phi + beta),   y' = v sin(phi + beta),   phi' = v tan(delta) / L

``delta`` is the front-wheel steering angle, ``beta`` a side-slip angle (bias plus a bounded random
walk), ``L`` the wheelbase.  One physics step (``Tractor.step``) runs, in this order:

1. steering: command -> clamp to +-max_steer -> dead-time FIFO (``dead_time_s / dt`` steps)
   -> first-order lag toward the delayed command (exact discretisation, gain ``1 - exp(-dt/tau)``)
   -> rate limit (``|d delta| <= steer_rate_max_rps * dt``);
2. speed: command clamped to [0, max_speed] -> first-order lag -> acceleration limit;
3. slip: walk += slip_walk_sigma * sqrt(dt) * N(0, 1), reflected into [-slip_max, +slip_max];
   beta = slip_bias + walk;
4. kinematics over ``dt`` with the new (delta, v, beta) held (zero-order hold): the exact arc
   (``integrator="exact"``) or one classical RK4 step (``integrator="rk4"``).

Sensors (``Tractor.measure``): the GNSS antenna position and the heading carry first-order
Gauss-Markov errors ``e_{k+1} = a e_k + sigma sqrt(1 - a^2) w_k``, ``a = exp(-dt_elapsed / tau)``,
started from their stationary distribution and advanced (exactly, for any elapsed time) when a
measurement is taken.  The rear-axle position is recovered from the noisy antenna position with
the noisy heading.  Steering angle and speed are reported exactly.  The slip walk and the sensor
noise draw from two independent generators derived from the ``rng`` given to ``reset``, so taking
measurements never changes the true trajectory.

Presets live in ``configs/vehicles/<name>.yaml`` (see ``docs/vehicles.md`` and ``_config_dir``).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tractor_gym import kernels
from tractor_gym import step_kernel as sk
from tractor_gym.geometry import wrap_angle
from tractor_gym.utils import did_you_mean

__all__ = [
    "REALISM_MAX",
    "Footprint",
    "Implement",
    "Measurement",
    "Realism",
    "Tractor",
    "VehicleParams",
    "VehicleState",
    "load_vehicle",
    "realism_from",
    "step_commands",
    "vehicle_names",
]

_TWO_PI = 2.0 * math.pi
_NORMAL_BLOCK = 1024  # slip-walk normals drawn per block (keeps per-step numpy calls out of step_n)
# sensor-noise normals drawn per block (3 per reading; a Generator's normals drawn in blocks are
# the same sequence as drawn 3 at a time)
_SENSOR_BLOCK = 3 * 256


# --------------------------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------------------------
def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _positive(name: str, value: Any) -> float:
    v = _finite(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v


def _non_negative(name: str, value: Any, allow_inf: bool = False) -> float:
    if allow_inf and isinstance(value, (int, float)) and not isinstance(value, bool):
        if float(value) == math.inf:
            return math.inf
    v = _finite(name, value)
    if v < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


def _check_keys(where: str, mapping: Mapping, allowed: set[str], required: set[str]) -> None:
    if not isinstance(mapping, Mapping):
        raise ValueError(f"{where} must be a mapping, got {mapping!r}")
    for key in mapping:
        if key not in allowed:
            hint = did_you_mean(key, sorted(allowed))
            raise ValueError(
                f"{where}: unknown key {key!r}{hint}; valid keys: {', '.join(sorted(allowed))}"
            )
    missing = sorted(required - set(mapping))
    if missing:
        raise ValueError(f"{where}: missing required key(s) {', '.join(map(repr, missing))}")


# --------------------------------------------------------------------------------------------
# geometry and parameters
# --------------------------------------------------------------------------------------------
def _rect(x_min: float, x_max: float, half_w: float) -> np.ndarray:
    """Axis-aligned rectangle, counter-clockwise, starting at the rear-right corner."""
    return np.array(
        [[x_min, -half_w], [x_max, -half_w], [x_max, half_w], [x_min, half_w]], dtype=float
    )


@dataclass(frozen=True)
class Footprint:
    """Body rectangle in the rear-axle frame (x forward from the rear axle, y left), metres.

    ``rear_overhang_m`` is the distance from the rear axle back to the body's rear edge, so the
    body spans x in [-rear_overhang_m, length_m - rear_overhang_m].
    """

    length_m: float
    width_m: float
    rear_overhang_m: float

    def __post_init__(self) -> None:
        _positive("body.length_m", self.length_m)
        _positive("body.width_m", self.width_m)
        _non_negative("body.rear_overhang_m", self.rear_overhang_m)
        if self.rear_overhang_m >= self.length_m:
            raise ValueError(
                f"body.rear_overhang_m must be < body.length_m ({self.length_m}), "
                f"got {self.rear_overhang_m}"
            )

    def polygon(self) -> np.ndarray:
        """(4, 2) vertices in the rear-axle frame, counter-clockwise."""
        return _rect(-self.rear_overhang_m, self.length_m - self.rear_overhang_m, self.width_m / 2)


@dataclass(frozen=True)
class Implement:
    """Rear implement, rigidly mounted: a rectangle behind the rear axle.

    ``hitch_offset_m`` is the distance from the rear axle back to the implement's front edge
    (positive = behind the axle); ``width_m`` is the default working width.  Trailed implements
    (``mounted=False``) need a hitch-angle state and are not modelled: they raise ValueError.
    """

    length_m: float
    width_m: float
    hitch_offset_m: float
    mounted: bool = True

    def __post_init__(self) -> None:
        _positive("implement.length_m", self.length_m)
        _positive("implement.width_m", self.width_m)
        _finite("implement.hitch_offset_m", self.hitch_offset_m)
        if self.mounted is not True:
            raise ValueError(
                f"implement.mounted must be true (trailed implements are not modelled), "
                f"got {self.mounted!r}"
            )

    def polygon(self, width_m: float | None = None) -> np.ndarray:
        """(4, 2) vertices in the rear-axle frame, CCW; ``width_m`` overrides the working width."""
        w = self.width_m if width_m is None else _positive("implement width_m", width_m)
        front = -self.hitch_offset_m
        return _rect(front - self.length_m, front, w / 2)


@dataclass(frozen=True)
class VehicleParams:
    """Geometry and limits of one vehicle (SI units)."""

    name: str
    wheelbase_m: float
    max_steer_rad: float
    body: Footprint
    implement: Implement
    min_speed_mps: float
    max_speed_mps: float
    max_accel_mps2: float
    nominal_speed_mps: float

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"vehicle.name must be a non-empty string, got {self.name!r}")
        _positive("vehicle.wheelbase_m", self.wheelbase_m)
        s = _finite("vehicle.max_steer_rad", self.max_steer_rad)
        if not 0.0 < s < math.pi / 2:
            raise ValueError(f"vehicle.max_steer_rad must be in (0, pi/2), got {s!r}")
        if not isinstance(self.body, Footprint):
            raise ValueError(f"vehicle.body must be a Footprint, got {self.body!r}")
        if not isinstance(self.implement, Implement):
            raise ValueError(f"vehicle.implement must be an Implement, got {self.implement!r}")
        vmin = _non_negative("vehicle.min_speed_mps", self.min_speed_mps)
        vmax = _positive("vehicle.max_speed_mps", self.max_speed_mps)
        if vmin > vmax:
            raise ValueError(f"vehicle.min_speed_mps must be <= max_speed_mps ({vmax}), got {vmin}")
        vnom = _finite("vehicle.nominal_speed_mps", self.nominal_speed_mps)
        if not vmin <= vnom <= vmax:
            raise ValueError(
                f"vehicle.nominal_speed_mps must be in [min_speed_mps, max_speed_mps] = "
                f"[{vmin}, {vmax}], got {vnom}"
            )
        _positive("vehicle.max_accel_mps2", self.max_accel_mps2)

    @property
    def min_turning_radius_m(self) -> float:
        """Rear-axle turning radius at full lock, L / tan(delta_max)."""
        return self.wheelbase_m / math.tan(self.max_steer_rad)

    @property
    def max_curvature_1pm(self) -> float:
        """K_max = 1 / R_min (paper eq. 9), 1/m."""
        return math.tan(self.max_steer_rad) / self.wheelbase_m


# --------------------------------------------------------------------------------------------
# realism
# --------------------------------------------------------------------------------------------
_EFFECT_GROUPS: dict[str, tuple[str, ...]] = {
    "dead_time": ("dead_time_s",),
    "lag": ("steer_tau_s",),
    "rate_limit": ("steer_rate_max_rps",),
    "speed": ("speed_tau_s", "accel_limit"),
    "slip": ("slip_bias_rad", "slip_walk_sigma_rad", "slip_max_rad"),
    "gnss": (
        "gnss_sigma_m",
        "gnss_tau_s",
        "heading_sigma_rad",
        "heading_tau_s",
        "antenna_offset_m",
    ),
}
# Degree aliases accepted in mappings (YAML): alias -> (field, factor to SI).
_DEG_ALIASES: dict[str, tuple[str, float]] = {
    "slip_bias_deg": ("slip_bias_rad", math.pi / 180),
    "slip_walk_sigma_deg": ("slip_walk_sigma_rad", math.pi / 180),
    "slip_max_deg": ("slip_max_rad", math.pi / 180),
    "heading_sigma_deg": ("heading_sigma_rad", math.pi / 180),
    "steer_rate_max_dps": ("steer_rate_max_rps", math.pi / 180),
}


#: Physically meaningful upper bounds of the Realism fields (SI units), far above any tractor or
#: car (dead time 0.1-0.4 s, lags < 1 s, RTK cm-level): a value past them is a typo or a probe,
#: and some cost memory in proportion (the dead-time FIFO holds dead_time_s / physics_dt_s steps).
REALISM_MAX: dict[str, float] = {
    "dead_time_s": 5.0,
    "steer_tau_s": 30.0,
    "speed_tau_s": 60.0,
    "slip_walk_sigma_rad": 1.0,
    "slip_max_rad": math.pi / 2,  # or inf: an unbounded walk
    "gnss_sigma_m": 100.0,
    "gnss_tau_s": 86_400.0,
    "heading_sigma_rad": math.pi,
    "heading_tau_s": 86_400.0,
    "antenna_offset_m": 50.0,  # |x| and |y| in the rear-axle frame
}


def _at_most(name: str, value: float) -> float:
    hi = REALISM_MAX[name]
    if value > hi:
        raise ValueError(
            f"realism.{name} must be in [0, {hi:g}] (physically meaningful range), got {value!r}"
        )
    return value


@dataclass(frozen=True)
class Realism:
    """Actuator, slip and sensor effects; each can be switched off. ``Realism()`` is ideal
    except for the acceleration limit; ``Realism.ideal()`` switches everything off."""

    integrator: str = "exact"  # "exact" (arc, zero-order hold) or "rk4"
    dead_time_s: float = 0.0  # steering dead time, an integer number of physics steps
    steer_tau_s: float = 0.0  # first-order steering lag time constant (0 = none)
    steer_rate_max_rps: float = math.inf  # steering rate limit, rad/s
    speed_tau_s: float = 0.0  # first-order speed lag time constant (0 = none)
    accel_limit: bool = True  # clip |dv/dt| to VehicleParams.max_accel_mps2
    slip_bias_rad: float = 0.0  # constant side-slip angle
    slip_walk_sigma_rad: float = 0.0  # random-walk intensity, rad / sqrt(s)
    slip_max_rad: float = 0.0  # |walk| <= slip_max_rad (reflecting bound; may be inf)
    gnss_sigma_m: float = 0.0  # stationary std of the antenna position error, per axis
    gnss_tau_s: float = 1.0  # its correlation time (0 = white)
    heading_sigma_rad: float = 0.0  # stationary std of the heading error
    heading_tau_s: float = 1.0  # its correlation time (0 = white)
    antenna_offset_m: tuple[float, float] = (0.0, 0.0)  # antenna in the rear-axle frame

    def __post_init__(self) -> None:
        if self.integrator not in ("exact", "rk4"):
            raise ValueError(
                f"realism.integrator must be 'exact' or 'rk4', got {self.integrator!r}"
            )
        _at_most("dead_time_s", _non_negative("realism.dead_time_s", self.dead_time_s))
        _at_most("steer_tau_s", _non_negative("realism.steer_tau_s", self.steer_tau_s))
        rate = _non_negative("realism.steer_rate_max_rps", self.steer_rate_max_rps, True)
        if rate == 0.0:
            raise ValueError(f"realism.steer_rate_max_rps must be > 0, got {rate!r}")
        _at_most("speed_tau_s", _non_negative("realism.speed_tau_s", self.speed_tau_s))
        if not isinstance(self.accel_limit, bool):
            raise ValueError(f"realism.accel_limit must be a bool, got {self.accel_limit!r}")
        _finite("realism.slip_bias_rad", self.slip_bias_rad)
        if abs(self.slip_bias_rad) >= math.pi / 4:
            raise ValueError(
                f"realism.slip_bias_rad must be within +-pi/4, got {self.slip_bias_rad!r}"
            )
        sig = _at_most(
            "slip_walk_sigma_rad",
            _non_negative("realism.slip_walk_sigma_rad", self.slip_walk_sigma_rad),
        )
        smax = _non_negative("realism.slip_max_rad", self.slip_max_rad, True)
        if smax != math.inf:
            _at_most("slip_max_rad", smax)
        if sig > 0.0 and smax == 0.0:
            raise ValueError(
                "realism.slip_max_rad must be > 0 when slip_walk_sigma_rad > 0 "
                f"(use inf for an unbounded walk), got {self.slip_max_rad!r}"
            )
        for name in ("gnss_sigma_m", "gnss_tau_s", "heading_sigma_rad", "heading_tau_s"):
            _at_most(name, _non_negative(f"realism.{name}", getattr(self, name)))
        off = self.antenna_offset_m
        if not isinstance(off, (tuple, list)) or len(off) != 2:
            raise ValueError(f"realism.antenna_offset_m must be a pair (x, y), got {off!r}")
        pair = (
            _finite("realism.antenna_offset_m[0]", off[0]),
            _finite("realism.antenna_offset_m[1]", off[1]),
        )
        if max(abs(pair[0]), abs(pair[1])) > REALISM_MAX["antenna_offset_m"]:
            raise ValueError(
                f"realism.antenna_offset_m must be within +-{REALISM_MAX['antenna_offset_m']:g} m "
                f"per axis (physically meaningful range), got {off!r}"
            )
        object.__setattr__(self, "antenna_offset_m", pair)

    @classmethod
    def ideal(cls) -> Realism:
        """Every effect off: instant, unlimited steering and speed, no slip, no noise."""
        return cls(accel_limit=False)

    @property
    def stochastic(self) -> bool:
        """True when the slip walk or sensor noise needs a random generator."""
        return self.slip_walk_sigma_rad > 0 or self.gnss_sigma_m > 0 or self.heading_sigma_rad > 0

    def with_only(self, effect: str) -> Realism:
        """This preset with a single effect group kept and all others ideal.

        Groups: "dead_time", "lag" (steering lag), "rate_limit", "speed" (speed lag and
        acceleration limit), "slip" (bias and walk), "gnss" (position and heading noise and the
        antenna offset).  The integrator is kept.
        """
        if effect not in _EFFECT_GROUPS:
            hint = did_you_mean(effect, list(_EFFECT_GROUPS))
            raise ValueError(
                f"with_only effect: unknown effect {effect!r}{hint}; "
                f"valid: {', '.join(_EFFECT_GROUPS)}"
            )
        keep = {name: getattr(self, name) for name in _EFFECT_GROUPS[effect]}
        return dataclasses.replace(Realism.ideal(), integrator=self.integrator, **keep)

    def dead_time_steps(self, physics_dt_s: float) -> int:
        """Dead time as a number of physics steps (validated)."""
        self.validate(physics_dt_s)
        return round(self.dead_time_s / physics_dt_s)

    def validate(self, physics_dt_s: float) -> None:
        """Checks that depend on the physics step; raises ValueError."""
        dt = _positive("physics_dt_s", physics_dt_s)
        ratio = self.dead_time_s / dt
        if abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"realism.dead_time_s must be an integer number of physics steps "
                f"(physics_dt_s={dt}), got {self.dead_time_s!r} = {ratio:.6g} steps"
            )

    @classmethod
    def from_mapping(
        cls, mapping: Mapping, base: Realism | None = None, where: str = "realism"
    ) -> Realism:
        """Build from a mapping of field names (or the ``*_deg`` / ``*_dps`` aliases) over
        ``base`` (default: ``Realism()``)."""
        names = {f.name for f in dataclasses.fields(cls)}
        _check_keys(where, mapping, names | set(_DEG_ALIASES), set())
        values: dict[str, Any] = {}
        for key, val in mapping.items():
            if key in _DEG_ALIASES:
                target, factor = _DEG_ALIASES[key]
                if target in mapping:
                    raise ValueError(f"{where}: give either {key!r} or {target!r}, not both")
                if isinstance(val, (int, float)) and not isinstance(val, bool):
                    val = float(val) * factor
                values[target] = val
            else:
                values[key] = val
        if "antenna_offset_m" in values and isinstance(values["antenna_offset_m"], list):
            values["antenna_offset_m"] = tuple(values["antenna_offset_m"])
        try:
            return dataclasses.replace(base if base is not None else cls(), **values)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None


# --------------------------------------------------------------------------------------------
# presets
# --------------------------------------------------------------------------------------------
def _config_dir() -> Any:
    """Directory holding the vehicle presets (``<name>.yaml``).

    Tried in order:

    1. ``importlib.resources.files("tractor_gym") / "configs" / "vehicles"``: the wheel ships
       ``configs/`` as the package ``tractor_gym.configs`` (pyproject ``package-dir``);
    2. ``importlib.resources.files("tractor_gym.configs") / "vehicles"``: the same package in an
       editable install, where it maps to the checkout's ``configs/``;
    3. the source checkout's ``<repo>/configs/vehicles`` next to the package directory.

    Returns a ``Path`` or an ``importlib.resources`` Traversable (both offer ``iterdir``,
    ``name``, ``is_dir``, ``read_text`` and ``/``).
    """
    for package, parts in (
        ("tractor_gym", ("configs", "vehicles")),
        ("tractor_gym.configs", ("vehicles",)),
    ):
        try:
            candidate = resources.files(package)
            for part in parts:
                candidate = candidate / part
            if candidate.is_dir():
                return candidate
        except (ModuleNotFoundError, TypeError, ValueError):  # not installed that way
            continue
    return Path(__file__).resolve().parent.parent / "configs" / "vehicles"


def vehicle_names() -> list[str]:
    """Names of the shipped vehicle presets, sorted."""
    d = _config_dir()
    if not d.is_dir():
        return []
    return sorted(p.name[: -len(".yaml")] for p in d.iterdir() if p.name.endswith(".yaml"))


def _read_preset(name: str) -> dict:
    """The preset's parsed YAML (a fresh deep copy: callers may mutate it)."""
    return copy.deepcopy(_read_preset_cached(name))


@functools.lru_cache(maxsize=32)
def _read_preset_cached(name: str) -> dict:
    names = vehicle_names()
    if name not in names:
        hint = did_you_mean(name, names)
        raise ValueError(f"vehicle: unknown preset {name!r}{hint}; valid: {', '.join(names)}")
    data = yaml.safe_load((_config_dir() / f"{name}.yaml").read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise ValueError(f"vehicle preset {name!r}: file is not a mapping")
    return data


def _merge(base: dict, over: Mapping) -> dict:
    out = copy.deepcopy(base)
    for key, val in over.items():
        if isinstance(val, Mapping) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], val)
        else:
            out[key] = copy.deepcopy(val)
    return out


_TOP_KEYS = {
    "name",
    "description",
    "wheelbase_m",
    "max_steer_deg",
    "body",
    "implement",
    "speed",
    "realistic",
    "sources",
}
_TOP_REQUIRED = {"name", "wheelbase_m", "max_steer_deg", "body", "implement", "speed"}
_BODY_KEYS = {"length_m", "width_m", "rear_overhang_m"}
_IMPL_KEYS = {"length_m", "width_m", "hitch_offset_m", "mounted"}
_IMPL_REQUIRED = {"length_m", "width_m", "hitch_offset_m"}
_SPEED_KEYS = {"min_mps", "max_mps", "nominal_mps", "max_accel_mps2"}


def _parse_vehicle(data: Mapping) -> tuple[VehicleParams, dict[str, Realism]]:
    _check_keys("vehicle", data, _TOP_KEYS, _TOP_REQUIRED)
    body, impl, speed = data["body"], data["implement"], data["speed"]
    _check_keys("vehicle.body", body, _BODY_KEYS, _BODY_KEYS)
    _check_keys("vehicle.implement", impl, _IMPL_KEYS, _IMPL_REQUIRED)
    _check_keys("vehicle.speed", speed, _SPEED_KEYS, _SPEED_KEYS)
    if "sources" in data:
        src = data["sources"]
        if not isinstance(src, Mapping) or not all(isinstance(v, str) for v in src.values()):
            raise ValueError(f"vehicle.sources must map value names to strings, got {src!r}")
    steer_deg = _finite("vehicle.max_steer_deg", data["max_steer_deg"])
    if not 0.0 < steer_deg < 90.0:
        raise ValueError(f"vehicle.max_steer_deg must be in (0, 90), got {steer_deg!r}")
    wheelbase = _positive("vehicle.wheelbase_m", data["wheelbase_m"])
    vmin = _non_negative("vehicle.speed.min_mps", speed["min_mps"])
    vmax = _positive("vehicle.speed.max_mps", speed["max_mps"])
    if vmin > vmax:
        raise ValueError(
            f"vehicle.speed.min_mps must be <= vehicle.speed.max_mps ({vmax}), got {vmin}"
        )
    mounted = impl.get("mounted", True)
    if not isinstance(mounted, bool):
        raise ValueError(f"vehicle.implement.mounted must be a bool, got {mounted!r}")
    try:
        params = VehicleParams(
            name=str(data["name"]),
            wheelbase_m=wheelbase,
            max_steer_rad=math.radians(steer_deg),
            body=Footprint(body["length_m"], body["width_m"], body["rear_overhang_m"]),
            implement=Implement(impl["length_m"], impl["width_m"], impl["hitch_offset_m"], mounted),
            min_speed_mps=vmin,
            max_speed_mps=vmax,
            max_accel_mps2=speed["max_accel_mps2"],
            nominal_speed_mps=speed["nominal_mps"],
        )
    except ValueError as exc:
        msg = str(exc)
        raise ValueError(msg if msg.startswith("vehicle") else f"vehicle.{msg}") from None
    realistic = Realism.from_mapping(data.get("realistic") or {}, where="vehicle.realistic")
    return params, {"ideal": Realism.ideal(), "realistic": realistic}


def load_vehicle(spec: str | Mapping) -> tuple[VehicleParams, dict[str, Realism]]:
    """Load a vehicle: a preset name (see ``vehicle_names()``) or a mapping with the YAML schema.

    A mapping may say ``base: <preset>`` and override any fields of it (nested sections merge
    key by key).  Returns ``(params, {"ideal": Realism, "realistic": Realism})``.
    """
    if isinstance(spec, str):
        return _parse_vehicle(_read_preset(spec))
    if not isinstance(spec, Mapping):
        raise ValueError(f"vehicle spec must be a preset name or a mapping, got {spec!r}")
    spec = dict(spec)
    base = spec.pop("base", None)
    if base is not None:
        if not isinstance(base, str):
            raise ValueError(f"vehicle.base must be a preset name, got {base!r}")
        spec = _merge(_read_preset(base), spec)
    return _parse_vehicle(spec)


def realism_from(spec: str | Mapping | Realism, presets: Mapping[str, Realism]) -> Realism:
    """Pick a realism: a preset name ("ideal", "realistic"), a ``Realism``, or a mapping
    overriding fields of a preset (``base:`` names it; default "realistic")."""
    if isinstance(spec, Realism):
        return spec
    if isinstance(spec, str):
        if spec not in presets:
            hint = did_you_mean(spec, list(presets))
            raise ValueError(f"realism: unknown preset {spec!r}{hint}; valid: {', '.join(presets)}")
        return presets[spec]
    if not isinstance(spec, Mapping):
        raise ValueError(f"realism must be a preset name or a mapping, got {spec!r}")
    spec = dict(spec)
    base_name = spec.pop("base", "realistic")
    base = realism_from(base_name, presets)
    return Realism.from_mapping(spec, base=base, where="realism")


# --------------------------------------------------------------------------------------------
# simulator
# --------------------------------------------------------------------------------------------
@dataclass
class VehicleState:
    """True state at the rear-axle point (SI units; heading wrapped to [-pi, pi))."""

    x_m: float
    y_m: float
    heading_rad: float
    steer_rad: float
    speed_mps: float
    slip_rad: float


@dataclass(frozen=True)
class Measurement:
    """What the controller sees: rear-axle position and heading estimated from the noisy GNSS
    antenna position and noisy heading; steering angle and speed exact."""

    x_m: float
    y_m: float
    heading_rad: float
    speed_mps: float
    steer_rad: float


def step_commands(steer_cmd: Any, speed_cmd: Any) -> tuple[float, float]:
    """A control step's commands (steering rad, speed m/s) as floats: ValueError naming the
    field for a non-number or a non-finite value (the one check of :meth:`Tractor.step_n` and
    :meth:`tractor_gym.envs.simulator.EpisodeSimulator.step`; saturation is the step's)."""
    try:
        sc = float(steer_cmd)
        vc = float(speed_cmd)
    except (TypeError, ValueError):
        raise ValueError(
            f"step commands must be numbers, got steer={steer_cmd!r}, speed={speed_cmd!r}"
        ) from None
    if not math.isfinite(sc):
        raise ValueError(f"step steer_cmd must be finite, got {steer_cmd!r}")
    if not math.isfinite(vc):
        raise ValueError(f"step speed_cmd must be finite, got {speed_cmd!r}")
    return sc, vc


def _measurement(x: float, y: float, h: float, v: float, d: float) -> Measurement:
    """``Measurement(x, y, h, v, d)`` built the fast way for the per-step reading: the frozen
    dataclass's generated ``__init__`` sets each field through ``object.__setattr__`` (~2 us a
    step); this fills the instance dict directly, which is all that ``__init__`` does (no
    defaults, no ``__post_init__``). The instance is the same: equal, hashable, frozen."""
    m = _new_object(Measurement)
    fields = m.__dict__
    fields["x_m"] = x
    fields["y_m"] = y
    fields["heading_rad"] = h
    fields["speed_mps"] = v
    fields["steer_rad"] = d
    return m


_new_object = object.__new__
_T_READY = sk.T_READY  # prepare's countdown slot (a module constant: prepare runs every step)


class Tractor:
    """Mutable rear-axle bicycle simulator with actuator, slip and sensor effects.

    Picklable and deep-copyable; a copy continues bit-identically.  Call ``reset`` before
    stepping when the realism is stochastic (it needs ``rng``).  The state lives in one float64
    array (:data:`~tractor_gym.step_kernel.T_X`.. layout) that the compiled step
    (:mod:`tractor_gym.step_kernel`) advances in place.
    """

    def __init__(self, params: VehicleParams, realism: Realism, physics_dt_s: float = 0.01):
        if not isinstance(params, VehicleParams):
            raise ValueError(f"params must be VehicleParams, got {params!r}")
        if not isinstance(realism, Realism):
            raise ValueError(f"realism must be Realism, got {realism!r}")
        realism.validate(physics_dt_s)
        self.params = params
        self.realism = realism
        self.physics_dt_s = dt = float(physics_dt_s)
        # constants of the inner loop
        self._inv_L = 1.0 / params.wheelbase_m
        self._max_steer = params.max_steer_rad
        self._max_speed = params.max_speed_mps
        self._n_delay = realism.dead_time_steps(dt)
        self._steer_gain = (
            1.0 - math.exp(-dt / realism.steer_tau_s) if realism.steer_tau_s > 0 else 1.0
        )
        self._steer_step = realism.steer_rate_max_rps * dt
        self._speed_gain = (
            1.0 - math.exp(-dt / realism.speed_tau_s) if realism.speed_tau_s > 0 else 1.0
        )
        self._accel_step = params.max_accel_mps2 * dt if realism.accel_limit else math.inf
        self._walk_step = realism.slip_walk_sigma_rad * math.sqrt(dt)
        self._rk4 = realism.integrator == "rk4"
        self._noisy = realism.gnss_sigma_m > 0 or realism.heading_sigma_rad > 0
        self._pose_buf = np.empty((0, 3))  # the substep poses of the last step_n
        self.reset(0.0, 0.0, 0.0, 0.0, None)

    def _fresh_state(self) -> np.ndarray:
        """The state array with the constants filled (physics ``P_*`` at ``T_KP``)."""
        tv = np.zeros(sk.N_TRACTOR)
        kp = tv[sk.T_KP:]  # the constants of physics_substeps
        kp[kernels.P_DT] = self.physics_dt_s
        kp[kernels.P_INV_L] = self._inv_L
        kp[kernels.P_N_DELAY] = self._n_delay
        kp[kernels.P_STEER_GAIN] = self._steer_gain
        kp[kernels.P_STEER_STEP] = self._steer_step
        kp[kernels.P_SPEED_GAIN] = self._speed_gain
        kp[kernels.P_ACCEL_STEP] = self._accel_step
        kp[kernels.P_WALK_STEP] = self._walk_step
        kp[kernels.P_WALK_MAX] = self.realism.slip_max_rad
        kp[kernels.P_BIAS] = self.realism.slip_bias_rad
        kp[kernels.P_RK4] = 1.0 if self._rk4 else 0.0
        tv[sk.T_OX], tv[sk.T_OY] = self.realism.antenna_offset_m
        tv[sk.T_NOISE] = 1.0 if self._noisy else 0.0
        tv[sk.T_COEF_ELAPSED] = -1.0
        return tv

    # ---------------------------------------------------------------- state
    def reset(
        self,
        x: float,
        y: float,
        heading: float,
        speed: float = 0.0,
        rng: np.random.Generator | None = None,
        *,
        steer: float = 0.0,
    ) -> None:
        """Place the vehicle (rear axle at (x, y), heading rad, speed m/s, steer rad).

        ``rng`` drives the slip walk and the sensor noise (two independent child generators are
        seeded from it); it is required when the realism is stochastic.  The dead-time FIFO is
        filled with ``steer``; the slip walk starts at 0 (slip = bias); sensor errors start from
        their stationary distribution.
        """
        x = _finite("reset x", x)
        y = _finite("reset y", y)
        heading = _finite("reset heading", heading)
        speed = _finite("reset speed", speed)
        steer = _finite("reset steer", steer)
        if not 0.0 <= speed <= self._max_speed:
            raise ValueError(f"reset speed must be in [0, {self._max_speed}], got {speed}")
        if abs(steer) > self._max_steer:
            raise ValueError(f"reset steer must be within +-{self._max_steer}, got {steer}")
        r = self.realism
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise ValueError(f"reset rng must be a numpy Generator, got {rng!r}")
        if rng is None:
            self._slip_rng = self._sensor_rng = None
        else:
            s1, s2 = rng.integers(0, 2**63 - 1, size=2)
            self._slip_rng = np.random.default_rng(int(s1))
            self._sensor_rng = np.random.default_rng(int(s2))
        self._tv = tv = self._fresh_state()  # T_READY 0: prepare() must look
        self._ready_n = 0
        self._ready: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        tv[sk.T_X], tv[sk.T_Y], tv[sk.T_PHI] = x, y, wrap_angle(heading)
        tv[sk.T_DELTA], tv[sk.T_V] = steer, speed
        self._fifo = np.full(self._n_delay, steer)
        self._normals = np.empty(0)
        self._sensor_normals = np.empty(0)
        if self._noisy and self._sensor_rng is not None:
            w = self._sensor_rng.standard_normal(3)
            tv[sk.T_EX] = r.gnss_sigma_m * float(w[0])
            tv[sk.T_EY] = r.gnss_sigma_m * float(w[1])
            tv[sk.T_EH] = r.heading_sigma_rad * float(w[2])

    @property
    def state(self) -> VehicleState:
        """A copy of the true state."""
        x, y, phi, d, v, walk = self._tv[:6].tolist()
        return VehicleState(x, y, phi, d, v, self.realism.slip_bias_rad + walk)

    @property
    def time_s(self) -> float:
        """Simulated time since reset."""
        return int(self._tv[sk.T_K]) * self.physics_dt_s

    def _refill_normals(self, n: int) -> None:
        """Make at least ``n`` unused slip-walk normals available (the unused rest followed by
        fresh blocks: the same sequence as drawing them one by one)."""
        if self._slip_rng is None:
            raise RuntimeError("Tractor: realism has a slip walk; call reset(..., rng=...) first")
        rest = self._normals[int(self._tv[sk.T_NI]):]
        blocks = -(-(n - len(rest)) // _NORMAL_BLOCK)
        fresh = self._slip_rng.standard_normal(blocks * _NORMAL_BLOCK)
        self._normals = np.concatenate((rest, fresh)) if len(rest) else fresh
        self._tv[sk.T_NI] = 0

    def prepare(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ready ``n`` physics steps and the reading after them (the random numbers and the
        sensor errors' coefficients, drawn and computed here in Python):
        (FIFO, slip normals, sensor normals) for :mod:`tractor_gym.step_kernel`. After the
        first call it knows how many more such steps need nothing new and answers them at once."""
        tv = self._tv
        if tv[_T_READY] > 0.0 and n == self._ready_n:
            tv[_T_READY] -= 1.0
            return self._ready
        if self._walk_step and tv[sk.T_NI] + n > len(self._normals):
            self._refill_normals(n)
        if self._noisy and tv[sk.T_NK] != tv[sk.T_K] + n:
            self._ready_reading((int(tv[sk.T_K]) + n - int(tv[sk.T_NK])) * self.physics_dt_s)
        # the steps after this one that need no refill and reuse these coefficients
        left = 1 << 62
        if self._walk_step:
            left = (len(self._normals) - int(tv[sk.T_NI]) - n) // n
        if self._noisy:
            if tv[sk.T_COEF_ELAPSED] != n * self.physics_dt_s:
                left = 0
            left = min(left, (len(self._sensor_normals) - int(tv[sk.T_SI]) - 3) // 3)
        tv[sk.T_READY], self._ready_n = float(max(left, 0)), n
        self._ready = (self._fifo, self._normals, self._sensor_normals)
        return self._ready

    def _ready_reading(self, elapsed: float) -> None:
        """Sensor normals for one more reading and the Gauss-Markov coefficients of a reading
        ``elapsed`` s after the last one (computed once per distinct interval)."""
        if self._sensor_rng is None:
            raise RuntimeError("Tractor: realism has sensor noise; call reset(..., rng=...) first")
        tv = self._tv
        if tv[sk.T_SI] >= len(self._sensor_normals):
            self._sensor_normals = self._sensor_rng.standard_normal(_SENSOR_BLOCK)
            tv[sk.T_SI] = 0
        if tv[sk.T_COEF_ELAPSED] != elapsed:  # the usual case: readings a fixed interval apart
            r = self.realism
            ag = math.exp(-elapsed / r.gnss_tau_s) if r.gnss_tau_s > 0 else 0.0
            ah = math.exp(-elapsed / r.heading_tau_s) if r.heading_tau_s > 0 else 0.0
            tv[sk.T_AG], tv[sk.T_AH] = ag, ah
            tv[sk.T_BG] = r.gnss_sigma_m * math.sqrt(1.0 - ag * ag)
            tv[sk.T_BH] = r.heading_sigma_rad * math.sqrt(1.0 - ah * ah)
            tv[sk.T_COEF_ELAPSED] = elapsed

    # ---------------------------------------------------------------- dynamics
    def step(self, steer_cmd_rad: float, speed_cmd_mps: float) -> VehicleState:
        """One physics step; returns the new true state (a copy)."""
        return self.step_n(steer_cmd_rad, speed_cmd_mps, 1)

    def step_n(
        self,
        steer_cmd: float,
        speed_cmd: float,
        n: int,
        poses: list[tuple[float, float, float]] | None = None,
    ) -> VehicleState:
        """``n`` physics steps with the command held; returns the new true state (a copy).

        Commands saturate: steering to +-max_steer, speed to [0, max_speed].  Non-finite
        commands raise ValueError.  ``poses``, if given, gets the true ``(x, y, heading)`` after
        each of the ``n`` steps appended (the same as ``n`` calls with ``n=1``).
        """
        sc, vc = step_commands(steer_cmd, speed_cmd)
        if (type(n) is not int and (
            not isinstance(n, (int, np.integer)) or isinstance(n, bool)
        )) or n < 1:
            raise ValueError(f"step_n n must be an integer >= 1, got {n!r}")
        n = int(n)
        self._tv[sk.T_READY] = 0.0  # a step without the reading: prepare() must look again
        if self._walk_step and self._tv[sk.T_NI] + n > len(self._normals):
            self._refill_normals(n)
        sk.vehicle_substeps(self._tv, sc, vc, n, self._max_steer, self._max_speed, self._fifo,
                            self._normals, self.pose_buffer(n))
        if poses is not None:
            poses.extend(map(tuple, self._pose_buf[:n].tolist()))
        return self.state

    def pose_buffer(self, n: int) -> np.ndarray:
        """The (>= n, 3) array that the substep poses of a step of ``n`` go to."""
        if self._pose_buf.shape[0] < n:
            self._pose_buf = np.empty((n, 3))
        return self._pose_buf

    # ---------------------------------------------------------------- sensors
    def measure(self) -> Measurement:
        """Sensor reading now (taking it twice at the same time returns the same reading)."""
        tv = self._tv
        if self._noisy and tv[sk.T_NK] != tv[sk.T_K]:
            tv[sk.T_READY] = 0.0
            self._ready_reading((int(tv[sk.T_K]) - int(tv[sk.T_NK])) * self.physics_dt_s)
        mx, my, mh = sk.vehicle_reading(tv, self._sensor_normals)
        return _measurement(mx, my, mh, float(tv[sk.T_V]), float(tv[sk.T_DELTA]))

    @property
    def pose(self) -> tuple[float, float, float]:
        """The true (x m, y m, heading rad) of the rear axle."""
        x, y, h = self._tv[:3].tolist()
        return x, y, h

    @property
    def state_array(self) -> np.ndarray:
        """The state array itself (``T_*`` layout; the compiled step writes it in place)."""
        return self._tv

    def adopt_state(self, out: np.ndarray) -> None:
        """Copy the state into ``out`` (float64, ``N_TRACTOR``; e.g. a row of a batched env's
        array) and keep it there from now on: the same state, stored elsewhere."""
        out[:] = self._tv
        self._tv = out

    @property
    def random_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(dead-time FIFO, slip normals, sensor normals) as the compiled step reads them now
        (the normals are new arrays after :meth:`prepare` draws more)."""
        return self._fifo, self._normals, self._sensor_normals

    def __repr__(self) -> str:
        return (
            f"Tractor({self.params.name!r}, t={self.time_s:.3f}s, state={self.state}, "
            f"realism={self.realism})"
        )

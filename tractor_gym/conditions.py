"""Field conditions of a scenario: slip, steering actuator, RTK quality and working speed (floor 3).

Real fields differ: slip with soil moisture and side slope, the hydraulic steering's delay and lag
with oil temperature and load, RTK quality with sky view, the working speed with the implement.
:func:`draw_conditions` gives every scenario ``(split, index)`` its own :class:`FieldConditions`,
continuous values drawn from :data:`DISTRIBUTIONS` on a stream of its own::

    np.random.default_rng(np.random.SeedSequence([SPLIT_CODE[split], index, CONDITIONS_TAG]))

independent of the geometry stream (tag ``GEOM_TAG``, with ``attempt``) and of the slip/sensor-noise
stream (``NOISE_TAG``) of :mod:`tractor_gym.generator`: a geometry redraw or another agent never
changes the conditions, and the conditions never change the noise realisation's stream.

:meth:`FieldConditions.realism_overrides` turns the conditions into the vehicle floor's
representation (fields of :class:`tractor_gym.vehicle.Realism`, over the ``realistic`` preset);
the nominal working speed is the scenario's ``speed``. :meth:`FieldConditions.levels` bins each
condition into named levels for per-condition report breakdowns. See ``docs/conditions.md``.

Import rule: this module imports the generator's split table; the generator must not import it
(the environment composes a scenario with its conditions).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from tractor_gym.generator import SPLIT_CODE, split_size
from tractor_gym.utils import did_you_mean
from tractor_gym.vehicle import Realism

__all__ = [
    "CONDITIONS_TAG",
    "CONDITIONS_VERSION",
    "DISTRIBUTIONS",
    "LEVELS",
    "REALISM_FIELDS",
    "Distribution",
    "FieldConditions",
    "conditions_seed",
    "draw_conditions",
]

CONDITIONS_TAG = 0x434F4E44  # "COND": the conditions stream's last entropy word
CONDITIONS_VERSION = 1  # bump when a distribution, the draw order or the binning changes

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class Distribution:
    """A continuous uniform draw on ``[low, high]`` (SI units), optionally with a random sign
    (``signed``: the magnitude is drawn, then the sign with probability 1/2 each), and where it
    comes from (a source, or ``"assumption: why"``)."""

    low: float
    high: float
    source: str
    signed: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"distribution needs finite low < high, got {self.low}, {self.high}")


# Draw order = field order of FieldConditions (changing it changes every scenario: bump the version).
DISTRIBUTIONS: Mapping[str, Distribution] = MappingProxyType(
    {
        "slip_bias_rad": Distribution(
            0.0,
            3.0 * _DEG,
            "assumption: steady side slip of a tractor with a rear implement on soft soil or a "
            "side slope; 0-3 deg either sign (the side of the slope); DESIGN-NOTES section 3: "
            "2 deg already gives 7-19 cm of pure-pursuit offset, the 'realistic' preset has 1 deg",
            signed=True,
        ),
        "slip_walk_sigma_rad": Distribution(
            0.1 * _DEG,
            0.5 * _DEG,
            "assumption: soil changes along the track, 0.1-0.5 deg/sqrt(s) around the "
            "'realistic' preset's 0.3 (the walk stays within +-slip_max_rad of the bias)",
        ),
        "dead_time_s": Distribution(
            0.1,
            0.4,
            "assumption: hydraulic steering via a steering-wheel motor; a widely used driving "
            "simulator has 0.24 s for cars (DESIGN-NOTES section 3); cold oil or a heavy front "
            "load slows it (0.4 s), a well-tuned valve is faster (0.1 s); rounded to the physics "
            "step when applied",
        ),
        "steer_tau_s": Distribution(
            0.2,
            0.8,
            "assumption: first-order steering lag from the car-like 0.27 s of the driving "
            "simulator (DESIGN-NOTES section 3) up to a slow hydraulic circuit (0.8 s); "
            "'realistic' has 0.5 s",
        ),
        "steer_rate_max_rps": Distribution(
            0.25,
            0.6,
            "assumption: 14-34 deg/s at the wheels (lock to lock 1.8-4.3 s for +-31 deg) around "
            "the 'realistic' preset's 0.4 rad/s, with pump flow varying with engine speed",
        ),
        "gnss_sigma_m": Distribution(
            0.005,
            0.02,
            "Table 2 of the paper: RTK accuracy 1 cm (CGI-610); assumption: 0.5 cm under an "
            "open sky to 2 cm near tree lines and buildings (multipath, fewer satellites)",
        ),
        "gnss_tau_s": Distribution(
            5.0,
            30.0,
            "assumption: RTK errors drift over seconds to minutes (multipath, atmosphere); "
            "5-30 s around the 'realistic' preset's 10 s",
        ),
        "nominal_speed_mps": Distribution(
            0.6,
            1.5,
            "the paper's tested range: field test 0.6 / 0.8 / 1.0 m/s, simulation up to 1.5 m/s "
            "(section 3); the working speed the implement asks for",
        ),
    }
)

# Level boundaries (SI units) per condition: a value v falls into the first level whose upper
# bound exceeds it (the last level has none). The slip bias is binned by its magnitude.
LEVELS: Mapping[str, tuple[tuple[str, float], ...]] = MappingProxyType(
    {
        "slip_bias_rad": (("low", 1.0 * _DEG), ("medium", 2.0 * _DEG), ("high", math.inf)),
        "slip_walk_sigma_rad": (
            ("low", 0.233 * _DEG),
            ("medium", 0.367 * _DEG),
            ("high", math.inf),
        ),
        "dead_time_s": (("short", 0.2), ("medium", 0.3), ("long", math.inf)),
        "steer_tau_s": (("fast", 0.4), ("medium", 0.6), ("slow", math.inf)),
        "steer_rate_max_rps": (("slow", 0.367), ("medium", 0.483), ("fast", math.inf)),
        "gnss_sigma_m": (("good", 0.01), ("fair", 0.015), ("poor", math.inf)),
        "gnss_tau_s": (("short", 13.33), ("medium", 21.67), ("long", math.inf)),
        "nominal_speed_mps": (("slow", 0.9), ("medium", 1.2), ("fast", math.inf)),
    }
)

#: the FieldConditions fields that are Realism fields (same name), i.e. every condition but the
#: working speed; the env reports them as ``nominal_<name>`` and ``true_<name>`` info keys
REALISM_FIELDS = (
    "slip_bias_rad",
    "slip_walk_sigma_rad",
    "dead_time_s",
    "steer_tau_s",
    "steer_rate_max_rps",
    "gnss_sigma_m",
    "gnss_tau_s",
)


@dataclass(frozen=True)
class FieldConditions:
    """The conditions of one scenario (SI units). ``slip_walk_sigma_rad`` is in rad/sqrt(s)."""

    slip_bias_rad: float
    slip_walk_sigma_rad: float
    dead_time_s: float
    steer_tau_s: float
    steer_rate_max_rps: float
    gnss_sigma_m: float
    gnss_tau_s: float
    nominal_speed_mps: float

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise ValueError(f"conditions.{f.name} must be a number, got {v!r}")
            v = float(v)
            if not math.isfinite(v):
                raise ValueError(f"conditions.{f.name} must be finite, got {v!r}")
            if f.name != "slip_bias_rad" and v < 0.0:
                raise ValueError(f"conditions.{f.name} must be >= 0, got {v!r}")
            object.__setattr__(self, f.name, v)
        for name in ("steer_rate_max_rps", "nominal_speed_mps"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"conditions.{name} must be > 0, got {getattr(self, name)!r}")

    # ----------------------------------------------------------------------------- conversions
    def realism_overrides(self, physics_dt_s: float = 0.01) -> dict[str, float]:
        """The conditions as :class:`~tractor_gym.vehicle.Realism` field values, to lay over a
        preset (``{"base": "realistic", **overrides}`` is a valid env ``realism`` config).

        The dead time is rounded to a whole number of physics steps (the vehicle's FIFO holds
        whole steps); the nominal speed is not a realism field (it is the scenario's ``speed``).
        """
        if not (math.isfinite(physics_dt_s) and physics_dt_s > 0):
            raise ValueError(f"physics_dt_s must be finite and > 0, got {physics_dt_s!r}")
        out = {name: float(getattr(self, name)) for name in REALISM_FIELDS}
        out["dead_time_s"] = round(self.dead_time_s / physics_dt_s) * physics_dt_s
        return out

    def realism(self, base: Realism, physics_dt_s: float = 0.01) -> Realism:
        """``base`` (e.g. the vehicle's ``realistic`` preset) with these conditions laid over it;
        everything else (speed lag, heading noise, antenna offset, slip bound) stays ``base``'s."""
        if not isinstance(base, Realism):
            raise ValueError(f"base must be a Realism, got {base!r}")
        r = dataclasses.replace(base, **self.realism_overrides(physics_dt_s))
        r.validate(physics_dt_s)
        return r

    def levels(self) -> dict[str, str]:
        """The named level of each condition (see :data:`LEVELS`; the slip bias by magnitude)."""
        out: dict[str, str] = {}
        for name, bins in LEVELS.items():
            v = getattr(self, name)
            v = abs(v) if name == "slip_bias_rad" else v
            out[name] = next(label for label, upper in bins if v < upper)
        return out

    def to_dict(self) -> dict[str, float]:
        """Plain mapping of every field (what a record stores as ``true_conditions``)."""
        return {f.name: float(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_flat(cls, data: Mapping[str, Any], prefix: str = "true_") -> FieldConditions:
        """From the env's flat keys (``info`` or ``episode_metrics``): ``<prefix><field>`` for
        each of :data:`REALISM_FIELDS` and ``nominal_speed_mps``; missing keys raise ValueError."""
        keys = {n: f"{prefix}{n}" for n in REALISM_FIELDS}
        keys["nominal_speed_mps"] = "nominal_speed_mps"
        missing = [k for k in keys.values() if k not in data]
        if missing:
            raise ValueError(f"conditions: missing key(s) {', '.join(missing)}")
        return cls(**{n: float(data[k]) for n, k in keys.items()})

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> FieldConditions:
        """Inverse of :meth:`to_dict`; unknown or missing keys raise ValueError."""
        names = [f.name for f in dataclasses.fields(cls)]
        for key in data:
            if key not in names:
                raise ValueError(f"conditions: unknown key {key!r}{did_you_mean(key, names)}")
        missing = [n for n in names if n not in data]
        if missing:
            raise ValueError(f"conditions: missing key(s) {', '.join(missing)}")
        return cls(**{n: data[n] for n in names})


# --------------------------------------------------------------------------------------------- draw
def conditions_seed(split: str, index: int) -> np.random.SeedSequence:
    """The SeedSequence of the conditions stream of scenario ``(split, index)``."""
    size = split_size(split)  # raises for an unknown split, with a suggestion
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
        raise ValueError(f"index must be an integer, got {index!r}")
    index = int(index)
    if index < 0 or (size is not None and index >= size):
        valid = "0 or more" if size is None else f"0..{size - 1}"
        raise ValueError(f"index must be in {valid} for split {split!r}, got {index}")
    return np.random.SeedSequence([SPLIT_CODE[split], index, CONDITIONS_TAG])


def draw_conditions(split: str, index: int) -> FieldConditions:
    """The field conditions of scenario ``(split, index)``: a pure function of its arguments.

    One uniform draw per condition in :data:`DISTRIBUTIONS` order, then one sign draw for each
    signed condition (so the magnitudes do not depend on the signs)."""
    rng = np.random.default_rng(conditions_seed(split, index))
    u = rng.random(len(DISTRIBUTIONS))
    signs = rng.random(len(DISTRIBUTIONS))
    values: dict[str, float] = {}
    for i, (name, dist) in enumerate(DISTRIBUTIONS.items()):
        v = dist.low + float(u[i]) * (dist.high - dist.low)
        if dist.signed and signs[i] < 0.5:
            v = -v
        values[name] = v
    return FieldConditions(**values)

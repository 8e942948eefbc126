"""The paper's settings and reported values (floor 8, the bottom of :mod:`baselines.paper`):
the realism variants, the agents, the metrics, the paper's numbers per setting, the variant
perturbations and the sensitivity and speed-sweep grids.

Imports: nothing from ``baselines`` or ``tractor_gym``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "ACTUATORS",
    "AGENTS",
    "EFFECTS",
    "EXTRA_REALISMS",
    "FAMILIES",
    "LATERAL_FRACTION",
    "LONGITUDINAL_FRACTION",
    "METRICS",
    "PLATFORM_OVERALL",
    "QUICK_SENS_LOOKAHEAD_WB",
    "QUICK_SENS_SPEEDS_MPS",
    "QUICK_SWEEP_REALISMS",
    "QUICK_SWEEP_SPEEDS_MPS",
    "RADIUS_SCALE",
    "REALISMS",
    "REALISM_LABELS",
    "SENS_LOOKAHEAD_WB",
    "SENS_SPEEDS_MPS",
    "SETTINGS",
    "SWEEP_REALISMS",
    "SWEEP_SPEEDS_MPS",
    "Setting",
]

# ------------------------------------------------------------------------------------ settings
EFFECTS = ("dead_time", "lag", "rate_limit", "speed", "slip", "gnss")
ACTUATORS = ("dead_time", "lag", "rate_limit")
# ideal; each effect alone; the three steering-actuator effects together; realistic; realistic
# with one effect removed (leave-one-out: which effect the realistic result depends on)
REALISMS = (
    "ideal",
    *EFFECTS,
    "actuators",
    "realistic",
    *(f"no_{e}" for e in EFFECTS),
)
#: The paper's planner: concentric rounding and its gentler ladder only (no tangent rounding or
#: straight lateral shift before a refusal, issue 23), so the reproduction plans as the paper does.
PAPER_PLANNER = {"narrower_detours": False}
AGENTS = ("paper", "best-constant", "adaptive-pp", "rpp", "stanley")
EXTRA_REALISMS = ("ideal", "realistic")  # the extra agents run under these only
METRICS = ("lateral_mean_cm", "lateral_max_cm", "lateral_rmse_cm", "detour_lateral_mean_cm")

REALISM_LABELS = {
    "ideal": "ideal (kinematic bicycle, no effect)",
    "dead_time": "dead time alone",
    "lag": "steering lag alone",
    "rate_limit": "steering rate limit alone",
    "speed": "speed lag + acceleration limit alone",
    "slip": "side slip alone",
    "gnss": "GNSS / heading noise + antenna offset alone",
    "actuators": "dead time + lag + rate limit",
    "realistic": "realistic (all effects)",
    **{f"no_{e}": f"realistic without {e.replace('_', ' ')}" for e in EFFECTS},
}


@dataclass(frozen=True)
class Setting:
    """One of the paper's experiments: a vehicle, a scenario family, a speed and the paper's
    reported values (cm and rad; ``None`` where the paper gives nothing)."""

    key: str
    family: str  # "sim" | "platform" | "tractor"
    label: str
    vehicle: str
    scenario: str
    speed_mps: float
    paper: Mapping[str, Any]


SETTINGS: dict[str, Setting] = {
    s.key: s
    for s in (
        Setting(
            "sim-1.5",
            "sim",
            "ROS/Gazebo simulation, DF2204 model, 1.5 m/s",
            "df2204",
            "paper",
            1.5,
            {
                "lateral_mean_cm": 1.75,
                "lateral_max_cm": 4.07,
                "lateral_rmse_cm": 1.12,
                "heading": None,
                "steer": (-0.12, 0.10),
                "source": "section 3.1, Fig. 13",
            },
        ),
        *(
            Setting(
                f"platform-{v}",
                "platform",
                f"mobile platform, {v} m/s",
                "mobile-platform",
                "paper-platform",
                v,
                {
                    "lateral_mean_cm": m,
                    "lateral_max_cm": None,
                    "lateral_rmse_cm": None,
                    "heading": (-0.159, 0.174),
                    "steer": None,
                    "source": "section 3.2, Figs. 14-15 (heading range: all three speeds)",
                },
            )
            for v, m in ((0.5, 2.63), (0.8, 5.01), (1.0, 6.80))
        ),
        *(
            Setting(
                f"tractor-{v}",
                "tractor",
                f"DF2204 field test, {v} m/s",
                "df2204",
                "paper",
                v,
                {
                    "lateral_mean_cm": m,
                    "lateral_max_cm": None,
                    "lateral_rmse_cm": r,
                    "heading": h,
                    "steer": None,
                    "source": "section 3.3, Figs. 16-17",
                },
            )
            for v, m, r, h in (
                (0.6, 5.17, 6.1, (-0.034, 0.037)),
                (0.8, 5.13, 3.9, (-0.038, 0.033)),
                (1.0, 6.10, 4.8, (-0.031, 0.040)),
            )
        ),
    )
}
FAMILIES = {
    "sim": "ROS/Gazebo simulation (DF2204 model)",
    "platform": "mobile platform",
    "tractor": "DF2204 field test",
}
PLATFORM_OVERALL = {"mean_cm": 4.81, "sd_cm": 3.07}  # section 3.2, Fig. 14 (all three speeds)

# variant perturbations, as fractions of the work width (3 m tractor, 0.8 m platform) and of the
# obstacle radius: the obstacle centre stays inside the working track, so the detour side is the
# paper's (un-worked side).
RADIUS_SCALE = (0.6, 1.6)
LATERAL_FRACTION = 0.4 / 3.0
LONGITUDINAL_FRACTION = 2.0 / 3.0

# sensitivity grid (DF2204, `paper` family, realistic)
SENS_LOOKAHEAD_WB = (0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)  # + the paper agent's own
SENS_SPEEDS_MPS = (0.6, 0.8, 1.0, 1.25, 1.5, 2.0)
QUICK_SENS_LOOKAHEAD_WB = (0.5, 1.0, 2.0)
QUICK_SENS_SPEEDS_MPS = (1.0, 1.5)
# speed sweep of the actuator effects (`paper` agent, DF2204, `paper` family)
SWEEP_SPEEDS_MPS = (0.6, 0.8, 1.0, 1.5, 2.0, 2.5, 3.0)
SWEEP_REALISMS = ("ideal", "dead_time", "lag", "rate_limit", "actuators", "slip", "realistic")
QUICK_SWEEP_SPEEDS_MPS = (1.0, 2.5)
QUICK_SWEEP_REALISMS = ("ideal", "lag")

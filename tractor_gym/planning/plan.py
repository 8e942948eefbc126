"""The planner's settings and results (floor 3): :class:`PlannerConfig` (validated, SI units),
:class:`Detour` (one optimised detour) and :class:`Plan` (the verified reference A -> B with its
diagnostics), plain frozen dataclasses that pickle (the env's plan store keeps ``Plan`` records).
:func:`tractor_gym.planning.planner.plan` makes them; they re-export from there and from
:mod:`tractor_gym.planning`.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from tractor_gym.geometry import ReferencePath
from tractor_gym.planning.ofc import OFC, side_name
from tractor_gym.planning.tangent import InitialPath
from tractor_gym.utils import to_plain

__all__ = ["CORRIDOR_FRAMES", "ROUNDINGS", "Detour", "Plan", "PlannerConfig"]

CORRIDOR_FRAMES = ("path", "axis")  # PlannerConfig.corridor_frame's choices
ROUNDINGS = ("concentric", "tangent")  # PlannerConfig.rounding's choices (the planner's order)


# ----------------------------------------------------------------------------------------------
# configuration
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlannerConfig:
    """Planner settings (SI units).

    curvature_margin: K_max = curvature_margin / R_min (1.0 reproduces eq. 9 exactly; < 1 leaves
        steering reserve for tracking).
    clearance_min_m: least distance of the swept footprint to any obstacle's true shape.
    knot_spacing_m: polynomial knots along the initial detour, separate from the corridor-sample
        spacing (eq. 7's 0.5 m read as knot spacing makes the QP 5-10x slower; the constraints
        keep eq. 7's density through ``sample_spacing_m``).
    sample_spacing_m: corridor and curvature samples along each segment (eq. 7's density, <= the
        corridor half size r).
    corridor_frame: "path" (box in the initial path's frame) or "axis" (eq. 8's axis-aligned box).
    corridor_half_size_m: r of eq. 8 (0.5 m); the outward lateral bound.
    degree: polynomial degree (7: snap-minimising with continuity to jerk).
    dense_spacing_m: spacing of the returned reference samples.
    approach_m: straight track kept before G and after I inside the QP, so the optimised path may
        start leaving the track before G (needed: eq. 4's zero acceleration at G against the
        initial path's curvature jump there).
    max_departure_deg: bound on the initial path's departure angle (see tangent.py).
    rounding: "concentric" (the paper: small OFCs become circles of radius R_min) or "tangent".
    group_gap_m: detours closer than this (approaches included) are merged into one.
    window_margin_m: detour windows extend this far before G and after I.
    max_retries: re-plans after a failed check (clearance: the failing OFC inflated; QP failure:
        another knot spacing; a gentler detour's boundary: the next gentler one).
    gentler_detours: when the tightest detour (R_min arcs) leaves the field boundary on both
        sides, try gentler ones (larger entry / exit radii, shallower departures) before giving up;
        False keeps the paper's tightest detour only.
    narrower_detours: when the detours of ``rounding`` (and their gentler ladder) leave no
        feasible side, try, in this order, tangent rounding (its tightest detour, then its gentler
        ladder; skipped when ``rounding`` is already "tangent") and a straight lateral shift (an
        S-curve onto a plateau at the track heading past the obstacles, :func:`lateral_shift_path`)
        before giving up; the plan reports the mode used (``diagnostics["detour_mode"]``). False
        keeps the paper's concentric rounding only (the paper reproduction's setting).
    max_qp_iterations: OSQP iterations one plan may spend over all its QPs (detours, refinements,
        knot spacings, retries); spent, the plan is infeasible and says so. The seeded benchmark
        set's plans need at most ~1,000 at ``qp_eps`` 1e-4 (about 13,000 at 1e-6): this only
        bounds pathological cases (before it, up to 20,000 per solve x 9 refinement rounds x 3
        knot spacings x 6 retries), by work done, not by the clock (results must not depend on
        the machine).
    qp_eps: OSQP's absolute and relative tolerance. 1e-4 halves the solve time against 1e-5 at a
        relative objective error near 1e-5; corridor and curvature are verified densely on the
        result either way, so a looser tolerance can never pass a bad path.
    """

    curvature_margin: float = 0.9
    clearance_min_m: float = 0.2
    knot_spacing_m: float = 2.0
    sample_spacing_m: float = 0.5
    corridor_frame: str = "path"
    corridor_half_size_m: float = 0.5
    degree: int = 7
    dense_spacing_m: float = 0.05
    approach_m: float = 3.0
    max_departure_deg: float = 45.0
    rounding: str = "concentric"
    group_gap_m: float = 1.0
    window_margin_m: float = 5.0
    max_retries: int = 5
    qp_eps: float = 1e-4
    gentler_detours: bool = True
    narrower_detours: bool = True
    max_qp_iterations: int = 50000

    def __post_init__(self) -> None:
        def pos(name: str, upper: float = math.inf, strict: bool = True) -> None:
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            if not ok or (v <= 0 if strict else v < 0) or v > upper:
                rule = ("> 0" if strict else ">= 0") + (f" and <= {upper}" if upper < math.inf
                                                        else "")
                raise ValueError(f"planner.{name} must be {rule}, got {v!r}")

        pos("curvature_margin", 1.0)
        pos("clearance_min_m", strict=False)
        pos("knot_spacing_m")
        pos("sample_spacing_m")
        pos("corridor_half_size_m")
        pos("dense_spacing_m")
        pos("approach_m", strict=False)
        pos("max_departure_deg", 90.0)
        pos("group_gap_m", strict=False)
        pos("window_margin_m", strict=False)
        pos("qp_eps", 1e-2)
        if self.sample_spacing_m > self.corridor_half_size_m + 1e-12:
            raise ValueError(
                f"planner.sample_spacing_m must be <= corridor_half_size_m "
                f"({self.corridor_half_size_m}) (eq. 7 density), got {self.sample_spacing_m}"
            )
        if self.corridor_frame not in CORRIDOR_FRAMES:
            raise ValueError(f"planner.corridor_frame must be one of {CORRIDOR_FRAMES}, got "
                             f"{self.corridor_frame!r}")
        if self.rounding not in ROUNDINGS:
            raise ValueError(f"planner.rounding must be one of {ROUNDINGS}, got {self.rounding!r}")
        if not isinstance(self.degree, int) or isinstance(self.degree, bool) or self.degree < 5:
            raise ValueError(f"planner.degree must be an int >= 5, got {self.degree!r}")
        for flag in ("gentler_detours", "narrower_detours"):
            if not isinstance(getattr(self, flag), bool):
                raise ValueError(f"planner.{flag} must be true or false, got "
                                 f"{getattr(self, flag)!r}")
        if (not isinstance(self.max_qp_iterations, int) or isinstance(self.max_qp_iterations, bool)
                or self.max_qp_iterations < 1):
            raise ValueError(f"planner.max_qp_iterations must be an int >= 1, got "
                             f"{self.max_qp_iterations!r}")
        if not isinstance(self.max_retries, int) or self.max_retries < 0:
            raise ValueError(f"planner.max_retries must be an int >= 0, got {self.max_retries!r}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> PlannerConfig:
        """Build from a mapping; unknown keys raise ValueError with the nearest valid key."""
        names = [f.name for f in fields(cls)]
        for key in values:
            if key not in names:
                close = difflib.get_close_matches(str(key), names, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else f"; valid keys: {names}"
                raise ValueError(f"unknown key planner.{key}{hint}")
        return cls(**dict(values))

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


# ----------------------------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Detour:
    """One optimised detour (world frame).

    ``s_range_m`` = (s_G, s_I) and ``qp_range_m`` = (start, end) of the optimised part along the
    track (approaches included); ``initial`` the initial path (shortest-tangent or, for ``mode``
    "shift", a lateral shift); ``mode`` the detour kind (concentric / tangent / shift);
    ``qp`` the QP diagnostics;
    ``coefficients`` / ``durations`` the polynomial (see ``MinSnapResult``; empty if it failed);
    ``knots`` (K, 2); the corridor at its samples: reference points ``corridor_points`` (M, 2), left
    normals ``corridor_normals`` (M, 2) and allowed offsets ``corridor_right_m`` /
    ``corridor_left_m`` (M,).
    """

    s_range_m: tuple[float, float]
    qp_range_m: tuple[float, float]
    side: int
    ofc_indices: tuple[int, ...]
    initial: InitialPath
    qp: dict[str, Any]
    coefficients: np.ndarray
    durations: np.ndarray
    knots: np.ndarray
    corridor_points: np.ndarray
    corridor_normals: np.ndarray
    corridor_right_m: np.ndarray
    corridor_left_m: np.ndarray
    mode: str = "concentric"

    def to_dict(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "s_range_m": [float(v) for v in self.s_range_m],
            "qp_range_m": [float(v) for v in self.qp_range_m],
            "side": side_name(self.side),
            "ofc_indices": [int(i) for i in self.ofc_indices],
            "initial": self.initial.to_dict(),
            "qp": to_plain(self.qp, nonfinite="none"),
            "knots": self.knots.tolist(),
        }


@dataclass(frozen=True, eq=False)
class Plan:
    """A planned (and verified) reference A -> B.

    ``status`` is "ok" or "infeasible" (``reason`` says why; the paths of an infeasible plan are
    for inspection only). ``track`` is the straight track, ``initial`` the track with the initial
    detours, ``reference`` the optimised path (samples <= ``dense_spacing_m`` apart, exact
    curvature); ``detour_windows`` (start, end) arc lengths along ``reference`` from
    ``window_margin_m`` before G to after I (merged where they overlap).
    """

    status: str
    reason: str
    ofcs: tuple[OFC, ...]
    detours: tuple[Detour, ...]
    track: ReferencePath
    initial: ReferencePath
    reference: ReferencePath
    detour_windows: tuple[tuple[float, float], ...]
    diagnostics: dict[str, Any] = field(default_factory=dict)
    config: PlannerConfig = field(default_factory=PlannerConfig)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def to_dict(self) -> dict[str, Any]:
        ref = self.reference
        return {
            "status": self.status,
            "reason": self.reason,
            "samples": {k: getattr(ref, k).tolist() for k in ("x", "y", "heading", "curvature",
                                                              "s")},
            "detour_windows": [[float(a), float(b)] for a, b in self.detour_windows],
            "diagnostics": to_plain(self.diagnostics, nonfinite="none"),
            "ofcs": [o.to_dict() for o in self.ofcs],
            "detours": [d.to_dict() for d in self.detours],
            "config": self.config.to_dict(),
        }

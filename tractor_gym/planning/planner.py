"""The paper's obstacle-avoidance planner, end to end, with verification (floor 3; the top of
:mod:`tractor_gym.planning`: the orchestration over its modules).

``plan(scenario)`` turns a scenario into a verified reference path A -> B:

1. **OFC** (section 2.1.2, Fig. 4): three layers per obstacle, conflict test and side choice
   (:mod:`tractor_gym.planning.ofc`).
2. **Grouping**: one detour per group of interfering OFCs. Each conflicting OFC starts its own
   group; groups whose detours (plus their straight approaches) come within ``group_gap_m`` are
   merged, and an OFC whose layer the detour would cut joins that group; repeated until stable.
   A group passes on the un-worked side if any member's centre lies in the working track, otherwise
   on the side needing the smaller excursion; a side the field boundary closes is never taken.
3. **Initial path** (Fig. 5): the shortest-tangent detour G-H-E-F-J-I around the group's OFCs
   (:mod:`tractor_gym.planning.tangent`, fitted to A..B by :mod:`tractor_gym.planning.detours`).
   If the field boundary closes both sides to the tightest
   one (R_min arcs swing a rear-mounted implement and the body's front overhang outward), gentler
   ones (larger entry / exit radii, shallower departures) are tried before "infeasible"; the
   attempt used is reported (``diagnostics["detour_attempts"]``, ``["detour_turn_radius_m"]``).
   Then (``narrower_detours``, issue 23) tangent rounding and its gentler ladder, then straight
   lateral shifts (:func:`~tractor_gym.planning.shifts.fit_shift`); a plan still
   refused gets a second pass with stepped shifts (sides per obstacle,
   :func:`~tractor_gym.planning.shifts.fit_stepped`); the kind used is
   ``diagnostics["detour_mode"]``.
4. **Minimum snap** (section 2.1.3, eq. 1-17; :mod:`tractor_gym.planning.minsnap`): knots every
   ``knot_spacing_m`` along [G - approach, I + approach] of the initial path, boundary conditions
   eq. 4-5 on the track (unit tangent along the track, zero acceleration and jerk), continuity up
   to jerk (eq. 6), a corridor in the path's frame (eq. 8, :mod:`tractor_gym.planning.corridor`;
   "axis" = the paper's box) whose
   obstacle-side bound never lets the path into an OFC's middle layer plus ``clearance_min_m``,
   and the sound curvature bound ``K_max = curvature_margin / R_min`` (eq. 9/14).
5. **Verification** on the dense result (<= ``dense_spacing_m`` apart): exact curvature, swept
   footprint (body and implement, implement width = the scenario's work width) against each
   obstacle's *true* shape, field boundary, end poses. A plan failing any check is
   ``"infeasible"`` with the check and the numbers in ``reason``; solver failures too, and a spent
   OSQP iteration budget (``max_qp_iterations``: the tail is bounded by work, never the clock).
   Every refusal carries a certificate (``diagnostics["certificate"]``,
   :func:`~tractor_gym.planning.certificate.refusal_certificate`): the necessary condition that
   fails, in numbers, or ``planner_miss``.
   Every reported clearance is the true minimum over the swept footprint
   (:func:`~tractor_gym.planning.verify.verify_path`).

A plan depends only on its scenario, vehicle and config: nothing is kept between calls (the
degree's constant QP blocks, :class:`~tractor_gym.planning.minsnap.PolynomialBasis`, live in the
per-call planner object; no warm start crosses plans).
"""

from __future__ import annotations

import functools
import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import numpy as np

from tractor_gym.geometry import ReferencePath
from tractor_gym.planning.certificate import refusal_certificate
from tractor_gym.planning.corridor import corridor_bounds
from tractor_gym.planning.detours import apex_leaves, boundary_problem, fit_detour
from tractor_gym.planning.minsnap import MinSnapSettings, PolynomialBasis, minimum_snap
from tractor_gym.planning.ofc import OFC, obstacle_feature_circles, side_name, with_side
from tractor_gym.planning.plan import ROUNDINGS, Detour, Plan, PlannerConfig
from tractor_gym.planning.room import Infeasible, TrackRoom
from tractor_gym.planning.shifts import SHIFTS, STEPS, fit_shift, fit_stepped
from tractor_gym.planning.tangent import InitialPath
from tractor_gym.planning.verify import verify_path
from tractor_gym.vehicle import VehicleParams, load_vehicle

__all__ = ["Detour", "Plan", "PlannerConfig", "plan", "verify_path"]

_KNOT_FACTORS = (1.0, 0.75, 1.5)  # knot spacings tried when a QP fails
# A failing OFC is inflated by GAIN x the clearance deficit + EXTRA: the re-planned path moves as
# well, so inflating by the deficit alone often falls short again; EXTRA keeps a tiny deficit
# from moving the path by less than the verification can resolve.
_INFLATION_GAIN = 1.5
_INFLATION_EXTRA_M = 0.1
# shapely reports any overlap of a polygon footprint as distance 0, so its depth is unknown: the
# inflation then assumes this much (about the footprint's step between two 5 cm samples x 6)
_UNKNOWN_OVERLAP_DEPTH_M = 0.3
# the QP aims a hair below K_max so that the 5 cm verification, denser than the QP's own curvature
# check points, cannot find a 1e-6 excess between them
_QP_CURVATURE_FACTOR = 1.0 - 5e-4
# Gentler detours tried, in order, when the tightest one (R_min arcs at max_departure_deg) leaves
# the field boundary on both sides: (entry / exit arc radius / R_min, departure-angle bound in deg,
# None = max_departure_deg); the first repeats the tightest, judged on its exact footprint instead
# of one widened by the corridor. A larger radius swings a rear-mounted implement and the body's
# front overhang less far out of the turn (the nose swing on the return arc ~ overhang^2 / 2R); a
# shallower departure turns less far.
_GENTLER_DETOURS: tuple[tuple[float, float | None], ...] = (
    (1.0, None), (1.5, None), (2.0, None), (3.0, None), (4.0, None), (6.0, None), (8.0, None),
    (4.0, 20.0))
_STEP_MAX_MEMBERS = 8  # every assignment of sides (2^n) up to this many members, else one side
_MODES = ("concentric", "tangent", "shift", "stepped")


class _Attempt(NamedTuple):
    """One detour the ladder may try: ``mode`` concentric / tangent (rounding of the OFCs) with
    entry / exit arcs of ``radius`` (m) and departure bound ``theta`` (rad), or a lateral shift
    (``mode`` "shift", ``variant`` indexing ``SHIFTS``)."""

    mode: str
    radius: float
    theta: float
    variant: int = 0


# ----------------------------------------------------------------------------------------------
# small geometry helpers
# ----------------------------------------------------------------------------------------------
def _straight(a: np.ndarray, b: np.ndarray, spacing: float) -> np.ndarray:
    n = max(1, math.ceil(float(np.hypot(*(b - a))) / spacing - 1e-9))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    return a + t * (b - a)


def _path_from(points: np.ndarray, heading: np.ndarray, curvature: np.ndarray) -> ReferencePath:
    d = np.hypot(*np.diff(points, axis=0).T)
    keep = np.concatenate([[True], d > 1e-9])
    points, heading, curvature = points[keep], heading[keep], curvature[keep]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    return ReferencePath(points[:, 0].copy(), points[:, 1].copy(), s, np.unwrap(heading),
                         curvature.copy())


# ----------------------------------------------------------------------------------------------
# planning
# ----------------------------------------------------------------------------------------------
@dataclass
class _Group:
    members: list[int]
    side: int = 1
    reason: str = ""
    path: InitialPath | None = None
    attempt: int = 0  # index into _Planner._attempts() of the detour used
    mode: str = "concentric"  # the detour kind used (_MODES)
    exact: bool = False  # accepted on its exact footprint (the verification judges the boundary)
    sides: dict[int, int] = field(default_factory=dict)  # per member, where they differ (stepped)


@functools.lru_cache(maxsize=16)
def _preset(name: str) -> Any:
    return load_vehicle(name)[0]  # VehicleParams is frozen: sharing it is safe


def _vehicle_params(scenario: Any, vehicle: Any) -> Any:
    if vehicle is None:
        vehicle = scenario.vehicle
    if isinstance(vehicle, VehicleParams):
        return vehicle
    if isinstance(vehicle, str):
        return _preset(vehicle)
    return load_vehicle(vehicle)[0]


def plan(scenario: Any, vehicle: Any = None, config: PlannerConfig | None = None) -> Plan:
    """Plan and verify the obstacle-avoiding reference for ``scenario`` (see the module docstring).

    ``vehicle``: a ``VehicleParams``, a preset name / mapping, or None for ``scenario.vehicle``.
    Never raises for a hard scenario: an impossible one gives ``status == "infeasible"`` with the
    reason. Raises ValueError only for invalid arguments (e.g. an unknown vehicle).
    """
    cfg = PlannerConfig() if config is None else config
    if not isinstance(cfg, PlannerConfig):
        raise ValueError(f"config must be a PlannerConfig, got {type(cfg).__name__}")
    t0 = time.perf_counter()
    veh = _vehicle_params(scenario, vehicle)
    return _Planner(scenario, veh, cfg, t0).run()


class _Planner:
    def __init__(self, scenario: Any, veh: Any, cfg: PlannerConfig, t0: float) -> None:
        self.sc, self.veh, self.cfg, self.t0 = scenario, veh, cfg, t0
        self.R = float(veh.min_turning_radius_m)
        self.kmax = cfg.curvature_margin / self.R
        pts = np.asarray(scenario.track.points, dtype=float)
        self.A, self.B = pts[0].copy(), pts[-1].copy()
        d = self.B - self.A
        self.L = float(np.hypot(*d))
        self.h = math.atan2(d[1], d[0])
        self.t = np.array([math.cos(self.h), math.sin(self.h)])
        self.nrm = np.array([-self.t[1], self.t[0]])
        rel = pts - self.A
        along, lat = rel @ self.t, rel @ self.nrm
        self.straight = bool(np.all(np.abs(lat) < 1e-6) and np.all(np.diff(along) > 0))
        self.shapes = [np.asarray(veh.body.polygon(), float),
                       np.asarray(veh.implement.polygon(scenario.work_width), float)]
        self.room = TrackRoom(
            origin=self.A, tangent=self.t, normal=self.nrm, heading_rad=self.h, length_m=self.L,
            r_min_m=self.R, curvature_max=self.kmax, shapes=tuple(self.shapes),
            obstacles=scenario.obstacles, boundary=scenario.boundary,
            clearance_min_m=cfg.clearance_min_m)
        body_w = float(veh.body.width_m)
        self.ofcs = obstacle_feature_circles(
            scenario.obstacles, pts, work_width=float(scenario.work_width), body_width=body_w,
            safety_margin=float(scenario.safety_margin), worked_side=scenario.worked_side,
            clearance_m=cfg.clearance_min_m)
        if not self.straight:
            self.ofcs = tuple(self._curved_conflict(o) for o in self.ofcs)
        self.infl = np.zeros(len(self.ofcs))
        self._set_geometry()
        self.timing: dict[str, float] = {"ofc_tangent_ms": 0.0, "qp_ms": 0.0, "verify_ms": 0.0}
        self.retries = 0
        self.qp_failed = False
        self.knot_try = 0
        self.qp_iterations = 0  # spent over the whole plan (max_qp_iterations)
        self.basis: PolynomialBasis | None = None  # built by the first QP, reused by the rest
        self.exact_floor = 0  # first gentler attempt the exact-footprint ladder may use
        # the second pass (:meth:`run`): stepped shifts in the ladder, and per group (members)
        # a floor above its tightest detour where that failed the verification
        self.second_pass = False
        self.group_floor: dict[tuple[int, ...], int] = {}
        self.cert: dict[str, Any] | None = None  # _certificate(), computed once
        self.infl_base = np.zeros(len(self.ofcs))  # the inflation the second pass started with
        self.blocked_cache: dict[tuple, str] = {}  # _blocked_side(), per (members, side)
        self.attempt_list: list[_Attempt] | None = None  # _attempts(), built once
        # the ladder's checks per (members, side, attempt, widening, geometry version): walking
        # on after a failed verification re-groups, and must not redo them
        self.ladder_cache: dict[tuple, tuple] = {}
        self.forced: set[int] = set()
        self.part_s: list[tuple[float, float]] = []
        self.part_s_total = 0.0
        self.track_path = (ReferencePath.straight(self.A, self.B, cfg.dense_spacing_m)
                           if self.straight else scenario.track.path(cfg.dense_spacing_m))

    def _set_geometry(self) -> None:
        """Radii the geometry keeps: the outer layer, at least middle + clearance_min_m (so the
        footprint clearance holds with a small safety margin), plus the retry inflation; per
        rounding (``geo_of``), ``geo`` the configured rounding's."""
        clr = self.cfg.clearance_min_m
        self.geo_of = {}
        for rounding in ROUNDINGS:
            geo = []
            for o, f in zip(self.ofcs, self.infl):
                base = max(o.outer_radius, o.middle_radius + clr)
                if f > 0 and rounding == "concentric":
                    base = max(base, self.R)  # inflate the circle actually followed
                geo.append(replace(o, outer_radius=base + float(f)))
            self.geo_of[rounding] = tuple(geo)
        self.geo = self.geo_of[self.cfg.rounding]

    def _geo_key(self, members: Sequence[int], stepped: bool = False) -> tuple:
        """What a group's detours depend on beyond the scenario (the ladder cache's key): its
        members' retry inflation, not the other OFCs'; for a stepped shift also the second
        pass's start (:meth:`_fit_stepped`), which no other detour reads, so the second pass
        finds the first's last checks of those."""
        idx = list(members)
        infl = tuple(self.infl[idx].tolist())
        return (infl, tuple(self.infl_base[idx].tolist())) if stepped else (infl,)

    def _curved_conflict(self, o: OFC) -> OFC:
        path = self.sc.track.path(0.25)
        dist = np.hypot(path.x - o.center[0], path.y - o.center[1])
        reach = max(o.outer_radius, o.middle_radius + self.cfg.clearance_min_m)
        return replace(o, conflicts=bool(np.min(dist) < reach))

    # ------------------------------------------------------------------ public driver
    def run(self) -> Plan:
        """Plan; on a failed clearance check inflate the failing OFCs by the shortfall (the
        paper's OFC models the vehicle by its half width only: a long body or implement can still
        touch a large obstacle when the path turns towards it) and plan again. With
        ``narrower_detours``, a fallback detour (ladder attempt > 0) whose QP fails or whose
        optimised path leaves the boundary makes the ladder walk on to the next attempt; these
        walks are bounded by the ladder's length, not by ``max_retries``. A clearance retry walks
        every group's ladder from its start again: inflating an OFC can make a gentler detour
        pass where it failed before (concentric rounding follows ``R + f`` once the inflated
        outer circle is inside ``R``), so a retry floor at the attempt the first pass used
        (tried in 3a48ae0, reverted) changed plans, e.g. seeded index 912 (issue 23).

        With ``narrower_detours``, a plan this leaves infeasible gets a second pass (nothing
        planned ok by the first changes): unless the refusal certificate's necessary conditions
        already rule every pass out, the ladder is walked again with the stepped shifts
        (``STEPS``) at its end, and a group whose tightest detour passed the widened check but
        failed the verification walks its ladder from the next attempt."""
        out = self._walk()
        if out[0] and self._second_pass_worthwhile(out):
            retries = self.retries
            self.second_pass, self.attempt_list = True, None
            self.infl_base = self.infl.copy()
            groups = out[1] or []
            margin = out[5].get("boundary_margin_m")
            if groups and (self.qp_failed or (margin is not None and margin < 0)):
                for g in groups:
                    if g.path is not None and g.attempt == 0 and not g.exact:
                        self.group_floor[tuple(g.members)] = 1
            self.knot_try = 0
            out = self._walk()
            self.retries += retries
        reason, groups, detours, init_parts, ref, checks = out
        if groups is None:
            return self._fail(reason, groups=[])
        initial = (self.track_path if init_parts is None
                   else self._assemble(init_parts)[0])
        return self._finish(groups, detours, initial, initial if ref is None else ref, reason,
                            checks)

    def _second_pass_worthwhile(self, out: tuple) -> bool:
        """Whether a refused first pass gets the second (see :meth:`run`): narrower detours on a
        straight track with some conflict, OSQP budget left, and no certificate from the
        necessary conditions alone (a "swing" certificate is a model bound, not a proof)."""
        cfg = self.cfg
        if not (cfg.narrower_detours and self.straight and self.qp_iterations
                < cfg.max_qp_iterations and any(o.conflicts for o in self.ofcs)):
            return False
        cert = self._certificate()
        return not (cert["certified"] and cert["kind"] == "necessary")

    def _walk(self) -> tuple:
        """One pass of :meth:`run`: (reason, groups (None: refused before any detour was
        built), detours, initial parts, reference, checks)."""
        cfg = self.cfg
        attempt = walks = 0
        while True:
            t_geo = time.perf_counter()
            try:
                groups = self._groups()
            except Infeasible as exc:
                self.timing["ofc_tangent_ms"] += 1e3 * (time.perf_counter() - t_geo)
                return str(exc), None, [], None, None, {}
            except (ValueError, ArithmeticError) as exc:  # degenerate geometry: never crash
                self.timing["ofc_tangent_ms"] += 1e3 * (time.perf_counter() - t_geo)
                return f"initial path construction failed: {exc}", None, [], None, None, {}
            self.timing["ofc_tangent_ms"] += 1e3 * (time.perf_counter() - t_geo)
            out = self._optimise_and_verify(groups)
            detours, init_parts, ref, reason, checks, short = out
            if not reason:
                break
            if cfg.narrower_detours and walks < len(self._attempts()):
                used = [g.attempt for g in groups if g.attempt > 0 or g.exact]
                margin = checks.get("boundary_margin_m")
                leaves = not short and margin is not None and margin < 0
                if (used and (self.qp_failed or leaves)
                        and max(used) + 1 < len(self._attempts())
                        and self.qp_iterations < cfg.max_qp_iterations):
                    self.exact_floor = max(used) + 1
                    self.knot_try = 0
                    walks += 1
                    continue
            if attempt == cfg.max_retries:
                break
            attempt += 1
            if self.qp_failed:  # another knot spacing (a different QP) before giving up
                if (self.knot_try + 1 >= len(_KNOT_FACTORS)
                        or self.qp_iterations >= cfg.max_qp_iterations):
                    break
                self.knot_try += 1
                continue
            if not short:
                # a gentler detour accepted on its exact footprint whose optimised path leaves
                # the boundary: walk on to the next gentler attempt
                exact = [g.attempt for g in groups if g.exact or g.attempt > 0]
                margin = checks.get("boundary_margin_m")
                if (exact and margin is not None and margin < 0
                        and max(exact) + 1 < len(self._attempts())):
                    self.exact_floor = max(exact) + 1
                    continue
                break
            grouped = {i for g in groups for i in g.members}
            for j, deficit in short.items():
                self.infl[j] += _INFLATION_GAIN * deficit + _INFLATION_EXTRA_M
                if j not in grouped:  # a detour's swinging body touched an obstacle off the
                    self.forced.add(j)  # track: wrap it with the nearest detour from now on
            self._set_geometry()
        self.retries = attempt
        if reason and self.qp_iterations >= cfg.max_qp_iterations:
            reason += (f"; OSQP iteration budget spent ({self.qp_iterations} of "
                       f"max_qp_iterations = {cfg.max_qp_iterations})")
        return reason, groups, detours, init_parts, ref, checks

    # ------------------------------------------------------------------ grouping and sides
    def _groups(self) -> list[_Group]:
        conflicting = [i for i, o in enumerate(self.ofcs) if o.conflicts]
        if not conflicting:
            return []
        if not self.straight:
            raise Infeasible(
                f"obstacles {conflicting} conflict with a curved (polyline) track; the planner "
                f"builds detours on straight tracks only")
        groups = [_Group([i]) for i in conflicting]
        for j in sorted(self.forced - set(conflicting)):
            s_j = self.ofcs[j].s_along_m
            near = min(groups, key=lambda g: min(abs(self.ofcs[i].s_along_m - s_j)
                                                 for i in g.members))
            near.members = sorted([*near.members, j])
        for _ in range(4 * len(self.ofcs) + 4):
            for g in groups:
                if g.path is None:
                    self._solve_group(g)
            groups.sort(key=lambda g: g.path.s_G if g.path else 0.0)
            changed = False
            # merge detours that come too close
            gap = 2.0 * self.cfg.approach_m + self.cfg.group_gap_m
            for a, b in itertools.pairwise(groups):
                if b.path.s_G - a.path.s_I < gap:
                    groups.remove(b)
                    groups[groups.index(a)] = _Group(sorted(a.members + b.members))
                    changed = True
                    break
            if changed:
                continue
            # OFCs a detour would cut join its group
            for g in groups:
                smp = g.path.sample(0.25).points
                for j, o in enumerate(self.geo):
                    if j in g.members:
                        continue
                    d = float(np.min(np.hypot(*(smp - np.asarray(o.center)).T)))
                    if d < o.outer_radius - 1e-6:
                        others = [h for h in groups if j in h.members]
                        merged = set(g.members) | {j}
                        for h in others:
                            merged |= set(h.members)
                            groups.remove(h)
                        groups[groups.index(g)] = _Group(sorted(merged))
                        changed = True
                        break
                if changed:
                    break
            if not changed:
                return groups
        raise Infeasible("obstacle grouping did not settle (too many interfering obstacles)")

    def _preferred(self, members: list[int]) -> tuple[int, str]:
        ofcs = [self.ofcs[i] for i in members]
        if len(ofcs) == 1:
            return ofcs[0].side, ofcs[0].side_reason
        w = float(self.sc.work_width)
        inside = [o.obstacle_index for o in ofcs if abs(o.offset_m) <= w / 2]
        if inside:
            side = -1 if self.sc.worked_side == "left" else 1
            return side, (f"group {members}: centre of obstacle(s) {inside} inside the working "
                          f"track: pass on the un-worked side ({side_name(side)})")
        exc = {}
        for sd in (1, -1):
            exc[sd] = max(sd * self.geo[i].offset_m + max(self.geo[i].outer_radius, self.R)
                          for i in members)
        side = 1 if exc[1] < exc[-1] else -1
        return side, (f"group {members}: smaller excursion on the {side_name(side)} "
                      f"({exc[side]:.2f} m vs {exc[-side]:.2f} m)")

    def _attempts(self) -> list[_Attempt]:
        """The detours the ladder may try, in order: the tightest of ``rounding`` first, then its
        gentler ones (``_GENTLER_DETOURS``, if ``gentler_detours``); with ``narrower_detours``
        then tangent rounding's tightest and gentler ones (unless ``rounding`` is tangent) and
        the straight lateral shifts of ``SHIFTS``."""
        if self.attempt_list is not None:
            return self.attempt_list
        base = math.radians(self.cfg.max_departure_deg)

        def ladder(mode: str, first: bool) -> list[_Attempt]:
            out = [_Attempt(mode, self.R, base)] if first else []
            if self.cfg.gentler_detours:
                for factor, deg in _GENTLER_DETOURS[(0 if first else 1):]:
                    out.append(_Attempt(mode, self.R * factor,
                                        base if deg is None else min(base, math.radians(deg))))
            return out

        out = ladder(self.cfg.rounding, True)
        if self.cfg.narrower_detours:
            if self.cfg.rounding == "concentric":
                out += [_Attempt("tangent", self.R, base), *ladder("tangent", False)]
            out += [_Attempt("shift", math.nan, 0.0, k) for k in range(len(SHIFTS))]
            if self.second_pass:
                out += [_Attempt("stepped", math.nan, 0.0, k) for k in range(len(STEPS))]
        self.attempt_list = out
        return out

    def _solve_group(self, g: _Group) -> None:
        """Side and initial path of a group: the tightest detour on the preferred side, then on
        the other; if the field boundary closes both, gentler detours (larger entry / exit radii,
        shallower departures) in the same order; then (``narrower_detours``) tangent rounding and
        straight lateral shifts (:meth:`_attempts`). The tightest is first checked with its
        footprint widened by the corridor half size (the optimised path may move that far); if
        the boundary closes it that way, the ladder is walked from ``self.exact_floor`` with the
        exact footprint (``g.exact``), leaving the optimised path's boundary to the verification,
        which moves on to the next attempt if it fails (see :meth:`run`). A mode whose attempt
        the boundary closed on neither side (the track's ends did) is not walked further: a
        gentler one of that mode is longer."""
        pref, why = self._preferred(g.members)
        # the ladder's; all_failures() puts the blocked sides first and measures the boundary
        # problems (a check kept as the call that measures it, run only when a reason is built)
        failures: list[str | Callable[[], str]] = []
        attempts = self._attempts()
        first_mode = attempts[0].mode
        hs = self.cfg.corridor_half_size_m
        ladder = []  # (attempt, widening): each mode's first widened, then exact
        key_g = tuple(g.members)
        floor = max(self.exact_floor, self.group_floor.get(key_g, 0))
        first = key_g not in self.group_floor  # its tightest detour failed the verification
        for k, att in enumerate(attempts):
            if att.mode == "stepped":  # judged on the exact footprint only
                if k >= floor:
                    ladder.append((k, 0.0))
                continue
            if ((k == 0 and first) or k >= floor) and (k == 0 or att.mode != attempts[k - 1].mode):
                ladder.append((k, hs))
            if k >= floor and (att.mode != first_mode or (
                    self.cfg.gentler_detours and self.sc.boundary is not None)):
                ladder.append((k, 0.0))
        # per (attempt, side): the path fitted (or why none exists); a mode's first attempt is
        # judged widened, then exact, on the same path. Attempts are named by the first equal
        # one (``_GENTLER_DETOURS`` opens with the tightest again): the same detour, the same
        # checks, in the ladder cache too.
        fitted: dict[tuple[int, int], InitialPath | str] = {}
        same = {att: k for k, att in reversed(list(enumerate(attempts)))}
        hopeless: set[tuple[str, int]] = set()  # (mode, side) no gentler one opens (_apex_leaves)
        # the sides closed at any heading (_blocked_side), each judged when first needed
        closed_at_any: dict[int, str] = {}

        def blocked(sd: int) -> str:
            if sd not in closed_at_any:
                closed_at_any[sd] = (self._blocked_side(tuple(g.members), sd)
                                     if self.cfg.narrower_detours else "")
            return closed_at_any[sd]

        def boundary_failure(sd: int, path: InitialPath, widen: float) -> str:
            return f"{side_name(sd)}: {self._boundary_problem(path, widen)}"

        def all_failures() -> list[str]:
            return [f"{side_name(sd)}: {blocked(sd)}" for sd in (1, -1) if blocked(sd)] + [
                f() if callable(f) else f for f in failures]

        if blocked(pref) and blocked(-pref) and not self.second_pass:
            # (stepped shifts, in the second pass, pass sides per member)
            raise Infeasible(f"no feasible side for obstacle(s) {g.members}: " + "; ".join(
                f"{side_name(sd)}: {blocked(sd)}" for sd in (pref, -pref)))
        done: set[str] = set()  # modes not walked further
        # what the later modes met last, for the reason: a boundary problem as the check that
        # measures it (run only if the reason is built: the same pure function, the same text)
        later: dict[tuple[str, int], str | Callable[[], str]] = {}
        for attempt, widen in ladder:
            att = attempts[attempt]
            if att.mode in done:
                continue
            if att.mode == "stepped":
                msg = self._solve_stepped(g, attempt, why)
                if not msg:
                    return
                later[("stepped", pref)] = msg
                continue
            closed = 0
            for side in (pref, -pref):
                if blocked(side):
                    closed += 1
                    continue
                if not widen and (att.mode, side) in hopeless:
                    closed += 1
                    continue
                canon = same[att]
                key = (tuple(g.members), side, canon, widen, self._geo_key(g.members))
                hit = self.ladder_cache.get(key)
                if hit is None:  # (path or the reason it fails to exist, boundary problem, apex)
                    path = fitted.get((canon, side))
                    if path is None:
                        try:
                            if att.mode == "shift":
                                path = self._fit_shift(g.members, side, att.variant)
                            else:
                                path = self._fit(g.members, side, att.radius, att.theta,
                                                 att.mode)
                        except Infeasible as exc:
                            path = str(exc)
                        fitted[(canon, side)] = path
                    if isinstance(path, str):
                        hit = (None, path, False)
                    else:
                        # its truth decides; the distance is measured only for a reason
                        # (failures, later) when that is built
                        msg = self._boundary_problem(path, widen, att.mode != first_mode,
                                                     measure=False)
                        hit = (path, msg, bool(msg and widen and att.mode != "shift"
                                               and self._apex_leaves(path)))
                    self.ladder_cache[key] = hit
                path, msg, apex = hit
                if path is None:
                    if attempt == 0 and widen:
                        failures.append(f"{side_name(side)}: {msg}")
                    elif att.mode != first_mode:
                        later[(att.mode, side)] = msg
                    continue
                fitted[(canon, side)] = path
                if apex:
                    hopeless.add((att.mode, side))
                if msg:
                    closed += 1
                    if attempt == 0 and widen:
                        failures.append(functools.partial(boundary_failure, side, path, widen))
                    elif att.mode != first_mode:
                        later[(att.mode, side)] = functools.partial(
                            self._boundary_problem, path, widen, True)
                    continue
                g.side, g.path, g.attempt, g.exact = side, path, attempt, not widen
                g.mode = att.mode
                g.reason = why if side == pref else (
                    f"{why}; that side is closed ({all_failures()[0]}), passing on the "
                    f"{side_name(side)}")
                if att.mode == "shift":
                    g.reason += (f"; straight lateral shift (attempt {attempt}: "
                                 f"{path.extra_length:.2f} m longer, S-curve radius "
                                 f"{path.turn_radius:.2f} m)")
                elif att.mode != first_mode:
                    g.reason += (f"; {att.mode} rounding (attempt {attempt}: turn radius "
                                 f"{att.radius:.2f} m, departure <= "
                                 f"{math.degrees(att.theta):.0f} deg)")
                elif attempt:
                    g.reason += (f"; gentler detour (attempt {attempt}: turn radius "
                                 f"{att.radius:.2f} m, departure <= "
                                 f"{math.degrees(att.theta):.0f} deg)")
                return
            if closed == 0 and att.mode != "shift":
                # nothing the boundary closed: a gentler (longer) one of this mode cannot help
                done.add(att.mode)
        tried = ""
        conc = [a for a in attempts if a.mode == first_mode]
        failures = all_failures()
        if len(conc) > 1 and failures and all("boundary" in f for f in failures):
            tried = (f"; gentler detours (turn radius up to {conc[-1].radius:.2f} m, departure "
                     f"down to {math.degrees(conc[-1].theta):.0f} deg) do not fit either")
        for mode in _MODES:
            met = {sd: later[(mode, sd)] for sd in (pref, -pref) if (mode, sd) in later}
            said = [f"{side_name(sd)}: {m() if callable(m) else m}" for sd, m in met.items()]
            if said:
                what = {"shift": "a straight lateral shift", "stepped": "a stepped shift"}.get(
                    mode, f"{mode} rounding")
                tried += f"; {what} does not fit either ({'; '.join(said)})"
        raise Infeasible(f"no feasible side for obstacle(s) {g.members}: "
                          + "; ".join(failures) + tried)

    def _apex_leaves(self, path: InitialPath) -> bool:
        """:func:`~tractor_gym.planning.detours.apex_leaves` for this plan."""
        return apex_leaves(self.room, path)

    def _fit(self, members: list[int], side: int, radius: float, base: float,
             rounding: str) -> InitialPath:
        """:func:`~tractor_gym.planning.detours.fit_detour` on this plan's geometry for
        ``rounding``."""
        return fit_detour(self.room, self.geo_of[rounding], members, side, radius, base,
                          rounding)

    # ------------------------------------------------------------------ footprint and room
    def _blocked_side(self, members: tuple[int, ...], side: int) -> str:
        """:meth:`TrackRoom.blocked_side`, kept per plan (it depends on the scenario only)."""
        key = (members, side)
        if key not in self.blocked_cache:
            self.blocked_cache[key] = self.room.blocked_side(members, side)
        return self.blocked_cache[key]

    def _fit_shift(self, members: list[int], side: int, variant: int) -> InitialPath:
        """:func:`~tractor_gym.planning.shifts.fit_shift` for this plan."""
        return fit_shift(self.room, self.ofcs, self.infl, members, side, variant,
                         self.cfg.corridor_half_size_m, self.cfg.approach_m)

    def _solve_stepped(self, g: _Group, attempt: int, why: str) -> str:
        """Try the stepped shifts of ``STEPS[variant]`` (``attempt``) for group ``g``: every
        assignment of sides to its members that their zero-yaw gaps leave open (condition 1 of
        the certificates), fewest side changes first, then most members on their own OFC side;
        the first whose path exists and keeps its exact footprint inside the field is taken
        ("" returned, ``g`` set). Otherwise the reason of the first that came closest."""
        att = self._attempts()[attempt]
        members = sorted(g.members, key=lambda i: self.ofcs[i].s_along_m)
        opts = []
        ext = self.room.extents
        for i in members:
            sides = []
            for sd in (self.ofcs[i].side, -self.ofcs[i].side):
                reach, x_star, _, _ = self.room.extreme(i, sd)
                room, _, _, need = self.room.room_beyond(i, sd, x_star, reach, ext["width"])
                if room >= need or self.room.outside_field(i):
                    sides.append(sd)
            if not sides:
                return f"obstacle {i} has no side with room for the footprint at zero yaw"
            opts.append(sides)
        if len(members) > _STEP_MAX_MEMBERS:
            combos = [c for c in (tuple(1 for _ in members), tuple(-1 for _ in members))
                      if all(sd in o for sd, o in zip(c, opts))]
        else:
            combos = list(itertools.product(*opts))
        own = [self.ofcs[i].side for i in members]
        combos.sort(key=lambda c: (sum(a != b for a, b in itertools.pairwise(c)),
                                   sum(a != b for a, b in zip(c, own))))
        first_msg = ""
        for combo in combos:
            key = (tuple(members), combo, attempt, 0.0, self._geo_key(members, True))
            hit = self.ladder_cache.get(key)
            if hit is None:
                try:
                    path = self._fit_stepped(members, combo, att.variant)
                except Infeasible as exc:
                    hit = (None, str(exc), False)
                else:
                    hit = (path, self._boundary_problem(path, 0.0, True), False)
                self.ladder_cache[key] = hit
            path, msg, _ = hit
            if path is None or msg:
                first_msg = first_msg or msg
                continue
            g.side, g.path, g.attempt, g.exact, g.mode = path.side, path, attempt, True, "stepped"
            g.sides = {i: sd for i, sd in zip(members, combo) if sd != path.side}
            passes = ", ".join(f"obstacle {i} on its {side_name(sd)}"
                               for i, sd in zip(members, combo))
            g.reason = (f"{why}; no detour fits on one side: stepped shift (attempt {attempt}: "
                        f"{passes}; "
                        f"{path.extra_length:.2f} m longer, S-curve radius up to "
                        f"{path.turn_radius:.2f} m)")
            return ""
        return first_msg or "no assignment of sides leaves a stepped shift inside the field"

    def _fit_stepped(self, members: list[int], sides: Sequence[int], variant: int
                     ) -> InitialPath:
        """:func:`~tractor_gym.planning.shifts.fit_stepped` for this plan (the inflation of this
        pass only counts)."""
        return fit_stepped(self.room, self.ofcs, self.infl, self.infl_base, members, sides,
                           variant, self.cfg.corridor_half_size_m, self.cfg.approach_m)

    def _boundary_problem(self, path: InitialPath, grow: float, coarse: bool = False,
                          measure: bool = True) -> str:
        """:func:`~tractor_gym.planning.detours.boundary_problem` for this plan."""
        return boundary_problem(self.room, path, grow, coarse, measure)

    # ------------------------------------------------------------------ QP
    def _bounds_fn(self, ref_pts: np.ndarray, outward: int = 0, share: float = 1.0,
                   true_shapes: bool = False
                   ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """:func:`~tractor_gym.planning.corridor.corridor_bounds` for this plan's OFCs and their
        current inflation."""
        return corridor_bounds(self.room, self.ofcs, self.infl, ref_pts,
                               self.cfg.corridor_half_size_m, outward, share, true_shapes)

    def _detour(self, g: _Group, lo: float, hi: float, ref_pts: np.ndarray
                ) -> tuple[Detour, dict | None]:
        """The QP of one detour over ``ref_pts`` (the initial path from ``lo`` to ``hi`` along
        the track, samples <= dense_spacing_m apart)."""
        cfg = self.cfg
        ip = g.path
        assert ip is not None
        step = np.hypot(*np.diff(ref_pts, axis=0).T)
        ref_pts = ref_pts[np.concatenate([[True], step > 1e-9])]  # as _path_from keeps them
        ref_s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ref_pts, axis=0).T))])
        ref_len = float(ref_s[-1])
        spacing = cfg.knot_spacing_m * _KNOT_FACTORS[self.knot_try]
        n = max(2, math.ceil(ref_len / spacing - 1e-9))
        sk = np.linspace(0.0, ref_len, n + 1)
        knots = np.column_stack([np.interp(sk, ref_s, ref_pts[:, 0]),
                                 np.interp(sk, ref_s, ref_pts[:, 1])])
        knots[0], knots[-1] = ref_pts[0], ref_pts[-1]
        att = self._attempts()[g.attempt]
        if att.mode == "stepped":  # sides per member: the boundary caps both bounds
            bounds = self._bounds_fn(ref_pts, 2, STEPS[att.variant][2], true_shapes=True)
        else:
            bounds = self._bounds_fn(ref_pts, g.side if g.mode != self.cfg.rounding else 0,
                                     SHIFTS[att.variant][2] if att.mode == "shift" else 1.0,
                                     true_shapes=att.mode == "shift")
        # the QP aims a hair below K_max so that the 5 cm verification, denser than its own
        # curvature check, cannot find a 1e-6 excess between its check points
        st = MinSnapSettings(degree=cfg.degree, continuity=3, sample_spacing_m=cfg.sample_spacing_m,
                             corridor_frame=cfg.corridor_frame,
                             corridor_half_size_m=cfg.corridor_half_size_m,
                             curvature_max=self.kmax * _QP_CURVATURE_FACTOR,
                             eps_abs=cfg.qp_eps, eps_rel=cfg.qp_eps)
        tq = time.perf_counter()
        if self.basis is None:
            self.basis = PolynomialBasis.of(cfg.degree, st.check_points_per_segment)
        try:
            res = minimum_snap(knots, start_tangent=self.t, end_tangent=self.t, reference=ref_pts,
                               lateral_bounds=bounds, settings=st, basis=self.basis,
                               knot_arclength=sk,
                               iteration_budget=cfg.max_qp_iterations - self.qp_iterations)
            self.qp_iterations += res.iterations
            status = res.status
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            res, status = None, f"error: {exc}"
        self.timing["qp_ms"] += 1e3 * (time.perf_counter() - tq)
        cs = np.linspace(0.0, ref_len, max(2, math.ceil(ref_len / cfg.sample_spacing_m)) + 1)
        right, left = bounds(cs)
        cp = np.column_stack([np.interp(cs, ref_s, ref_pts[:, 0]),
                              np.interp(cs, ref_s, ref_pts[:, 1])])
        i = np.clip(np.searchsorted(ref_s, cs, side="right") - 1, 0, len(ref_s) - 2)
        tv = ref_pts[i + 1] - ref_pts[i]
        tv /= np.hypot(*tv.T)[:, None]
        qp = {"status": status, "n_knots": len(knots), "knot_spacing_m": spacing}
        samples = None
        if res is not None:
            qp.update(iterations=res.iterations, refinements=res.refinements,
                      n_variables=res.n_variables, n_constraints=res.n_constraints,
                      build_time_ms=res.build_time_ms, solve_time_ms=res.solve_time_ms,
                      check_time_ms=res.check_time_ms,
                      objective=res.objective, max_curvature=res.max_curvature,
                      max_corridor_violation_m=res.max_corridor_violation_m)
            if res.ok:
                samples = res.sample(cfg.dense_spacing_m)
        det = Detour(
            s_range_m=(ip.s_G, ip.s_I), qp_range_m=(lo, hi), side=g.side,
            ofc_indices=tuple(g.members), initial=ip, qp=qp,
            coefficients=(res.coefficients if res is not None and res.ok else np.zeros((0, 0, 2))),
            durations=(res.durations if res is not None and res.ok else np.zeros(0)),
            knots=knots, corridor_points=cp, corridor_normals=np.column_stack([-tv[:, 1], tv[:, 0]]),
            corridor_right_m=right, corridor_left_m=left, mode=g.mode)
        return det, samples

    def _ranges(self, groups: list[_Group]) -> list[tuple[float, float]]:
        out = []
        prev_end = 0.0
        for k, g in enumerate(groups):
            ip = g.path
            lo = max(prev_end, ip.s_G - self.cfg.approach_m)
            nxt = groups[k + 1].path.s_G if k + 1 < len(groups) else self.L
            hi = min(self.L, ip.s_I + self.cfg.approach_m,
                     0.5 * (ip.s_I + nxt) if k + 1 < len(groups) else self.L)
            out.append((max(0.0, lo), hi))
            prev_end = hi
        return out

    def _assemble(self, parts: list[tuple[float, float, np.ndarray, np.ndarray, np.ndarray]]
                  ) -> tuple[ReferencePath, list[tuple[float, float]]]:
        """Track pieces between the detours' (lo, hi) ranges, plus the detours' samples; also the
        reference arc lengths where each detour part starts and ends."""
        sp = self.cfg.dense_spacing_m
        P, Hh, K = [], [], []
        cur = 0.0
        marks = []  # (index of first sample, index of last sample) of each detour part
        count = 0
        for lo, hi, pts, hd, kk in parts:
            if lo > cur + 1e-9:
                seg = _straight(self.A + self.t * cur, self.A + self.t * lo, sp)
                P.append(seg[:-1])
                Hh.append(np.full(len(seg) - 1, self.h))
                K.append(np.zeros(len(seg) - 1))
                count += len(seg) - 1
            u = np.unwrap(np.asarray(hd, float) - self.h)
            u -= 2 * np.pi * np.round(u[0] / (2 * np.pi))
            P.append(pts)
            Hh.append(self.h + u)
            K.append(kk)
            marks.append((count, count + len(pts) - 1))
            count += len(pts)
            cur = hi
        seg = _straight(self.A + self.t * cur, self.B, sp)
        if parts:
            seg = seg[1:]
        P.append(seg)
        Hh.append(np.full(len(seg), self.h))
        K.append(np.zeros(len(seg)))
        pts = np.vstack(P)
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        bounds = [(float(s[a]), float(s[b])) for a, b in marks]
        return _path_from(pts, np.concatenate(Hh), np.concatenate(K)), bounds

    def _optimise_and_verify(self, groups: list[_Group]) -> tuple:
        """Detours, the initial reference's parts (None: the track; assembled only for the
        pass that makes the plan, :meth:`_initial_reference`), the reference (None where a QP
        failed), the failure reason, the checks and the clearance deficits."""
        cfg = self.cfg
        ranges = self._ranges(groups)
        # initial reference (exact arcs)
        init_parts = []
        for g, (lo, hi) in zip(groups, ranges):
            smp = g.path.sample(cfg.dense_spacing_m)
            pre = _straight(self.A + self.t * lo, g.path.G, cfg.dense_spacing_m)[:-1]
            post = _straight(g.path.I, self.A + self.t * hi, cfg.dense_spacing_m)[1:]
            init_parts.append((lo, hi, np.vstack([pre, smp.points, post]),
                               np.concatenate([np.full(len(pre), self.h), smp.heading,
                                               np.full(len(post), self.h)]),
                               np.concatenate([np.zeros(len(pre)), smp.curvature,
                                               np.zeros(len(post))])))
        if not groups:  # nothing conflicts: the straight track, still verified
            tv = time.perf_counter()
            checks, reason, short = self._verify(self.track_path)
            self.timing["verify_ms"] += 1e3 * (time.perf_counter() - tv)
            return [], None, self.track_path, reason, checks, short
        detours, parts, reason = [], [], ""
        self.qp_failed = False
        for g, (lo, hi), part in zip(groups, ranges, init_parts):
            det, smp = self._detour(g, lo, hi, part[2])
            detours.append(det)
            if smp is None:
                self.qp_failed = True
                reason = reason or (
                    f"minimum-snap QP for the detour around obstacle(s) {g.members} failed: "
                    f"{det.qp['status']}")
                continue
            pts = np.column_stack([smp["x"], smp["y"]])
            parts.append((lo, hi, pts, smp["heading"], smp["curvature"]))
        if reason:
            return detours, init_parts, None, reason, {}, {}
        ref, self.part_s = self._assemble(parts)
        tv = time.perf_counter()
        checks, reason, short = self._verify(ref)
        self.timing["verify_ms"] += 1e3 * (time.perf_counter() - tv)
        return detours, init_parts, ref, reason, checks, short

    def _verify(self, ref: ReferencePath) -> tuple[dict[str, Any], str, dict[int, float]]:
        cfg = self.cfg
        fails = []
        kabs = np.abs(ref.curvature)
        kmax_found = float(kabs.max()) if len(kabs) else 0.0
        if kmax_found > self.kmax * (1 + 1e-6):
            i = int(np.argmax(kabs))
            fails.append(f"curvature check failed: max |curvature| {kmax_found:.5f} 1/m > K_max "
                         f"{self.kmax:.5f} 1/m at s = {ref.s[i]:.2f} m")
        res = verify_path(ref.x, ref.y, ref.heading, self.sc.obstacles, self.shapes,
                          boundary=self.sc.boundary, s=ref.s,
                          enclosing=[(o.center, o.inner_radius) for o in self.ofcs])
        short: dict[int, float] = {}
        for j, (c, s_at, sg) in enumerate(zip(res["clearance_m"], res["clearance_s"],
                                              res["clearance_signed_m"])):
            if c < cfg.clearance_min_m - 1e-9:
                # the inflation that should clear it: the deficit, the overlap depth included
                short[j] = (cfg.clearance_min_m - sg if sg < 0 or c > 0
                            else cfg.clearance_min_m + _UNKNOWN_OVERLAP_DEPTH_M)
                fails.append(f"clearance check failed: obstacle {j} swept-footprint clearance "
                             f"{c:.3f} m < clearance_min_m {cfg.clearance_min_m} m at s = "
                             f"{s_at:.2f} m")
        if self.sc.boundary is not None and res["boundary_margin_m"] < 0:
            fails.append(f"boundary check failed: the footprint leaves the field boundary by "
                         f"{-res['boundary_margin_m']:.3f} m (from s = {res['boundary_exit_s']} m)")
        e0 = float(np.hypot(ref.x[0] - self.A[0], ref.y[0] - self.A[1]))
        e1 = float(np.hypot(ref.x[-1] - self.B[0], ref.y[-1] - self.B[1]))
        end_h = self.track_path.heading[-1]
        h0 = abs(float((ref.heading[0] - self.track_path.heading[0] + np.pi) % (2 * np.pi) - np.pi))
        h1 = abs(float((ref.heading[-1] - end_h + np.pi) % (2 * np.pi) - np.pi))
        if max(e0, e1) > 1e-6 or max(h0, h1) > 1e-6:
            fails.append(f"endpoint check failed: start error {e0:.2e} m / {h0:.2e} rad, end "
                         f"error {e1:.2e} m / {h1:.2e} rad")
        step = float(np.max(np.diff(ref.s))) if len(ref.s) > 1 else 0.0
        pts = ref.points
        path_clear = []
        for o in self.ofcs:
            path_clear.append(float(np.min(np.hypot(*(pts - np.asarray(o.center)).T))
                                    - o.inner_radius))
        checks = {
            "max_curvature": kmax_found,
            "min_clearance_per_obstacle_m": res["clearance_m"],
            "min_clearance_m": min(res["clearance_m"]) if res["clearance_m"] else None,
            "min_path_clearance_m": path_clear,
            "boundary_margin_m": res.get("boundary_margin_m"),
            "endpoint_error_m": max(e0, e1),
            "endpoint_heading_error_rad": max(h0, h1),
            "max_sample_spacing_m": step,
        }
        return checks, "; ".join(fails), short

    def _windows(self, detours: list[Detour]) -> tuple[tuple[float, float], ...]:
        if not detours:
            return ()
        m = self.cfg.window_margin_m
        length = self.part_s_total
        out: list[list[float]] = []
        for det, (a, b) in zip(detours, self.part_s):
            lo, hi = det.qp_range_m
            g_s, i_s = det.s_range_m
            out.append([max(0.0, a + (g_s - lo) - m), min(length, b - (hi - i_s) + m)])
        merged: list[list[float]] = []
        for w in out:
            if merged and w[0] <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], w[1])
            else:
                merged.append(w)
        return tuple((float(a), float(b)) for a, b in merged)

    # ------------------------------------------------------------------ refusal certificate
    def _certificate(self) -> dict[str, Any]:
        """:func:`~tractor_gym.planning.certificate.refusal_certificate` of this plan, computed
        once (it depends on the scenario only)."""
        if self.cert is None:
            self.cert = refusal_certificate(self.room, self.straight)
        return self.cert

    def _fail(self, reason: str, groups: list[_Group]) -> Plan:
        tr = self.track_path
        return self._plan("infeasible", reason, (), tr, tr, (), {}, groups)

    def _finish(self, groups: list[_Group], detours: list[Detour], initial: ReferencePath,
                ref: ReferencePath, reason: str, checks: dict[str, Any]) -> Plan:
        status = "ok" if not reason else "infeasible"
        self.part_s_total = ref.length
        windows = self._windows(detours) if status == "ok" else ()
        return self._plan(status, reason, tuple(detours), initial, ref, windows, checks, groups)

    def _plan(self, status: str, reason: str, detours: tuple[Detour, ...], initial: ReferencePath,
              ref: ReferencePath, windows: tuple, checks: dict[str, Any],
              groups: list[_Group]) -> Plan:
        ofcs = list(self.ofcs)
        rounded = [False] * len(ofcs)
        for g in groups:
            if g.path is None:
                continue
            for i in g.members:
                side_i = g.sides.get(i, g.side)
                why = g.reason if len(g.members) > 1 or side_i != ofcs[i].side else \
                    ofcs[i].side_reason
                ofcs[i] = with_side(ofcs[i], side_i, why)
            clr = self.cfg.clearance_min_m
            for i in g.path.ofc_indices:  # judged on the true OFC (before any retry inflation)
                rounded[i] = max(ofcs[i].outer_radius, ofcs[i].middle_radius + clr) < self.R
        qps = [d.qp for d in detours]

        def tot(key: str) -> float:
            return float(sum(q.get(key, 0) or 0 for q in qps))

        diag: dict[str, Any] = {
            "status": status,
            "r_min_m": self.R,
            "curvature_limit": self.kmax,
            "max_curvature": checks.get("max_curvature"),
            "min_clearance_m": checks.get("min_clearance_m"),
            "min_clearance_per_obstacle_m": checks.get("min_clearance_per_obstacle_m"),
            "min_path_clearance_m": checks.get("min_path_clearance_m"),
            "clearance_limit_m": self.cfg.clearance_min_m,
            "boundary_margin_m": checks.get("boundary_margin_m"),
            "endpoint_error_m": checks.get("endpoint_error_m"),
            "endpoint_heading_error_rad": checks.get("endpoint_heading_error_rad"),
            "max_sample_spacing_m": checks.get("max_sample_spacing_m"),
            "extra_length_m": ref.length - self.track_path.length,
            "initial_extra_length_m": initial.length - self.track_path.length,
            "n_detours": len(detours),
            "qp_variables": int(tot("n_variables")),
            "qp_constraints": int(tot("n_constraints")),
            "qp_iterations": int(tot("iterations")),
            "qp_refinements": int(tot("refinements")),
            "qp_build_time_ms": tot("build_time_ms"),
            "solve_time_ms": tot("solve_time_ms"),
            "qp_check_time_ms": tot("check_time_ms"),
            "rounded": rounded,
            "ofc_inflation_m": [float(e) for e in self.infl],
            "retries": int(self.retries),
            "detour_attempts": [int(g.attempt) for g in groups if g.path is not None],
            "detour_mode": [g.mode for g in groups if g.path is not None],
            "detour_turn_radius_m": [float(g.path.turn_radius) for g in groups
                                     if g.path is not None],
            "forced_into_detour": sorted(int(j) for j in self.forced),
            **self.timing,
            "total_time_ms": 1e3 * (time.perf_counter() - self.t0),
        }
        if status != "ok":
            cert = self._certificate()
            diag["certificate"] = cert
            diag["planner_miss"] = not cert["certified"]
            if cert["certified"]:
                reason += f"; certificate: {cert['summary']}"
            elif not self.straight:
                reason += "; no certificate: the conditions are checked on straight tracks only"
            else:
                reason += ("; no certificate: every necessary condition checked holds (a "
                           "planner miss)")
        return Plan(status=status, reason=reason, ofcs=tuple(ofcs), detours=detours,
                    track=self.track_path, initial=initial, reference=ref,
                    detour_windows=windows, diagnostics=diag, config=self.cfg)

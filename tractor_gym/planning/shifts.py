"""Straight lateral shifts and stepped shifts past a group of obstacles (floor 3): the narrower
detours the planner's ladder tries last (``narrower_detours``, issue 23). :func:`fit_shift` finds
the plateau offset and S-curve radii of a straight shift (:func:`~tractor_gym.planning.tangent.
lateral_shift_path`), :func:`fit_stepped` the levels of a stepped shift passing each member on a
side of its own (:meth:`~tractor_gym.planning.room.TrackRoom.levels_path`). Pure functions of a
:class:`~tractor_gym.planning.room.TrackRoom`, the OFCs and their retry inflation; a shift that
cannot be built raises :class:`~tractor_gym.planning.room.Infeasible`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from tractor_gym.planning.ofc import OFC, side_name
from tractor_gym.planning.room import (
    LEVEL_TOL_M,
    RUN_TOL_M,
    Infeasible,
    TrackRoom,
    least_step,
    plateau_levels,
)
from tractor_gym.planning.tangent import (
    InitialPath,
    lateral_shift_path,
    s_curve_radius,
    s_curve_run,
)

__all__ = ["SHIFTS", "SHIFT_RADIUS_CAP", "STEPS", "fit_shift", "fit_stepped"]

# Straight lateral shifts tried last (``narrower_detours``): (plateau, share of the lateral slack
# between the least offset that clears the group and the boundary's limit taken above the least
# offset, share of the footprint's boundary distance the QP may move outward, whether approach_m
# of straight track is kept before / after the S-curves). "full": the footprint at the track
# heading over the members' whole along-track extent (plus clearance_min_m); "core": only while
# it covers their extreme stations. A smaller outward share keeps the optimised path (and its
# heading: a 4.8 m nose swings 8 cm per degree) closer to the shift, whose footprint is inside
# the field. The last is the certificate's swing model (``_side_conditions`` in
# :mod:`tractor_gym.planning.certificate`).
SHIFTS: tuple[tuple[str, float, float, bool], ...] = (
    ("full", 0.5, 1.0, True), ("full", 0.5, 0.25, True), ("full", 0.2, 0.25, True),
    ("core", 0.5, 0.25, True), ("core", 0.5, 0.05, True), ("core", 0.1, 0.05, True),
    ("core", 0.0, 0.05, False))
# the gentlest shift's S-curve radius, in R_min (a longer, shallower S gains little swing and
# makes a longer QP)
SHIFT_RADIUS_CAP = 12.0
# the least shift (m) of a straight lateral shift: members already clear of the footprint on the
# track (need <= 0) still get a shift, as lateral_shift_path needs one > 0; the variants with an
# outward share (SHIFTS' second field > 0) at least 5 cm, the tightest at least 1 cm
MIN_SHARED_SHIFT_M = 0.05
MIN_SHIFT_M = 0.01
# Stepped shifts (``narrower_detours``, tried only when everything above failed: a second pass,
# so no plan made before changes): a plateau per cluster of group members at the offset that
# clears them, each member passed on a side of its own (every assignment of sides the members'
# zero-yaw gaps leave open, fewest side changes first), consecutive plateaus joined by two-arc
# S-curves (:func:`stepped_shift_path`). (plateau as in ``SHIFTS``, share of the lateral slack,
# share of the footprint's boundary distance the QP may move towards the boundary.)
# Last field: the S-curves' two arcs split to balance the overhangs' swing against the room
# beyond each level (:meth:`~tractor_gym.planning.room.TrackRoom.split_radii`), else equal.
STEPS: tuple[tuple[str, float, float, bool], ...] = (
    ("full", 0.5, 0.25, False), ("full", 0.5, 0.25, True), ("full", 0.2, 0.05, True),
    ("core", 0.5, 0.05, True), ("core", 0.0, 0.05, True), ("core", 0.0, 0.05, False))


def fit_shift(track: TrackRoom, ofcs: Sequence[OFC], infl: np.ndarray, members: list[int],
              side: int, variant: int, corridor_half_size_m: float, approach_m: float
              ) -> InitialPath:
    """A straight lateral shift past the group on ``side`` (variant ``SHIFTS[variant]``):
    the plateau's offset is the least that keeps the QP corridor's distance from every
    member's true shape (the middle layer's width + clearance_min_m + any retry inflation
    ``infl``: the planner's corridor bounds on true shapes) and the footprint clearance_min_m
    from it at the track heading, plus the variant's share of the slack below the field
    boundary (at most ``corridor_half_size_m``); its S-curves are the gentlest two-arc ones that
    fit between A (B) and the plateau, radius >= 1 / K_max, capped at ``SHIFT_RADIUS_CAP``
    R_min, keeping ``approach_m`` of track before / after them where the variant says so."""
    plateau_kind, share, _, approach = SHIFTS[variant]
    ext = track.extents
    clr = track.clearance_min_m
    w_in, w_out = ext["right" if side == 1 else "left"], ext["left" if side == 1 else "right"]
    need, lo, hi, core_lo, core_hi = -math.inf, math.inf, -math.inf, math.inf, -math.inf
    for i in members:
        o = ofcs[i]
        reach, x_star, x_lo, x_hi = track.extreme(i, side)
        half = o.middle_radius - o.inner_radius  # the corridor's kept width
        need = max(need, reach + clr + max(w_in, half) + float(infl[i]))
        lo, hi = min(lo, x_lo - clr), max(hi, x_hi + clr)
        core_lo, core_hi = min(core_lo, x_star), max(core_hi, x_star)
    if plateau_kind == "core":
        lo, hi = core_lo, core_hi
    x_e, x_f = lo - ext["front"], hi + ext["rear"]
    limit = track.boundary_limit(side, x_e, x_f) - w_out
    slack = limit - max(need, 0.0)
    if slack < 0:
        raise Infeasible(
            f"a straight lateral shift past obstacle(s) {members} needs the rear axle "
            f"{need:.2f} m {side_name(side)} of the track, the field boundary allows "
            f"{limit:.2f} m")
    shift = max(need, 0.0) + (min(share * slack, corridor_half_size_m) if share else 0.0)
    shift = max(shift, MIN_SHARED_SHIFT_M if share else MIN_SHIFT_M)
    r_eff, cap = 1.0 / track.curvature_max, SHIFT_RADIUS_CAP * track.r_min_m
    radii = []
    for room in (x_e, track.length_m - x_f):
        # keep approach_m of straight track before the S for the QP's zero-acceleration
        # start (eq. 4), where that leaves a curvature-limited S
        run = room - (approach_m if approach else 0.0)
        if run < s_curve_run(shift, r_eff):
            run = room
        try:
            rad = min(cap, max(r_eff, s_curve_radius(shift, run)))
        except ValueError:
            rad = r_eff
        if s_curve_run(shift, rad) > run + RUN_TOL_M:
            raise Infeasible(
                f"a straight lateral shift by {shift:.2f} m past obstacle(s) {members} "
                f"needs {s_curve_run(shift, r_eff):.2f} m along the track "
                f"({'before' if not radii else 'after'} them), there are {run:.2f} m")
        radii.append(rad)
    return lateral_shift_path(track.origin, track.heading_rad, side, shift, (x_e, x_f), radii[0],
                              radii[1], track.r_min_m, members)


def fit_stepped(track: TrackRoom, ofcs: Sequence[OFC], infl: np.ndarray, infl_base: np.ndarray,
                members: list[int], sides: Sequence[int], variant: int,
                corridor_half_size_m: float, approach_m: float) -> InitialPath:
    """A stepped shift (``STEPS[variant]``) passing each member on its side in ``sides``:
    per member the offset bound of :func:`fit_shift` (a lower bound on the signed offset
    for a member passed on its left, an upper one on its right) over its plateau; members
    whose plateaus overlap share one, bounded also by the field boundary; each plateau's
    offset is the least step from the previous one (the track before the first) within its
    bounds plus the variant's share of the slack away from the members (the middle where
    members lie both sides); the S-curves between
    plateaus are the gentlest two-arc ones in the room between them (radius >= 1 / K_max,
    at most ``SHIFT_RADIUS_CAP`` R_min), keeping ``approach_m`` of track after A and before
    B where that fits. ``infl`` - ``infl_base``: the retry inflation of this pass only (the
    first pass's grew around other detours)."""
    plateau_kind, share, _, balanced = STEPS[variant]
    ext = track.extents
    clr = track.clearance_min_m
    hs = corridor_half_size_m
    items = []
    for i, sd in zip(members, sides):
        o = ofcs[i]
        reach, x_star, x_lo, x_hi = track.extreme(i, sd)
        half = o.middle_radius - o.inner_radius  # the corridor's kept width
        # the inflation of this pass only: the first pass's grew around other detours
        need = reach + clr + max(ext["right" if sd == 1 else "left"], half) \
            + max(float(infl[i] - infl_base[i]), 0.0)
        lo, hi = (x_lo - clr, x_hi + clr) if plateau_kind == "full" else (x_star, x_star)
        items.append((lo - ext["front"], hi + ext["rear"], sd, need))
    items.sort()
    levels: list[tuple[float, float, float]] = []
    for x0, x1, y_lo, y_hi, tags in plateau_levels((*it, it[2]) for it in items):
        sds = set(tags)
        y_hi = min(y_hi, track.boundary_limit(1, x0, x1) - ext["left"])
        y_lo = max(y_lo, -(track.boundary_limit(-1, x0, x1) - ext["right"]))
        if y_lo > y_hi:
            raise Infeasible(
                f"a stepped shift finds no offset between stations {x0:.1f} and {x1:.1f} m: "
                f"the rear axle must be >= {y_lo:.2f} m and <= {y_hi:.2f} m left of the "
                f"track")
        # the least step from the previous level (the track before the first)
        base = least_step(levels[-1][0] if levels else 0.0, y_lo, y_hi)
        if sds == {1}:
            y = base + min(share * (y_hi - base), hs)
        elif sds == {-1}:
            y = base - min(share * (base - y_lo), hs)
        else:
            y = 0.5 * (y_lo + y_hi)
        if levels and abs(levels[-1][0] - y) < LEVEL_TOL_M:
            levels[-1] = (y, levels[-1][1], x1)
        else:
            levels.append((y, x0, x1))
    return track.levels_path(levels, members, SHIFT_RADIUS_CAP * track.r_min_m,
                             approach_m, balanced)

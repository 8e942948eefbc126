"""Refusal certificates (floor 3): necessary conditions for a verified plan, in numbers, per
obstacle and side, that say why a refused scenario cannot be planned (:func:`refusal_certificate`;
``docs/planner.md``, "Refusal certificates"). Pure functions of a :class:`~tractor_gym.planning.
room.TrackRoom`; the swing models are judged by :func:`~tractor_gym.planning.verify.verify_path`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

from tractor_gym.planning.ofc import side_name
from tractor_gym.planning.room import Infeasible, TrackRoom, least_step, plateau_levels
from tractor_gym.planning.tangent import lateral_shift_path, s_curve_radius, s_curve_run
from tractor_gym.planning.verify import verify_path

__all__ = ["refusal_certificate"]

_MAX_SWING_MODELS = 32  # assignments whose swing model (certificate condition 5) is computed
# condition 4 enumerates every assignment of open sides (up to 2^n): with more obstacles in a
# group than this it is not judged (no crossing certificate), to bound the certificate's time
_MAX_CROSSING_OBSTACLES = 10
# sample spacing (m) of the swing models' footprint check against the field boundary
# (conditions 3 and 5; docs/planner.md: "every 10 cm, exact boundary distance")
_SWING_SAMPLE_M = 0.1


def refusal_certificate(track: TrackRoom, straight: bool) -> dict[str, Any]:
    """Necessary conditions for a verified plan, in numbers, per obstacle and side (see
    ``docs/planner.md``, "Refusal certificates"). The footprint passes an obstacle's farthest
    point towards a side (station x*) at the track heading ("zero yaw"); then

    1. *lateral*: the free room beyond that point (to the field boundary or the next obstacle on
       the line across the track) must hold the widest footprint shape plus clearance_min_m
       (twice next to another obstacle);
    2. *along-track*: the rear axle must be shifted far enough (clearing the point by
       clearance_min_m) when the footprint's front reaches x*, starting from A on the track, and
       again when its rear leaves x*, ending at B: no path with curvature <= K_max shifts by d in
       less than :func:`s_curve_run` (d, 1 / K_max);
    3. *corner swing* (a bound from the gentlest curvature-limited shift, not a proof): the
       two-arc S-curves of the largest radius that fit those runs, with the plateau at that
       shift, must keep the footprint inside the field.

    A side fails if a condition fails; an obstacle both of whose sides fail is a certificate.
    Otherwise every assignment of open sides to the obstacles (all of them, conflicting or not,
    in station order) is tried: between two obstacles passed on opposite sides the rear axle must
    cross from one shift to the other (4. *crossing*: at least :func:`s_curve_run` of the lateral
    distance between the footprint's rear leaving one and its front reaching the next; 5. the
    assignment's swing model, :func:`_assignment_swing`); no assignment passing is a certificate
    too. ``certified`` says whether one was found ("necessary": conditions 1, 2 and 4 only,
    "swing": a swing bound needed), ``summary`` the first in words. ``straight``: whether the
    track is straight (the conditions are checked on straight tracks only; otherwise nothing is
    certified)."""
    if not straight or not track.obstacles:
        return {"certified": False, "kind": None, "summary": "", "obstacles": []}
    ext = track.extents
    clr = track.clearance_min_m
    r_eff = 1.0 / track.curvature_max
    rows, found, kind = [], [], None
    for j in range(len(track.obstacles)):  # every obstacle: each must be passed somehow
        if track.outside_field(j):
            continue  # wholly outside the field: the boundary keeps the footprint off it
        sides: dict[str, dict[str, Any]] = {}
        for side in (1, -1):
            sides[side_name(side)] = _side_conditions(track, j, side, ext, clr, r_eff)
        rows.append({"obstacle": j, "sides": sides})
        if all(v["fails"] for v in sides.values()):
            found.append(rows[-1])
    texts = []
    for row in found:
        parts = [f"{nm}: {v['fails'][0]}" for nm, v in row["sides"].items()]
        texts.append(f"obstacle {row['obstacle']} cannot be passed on either side ("
                     + "; ".join(parts) + ")")
        k = ("swing" if any(v["fails_kind"] == "swing" for v in row["sides"].values())
             else "necessary")
        kind = k if kind in (None, k) else "swing"
    crossing = None
    if not found and len(rows) > 1:
        crossing = _crossings(track, rows, r_eff)
        if crossing is not None:
            texts.append(crossing["text"])
            kind = crossing["kind"]
    return {"certified": bool(texts), "kind": kind, "summary": texts[0] if texts else "",
            "obstacles": rows, "crossing": crossing}


def _crossings(track: TrackRoom, rows: list[dict[str, Any]], r_eff: float
               ) -> dict[str, Any] | None:
    """Condition 4 of :func:`refusal_certificate`: None if some assignment of open sides passes,
    else the figures and the reason (every assignment's first failed crossing)."""
    order = sorted(rows, key=lambda r: min(v["station_m"] for v in r["sides"].values()))
    if len(order) > _MAX_CROSSING_OBSTACLES:  # 2^10 assignments at most
        return None
    opts = [[(sd, v) for sd, v in ((1, r["sides"]["left"]), (-1, r["sides"]["right"]))
             if not v["fails"]] for r in order]
    swing_closed = any(v["fails_kind"] == "swing" for r in rows for v in r["sides"].values())
    fails = []
    models = 0  # swing models computed (condition 5), at most _MAX_SWING_MODELS
    for combo in itertools.product(*opts):
        bad = None
        for (a_row, (sa, va)), (b_row, (sb, vb)) in itertools.pairwise(zip(order, combo)):
            if sa == sb:
                continue
            lat = va["shift_out_m"] + vb["shift_in_m"]  # from side sa to side sb
            x0 = va["station_m"] + track.extents["rear"]
            x1 = vb["station_m"] - track.extents["front"]
            need = s_curve_run(lat, r_eff)
            if x1 - x0 < need:
                bad = (f"crossing from the {side_name(sa)} of obstacle {a_row['obstacle']} "
                       f"to the {side_name(sb)} of obstacle {b_row['obstacle']} shifts the "
                       f"rear axle {lat:.2f} m in {max(x1 - x0, 0.0):.1f} m (stations "
                       f"{x0:.1f} to {x1:.1f} m); curvature <= K_max needs {need:.1f} m")
                break
        if bad is None:
            models += 1
            if models > _MAX_SWING_MODELS or track.boundary is None:
                return None
            bad = _assignment_swing(track, order, combo)
            if bad is None:
                return None
            swing_closed = True
        fails.append(bad)
    names = ", ".join(
        f"obstacle {r['obstacle']} " + "/".join(side_name(sd) for sd, _ in o)
        for r, o in zip(order, opts))
    return {"kind": "swing" if swing_closed else "necessary", "assignments": len(fails),
            "text": f"no assignment of sides passes (open: {names}): " + "; ".join(fails)}


def _assignment_swing(track: TrackRoom, order: list[dict[str, Any]], combo: Sequence[tuple]
                      ) -> str | None:
    """Condition 5 of :func:`refusal_certificate` (a bound from a model, like condition 3): the
    obstacles passed on the sides of ``combo`` (in station order ``order``), each shift held
    while the footprint covers the obstacle's farthest point (zero yaw: condition 2's
    shift), the least step from one to the next; the gentlest two-arc S-curves in the room
    between them (no radius cap, no approach kept; equal arcs, or split to balance the
    overhangs' swing: the better of the two) must keep the footprint inside the field
    (sampled every 10 cm). None if they do, else the failure in words."""
    ext = track.extents
    plateaus = [(v["station_m"] - ext["front"], v["station_m"] + ext["rear"], sd,
                 max(v["shift_in_m"], v["shift_out_m"]), row["obstacle"])
                for row, (sd, v) in zip(order, combo)]
    levels, y = [], 0.0
    for x0, x1, lo, hi, obs in plateau_levels(plateaus):
        if lo > hi:
            return (f"obstacles {obs} passed on those sides need the rear axle >= {lo:.2f} m "
                    f"and <= {hi:.2f} m left of the track at once (stations {x0:.1f} to "
                    f"{x1:.1f} m)")
        y = least_step(y, lo, hi)
        levels.append((y, x0, x1))
    names = ", ".join(f"obstacle {r['obstacle']} on its {side_name(sd)}"
                      for r, (sd, _) in zip(order, combo))
    best, exit_s, where = -math.inf, None, ""
    for balanced in (False, True):
        try:
            model = track.levels_path(levels, [r["obstacle"] for r in order], math.inf,
                                      0.0, balanced)
        except Infeasible as exc:
            where = where or str(exc)
            continue
        smp = model.sample(_SWING_SAMPLE_M)
        res = verify_path(smp.points[:, 0], smp.points[:, 1], smp.heading, [], track.shapes,
                          boundary=track.boundary, s=smp.s)
        if float(res["boundary_margin_m"]) > best:
            best, exit_s = float(res["boundary_margin_m"]), res["boundary_exit_s"]
    if best >= 0:
        return None
    if best > -math.inf:
        where = ("the gentlest curvature-limited stepped shift for them (offsets "
                 + ", ".join(f"{lv[0]:.2f}" for lv in levels) + " m left) swings the "
                 f"footprint {-best:.2f} m past the field boundary (from s = {exit_s:.1f} m)")
    return f"passing {names}: {where}"


def _side_conditions(track: TrackRoom, j: int, side: int, ext: dict[str, Any], clr: float,
                     r_eff: float) -> dict[str, Any]:
    """The certificate's conditions for passing obstacle ``j`` on ``side`` (see
    :func:`refusal_certificate`): figures and the failed ones in words."""
    nm = side_name(side)
    reach, x_star, _, _ = track.extreme(j, side)
    room, what, offset, need = track.room_beyond(j, side, x_star, reach, ext["width"])
    out: dict[str, Any] = {"station_m": x_star, "reach_m": reach, "room_m": room,
                           "gap_offset_m": offset, "bounded_by": what or None,
                           "needed_m": need, "fails": [], "fails_kind": None}
    if room < 0:
        out["fails"].append(
            f"obstacle {j} reaches {-room:.2f} m past the field boundary at station "
            f"{x_star:.1f} m")
        out["fails_kind"] = "lateral"
        return out
    if room < need:
        out["fails"].append(
            f"the gap between obstacle {j} and {what} is {room:.2f} m at station "
            f"{x_star:.1f} m (and none wider beyond); the footprint needs {need:.2f} m "
            f"({ext['width']:.2f} m wide at zero yaw + clearance_min_m)")
        out["fails_kind"] = "lateral"
        return out
    w_front = ext["front_side"][-side]  # extent towards the obstacle
    w_rear = ext["rear_side"][-side]
    d_in, d_out = reach + offset + clr + w_front, reach + offset + clr + w_rear
    x_in, x_out = x_star - ext["front"], track.length_m - (x_star + ext["rear"])
    need_in, need_out = s_curve_run(d_in, r_eff), s_curve_run(d_out, r_eff)
    out.update(shift_in_m=d_in, shift_out_m=d_out, run_in_m=x_in, run_out_m=x_out,
               run_in_needed_m=need_in, run_out_needed_m=need_out)
    for d, run, needed, where in ((d_in, x_in, need_in, "after A"),
                                  (d_out, x_out, need_out, "before B")):
        if d > 0 and run < needed:
            out["fails"].append(
                f"the rear axle must be {d:.2f} m {nm} of the track (zero yaw) "
                f"{max(run, 0.0):.1f} m {where} to pass obstacle {j} at station "
                f"{x_star:.1f} m; curvature <= K_max needs {needed:.1f} m for that shift")
            out["fails_kind"] = "along-track"
            return out
    if what != "the field boundary" or max(d_in, d_out) <= 0:
        return out
    d = max(d_in, d_out)
    radii = []
    for run in (x_in, x_out):
        try:
            radii.append(max(r_eff, s_curve_radius(d, run)))
        except ValueError:
            radii.append(r_eff)
    try:
        model = lateral_shift_path(track.origin, track.heading_rad, side, d,
                                   (x_star - ext["front"], x_star + ext["rear"]),
                                   radii[0], radii[1], track.r_min_m, (j,))
    except ValueError:
        return out
    smp = model.sample(_SWING_SAMPLE_M)
    res = verify_path(smp.points[:, 0], smp.points[:, 1], smp.heading, [], track.shapes,
                      boundary=track.boundary, s=smp.s)
    margin = float(res["boundary_margin_m"])
    out.update(swing_radii_m=radii, swing_heading_deg=math.degrees(
        max(model.departure_rad, model.return_rad)), swing_margin_m=margin)
    if margin < 0:
        out["fails"].append(
            f"the gentlest curvature-limited shift by {d:.2f} m that fits (S-curve radii "
            f"{radii[0]:.1f} / {radii[1]:.1f} m, heading up to "
            f"{out['swing_heading_deg']:.0f} deg) swings the footprint {-margin:.2f} m "
            f"past the field boundary (from s = {res['boundary_exit_s']:.1f} m)")
        out["fails_kind"] = "swing"
    return out

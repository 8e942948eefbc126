"""Shortest-tangent initial detour (paper section 2.1.2, Fig. 5: points G-H-E-F-J-I).

Geometry (worked in the *detour frame*: x along the track from A, y towards the detour side, so
that every detour goes "up"; results are mapped back to the world frame):

* the vehicle drives along the track (y = 0) in +x;
* **G -> H**: an arc of radius ``R_min`` turning *towards* the detour side (centre ``O1`` on the
  detour side, tangent to the track at G);
* **H -> E**: the straight line at the departure angle ``theta1``, an *inner (cross) tangent* of
  ``O1`` (turned counter-clockwise) and the OFC (passed clockwise, the OFC on the vehicle's other
  side). Its extension meets the track at the paper's point ``P``;
* **E -> F**: along the OFC (radius ``rho = max(outer radius, R_min)``: a circle the vehicle can
  follow; a smaller OFC is *rounded* to the concentric circle of radius ``R_min``, reported as
  ``rounded``). A group of OFCs is wrapped by the upper boundary of the convex hull of their circles:
  arcs joined by outer common tangents (gift wrapping over the circles);
* **F -> J**, **J -> I**: the mirror image, back onto the track at I with the track heading.

Which tangent: the departure angle is ``theta = min(max_departure_rad, theta_c)`` where
``theta_c`` is the angle at which the straight part H -> E vanishes (``O1`` touches the OFC; a
shallow detour, ``cos(theta_c) = (R - d) / (R + rho)`` for one circle at lateral distance ``d``).
The extra length over the straight track grows monotonically with ``theta`` while the detour window
``[s_G, s_I]`` shrinks (see ``docs/planner.md``), so there is no "shortest" without a bound on one of
them: the departure angle (default 45 deg) is that bound. For the window it yields, the path is the
shortest forward path with curvature <= 1 / R_min that keeps out of the circles (Dubins-type
arc-line-arc-line-arc through exact tangencies); tests compare it against perturbed variants.

Gentler detours: ``turn_radius`` (>= R_min) replaces R_min as the radius of the entry and exit arcs
G-H and J-I only (the OFCs are still rounded to R_min); the planner uses it when the tightest detour
leaves the field boundary. The construction is the same with the larger radius.

Straight lateral shift (:func:`lateral_shift_path`, not in the paper): an S-curve of two arcs
(radius ``turn_radius``) off the track to a lateral offset ``shift_m``, a straight *plateau* parallel
to the track past the obstacles, and the mirrored S back. The planner tries it last, when no
detour around the OFCs fits between the obstacles and a near field boundary: on the plateau the
footprint is at the track heading (no corner swing), and a long, shallow S swings the front
corners outward less than an R_min turn. :func:`s_curve_run` is the along-track run such a shift
needs (the least any path with curvature <= 1 / R needs to shift by ``d`` and come back to the
track heading): the planner's refusal certificates use the same formula.

Every junction is C1 (position and heading continuous to ~1e-12); curvature jumps at junctions
(the minimum-snap stage smooths them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from tractor_gym.planning.ofc import OFC, side_name

__all__ = ["InitialPath", "PathSamples", "Segment", "initial_path", "lateral_shift_path",
           "s_curve_radius", "s_curve_run", "stepped_shift_path"]

_ROUNDING = ("concentric", "tangent")


class PathSamples(NamedTuple):
    """Dense samples of a path: ``points`` (M, 2), ``heading`` (rad, unwrapped), ``curvature``
    (1/m, signed, left positive: exact on each line / arc) and arc length ``s`` (m)."""

    points: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    s: np.ndarray


@dataclass(frozen=True)
class Segment:
    """A line or circular arc in the world frame.

    ``curvature`` is signed (left turn positive, 0 for lines); arcs have ``center`` and ``radius``
    and the polar angles ``angle_start`` / ``angle_end`` (rad) of their end points about the centre.
    ``role`` names the part: entry_arc (G-H), entry_line (H-E), wrap_arc / wrap_line (E-F),
    exit_line (F-J), exit_arc (J-I); a lateral shift has entry_arc, entry_line, shift_arc (H-E,
    back to the track heading), plateau (E-F), shift_arc (F-J), exit_line, exit_arc.
    """

    kind: str
    role: str
    start: tuple[float, float]
    heading_start: float
    length: float
    curvature: float
    center: tuple[float, float] | None = None
    radius: float | None = None
    angle_start: float | None = None
    angle_end: float | None = None

    @property
    def heading_end(self) -> float:
        return self.heading_start + self.curvature * self.length

    def point_at(self, t: np.ndarray) -> np.ndarray:
        """Points (m, 2) at arc lengths ``t`` (m) from the segment start."""
        t = np.asarray(t, dtype=float)
        x0, y0 = self.start
        h0 = self.heading_start
        if self.kind == "line":
            return np.column_stack([x0 + t * math.cos(h0), y0 + t * math.sin(h0)])
        k = self.curvature
        h = h0 + k * t
        return np.column_stack(
            [x0 + (np.sin(h) - math.sin(h0)) / k, y0 - (np.cos(h) - math.cos(h0)) / k]
        )

    @property
    def end(self) -> tuple[float, float]:
        p = self.point_at(np.array([self.length]))[0]
        return float(p[0]), float(p[1])

    def to_dict(self) -> dict:
        d = {
            "kind": self.kind,
            "role": self.role,
            "start": list(self.start),
            "end": list(self.end),
            "heading_start": self.heading_start,
            "heading_end": self.heading_end,
            "length": self.length,
            "curvature": self.curvature,
        }
        if self.kind == "arc":
            d.update(
                center=list(self.center or ()),
                radius=self.radius,
                angle_start=self.angle_start,
                angle_end=self.angle_end,
            )
        return d


@dataclass(frozen=True, eq=False)
class InitialPath:
    """The initial detour G -> I (world frame, m / rad).

    Key points ``G``, ``H``, ``E``, ``F``, ``J``, ``I`` as (2,) arrays; ``segments`` in driving
    order (zero-length parts omitted; H == E when the straight part vanishes); ``s_G`` / ``s_I``
    along the track from A; ``wrap_centers`` (K, 2) / ``wrap_radii`` (K,) the circles actually
    followed between E and F (in order), ``ofc_indices`` the obstacles they belong to,
    ``rounded`` whether each was rounded up to ``R_min``.
    """

    G: np.ndarray
    H: np.ndarray
    E: np.ndarray
    F: np.ndarray
    J: np.ndarray
    I: np.ndarray
    segments: tuple[Segment, ...]
    length: float
    s_G: float
    s_I: float
    side: int
    r_min: float
    departure_rad: float
    return_rad: float
    track_start: np.ndarray
    track_heading: float
    wrap_centers: np.ndarray
    wrap_radii: np.ndarray
    ofc_indices: tuple[int, ...]
    group_indices: tuple[int, ...]
    rounded: tuple[bool, ...]
    rounding: str
    turn_radius: float = math.nan

    @property
    def extra_length(self) -> float:
        """Path length minus the straight track it replaces (m)."""
        return self.length - (self.s_I - self.s_G)

    @property
    def key_points(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in ("G", "H", "E", "F", "J", "I")}

    def sample(self, spacing_m: float = 0.05) -> PathSamples:
        """Dense samples at most ``spacing_m`` apart, every segment end included (exact arcs)."""
        if not (math.isfinite(spacing_m) and spacing_m > 0):
            raise ValueError(f"spacing_m must be > 0, got {spacing_m}")
        pts, hs, ks, ss = [], [], [], []
        s0 = 0.0
        for i, seg in enumerate(self.segments):
            n = max(1, math.ceil(seg.length / spacing_m - 1e-9))
            t = np.linspace(0.0, seg.length, n + 1)
            if i > 0:
                t = t[1:]
            pts.append(seg.point_at(t))
            hs.append(seg.heading_start + seg.curvature * t)
            ks.append(np.full(len(t), seg.curvature))
            ss.append(s0 + t)
            s0 += seg.length
        return PathSamples(
            np.vstack(pts), np.concatenate(hs), np.concatenate(ks), np.concatenate(ss)
        )

    def to_dict(self) -> dict:
        return {
            "key_points": {k: v.tolist() for k, v in self.key_points.items()},
            "segments": [s.to_dict() for s in self.segments],
            "length": self.length,
            "extra_length_m": self.extra_length,
            "s_G": self.s_G,
            "s_I": self.s_I,
            "side": side_name(self.side),
            "r_min": self.r_min,
            "turn_radius": self.turn_radius,
            "departure_rad": self.departure_rad,
            "return_rad": self.return_rad,
            "wrap_centers": self.wrap_centers.tolist(),
            "wrap_radii": self.wrap_radii.tolist(),
            "ofc_indices": list(self.ofc_indices),
            "rounded": list(self.rounded),
            "rounding": self.rounding,
        }


# ----------------------------------------------------------------------------------------------
# detour-frame geometry (x along the track, y towards the detour side)
# ----------------------------------------------------------------------------------------------
def _n(psi: float) -> np.ndarray:
    """Left normal of the direction psi."""
    return np.array([-math.sin(psi), math.cos(psi)])


def _u(psi: float) -> np.ndarray:
    return np.array([math.cos(psi), math.sin(psi)])


@dataclass
class _Entry:
    theta: float
    k: int  # contact circle
    o1: np.ndarray
    g: np.ndarray
    h: np.ndarray
    e: np.ndarray
    ell: float


# Numerical tolerances.  Group geometry is exact up to rounding (~1e-16 relative); these only
# decide *ties* (a straight tangent touching several circles, a circle barely inside another),
# where either choice is the same path up to the tolerance itself.
_TIE_REL = 1e-12  # support / tangent-point ties, relative to the coordinate scale (m)
_NEST_ABS = 1e-10  # a circle sticking out of another by less than this is treated as inside (m)
_ANG_EPS = 1e-12  # angle noise (rad) accepted when a hull tangent coincides with the current one


def _scale(c: np.ndarray, r: np.ndarray) -> float:
    return max(1.0, float(np.max(np.abs(c))) + float(np.max(r)))


def _support(c: np.ndarray, r: np.ndarray, psi: float) -> np.ndarray:
    """Offsets of the circles' tangent lines of direction ``psi`` along its left normal."""
    return c @ _n(psi) + r


def _outer_tangent(c: np.ndarray, r: np.ndarray, i: int, j: int) -> float | None:
    """Direction of the outer common tangent leaving circle ``i`` for circle ``j`` with both on
    its right (the clockwise hull wrap), or None when one circle is inside the other."""
    d = c[j] - c[i]
    dist = float(np.hypot(*d))
    dr = float(r[i] - r[j])
    if dist <= abs(dr):
        return None
    # atan2 form: stable when the circles are nearly internally tangent (|dr| -> dist)
    return math.atan2(d[1], d[0]) - math.atan2(dr, math.sqrt((dist - dr) * (dist + dr)))


def _entry_at(c: np.ndarray, r: np.ndarray, R: float, theta: float) -> _Entry:
    nn = _n(theta)
    sup = c @ nn + r
    m = float(np.max(sup))
    # ties (the line is a common tangent of several circles, up to rounding): the path runs along
    # it to the circle touched last, the earlier ones stay behind it.  The tolerance is at noise
    # level so that E, taken on that circle, is on the line to ~1e-12 (C1 junction)
    tie = np.nonzero(sup >= m - _TIE_REL * _scale(c, r))[0]
    k = int(tie[np.argmax(c[tie] @ _u(theta))]) if len(tie) > 1 else int(np.argmax(sup))
    x1 = -(m + R * (1.0 - math.cos(theta))) / math.sin(theta)
    o1 = np.array([x1, R])
    h = o1 - R * nn
    e = c[k] + r[k] * nn
    return _Entry(theta, k, o1, np.array([x1, 0.0]), h, e, float(_u(theta) @ (e - h)))


def _ell_k(circles: list[tuple[float, float, float]], R: float, theta: float, tol: float
           ) -> tuple[float, int]:
    """Straight-part length ``ell`` and contact circle ``k`` of :func:`_entry_at` (scalar math
    on the circles as (x, y, r) floats, for the bisection: the same operations, in the same
    order, as the array form, so the same values)."""
    ct, st = math.cos(theta), math.sin(theta)
    sup = [cy * ct - cx * st + rr for cx, cy, rr in circles]
    m = max(sup)
    k = sup.index(m)  # the first maximum, as np.argmax
    tie = [i for i, v in enumerate(sup) if v >= m - tol]
    if len(tie) > 1:
        along = [circles[i][0] * ct + circles[i][1] * st for i in tie]
        k = tie[along.index(max(along))]
    x1 = -(m + R * (1.0 - ct)) / st
    hx, hy = x1 + R * st, R - R * ct  # H = O1 - R n(theta)
    cx, cy, rr = circles[k]
    ex, ey = cx - rr * st, cy + rr * ct  # E = c_k + r_k n(theta)
    return ct * (ex - hx) + st * (ey - hy), k


def _entry(c: np.ndarray, r: np.ndarray, R: float, theta_max: float) -> _Entry:
    """Entry G-H-E of the detour around circles (c, r) with departure angle <= theta_max."""
    ent = _entry_at(c, r, R, theta_max)
    if ent.ell >= 0.0:
        return ent
    # shallow detour: the straight part vanishes before theta_max; find the contact circle at the
    # critical angle by bisection on ell(theta) (decreasing), then solve it in closed form (one
    # circle: it is the contact, no bisection needed)
    lo, hi = 1e-9, theta_max
    tol = _TIE_REL * _scale(c, r)
    circles = [(float(a), float(b), float(q)) for (a, b), q in zip(c, r)]
    for _ in range(80 if len(c) > 1 else 0):
        mid = 0.5 * (lo + hi)
        if _ell_k(circles, R, mid, tol)[0] >= 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-13:
            break
    k_lo, k_hi = _ell_k(circles, R, lo, tol)[1], _ell_k(circles, R, hi, tol)[1]
    if k_lo != k_hi:
        # ell jumps where the contact switches (the line becomes the outer tangent of two
        # circles, k_hi met first): O1 touches that hull edge between them; the path joins it
        # there and goes on to k_lo (a line case at exactly the switch angle)
        theta = _outer_tangent(c, r, k_hi, k_lo)
        if theta is None:  # cannot happen: nested circles are pruned
            raise ValueError("internal: nested circles in the entry contact switch")
        nn = _n(theta)
        m = float(c[k_lo] @ nn + r[k_lo])
        x1 = -(m + R * (1.0 - math.cos(theta))) / math.sin(theta)
        o1 = np.array([x1, R])
        h = o1 - R * nn
        e = c[k_lo] + r[k_lo] * nn
        ell = float(_u(theta) @ (e - h))
        if ell >= -1e-9:
            return _Entry(theta, k_lo, o1, np.array([x1, 0.0]), h, e, max(ell, 0.0))
    k = k_lo
    big = R + r[k]
    cos_t = (R - c[k, 1]) / big
    theta = math.acos(min(1.0, max(-1.0, cos_t)))
    theta = max(theta, 1e-9)
    o1 = np.array([c[k, 0] - big * math.sin(theta), R])
    touch = o1 + R * (c[k] - o1) / big
    return _Entry(theta, k, o1, np.array([o1[0], 0.0]), touch, touch.copy(), 0.0)


def _hull_sequence(
    c: np.ndarray, r: np.ndarray, k_in: int, psi_in: float, psi_out: float
) -> list[tuple[int, float, float]]:
    """Gift-wrap the upper hull of the circles clockwise from ``k_in`` at tangent direction
    ``psi_in`` down to ``psi_out``. Returns [(circle, psi_enter, psi_leave), ...].

    Degenerate groups are resolved consistently with :func:`_entry_at`'s ties:

    * several circles on one hull tangent (up to rounding): the wrap goes straight to the one
      farthest along it, and a tangent that coincides with the current direction up to angle noise
      (``psi_j`` a hair above ``psi``) is still taken (otherwise that circle would be skipped and
      the path would cut through it);
    * a circle whose take-over at the end would stick out of the exit tangent by less than the tie
      tolerance is not switched to: the exit line, a common tangent of both, passes it (the exit's
      tie rule picks the circle touched first, which is where the wrap then ends).

    The last circle is the exit contact up to such a tie; the caller checks that.
    """
    tol = _TIE_REL * _scale(c, r)
    seq: list[tuple[int, float, float]] = []
    cur, psi = k_in, psi_in
    for _ in range(4 * len(c) + 4):
        best_j, best_psi, best_fwd = -1, -math.inf, -math.inf
        for j in range(len(c)):
            if j == cur:
                continue
            psi_j = _outer_tangent(c, r, cur, j)
            if psi_j is None or not (psi_j < psi + _ANG_EPS and psi_j > psi_out):
                continue  # nested circles never take over; outside the wrapped range
            dist = float(np.hypot(*(c[j] - c[cur])))
            if dist * (psi_j - psi_out) <= tol:
                continue  # exit tie: j pokes out of the exit tangent by <= tol
            fwd = float(_u(psi_j) @ (c[j] - c[cur]))
            if psi_j > best_psi + _ANG_EPS or (psi_j >= best_psi - _ANG_EPS and fwd > best_fwd):
                best_j, best_psi, best_fwd = j, psi_j, fwd
        if best_j < 0:
            seq.append((cur, psi, psi_out))
            return seq
        seq.append((cur, psi, min(best_psi, psi)))
        cur, psi = best_j, best_psi
    raise ValueError("degenerate OFC group: the convex-hull wrap does not terminate")


def _prune_nested(c: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Indices of circles not contained in another (ties: keep the first).

    A circle sticking out of another by less than ``_NEST_ABS`` counts as contained: its hull
    tangents are ill-conditioned (nearly internally tangent circles) and the path along the other
    circle clears it up to that tolerance."""
    keep = []
    for i in range(len(c)):
        inside = False
        for j in range(len(c)):
            if i == j:
                continue
            d = float(np.hypot(*(c[i] - c[j])))
            poke = d + r[i] - r[j]  # how far circle i reaches outside circle j
            if poke <= _NEST_ABS and (r[i] < r[j] or (r[i] == r[j] and j < i)):
                inside = True
                break
        if not inside:
            keep.append(i)
    return np.array(keep, dtype=int)


def initial_path(
    track_start: Sequence[float],
    track_heading: float,
    ofc_or_group: OFC | Sequence[OFC],
    side: int,
    r_min: float,
    *,
    max_departure_rad: float = math.pi / 4,
    max_return_rad: float | None = None,
    rounding: str = "concentric",
    turn_radius: float | None = None,
) -> InitialPath:
    """Shortest-tangent detour G-H-E-F-J-I around one OFC or a group (their convex hull).

    ``track_start`` (A) and ``track_heading`` (rad) define the straight track; ``side`` is +1 to
    pass on the left, -1 on the right; ``r_min`` the minimum turning radius (m);
    ``max_departure_rad`` / ``max_return_rad`` (default: the same) bound the angle between the
    straight tangents and the track (0, pi/2]. ``rounding``: ``"concentric"`` (the paper: an OFC
    smaller than R_min is replaced by the concentric circle of radius R_min) or ``"tangent"`` (the
    circle of radius R_min touching the OFC's far side from inside: it still contains the OFC but
    the detour is only as wide as the OFC). ``turn_radius`` (>= ``r_min``, default ``r_min``) is
    the radius of the entry and exit arcs G-H and J-I: a larger one gives a gentler detour (a
    rear-mounted implement swings less far out of the turn); the OFCs are still rounded to
    ``r_min``.

    Raises ValueError for bad arguments or an OFC group that does not reach the track on that side.
    """
    if side not in (1, -1):
        raise ValueError(f"side must be +1 (left) or -1 (right), got {side!r}")
    if not (math.isfinite(r_min) and r_min > 0):
        raise ValueError(f"r_min must be > 0, got {r_min}")
    if rounding not in _ROUNDING:
        raise ValueError(f"rounding must be one of {_ROUNDING}, got {rounding!r}")
    Rt = float(r_min if turn_radius is None else turn_radius)
    if not (math.isfinite(Rt) and Rt >= r_min):
        raise ValueError(f"turn_radius must be finite and >= r_min ({r_min}), got {turn_radius}")
    theta_in = float(max_departure_rad)
    theta_out = float(max_return_rad if max_return_rad is not None else max_departure_rad)
    for nm, v in (("max_departure_rad", theta_in), ("max_return_rad", theta_out)):
        if not (0.0 < v <= math.pi / 2 + 1e-12):
            raise ValueError(f"{nm} must be in (0, pi/2], got {v}")
    group = [ofc_or_group] if isinstance(ofc_or_group, OFC) else list(ofc_or_group)
    if not group:
        raise ValueError("ofc_or_group must contain at least one OFC")
    a = np.asarray(track_start, dtype=float).reshape(2)
    hd = float(track_heading)
    ct, st = math.cos(hd), math.sin(hd)
    R = float(r_min)

    # OFCs in the detour frame, rounded to radii the vehicle can follow
    cen = np.array([o.center for o in group], dtype=float) - a
    loc = np.column_stack(
        [ct * cen[:, 0] + st * cen[:, 1], side * (-st * cen[:, 0] + ct * cen[:, 1])]
    )
    outer = np.array([o.outer_radius for o in group], dtype=float)
    rounded_all = outer < R
    rad = np.maximum(outer, R)
    if rounding == "tangent":
        loc = loc.copy()
        loc[:, 1] -= np.where(rounded_all, R - outer, 0.0)
    reach = loc[:, 1] + rad
    if not np.any(reach > 1e-9):
        raise ValueError(
            f"no OFC of the group reaches the track on the {side_name(side)} side: nothing to avoid"
        )
    # circles wholly on the other side of the track cannot touch a detour that stays on this side
    use = np.nonzero(reach > 1e-9)[0]
    use = use[_prune_nested(loc[use], rad[use])]
    c, r = loc[use], rad[use]

    ent = _entry(c, r, Rt, theta_in)
    cm = c * np.array([-1.0, 1.0])  # exit = mirrored entry
    ex_m = _entry(cm, r, Rt, theta_out)
    flip = np.array([-1.0, 1.0])
    th2 = ex_m.theta
    o2, i_pt, j_pt, f_pt = ex_m.o1 * flip, ex_m.g * flip, ex_m.h * flip, ex_m.e * flip
    th1 = ent.theta
    seq = _hull_sequence(c, r, ent.k, th1, -th2)
    exit_ell = ex_m.ell
    k_f = seq[-1][0]
    if k_f != ex_m.k:
        # the exit line is a common tangent of several circles (up to rounding) and the wrap ended
        # on another of them: leave from that one, along the same line, if it is on it and not
        # past J; anything else would be a broken path
        gap = float(np.max(_support(c, r, -th2)) - _support(c, r, -th2)[k_f])  # off the line
        tol = 10.0 * _TIE_REL * _scale(c, r)
        f_new = c[k_f] + r[k_f] * _n(-th2)
        ell_new = float(_u(-th2) @ (j_pt - f_new))
        if gap > tol or ell_new < -tol:
            raise ValueError(
                f"degenerate OFC group: the hull wrap ends on circle {k_f} but the exit tangent "
                f"leaves circle {ex_m.k} ({gap:.3g} m off that line, line length {ell_new:.3g} m)"
            )
        f_pt, exit_ell = f_new, max(ell_new, 0.0)

    # segments in the detour frame: (kind, role, start, heading, length, curvature, centre, radius)
    raw: list[tuple] = []

    def add(
        kind: str,
        role: str,
        start: np.ndarray,
        heading: float,
        length: float,
        curv: float,
        centre: np.ndarray | None = None,
        radius: float | None = None,
    ) -> None:
        if length > 1e-12:
            raw.append(
                (kind, role, np.asarray(start, float), heading, length, curv, centre, radius)
            )

    add("arc", "entry_arc", ent.g, 0.0, Rt * th1, 1.0 / Rt, ent.o1, Rt)
    add("line", "entry_line", ent.h, th1, ent.ell, 0.0)
    for idx, (k, p_in, p_out) in enumerate(seq):
        start = c[k] + r[k] * _n(p_in)
        add("arc", "wrap_arc", start, p_in, r[k] * (p_in - p_out), -1.0 / r[k], c[k], r[k])
        if idx + 1 < len(seq):
            k2 = seq[idx + 1][0]
            t1 = c[k] + r[k] * _n(p_out)
            t2 = c[k2] + r[k2] * _n(p_out)
            add("line", "wrap_line", t1, p_out, float(_u(p_out) @ (t2 - t1)), 0.0)
    add("line", "exit_line", f_pt, -th2, exit_ell, 0.0)
    add("arc", "exit_arc", j_pt, -th2, Rt * th2, 1.0 / Rt, o2, Rt)

    def world(p: np.ndarray) -> np.ndarray:
        x, y = float(p[0]), side * float(p[1])
        return np.array([a[0] + ct * x - st * y, a[1] + st * x + ct * y])

    segs = []
    for kind, role, start, heading, length, curv, centre, radius in raw:
        w0 = world(start)
        hw = hd + side * heading
        kw = side * curv
        if kind == "arc":
            cw = world(centre)
            a0 = math.atan2(w0[1] - cw[1], w0[0] - cw[0])
            a1 = a0 + kw * length
            segs.append(
                Segment(
                    kind,
                    role,
                    (float(w0[0]), float(w0[1])),
                    hw,
                    float(length),
                    float(kw),
                    (float(cw[0]), float(cw[1])),
                    float(radius),
                    a0,
                    a1,
                )
            )
        else:
            segs.append(Segment(kind, role, (float(w0[0]), float(w0[1])), hw, float(length), 0.0))
    total = float(sum(s.length for s in segs))
    wrap_c = np.array([world(c[k]) for k, _, _ in seq])
    gi = [use[k] for k, _, _ in seq]
    return InitialPath(
        G=world(ent.g),
        H=world(ent.h),
        E=world(ent.e),
        F=world(f_pt),
        J=world(j_pt),
        I=world(i_pt),
        segments=tuple(segs),
        length=total,
        s_G=float(ent.g[0]),
        s_I=float(i_pt[0]),
        side=int(side),
        r_min=R,
        departure_rad=float(th1),
        return_rad=float(th2),
        track_start=a.copy(),
        track_heading=hd,
        wrap_centers=wrap_c,
        wrap_radii=np.array([r[k] for k, _, _ in seq]),
        ofc_indices=tuple(int(group[i].obstacle_index) for i in gi),
        group_indices=tuple(int(o.obstacle_index) for o in group),
        rounded=tuple(bool(rounded_all[i]) for i in gi),
        rounding=rounding,
        turn_radius=Rt,
    )


# ----------------------------------------------------------------------------------------------
# straight lateral shift
# ----------------------------------------------------------------------------------------------
def s_curve_run(shift_m: float, radius_m: float) -> float:
    """Along-track run (m) of the shortest shift by ``shift_m`` from heading 0 back to heading 0
    with curvature <= 1 / ``radius_m``: two arcs, ``2 sqrt(R d - d^2 / 4)`` for d <= 2R, else two
    quarter circles joined by a lateral line (2R). No path with that curvature bound shifts by d
    in a shorter run (0 for d <= 0)."""
    d, r = float(shift_m), float(radius_m)
    if not (math.isfinite(d) and math.isfinite(r) and r > 0):
        raise ValueError(f"s_curve_run needs a finite shift and a radius > 0, got {d}, {r}")
    if d <= 0.0:
        return 0.0
    if d >= 2.0 * r:
        return 2.0 * r
    return 2.0 * math.sqrt(r * d - 0.25 * d * d)


def s_curve_radius(shift_m: float, run_m: float) -> float:
    """Radius (m) of the two-arc S-curve that shifts by ``shift_m`` in exactly ``run_m`` along the
    track (the gentlest two-arc shift in that run; its heading at the inflection is
    ``2 atan(d / run)``); inf for d <= 0. Raises ValueError if run < d (no two-arc S fits)."""
    d, x = float(shift_m), float(run_m)
    if d <= 0.0:
        return math.inf
    if not x >= d:
        raise ValueError(f"a two-arc shift by {d:.3f} m needs a run >= the shift, got {x:.3f} m")
    return (x * x + d * d) / (4.0 * d)


def lateral_shift_path(
    track_start: Sequence[float],
    track_heading: float,
    side: int,
    shift_m: float,
    plateau_m: tuple[float, float],
    turn_radius_in: float,
    turn_radius_out: float,
    r_min: float,
    group_indices: Sequence[int] = (),
) -> InitialPath:
    """A straight lateral shift by ``shift_m`` (> 0) to ``side`` (+1 left, -1 right): a two-arc
    S-curve of radius ``turn_radius_in`` ending at heading 0 at ``plateau_m[0]`` (arc length along
    the track from A), the plateau to ``plateau_m[1]``, and the mirrored S of radius
    ``turn_radius_out`` back onto the track (a quarter-circle S with a lateral line when the shift
    exceeds twice the radius). G = start of the shift, H = its inflection, E / F the plateau's
    ends, J the return's inflection, I its end. Both radii must be >= ``r_min``. The one-level
    case of :func:`stepped_shift_path`."""
    if side not in (1, -1):
        raise ValueError(f"side must be +1 (left) or -1 (right), got {side!r}")
    d = float(shift_m)
    if not (math.isfinite(d) and d > 0):
        raise ValueError(f"shift_m must be > 0, got {shift_m}")
    return stepped_shift_path(track_start, track_heading, [(side * d, *plateau_m)],
                              [turn_radius_in, turn_radius_out], r_min, group_indices)


def stepped_shift_path(
    track_start: Sequence[float],
    track_heading: float,
    levels: Sequence[tuple[float, float, float]],
    turn_radii: Sequence[float | tuple[float, float]],
    r_min: float,
    group_indices: Sequence[int] = (),
) -> InitialPath:
    """A staircase of straight lateral shifts: ``levels`` = [(offset_m, start_m, end_m), ...] in
    station order, each a *plateau* parallel to the track at ``offset_m`` (signed, + left of the
    track; != 0 for the first and the last) from station ``start_m`` to ``end_m`` (arc length
    along the track from A); consecutive plateaus (and the track before the first and after the
    last) are joined by two-arc S-curves of radius ``turn_radii[k]`` (len(levels) + 1 of them,
    each >= ``r_min``; a quarter-circle S with a lateral line when a step exceeds twice the
    radius), or of radii ``(first, second)``: an unequal S, whose step d takes the run
    ``(r1 + r2) sin(psi)`` with ``cos(psi) = 1 - d / (r1 + r2)`` (a body overhang x swings about
    x^2 / 2r outside each arc: a larger second radius keeps the front from overshooting the new
    level, a larger first one the rear from swinging back past the old). The first S ends at the
    first plateau's start, the last starts at the last
    plateau's end, a middle S is centred in the gap between its plateaus (which must hold its
    run, :func:`s_curve_run`). G / I: start / end of the whole shift, H / J the first / last
    inflection, E / F the first plateau's start / the last plateau's end; ``side`` the sign of
    the largest offset. Lets one detour pass obstacles at different offsets, or on different
    sides (a plateau between them)."""
    if len(levels) < 1 or len(turn_radii) != len(levels) + 1:
        raise ValueError(f"stepped_shift_path needs >= 1 level and one radius more than levels, "
                         f"got {len(levels)} levels and {len(turn_radii)} radii")
    lv = [(float(y), float(x0), float(x1)) for y, x0, x1 in levels]
    for k, (y, x0, x1) in enumerate(lv):
        if not (math.isfinite(y) and math.isfinite(x0) and math.isfinite(x1) and x1 >= x0):
            raise ValueError(f"levels[{k}] must be (offset, start, end) with end >= start, got "
                             f"{levels[k]}")
    if lv[0][0] == 0.0 or lv[-1][0] == 0.0:
        raise ValueError("the first and the last level's offset must be != 0")
    pairs = []
    for k, v in enumerate(turn_radii):
        ra, rb = (v, v) if np.isscalar(v) else v
        for r in (ra, rb):
            if not (math.isfinite(r) and r >= r_min > 0):
                raise ValueError(f"turn_radii[{k}] must be finite and >= r_min ({r_min}), got "
                                 f"{v}")
        pairs.append((float(ra), float(rb)))
    a = np.asarray(track_start, dtype=float).reshape(2)
    hd = float(track_heading)
    ct, st = math.cos(hd), math.sin(hd)

    def s_curve(d: float, ra: float, rb: float) -> tuple[float, float, float]:
        """(inflection heading, lateral line length, run) of the S shifting by ``d`` > 0 with
        arcs ``ra`` then ``rb``."""
        if ra == rb:
            run = s_curve_run(d, ra)
            if d >= 2.0 * ra:
                return math.pi / 2, d - 2.0 * ra, run
            return math.acos(1.0 - d / (2.0 * ra)), 0.0, run
        both = ra + rb
        if d >= both:
            return math.pi / 2, d - both, both
        psi = math.acos(1.0 - d / both)
        return psi, 0.0, both * math.sin(psi)

    # (kind, role, start (track frame: x along, y to the left), heading, length, curvature)
    raw: list[tuple] = []
    inflections: list[np.ndarray] = []
    heads: list[float] = []
    ends = [(0.0, -math.inf), *[(y, x0) for y, x0, _ in lv]]  # (offset, station it is reached)
    starts = [*[(y, x1) for y, _, x1 in lv], (0.0, math.inf)]  # (offset, station it is left)
    x_g = x_i = math.nan
    n = len(lv)
    for k in range(n + 1):
        y_a, x_a = starts[k - 1] if k else (0.0, -math.inf)
        y_b, x_b = ends[k + 1] if k < n else (0.0, math.inf)
        ra, rb = pairs[k]
        d = abs(y_b - y_a)
        sg = 1.0 if y_b > y_a else -1.0
        psi, ln, run = s_curve(d, ra, rb) if d > 0 else (0.0, 0.0, 0.0)
        if k == n:  # back onto the track: built backwards from its end (x_a + run)
            x_i = x_a + run
            end = np.array([x_i, y_b])
            j = end + rb * np.array([-math.sin(psi), -sg * (1.0 - math.cos(psi))])
            j2 = j + ln * np.array([-math.cos(psi), -sg * math.sin(psi)])
            raw.append(("line", "plateau", np.array([lv[-1][1], y_a]), 0.0, x_a - lv[-1][1], 0.0))
            raw.append(("arc", "shift_arc", np.array([x_a, y_a]), 0.0, ra * psi, sg / ra))
            raw.append(("line", "exit_line", j2, sg * psi, ln, 0.0))
            raw.append(("arc", "exit_arc", j, sg * psi, rb * psi, -sg / rb))
            inflections.append(j)
            heads.append(psi)
            continue
        if k == 0:
            x0 = x_b - run
            x_g = x0
        else:
            if d > 0 and x_b - x_a < run - 1e-9:
                raise ValueError(f"the step from level {k - 1} to level {k} ({d:.3f} m) needs "
                                 f"{run:.3f} m along the track, the plateaus leave "
                                 f"{x_b - x_a:.3f} m")
            x0 = x_a + 0.5 * ((x_b - x_a) - run) if d > 0 else x_b
            raw.append(("line", "plateau", np.array([lv[k - 1][1], y_a]), 0.0,
                        x0 - lv[k - 1][1], 0.0))
        if d <= 0:
            continue
        g = np.array([x0, y_a])
        h = g + ra * np.array([math.sin(psi), sg * (1.0 - math.cos(psi))])
        h2 = h + ln * np.array([math.cos(psi), sg * math.sin(psi)])
        raw.append(("arc", "entry_arc" if k == 0 else "step_arc", g, 0.0, ra * psi, sg / ra))
        raw.append(("line", "entry_line" if k == 0 else "step_line", h, sg * psi, ln, 0.0))
        raw.append(("arc", "shift_arc", h2, sg * psi, rb * psi, -sg / rb))
        inflections.append(h)
        heads.append(psi)
        if k > 0:  # the next plateau starts where this S ends
            lv[k] = (lv[k][0], x0 + run, lv[k][2])

    def world(p: np.ndarray) -> np.ndarray:
        x, y = float(p[0]), float(p[1])
        return np.array([a[0] + ct * x - st * y, a[1] + st * x + ct * y])

    segs = []
    for kind, role, start, heading, length, curv in raw:
        if length <= 1e-12:
            continue
        w0 = world(start)
        hw = hd + heading
        if kind == "arc":
            kw = curv
            rad = 1.0 / abs(curv)
            cw = w0 + rad * np.sign(kw) * np.array([-math.sin(hw), math.cos(hw)])
            a0 = math.atan2(w0[1] - cw[1], w0[0] - cw[0])
            segs.append(Segment(kind, role, (float(w0[0]), float(w0[1])), hw, float(length),
                                float(kw), (float(cw[0]), float(cw[1])), rad, a0,
                                a0 + kw * length))
        else:
            segs.append(Segment(kind, role, (float(w0[0]), float(w0[1])), hw, float(length), 0.0))
    big = max(lv, key=lambda v: abs(v[0]))[0]
    return InitialPath(
        G=world(np.array([x_g, 0.0])), H=world(inflections[0]),
        E=world(np.array([lv[0][1], lv[0][0]])), F=world(np.array([lv[-1][2], lv[-1][0]])),
        J=world(inflections[-1]), I=world(np.array([x_i, 0.0])),
        segments=tuple(segs), length=float(sum(sg.length for sg in segs)), s_G=x_g, s_I=x_i,
        side=1 if big > 0 else -1, r_min=float(r_min), departure_rad=heads[0],
        return_rad=heads[-1], track_start=a.copy(), track_heading=hd,
        wrap_centers=np.zeros((0, 2)), wrap_radii=np.zeros(0), ofc_indices=(),
        group_indices=tuple(int(i) for i in group_indices), rounded=(), rounding="shift",
        turn_radius=max(max(ab) for ab in pairs))

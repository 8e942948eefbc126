"""Minimum-snap piecewise polynomials with corridor and sound curvature constraints (OSQP).

Implements section 2.1.3 of Zhao et al.'s tractor obstacle-avoidance planner (OFC, shortest tangent,
minimum snap), equation numbers as in the paper, with the corrections stated below where they
apply.  Depends only on numpy, scipy, osqp.

Polynomial (eq. 1-3)
    The path is ``k`` polynomial segments of degree ``n`` (``settings.degree``, default 7) in 2-D.
    Segment ``i`` is written in a *normalised* parameter ``tau in [0, 1]``,
    ``r_i(tau) = sum_j c_ij tau^j`` (eq. 1-2), over a global parameter ``u in [U_i, U_i + T_i]``,
    ``tau = (u - U_i) / T_i``; a derivative of order ``r`` w.r.t. ``u`` is ``T_i^-r`` times the
    ``tau`` derivative, whose basis row is ``[0, .., j!/(j-r)! tau^(j-r), ..]`` (eq. 3).  Absolute
    or local time made OSQP fail or stop 8 % off the optimum; normalised time converges.  By default
    ``T_i`` is the arc length of the reference between knots ``i`` and ``i+1``, so ``u`` is (close
    to) arc length: ``|r'| ~ 1`` and curvature ``~ |r''|``.

Boundary conditions (eq. 4-5)
    Position equals the first / last knot.  When a tangent is given, ``r'`` equals that unit
    vector (unit speed, because ``u`` is arc length; the paper's ``[v0x, 0]`` contradicts its text,
    which says zero) and ``r'' = r''' = 0`` (zero acceleration and jerk).  Without a tangent that
    end's derivatives are free.

Continuity (eq. 6)
    At every interior knot the derivatives ``0..settings.continuity`` (3 = jerk, as eq. 6) w.r.t.
    the global parameter ``u`` agree: ``T_{i-1}^-r r_{i-1}^(r)(1) = T_i^-r r_i^(r)(0)``.
    Interior knots are *not* pinned by default (they are samples of an initial path the optimiser
    may leave inside the corridor); ``fix_interior=True`` pins them (classic min-snap).

Densification (eq. 7)
    Eq. 7 squares a distance and divides it by ``r``; read as a sample count it is
    ``n = ceil(L / r) + 1`` points per segment of length ``L`` (see :func:`densify`).  Knot spacing
    and corridor-sample spacing are separate here: corridor / curvature rows are placed at most
    ``settings.sample_spacing_m`` apart along each segment, so fewer, longer segments stay sound.

Corridor (eq. 8)
    ``corridor_frame="axis"``: the paper's axis-aligned square of half size
    ``corridor_half_size_m`` around the reference point (eq. 8), which allows 0.71 m on the diagonal
    and changes with heading.  ``corridor_frame="path"`` (default): a box in the reference's own
    frame, lateral offset ``n . (r - p_ref(s))`` in ``[-right(s), left(s)]`` (``lateral_bounds``,
    default +-``corridor_half_size_m``) and longitudinal offset ``|t . (r - p_ref(s))|`` within
    ``corridor_half_size_m``.  Segment ``i`` at ``tau`` maps to reference arc length
    ``s = S_i + tau (S_{i+1} - S_i)``.

Curvature (eq. 9-14)
    ``K_max <= 1 / R_min`` (eq. 9).  The paper bounds the second difference of the samples by a
    disc (eq. 14; a second-order cone, not a linear constraint).  That does *not* bound curvature:
    the optimiser bunches the samples (spacing fell to 0.81 ds on a 6 m detour) and the path peaked
    at 0.238 1/m against a 0.167 1/m limit).  Here (``curvature_method="sound"``) every sample
    gets ``t_ref . r'(u) >= speed_floor`` and ``r''(u)`` inside the regular polygon (``polygon_sides``)
    inscribed in the disc of radius ``K_max speed_floor^2``; then at the samples
    ``kappa = |r' x r''| / |r'|^3 <= |r''| / |r'|^2 <= K_max``.  All rows are linear.  Curvature is then
    checked densely with the exact formula (``check_points_per_segment`` per segment); where it
    exceeds ``K_max`` samples are added there (new OSQP setup, warm-started) or, where a sample
    already sits, its polygon is shrunk (``update(u=...)``, same pattern), and the QP is re-solved,
    up to ``max_refinements`` times.  The corridor is verified and refined the same way; from
    refinement round ``corridor_margin_round`` (1) on, a corridor still violated is also tightened
    everywhere (lateral and longitudinal, never past its middle) by the violation found + 0.1 mm:
    OSQP's relative tolerance on rows of tens of metres leaves ~1-2 mm between samples, and adding
    one sample per round there cycled (8 rounds, then a QP failure and another knot spacing).  If either
    is still violated the status says so.  ``curvature_method="paper"`` implements eq. 14 (second
    difference of consecutive samples in an inscribed polygon of radius ``ds^2 K_max``) for
    comparison; it is never refined and its result is only "solved" if the dense check passes.

QP (eq. 15-17)
    ``min sum_i T_i^-7 c_i' Q c_i`` with the constant ``(n+1)x(n+1)`` ``Q`` of eq. 17 on ``[0, 1]``
    (:func:`snap_cost_matrix`; ``d^4/du^4`` picks up ``T^-4``, squared and integrated over ``du =
    T dtau``: ``T^-7``), subject to the equalities above (rows with ``l = u`` in OSQP's ``A``) and
    the inequalities.  Numerics (measured, see ``benchmarks/bench_minsnap.py``):

    - The QP variables are the segments' Bezier control points (``c = M b``), as deviations from
      the control points of the chord between the knots.  The chord has zero snap, so ``q = 0``,
      and the variables stay O(corridor) whatever the coordinates.  Monomial coefficients on
      ``[0, 1]`` are Hilbert-like ill-conditioned; results are still returned as monomial
      coefficients.
    - With sound curvature, ``r''(tau_j)`` is an auxiliary variable per sample
      (``acceleration_variables``): the polygon rows then have 2 non-zeros, not ``2(n+1)``.
    - The cost is normalised by the median segment (``(T_i / T_med)^-7``) and multiplied by
      ``cost_scale``; OSQP runs without Ruiz scaling, ``rho`` / ``alpha`` as in the settings, and
      polishing off.  These were picked by a sweep over detours (30-60 deg, 10-40 segments): Ruiz
      scaling tripled the iterations, and larger cost scales were slower, not more accurate.
      ``osqp_rho = 1.5e-3`` with a termination check every 10 iterations was chosen on the plans
      of 250 scenarios (200 of the benchmark's seeded set, 50 val; the same 227 plans ok):
      total OSQP iterations 37,930 against 43,325 for the former ``rho = 3e-3`` / every 25;
      ``rho`` 1e-3 / 3e-4 gave 42,050 / 44,775, and 1e-2 / 3e-2 / 1e-1 gave 65,925 / 81,275 /
      80,500 (a larger rho, which helps a default-settings OSQP, is slower with this scaling);
      ``alpha`` 1.6 / 1.7 / 1.9 did not help.  Checking every 5 iterations saves 4 % more
      iterations but pays for twice the residual evaluations.  OSQP 1.x's duality-gap
      termination test (``check_dualgap``) is off (``osqp_check_dualgap``): on the first 150
      plans of the seeded set 20,600 instead of 21,910 iterations, the same statuses, paths
      within 5 cm (the verification is the judge).  Starting a refinement's re-setup from the
      previous solve's rho estimate saved 9 % more but moved a test plan by 0.21 m (another
      refinement path), so it is not done.
    - Any OSQP status but "solved" is reported as a failure.  The equalities are then satisfied
      exactly by a minimum-norm projection of the OSQP point (its ~1e-5 residuals would show as
      jerk jumps at the knots); every check runs on the projected coefficients.
    - The OSQP object is never kept: results pickle.  :func:`build_qp` exposes the first-round QP
      for other backends (cvxpy / Clarabel cross-checks).
"""

from __future__ import annotations

import difflib
import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields

import numpy as np
import osqp
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

__all__ = [
    "MinSnapQP",
    "MinSnapResult",
    "MinSnapSettings",
    "PolynomialBasis",
    "build_qp",
    "densify",
    "minimum_snap",
    "snap_cost_matrix",
]

_CORRIDOR_FRAMES = ("path", "axis")
_CURVATURE_METHODS = ("sound", "paper")
_BOUNDARY_DERIVATIVES = 3  # eq. 4-5: velocity, acceleration, jerk
# OSQP's linear-algebra backend, named: without it every solver object probes the CUDA and MKL
# backends first (a failed import each time, ~0.5 ms), and results would depend on what is installed
_OSQP_ALGEBRA = "builtin"


def _bad_choice(name: str, value: object, options: tuple[str, ...]) -> ValueError:
    close = difflib.get_close_matches(str(value), options, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return ValueError(f"{name} must be one of {options}, got {value!r}{hint}")


@dataclass(frozen=True)
class MinSnapSettings:
    """Settings of :func:`minimum_snap`.  Lengths in m, curvature in 1/m."""

    degree: int = 7
    continuity: int = 3
    sample_spacing_m: float = 0.5
    corridor_frame: str = "path"
    corridor_half_size_m: float = 0.5
    curvature_max: float | None = None
    speed_floor: float = 0.9
    polygon_sides: int = 16
    check_points_per_segment: int = 64
    max_refinements: int = 8
    eps_abs: float = 1e-5
    eps_rel: float = 1e-5
    max_iter: int = 20000
    cost_scale: float = 3e-3
    curvature_method: str = "sound"
    corridor_tolerance_m: float = 1e-3
    curvature_tolerance: float = 1e-6
    knot_tolerance_m: float = 1e-3
    osqp_scaling: int = 0
    osqp_rho: float = 1.5e-3
    osqp_alpha: float = 1.8
    osqp_check_termination: int = 10
    osqp_check_dualgap: bool = False
    corridor_margin_round: int = 1
    acceleration_variables: bool = True

    def __post_init__(self) -> None:
        def need(cond: bool, name: str, rule: str, value: object) -> None:
            if not cond:
                raise ValueError(f"settings.{name} must be {rule}, got {value!r}")

        def is_int(v: object) -> bool:
            return isinstance(v, int | np.integer) and not isinstance(v, bool)

        def finite_pos(v: object) -> bool:
            return isinstance(v, int | float | np.number) and math.isfinite(v) and v > 0

        need(is_int(self.degree) and self.degree >= 5, "degree", "an int >= 5", self.degree)
        need(
            is_int(self.continuity) and 0 <= self.continuity < self.degree,
            "continuity",
            f"an int in [0, degree={self.degree})",
            self.continuity,
        )
        need(finite_pos(self.sample_spacing_m), "sample_spacing_m", "finite and > 0",
             self.sample_spacing_m)
        if self.corridor_frame not in _CORRIDOR_FRAMES:
            raise _bad_choice("settings.corridor_frame", self.corridor_frame, _CORRIDOR_FRAMES)
        need(
            isinstance(self.corridor_half_size_m, int | float | np.number)
            and not math.isnan(self.corridor_half_size_m)
            and self.corridor_half_size_m >= 0,
            "corridor_half_size_m",
            ">= 0 (inf = no corridor)",
            self.corridor_half_size_m,
        )
        if self.curvature_max is not None:
            need(finite_pos(self.curvature_max), "curvature_max", "None or finite and > 0",
                 self.curvature_max)
        need(finite_pos(self.speed_floor), "speed_floor", "finite and > 0", self.speed_floor)
        need(is_int(self.polygon_sides) and self.polygon_sides >= 4 and self.polygon_sides % 2 == 0,
             "polygon_sides", "an even int >= 4", self.polygon_sides)
        need(is_int(self.check_points_per_segment) and self.check_points_per_segment >= 8,
             "check_points_per_segment", "an int >= 8", self.check_points_per_segment)
        need(is_int(self.max_refinements) and self.max_refinements >= 0, "max_refinements",
             "an int >= 0", self.max_refinements)
        for name in ("eps_abs", "eps_rel", "cost_scale", "corridor_tolerance_m",
                     "curvature_tolerance", "knot_tolerance_m"):
            need(finite_pos(getattr(self, name)), name, "finite and > 0", getattr(self, name))
        need(is_int(self.max_iter) and self.max_iter >= 1, "max_iter", "an int >= 1",
             self.max_iter)
        need(is_int(self.osqp_scaling) and self.osqp_scaling >= 0, "osqp_scaling", "an int >= 0",
             self.osqp_scaling)
        need(finite_pos(self.osqp_rho), "osqp_rho", "finite and > 0", self.osqp_rho)
        need(finite_pos(self.osqp_alpha) and self.osqp_alpha < 2, "osqp_alpha", "in (0, 2)",
             self.osqp_alpha)
        need(is_int(self.osqp_check_termination) and self.osqp_check_termination >= 1,
             "osqp_check_termination", "an int >= 1", self.osqp_check_termination)
        need(isinstance(self.osqp_check_dualgap, bool), "osqp_check_dualgap", "a bool",
             self.osqp_check_dualgap)
        need(is_int(self.corridor_margin_round) and self.corridor_margin_round >= 0,
             "corridor_margin_round", "an int >= 0", self.corridor_margin_round)
        if self.curvature_method not in _CURVATURE_METHODS:
            raise _bad_choice("settings.curvature_method", self.curvature_method,
                              _CURVATURE_METHODS)

    @classmethod
    def from_dict(cls, values: dict[str, object]) -> MinSnapSettings:
        """Build from a mapping (e.g. a YAML section); unknown keys raise with a suggestion."""
        names = tuple(f.name for f in fields(cls))
        for key in values:
            if key not in names:
                close = difflib.get_close_matches(str(key), names, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise ValueError(f"unknown minsnap setting {key!r}{hint}")
        return cls(**values)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------------------------
# Polynomial basics
# ----------------------------------------------------------------------------------------------


def _falling(n: int, r: int) -> np.ndarray:
    """``j!/(j-r)!`` for j = 0..n (0 where j < r)."""
    j = np.arange(n + 1, dtype=float)
    out = np.ones(n + 1)
    for q in range(r):
        out *= j - q
    out[: min(r, n + 1)] = 0.0
    return out


def _basis(tau: np.ndarray, n: int, r: int) -> np.ndarray:
    """Rows of eq. 3: ``d^r/dtau^r [1, tau, .., tau^n]`` at each tau, shape (..., n+1)."""
    tau = np.asarray(tau, dtype=float)[..., None]
    power = np.clip(np.arange(n + 1) - r, 0, None)
    return _falling(n, r) * tau**power


def _bases(tau: np.ndarray, n: int, orders: list[int]) -> list[np.ndarray]:
    """:func:`_basis` for several derivative orders, the powers of tau computed once."""
    tau = np.asarray(tau, dtype=float)[..., None]
    powers = tau ** np.arange(n + 1)
    out = []
    for r in orders:
        power = np.clip(np.arange(n + 1) - r, 0, None)
        out.append(np.ascontiguousarray(_falling(n, r) * powers[..., power]))
    return out


# 5-point Gauss-Legendre nodes and weights on [-1, 1] (leggauss solves an eigenproblem per call)
_GAUSS_LEGENDRE_5 = tuple(np.polynomial.legendre.leggauss(5))
for _arr in _GAUSS_LEGENDRE_5:
    _arr.setflags(write=False)


@functools.lru_cache(maxsize=8)
def _speed_grid_rows(n: int) -> np.ndarray:
    """Rows of d/dtau on 257 points of [0, 1] (a read-only constant of the degree)."""
    rows = _basis(np.linspace(0.0, 1.0, 257), n, 1)
    rows.setflags(write=False)
    return rows


def _bernstein_to_monomial(n: int) -> np.ndarray:
    """``M`` with monomial coefficients ``c = M b`` of the Bezier curve with control points b."""
    m = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for j in range(i, n + 1):
            m[j, i] = math.comb(n, i) * math.comb(n - i, j - i) * (-1.0) ** (j - i)
    return m


def snap_cost_matrix(degree: int, derivative: int = 4) -> np.ndarray:
    """Eq. 17 on tau in [0, 1]: ``Q[j, l] = int_0^1 (d^r tau^j)(d^r tau^l) dtau``.

    ``Q[j, l] = j!/(j-r)! * l!/(l-r)! / (j + l - 2r + 1)`` for ``j, l >= r`` (else 0).
    """
    if not isinstance(degree, int | np.integer) or degree < 0:
        raise ValueError(f"degree must be an int >= 0, got {degree!r}")
    if not isinstance(derivative, int | np.integer) or derivative < 0:
        raise ValueError(f"derivative must be an int >= 0, got {derivative!r}")
    f = _falling(int(degree), int(derivative))
    j = np.arange(degree + 1)
    denom = j[:, None] + j[None, :] - 2 * derivative + 1
    active = (j[:, None] >= derivative) & (j[None, :] >= derivative)
    q = np.zeros((degree + 1, degree + 1))
    q[active] = (np.outer(f, f)[active]) / denom[active]
    return q


def _end_rows(n: int, M: np.ndarray) -> np.ndarray:
    """Bezier rows of ``d^r/dtau^r`` at tau = 0 and 1, shape (2, n+1 (r), n+1)."""
    # d^r/dtau^r tau^j is r! at tau = 0 for j = r only, and j!/(j-r)! at tau = 1
    fact = np.array([math.factorial(r) for r in range(n + 1)], dtype=float)
    return np.stack([fact[:, None] * M, np.stack([_falling(n, r) for r in range(n + 1)]) @ M])


@dataclass(frozen=True, eq=False)
class PolynomialBasis:
    """Constants of one polynomial degree that every QP build would otherwise recompute.

    ``M`` (Bezier -> monomial), the upper-triangle entries of the Bezier snap block ``M'QM`` in
    CSC order for one segment (``cost_rows`` within the segment's 2(n+1) variables, ``cost_vals``,
    ``cost_counts`` per column), the Bezier rows of ``d^r/dtau^r`` at tau = 0 and 1
    (``end_rows[end, r]``) and the monomial rows of ``d^r/dtau^r``, r = 0, 1, 2, on the dense
    check grid (``check_tau``, ``check_rows``). Immutable arrays, built once per (degree, check
    points) and cached by :meth:`of` (0.3 ms a build): the planner passes it to
    :func:`minimum_snap` (``basis=``), which fetches it otherwise. It carries no solver state, so
    results never depend on it.
    """

    degree: int
    check_points: int
    M: np.ndarray
    cost_rows: np.ndarray
    cost_vals: np.ndarray
    cost_counts: np.ndarray
    end_rows: np.ndarray
    check_tau: np.ndarray
    check_rows: tuple[np.ndarray, np.ndarray, np.ndarray]

    @classmethod
    def of(cls, degree: int, check_points: int = 64) -> PolynomialBasis:
        """The constants of ``degree`` (cached: immutable, a pure function of its arguments)."""
        return _polynomial_basis(int(degree), int(check_points))

    @classmethod
    def _build(cls, degree: int, check_points: int) -> PolynomialBasis:
        n = int(degree)
        n1 = n + 1
        M = _bernstein_to_monomial(n)
        q = M.T @ snap_cost_matrix(n, 4) @ M
        tiny = 1e-12 * np.abs(q).max()
        rows, vals, counts = [], [], []
        for col in range(2 * n1):  # variable (j, d) = 2 j + d of one segment, column order
            l, d = divmod(col, 2)
            js = [j for j in range(l + 1) if abs(q[j, l]) > tiny]
            rows += [2 * j + d for j in js]
            vals += [q[j, l] for j in js]
            counts.append(len(js))
        ends = _end_rows(n, M)
        tau = np.linspace(0.0, 1.0, int(check_points))
        arrays = [M, np.array(rows, dtype=np.int64), np.array(vals), np.array(counts), ends, tau]
        check = tuple(_basis(tau, n, r) for r in range(3))
        for arr in (*arrays, *check):
            arr.setflags(write=False)
        return cls(n, int(check_points), arrays[0], arrays[1], arrays[2], arrays[3], arrays[4],
                   arrays[5], check)


@functools.lru_cache(maxsize=8)
def _polynomial_basis(degree: int, check_points: int) -> PolynomialBasis:
    # read-only arrays, no solver state: sharing them cannot make a plan depend on another
    return PolynomialBasis._build(degree, check_points)


@dataclass(frozen=True, eq=False)
class _EqualityPattern:
    """The sparsity of eq. 4-6 for one structure (degree, segments, which end tangents are given,
    continuity order, pinned knots): immutable, a pure function of those (cached by
    :func:`_equality_pattern`). Only the values depend on the durations: entry ``e`` of the CSR
    matrix is ``scales[scale_of[e]] * const[e]`` (``scales`` from :meth:`scales`) and the right-hand
    side is ``[0, knots.ravel(), t0, t1][rhs_of]``. ``x_rows`` / ``y_rows``: the rows of each
    coordinate (the same coefficients on the even / odd columns), ``entry_row`` each stored
    entry's row. The x rows' Gram matrix
    ``A_x A_x'`` is block diagonal (rows at one knot share no coefficient with another knot's
    for degree >= 2 continuity + 1): ``blocks`` (b, B) holds each block's x-row numbers (padded
    with ``len(x_rows)``), ``gram_a`` / ``gram_b`` the pairs of stored x-row entries that share
    a column and ``gram_at`` their flat index in the (b, B, B) blocks (the block values:
    ``bincount(gram_at, data[a] * data[b])``), ``pad_at`` the padding's diagonal (set to 1)."""

    shape: tuple[int, int]
    indptr: np.ndarray
    indices: np.ndarray
    scale_of: np.ndarray
    const: np.ndarray
    rhs_of: np.ndarray
    x_rows: np.ndarray
    y_rows: np.ndarray
    entry_row: np.ndarray
    blocks: np.ndarray
    gram_a: np.ndarray
    gram_b: np.ndarray
    gram_at: np.ndarray
    pad_at: np.ndarray
    continuity: int

    def scales(self, T: np.ndarray) -> np.ndarray:
        """``[0, 1, 1/T_0, 1/T_-1]``, then per continuity order r ``(Tbar/T_left)^r`` and
        ``-(Tbar/T_right)^r`` over the interior knots (``Tbar`` their mean)."""
        parts = [np.array([0.0, 1.0, 1.0 / T[0], 1.0 / T[-1]])]
        if len(T) > 1:
            left, right = T[:-1], T[1:]
            tbar = 0.5 * (left + right)
            for r in range(self.continuity + 1):
                parts.append((tbar / left) ** r)
                parts.append(-((tbar / right) ** r))
        return np.concatenate(parts)


@functools.lru_cache(maxsize=64)
def _equality_pattern(n: int, k: int, t0: bool, t1: bool, continuity: int,
                      fix_interior: bool) -> _EqualityPattern:
    # read-only arrays, a pure function of the structure: sharing them cannot make a plan depend
    # on another
    ends = _end_rows(n, _bernstein_to_monomial(n))
    n1 = n + 1
    # per group: (segments, end, r, scale index per row, rhs index per row (x), segments 2,
    # end 2, scale index 2 per row); scale indices into EqualityPattern.scales(T)
    groups: list[tuple] = []
    zero, last = np.zeros(1, dtype=np.int64), np.array([k - 1])
    none = np.zeros(1, dtype=np.int64)
    groups.append((zero, 0, 0, np.array([1]), np.array([1]), None, 0, none))
    groups.append((last, 1, 0, np.array([1]), np.array([1 + 2 * k]), None, 0, none))
    for has, seg, end, inv, rhs0 in ((t0, zero, 0, 2, 1 + 2 * (k + 1)),
                                     (t1, last, 1, 3, 1 + 2 * (k + 1) + 2)):
        if not has:
            continue
        groups.append((seg, end, 1, np.array([inv]), np.array([rhs0]), None, 0, none))
        for r in range(2, _BOUNDARY_DERIVATIVES + 1):
            groups.append((seg, end, r, np.array([1]), np.array([0]), None, 0, none))
    if k > 1:
        left = np.arange(k - 1)
        base = 4
        for r in range(continuity + 1):
            groups.append((left, 1, r, base + left, np.zeros(k - 1, dtype=np.int64), left + 1, 0,
                           base + (k - 1) + left))
            base += 2 * (k - 1)
        if fix_interior:
            groups.append((left + 1, 0, 0, np.ones(k - 1, dtype=np.int64), 1 + 2 * (left + 1),
                           None, 0, np.zeros(k - 1, dtype=np.int64)))
    rows_l, cols_l, sc_l, cst_l, rhs_l, dim_l = [], [], [], [], [], []
    row = 0
    jn = np.arange(n1)
    for seg, end, r, sc1, rhs, seg2, end2, sc2 in groups:
        m = len(seg)
        sc1 = np.broadcast_to(sc1, (m,))
        for d in (0, 1):
            rr = row + np.arange(m)
            blocks = [(seg, end, sc1)] + ([] if seg2 is None else [(seg2, end2, sc2)])
            for sg, en, sc in blocks:
                rows_l.append(np.repeat(rr, n1))
                cols_l.append(((sg[:, None] * n1 + jn) * 2 + d).ravel())
                sc_l.append(np.repeat(sc, n1))
                cst_l.append(np.tile(ends[en, r], m))
            rhs_l.append(np.where(rhs > 0, rhs + d, 0))
            dim_l.append(np.full(m, d))
            row += m
    rows, cols = np.concatenate(rows_l), np.concatenate(cols_l)
    sc, cst = np.concatenate(sc_l), np.concatenate(cst_l)
    keep = cst != 0.0  # exact zeros of the end rows (a scale is never 0)
    ids = np.arange(int(keep.sum()), dtype=float) + 1.0
    csr = sp.csr_matrix((ids, (rows[keep], cols[keep])), shape=(row, k * n1 * 2))
    order = csr.data.astype(np.int64) - 1
    dim = np.concatenate(dim_l)
    x_rows = np.flatnonzero(dim == 0)
    local = np.full(row, -1, dtype=np.int64)
    local[x_rows] = np.arange(len(x_rows))
    entry_row = np.repeat(np.arange(row), np.diff(csr.indptr))
    xe = np.flatnonzero(dim[entry_row] == 0)
    by_col: dict[int, list[int]] = {}
    for e in xe.tolist():
        by_col.setdefault(int(csr.indices[e]), []).append(e)
    pairs = np.array([(a, b) for es in by_col.values() for a in es for b in es],
                     dtype=np.int64).reshape(-1, 2)
    mx = len(x_rows)
    gi, gj = local[entry_row[pairs[:, 0]]], local[entry_row[pairs[:, 1]]]
    n_blocks, label = connected_components(
        sp.csr_matrix((np.ones(len(gi)), (gi, gj)), shape=(mx, mx)), directed=False)
    members = [np.flatnonzero(label == b) for b in range(n_blocks)]
    width = max(len(m) for m in members)
    blocks = np.full((n_blocks, width), mx, dtype=np.int64)
    pos = np.empty(mx, dtype=np.int64)
    for b, m in enumerate(members):
        blocks[b, :len(m)] = m
        pos[m] = np.arange(len(m))
    gram_at = (label[gi] * width + pos[gi]) * width + pos[gj]
    pb, pp = np.nonzero(blocks == mx)
    pad_at = (pb * width + pp) * width + pp
    arrays = [csr.indptr.astype(np.int64), csr.indices.astype(np.int64), sc[keep][order],
              cst[keep][order], np.concatenate(rhs_l).astype(np.int64), x_rows,
              np.flatnonzero(dim == 1), entry_row, blocks, pairs[:, 0].copy(), pairs[:, 1].copy(),
              gram_at.astype(np.int64), pad_at.astype(np.int64)]
    for arr in arrays:
        arr.setflags(write=False)
    return _EqualityPattern((row, k * n1 * 2), *arrays, continuity)


def densify(points: np.ndarray, spacing_m: float) -> np.ndarray:
    """Eq. 7 as a sample count: ``n = ceil(L / r) + 1`` evenly spaced points per polyline segment.

    The paper writes ``ceil(ceil((x_i - x_{i+1})^2 + (y_i - y_{i+1})^2) / r) + 1``, squaring the
    distance; dimensionally that only reads as a count from the segment *length* ``L`` divided by
    the spacing ``r``.  Shared end points appear once; zero-length segments are dropped.  Returns
    (M, 2) points whose spacing along each segment is ``<= spacing_m``.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
        raise ValueError(f"points must have shape (N >= 2, 2), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points must be finite, got NaN or inf")
    if not (isinstance(spacing_m, int | float | np.number) and math.isfinite(spacing_m)
            and spacing_m > 0):
        raise ValueError(f"spacing_m must be finite and > 0, got {spacing_m!r}")
    lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    counts = np.where(lengths > 0, np.ceil(lengths / spacing_m).astype(int) + 1, 1)
    out = [pts[:1]]
    for a, b, c in zip(pts[:-1], pts[1:], counts):
        if c > 1:
            t = np.linspace(0.0, 1.0, c)[1:, None]
            out.append(a + t * (b - a))
    return np.vstack(out)


# ----------------------------------------------------------------------------------------------
# Reference path
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Reference:
    points: np.ndarray  # (M, 2), no repeated consecutive points
    s: np.ndarray  # (M,)
    tangents: np.ndarray  # (M-1, 2) unit

    @classmethod
    def from_points(cls, pts: np.ndarray) -> _Reference:
        seg = np.diff(pts, axis=0)
        lengths = np.linalg.norm(seg, axis=1)
        if not np.all(lengths > 1e-12):  # repeated points dropped, the steps computed again
            pts = pts[np.concatenate([[True], lengths > 1e-12])]
            if pts.shape[0] < 2:
                raise ValueError("reference must have positive length, got all points equal")
            seg = np.diff(pts, axis=0)
            lengths = np.linalg.norm(seg, axis=1)
        s = np.concatenate([[0.0], np.cumsum(lengths)])
        return cls(pts, s, seg / lengths[:, None])

    def frame(self, s_query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sq = np.asarray(s_query, dtype=float)
        idx = np.clip(np.searchsorted(self.s, sq, side="right") - 1, 0, len(self.s) - 2)
        frac = (sq - self.s[idx]) / (self.s[idx + 1] - self.s[idx])
        pos = self.points[idx] + frac[..., None] * (self.points[idx + 1] - self.points[idx])
        return pos, self.tangents[idx]

    def project_monotone(self, knots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc length and distance of each knot's nearest reference point, never going back."""
        a = self.points[:-1]
        seg = self.points[1:] - a
        seglen = self.s[1:] - self.s[:-1]
        ks = knots @ seg.T - np.einsum("md,md->m", a, seg)  # (N, M-1): (knot - a) . seg
        t = np.clip(ks / seglen**2, 0.0, 1.0)
        s_cand = self.s[:-1] + t * seglen
        rel2 = (np.sum(knots**2, axis=1)[:, None] - 2.0 * knots @ a.T
                + np.sum(a**2, axis=1)[None, :])
        d2 = np.maximum(rel2 - 2.0 * t * ks + t**2 * seglen**2, 0.0)
        rows = np.arange(len(knots))
        j_all = np.argmin(d2, axis=1)
        s_all = s_cand[rows, j_all]
        if np.all(np.diff(s_all) >= -1e-12):  # the nearest points are in order already
            return s_all, np.sqrt(d2[rows, j_all])
        s_out = np.empty(len(knots))
        dist = np.empty(len(knots))
        s_prev = -np.inf
        for i in range(len(knots)):
            di = np.where(s_cand[i] >= s_prev - 1e-12, d2[i], np.inf)
            j = int(np.argmin(di))
            s_out[i] = s_cand[i, j]
            dist[i] = math.sqrt(di[j])
            s_prev = s_out[i]
        return s_out, dist


# ----------------------------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MinSnapResult:
    """Outcome of :func:`minimum_snap`.  Only ``status == "solved"`` (``ok``) may be used.

    ``coefficients[i, j, d]``: coefficient of ``tau^j`` of segment ``i``, coordinate ``d`` (x, y),
    in the normalised parameter ``tau in [0, 1]``; ``durations[i] = T_i``.
    """

    status: str
    coefficients: np.ndarray
    durations: np.ndarray
    iterations: int
    refinements: int
    solve_time_ms: float
    build_time_ms: float
    check_time_ms: float
    n_variables: int
    n_constraints: int
    objective: float
    max_curvature: float
    max_corridor_violation_m: float
    reference_arclength: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_samples: int = 0
    equality_residual: float = math.inf
    curvature_max: float | None = None

    @property
    def ok(self) -> bool:
        return self.status == "solved"

    @property
    def length_parameter(self) -> float:
        """Total of the global parameter ``u`` (``sum(durations)``)."""
        return float(np.sum(self.durations))

    def _require_coefficients(self) -> None:
        if self.coefficients.size == 0 or not np.all(np.isfinite(self.coefficients)):
            raise ValueError(f"result has no finite coefficients (status: {self.status!r})")

    def evaluate(self, u: np.ndarray, derivative: int = 0) -> np.ndarray:
        """Position (or its ``derivative``-th derivative w.r.t. ``u``) at global parameters ``u``.

        ``u`` in ``[0, sum(durations)]``; returns shape (m, 2).
        """
        self._require_coefficients()
        n = self.coefficients.shape[1] - 1
        if not isinstance(derivative, int | np.integer) or not 0 <= derivative <= n:
            raise ValueError(f"derivative must be an int in [0, {n}], got {derivative!r}")
        uu = np.atleast_1d(np.asarray(u, dtype=float)).ravel()
        total = self.length_parameter
        if not np.all(np.isfinite(uu)):
            raise ValueError("u must be finite, got NaN or inf")
        tol = 1e-9 * max(total, 1.0)
        if uu.size and (uu.min() < -tol or uu.max() > total + tol):
            raise ValueError(f"u must lie in [0, {total:.6g}], got [{uu.min():.6g}, {uu.max():.6g}]")
        knots_u = np.concatenate([[0.0], np.cumsum(self.durations)])
        seg = np.clip(np.searchsorted(knots_u, uu, side="right") - 1, 0, len(self.durations) - 1)
        tau = np.clip((uu - knots_u[seg]) / self.durations[seg], 0.0, 1.0)
        b = _basis(tau, n, derivative)  # (m, n+1)
        vals = (b[:, None, :] @ self.coefficients[seg])[:, 0, :]
        return vals * (self.durations[seg] ** (-float(derivative)))[:, None]

    def sample(self, spacing_m: float = 0.05) -> dict[str, np.ndarray]:
        """Dense samples with true arc length spacing ``<= spacing_m``.

        Keys: ``u`` (global parameter), ``x``, ``y``, ``heading`` (rad), ``curvature`` (signed,
        left positive, 1/m, exact formula) and ``s`` (arc length by 5-point Gauss-Legendre
        integration of ``|r'|`` between consecutive samples, m).
        """
        self._require_coefficients()
        if not (isinstance(spacing_m, int | float | np.number) and math.isfinite(spacing_m)
                and spacing_m > 0):
            raise ValueError(f"spacing_m must be finite and > 0, got {spacing_m!r}")
        c = self.coefficients
        k, n1, _ = c.shape
        n = n1 - 1
        T = self.durations
        speed = np.linalg.norm(_speed_grid_rows(n) @ c, axis=2)  # (k, 257)
        vmax = speed.max(axis=1) / T  # per unit u
        counts = np.maximum(1, np.ceil(1.05 * vmax * T / spacing_m).astype(int))
        gl_x, gl_w = _GAUSS_LEGENDRE_5
        dc = c[:, 1:, :] * np.arange(1, n1, dtype=float)[None, :, None]  # d/dtau, (k, n, 2)
        for _ in range(8):
            seg_of = np.repeat(np.arange(k), counts)
            local = np.arange(len(seg_of)) - np.repeat(np.cumsum(counts) - counts, counts)
            per = counts[seg_of].astype(float)
            ta, tb = local / per, (local + 1) / per
            nodes = (ta[:, None] + (tb - ta)[:, None] * (gl_x[None, :] + 1.0) / 2.0)[..., None]
            dq = dc[seg_of]  # (q, n, 2)
            d = dq[:, None, n - 1, :]  # r'(tau) at the nodes by Horner's rule, (q, 5, 2)
            for j in range(n - 2, -1, -1):
                d = d * nodes + dq[:, None, j, :]
            sp_ = np.linalg.norm(d, axis=2) / T[seg_of][:, None]
            ds = (tb - ta) * T[seg_of] / 2.0 * (sp_ @ gl_w)
            too_long = np.bincount(seg_of, weights=ds > spacing_m, minlength=k) > 0
            if not too_long.any():
                break
            counts = np.where(too_long, counts * 2, counts)
        u_knots = np.concatenate([[0.0], np.cumsum(T)])
        seg_all = np.concatenate([seg_of, [k - 1]])
        tau_all = np.concatenate([ta, [1.0]])
        u = np.concatenate([u_knots[seg_of] + ta * T[seg_of], u_knots[-1:]])
        s = np.concatenate([[0.0], np.cumsum(ds)])
        cs = c[seg_all]  # evaluated per (segment, tau) directly, as evaluate(u) would
        b0, b1, b2 = _bases(tau_all, n, [0, 1, 2])
        p = (b0[:, None, :] @ cs)[:, 0, :]
        v = (b1[:, None, :] @ cs)[:, 0, :] / T[seg_all][:, None]
        a = (b2[:, None, :] @ cs)[:, 0, :] / (T[seg_all] ** 2)[:, None]
        spd = np.hypot(v[:, 0], v[:, 1])
        curv = (v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]) / np.maximum(spd, 1e-300) ** 3
        return {
            "u": u,
            "x": p[:, 0],
            "y": p[:, 1],
            "heading": np.arctan2(v[:, 1], v[:, 0]),
            "curvature": curv,
            "s": s,
        }


@dataclass(frozen=True)
class MinSnapQP:
    """The first QP :func:`minimum_snap` solves (before any refinement), for other backends.

    ``min 1/2 z'Pz  s.t.  l <= Az <= u`` (``q = 0``; ``P`` upper-triangular CSC, cost-scaled).
    ``z[:n_coef]`` are the Bezier control points' deviation from the chord's (see
    :meth:`coefficients`); any further entries are auxiliary accelerations (2 per sample,
    sound curvature).  The true snap objective is ``objective_weight * 1/2 z'Pz``.  Rows: the
    ``n_eq`` equalities (eq. 4-6), then ``rows_per_sample`` rows per sample in the order of
    ``sample_segment`` / ``sample_tau``, then (``curvature_method="paper"``) the eq. 14 rows.
    """

    P: sp.csc_matrix
    A: sp.csc_matrix
    l: np.ndarray
    u: np.ndarray
    n_coef: int
    n_eq: int
    rows_per_sample: int
    sample_segment: np.ndarray
    sample_tau: np.ndarray
    sample_s: np.ndarray
    objective_weight: float
    offset: np.ndarray
    bernstein_to_monomial: np.ndarray
    shape: tuple[int, int, int]

    def coefficients(self, z: np.ndarray) -> np.ndarray:
        """Monomial coefficients (k, n+1, 2) in tau of a QP point z."""
        b = (self.offset + np.asarray(z, dtype=float)[: self.n_coef]).reshape(self.shape)
        return self.bernstein_to_monomial @ b

    def objective(self, z: np.ndarray) -> float:
        """True snap cost ``sum_i T_i^-7 c_i' Q c_i`` of a QP point z."""
        z = np.asarray(z, dtype=float)
        full = self.P + sp.triu(self.P, 1).T
        return float(0.5 * z @ (full @ z) * self.objective_weight)


# ----------------------------------------------------------------------------------------------
# Problem assembly
# ----------------------------------------------------------------------------------------------


def _as_points(name: str, value: object, min_rows: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < min_rows:
        raise ValueError(f"{name} must have shape (N >= {min_rows}, 2), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name} must be finite, got {arr[tuple(bad)]} at index {tuple(bad)}")
    return arr


def _as_tangent(name: str, value: object) -> np.ndarray | None:
    if value is None:
        return None
    t = np.asarray(value, dtype=float).ravel()
    if t.shape != (2,) or not np.all(np.isfinite(t)):
        raise ValueError(f"{name} must be a finite 2-vector, got {value!r}")
    norm = float(np.linalg.norm(t))
    if norm < 1e-9:
        raise ValueError(f"{name} must have non-zero length, got {value!r}")
    return t / norm


class _Problem:
    """Everything fixed for one call; assembles QPs for a given sample set and bounds."""

    def __init__(
        self,
        waypoints: object,
        durations: object,
        start_tangent: object,
        end_tangent: object,
        reference: object,
        lateral_bounds: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None,
        settings: MinSnapSettings,
        fix_interior: bool,
        basis: PolynomialBasis | None = None,
        knot_arclength: object = None,
    ) -> None:
        if not isinstance(settings, MinSnapSettings):
            raise ValueError(f"settings must be a MinSnapSettings, got {type(settings).__name__}")
        self.st = settings
        self.lon_margin_m = 0.0  # longitudinal corridor tightening of a refinement (minimum_snap)
        self.check_frame: tuple | None = None  # the dense check grid's frame and corridor (check)
        knots = _as_points("waypoints", waypoints, 2)
        steps = np.linalg.norm(np.diff(knots, axis=0), axis=1)
        if np.any(steps <= 1e-9):
            i = int(np.argmax(steps <= 1e-9))
            raise ValueError(f"waypoints[{i}] and waypoints[{i + 1}] coincide: {knots[i]}")
        self.knots = knots
        self.k = knots.shape[0] - 1
        self.n = settings.degree
        self.fix_interior = bool(fix_interior)
        self.t0 = _as_tangent("start_tangent", start_tangent)
        self.t1 = _as_tangent("end_tangent", end_tangent)

        if reference is None:
            self.ref = _Reference.from_points(knots)
            self.S = np.concatenate([[0.0], np.cumsum(steps)])
        else:
            ref_pts = _as_points("reference", reference, 2)
            self.ref = _Reference.from_points(ref_pts)
            if knot_arclength is None:
                S, dist = self.ref.project_monotone(knots)
            else:
                S = np.asarray(knot_arclength, dtype=float).ravel()
                if S.shape != (len(knots),) or not np.all(np.isfinite(S)):
                    raise ValueError(f"knot_arclength must be {len(knots)} finite arc lengths, "
                                     f"got shape {S.shape}")
                dist = np.hypot(*(self.ref.frame(S)[0] - knots).T)
            worst = int(np.argmax(dist))
            if dist[worst] > settings.knot_tolerance_m:
                raise ValueError(
                    f"waypoints[{worst}] lies {dist[worst]:.4g} m from the reference "
                    f"(settings.knot_tolerance_m={settings.knot_tolerance_m}); knots must lie on it"
                )
            dS = np.diff(S)
            if np.any(dS <= 1e-9):
                i = int(np.argmax(dS <= 1e-9))
                raise ValueError(
                    f"waypoints[{i}] and waypoints[{i + 1}] project to the same or decreasing "
                    f"reference arc length ({S[i]:.6g}, {S[i + 1]:.6g}); knots must be in order"
                )
            self.S = S

        if durations is None:
            self.T = np.diff(self.S)
        else:
            T = np.asarray(durations, dtype=float).ravel()
            if T.shape != (self.k,):
                raise ValueError(f"durations must have shape ({self.k},), got {T.shape}")
            if not np.all(np.isfinite(T)) or np.any(T <= 0):
                i = int(np.argmax(~np.isfinite(T) | (T <= 0)))
                raise ValueError(f"durations must be finite and > 0, got durations[{i}]={T[i]}")
            self.T = T

        if lateral_bounds is not None and not callable(lateral_bounds):
            raise ValueError(f"lateral_bounds must be callable or None, got {lateral_bounds!r}")
        self.lateral_bounds = lateral_bounds
        hs = float(settings.corridor_half_size_m)
        self.axis = settings.corridor_frame == "axis"
        if self.axis:
            self.has_corridor = math.isfinite(hs)
            self.corridor_rows = 2 if self.has_corridor else 0
            self.has_lon = False
        else:
            self.has_lon = math.isfinite(hs)
            self.has_lat = lateral_bounds is not None or math.isfinite(hs)
            self.has_corridor = self.has_lat or self.has_lon
            self.corridor_rows = int(self.has_lat) + int(self.has_lon)
        self.kmax = settings.curvature_max
        self.sound = self.kmax is not None and settings.curvature_method == "sound"
        self.paper = self.kmax is not None and settings.curvature_method == "paper"
        self.half_poly = settings.polygon_sides // 2
        ang = (2 * np.arange(self.half_poly) + 1) * np.pi / settings.polygon_sides
        self.poly_normals = np.stack([np.cos(ang), np.sin(ang)], axis=1)  # (N/2, 2)
        self.poly_factor = math.cos(math.pi / settings.polygon_sides)
        # sound curvature: speed row, 2 rows r''(tau_j) - a_j = 0 on auxiliary variables a_j,
        # and the polygon rows on a_j alone (2 non-zeros each instead of 2(n+1))
        self.aux_per_sample = 2 if (self.sound and settings.acceleration_variables) else 0
        self.rows_per_sample = self.corridor_rows + (
            (1 + self.aux_per_sample + self.half_poly) if self.sound else 0
        )

        # QP variables: Bezier control points (deviation from the chord's), better conditioned
        # than monomial coefficients; results are converted back (c = M b per segment)
        if basis is None:
            basis = PolynomialBasis.of(self.n, settings.check_points_per_segment)
        elif basis.degree != self.n or basis.check_points != settings.check_points_per_segment:
            raise ValueError(
                f"basis is for degree {basis.degree} / {basis.check_points} check points, the "
                f"settings ask for {self.n} / {settings.check_points_per_segment}")
        self.basis = basis
        self.M = basis.M
        self.ncoef = self.k * (self.n + 1) * 2
        frac = np.arange(self.n + 1) / self.n
        off = knots[:-1, None, :] + frac[None, :, None] * (knots[1:] - knots[:-1])[:, None, :]
        self.offset = off.ravel()
        self.Tref = float(np.median(self.T))
        self.P = self._cost()
        self.Aeq, self.beq = self._equalities()
        self.shift = np.zeros(0)

    # -- cost -----------------------------------------------------------------------------
    def _cost(self) -> sp.csc_matrix:
        """Block-diagonal snap cost: the constant Bezier block of :class:`PolynomialBasis` per
        segment and coordinate, weighted by ``T^-7``; written straight into CSC arrays."""
        b = self.basis
        w = 2.0 * self.st.cost_scale * (self.T / self.Tref) ** -7.0  # OSQP minimises 1/2 z'Pz
        width = 2 * (self.n + 1)
        rows = (np.arange(self.k)[:, None] * width + b.cost_rows[None, :]).ravel()
        vals = (w[:, None] * b.cost_vals[None, :]).ravel()
        counts = np.tile(b.cost_counts, self.k)
        indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        # true objective = sum T^-7 c'Qc = (1/2 z'Pz) * objective_weight
        self.objective_weight = self.Tref**-7.0 / self.st.cost_scale
        return sp.csc_matrix((vals, rows, indptr), shape=(self.ncoef,) * 2)

    # -- equalities (eq. 4-6) ----------------------------------------------------------------
    def _equalities(self) -> tuple[sp.csr_matrix, np.ndarray]:
        """Eq. 4-6 rows: each row is ``scale * d^r/dtau^r`` of one coordinate of one segment at
        tau = 0 or 1 (minus the same of the next segment for continuity). Row order: end
        positions, start / end derivatives, continuity per order, pinned knots; within a group
        the x rows, then the y rows. Exact zeros are not stored. The sparsity is the cached
        :class:`_EqualityPattern` of the structure; only the values are computed here."""
        pat = _equality_pattern(self.n, self.k, self.t0 is not None, self.t1 is not None,
                                self.st.continuity, self.fix_interior)
        self.eq_pattern = pat
        data = pat.scales(self.T)[pat.scale_of] * pat.const
        A = sp.csr_matrix((data, pat.indices, pat.indptr), shape=pat.shape)
        no_tan = np.zeros(2)
        rhs = np.concatenate([[0.0], self.knots.ravel(), no_tan if self.t0 is None else self.t0,
                              no_tan if self.t1 is None else self.t1])[pat.rhs_of]
        beq = rhs - A @ self.offset
        return A, beq

    # -- samples -------------------------------------------------------------------------------
    def initial_samples(self) -> tuple[np.ndarray, np.ndarray]:
        L = np.diff(self.S)
        m = np.maximum(1, np.ceil(L / self.st.sample_spacing_m - 1e-9).astype(int))
        seg = np.concatenate([np.repeat(np.arange(self.k), m), [self.k - 1]])
        start = np.concatenate([[0], np.cumsum(m)[:-1]])
        local = np.arange(int(m.sum())) - np.repeat(start, m)
        tau = np.concatenate([local / np.repeat(m, m), [1.0]])
        return seg, tau

    def sample_s(self, seg: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return self.S[seg] + tau * (self.S[seg + 1] - self.S[seg])

    def corridor_bounds(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(right, left) lateral allowance at arc lengths s (path frame)."""
        hs = float(self.st.corridor_half_size_m)
        if self.lateral_bounds is None:
            return np.full(s.shape, hs), np.full(s.shape, hs)
        out = self.lateral_bounds(s)
        try:
            right, left = out
            right = np.broadcast_to(np.asarray(right, dtype=float), s.shape)
            left = np.broadcast_to(np.asarray(left, dtype=float), s.shape)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"lateral_bounds must return (right_m, left_m) arrays of shape {s.shape}"
            ) from exc
        if np.any(np.isnan(right)) or np.any(np.isnan(left)) or np.any(right < 0) or np.any(
            left < 0
        ):
            raise ValueError("lateral_bounds must return non-negative, non-NaN (right_m, left_m)")
        return right, left

    def _sample_bounds(self, m: int, pos: np.ndarray, tan: np.ndarray, nor: np.ndarray,
                       rho: np.ndarray, lat: tuple[np.ndarray, np.ndarray]
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Lower / upper bounds (m, rows_per_sample) of the per-sample rows (see sample_rows)."""
        lo, hi = [], []
        if self.axis and self.has_corridor:
            lo_xy, hi_xy = lat
            for d in range(2):
                lo.append(pos[:, d] + lo_xy[:, d])
                hi.append(pos[:, d] + hi_xy[:, d])
        elif not self.axis:
            if self.has_lat:
                base = nor[:, 0] * pos[:, 0] + nor[:, 1] * pos[:, 1]
                lo.append(base + lat[0])
                hi.append(base + lat[1])
            if self.has_lon:
                base = tan[:, 0] * pos[:, 0] + tan[:, 1] * pos[:, 1]
                hs = float(self.st.corridor_half_size_m) - self.lon_margin_m
                lo.append(base - hs)
                hi.append(base + hs)
        if self.sound:
            lo.append(np.full(m, self.st.speed_floor))
            hi.append(np.full(m, np.inf))
            h = rho * self.poly_factor
            if not self.aux_per_sample:
                lo += [-h] * self.half_poly
                hi += [h] * self.half_poly
            lo += [np.zeros(m)] * self.aux_per_sample
            hi += [np.zeros(m)] * self.aux_per_sample
            if self.aux_per_sample:
                lo += [-h] * self.half_poly
                hi += [h] * self.half_poly
        return np.stack(lo, axis=1), np.stack(hi, axis=1)

    def sample_rows(self, seg: np.ndarray, tau: np.ndarray, rho: np.ndarray,
                    lat: tuple[np.ndarray, np.ndarray], row0: int
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """COO entries and bounds of the per-sample rows, sample-major (vectorised).

        ``lat`` = (lower, upper) of the first corridor row(s): lateral offset (path) or x/y offset
        (axis, arrays of shape (m, 2)).  ``rho`` = |r''| bound per sample (sound curvature).
        Per sample, in order: corridor rows, then (sound) the speed row, the polygon rows on the
        coefficients or the two ``r'' - a = 0`` rows and the polygon rows on ``a``.
        """
        m = len(seg)
        R = self.rows_per_sample
        if m == 0 or R == 0:
            z = np.zeros(0)
            return z.astype(int), z.astype(int), z, z, z
        n1 = self.n + 1
        s = self.sample_s(seg, tau)
        pos, tan = self.ref.frame(s)
        nor = np.stack([-tan[:, 1], tan[:, 0]], axis=1)
        lo, hi = self._sample_bounds(m, pos, tan, nor, rho, lat)
        cols_c = (seg[:, None, None] * n1 + np.arange(n1)[None, :, None]) * 2 + np.arange(2)
        cols_c = cols_c.reshape(m, 2 * n1)  # the coefficients of each sample's segment
        need = {0} if self.has_corridor else set()
        if self.sound:
            need |= {1, 2}
        bm = dict(zip(sorted(need), (b @ self.M for b in _bases(tau, self.n, sorted(need)))))

        def on_coef(b: np.ndarray, w: np.ndarray) -> np.ndarray:  # (m, n1) x (m, 2) -> (m, 2n1)
            return (b[:, :, None] * w[:, None, :]).reshape(m, 2 * n1)

        blocks: list[tuple[np.ndarray, np.ndarray]] = []  # (cols (m, w), vals (m, w))
        if self.axis and self.has_corridor:
            for d in range(2):
                w = np.zeros((m, 2))
                w[:, d] = 1.0
                blocks.append((cols_c, on_coef(bm[0], w)))
        elif not self.axis:
            if self.has_lat:
                blocks.append((cols_c, on_coef(bm[0], nor)))
            if self.has_lon:
                blocks.append((cols_c, on_coef(bm[0], tan)))
        if self.sound:
            T = self.T[seg]
            blocks.append((cols_c, on_coef(bm[1] / T[:, None], tan)))
            b2 = bm[2] / (T**2)[:, None]
            if not self.aux_per_sample:
                for a in self.poly_normals:
                    blocks.append((cols_c, on_coef(b2, np.broadcast_to(a, (m, 2)))))
            aux = self.ncoef + 2 * np.arange(m)[:, None] + np.arange(2)[None, :]  # (m, 2)
            for d in range(self.aux_per_sample):  # T^-2 d2/dtau2 r_d(tau_j) - a_jd = 0
                cols_d = np.hstack([cols_c.reshape(m, n1, 2)[:, :, d], aux[:, d:d + 1]])
                blocks.append((cols_d, np.hstack([b2, -np.ones((m, 1))])))
        rows_l, cols_l, vals_l = [], [], []
        base = row0 + R * np.arange(m)
        for q, (c, v) in enumerate(blocks):
            rows_l.append(np.repeat(base + q, c.shape[1]))
            cols_l.append(c.ravel())
            vals_l.append(np.ascontiguousarray(v).ravel())
        if self.sound and self.aux_per_sample:  # the polygon rows on a_j, all sides at once
            q0 = len(blocks)
            hp = self.half_poly
            rows_l.append(np.repeat((base[:, None] + q0 + np.arange(hp)).ravel(), 2))
            cols_l.append(np.broadcast_to(aux[:, None, :], (m, hp, 2)).ravel())
            vals_l.append(np.broadcast_to(self.poly_normals, (m, hp, 2)).ravel())
        return (np.concatenate(rows_l), np.concatenate(cols_l), np.concatenate(vals_l),
                lo.ravel(), hi.ravel())

    def paper_rows(self, seg: np.ndarray, tau: np.ndarray, row0: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Eq. 14 on consecutive samples, polygon-linearised (inscribed), nonuniform spacing."""
        s = self.sample_s(seg, tau)
        if len(s) < 3:
            z = np.zeros(0)
            return z.astype(int), z.astype(int), z, z, z
        h1 = s[1:-1] - s[:-2]
        h2 = s[2:] - s[1:-1]
        # second difference 2/(h1+h2) * ((p+ - p)/h2 - (p - p-)/h1) approximates r''(s)
        coef = np.stack([2 / (h1 * (h1 + h2)), -2 / (h1 * h2), 2 / (h2 * (h1 + h2))], axis=1)
        n1 = self.n + 1
        b0 = _basis(tau, self.n, 0) @ self.M
        m = len(s) - 2
        rows_l, cols_l, vals_l = [], [], []
        hval = self.kmax * self.poly_factor
        for q, a in enumerate(self.poly_normals):
            for off in range(3):
                idx = np.arange(m) + off
                cols = (seg[idx][:, None, None] * n1 + np.arange(n1)[None, :, None]) * 2 + np.arange(
                    2)
                vals = coef[:, off][:, None, None] * b0[idx][:, :, None] * a[None, None, :]
                rr = row0 + q * m + np.arange(m)
                rows_l.append(np.broadcast_to(rr[:, None, None], cols.shape).ravel())
                cols_l.append(cols.ravel())
                vals_l.append(vals.ravel())
        nrows = m * self.half_poly
        return (np.concatenate(rows_l), np.concatenate(cols_l), np.concatenate(vals_l),
                np.full(nrows, -hval), np.full(nrows, hval))

    def n_total(self, n_samples: int) -> int:
        return self.ncoef + self.aux_per_sample * n_samples

    def padded_P(self, n_samples: int) -> sp.csc_matrix:
        N = self.n_total(n_samples)
        P = self.P
        indptr = np.concatenate([P.indptr, np.full(N - self.ncoef, P.indptr[-1])])
        return sp.csc_matrix((P.data, P.indices, indptr), shape=(N, N))

    def assemble(self, seg: np.ndarray, tau: np.ndarray, rho: np.ndarray,
                 lat: tuple[np.ndarray, np.ndarray]) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
        """OSQP ``A, l, u`` for the sample set; equality rows first, then sample-major rows.
        One COO -> CSC conversion; exact zeros dropped (the pattern is never updated in place)."""
        n_eq = self.Aeq.shape[0]
        N = self.n_total(len(seg))
        r1, c1, v1, l1, u1 = self.sample_rows(seg, tau, rho, lat, 0)
        rows, cols, vals, ls, us = [r1], [c1], [v1], [l1], [u1]
        if self.paper:
            r2, c2, v2, l2, u2 = self.paper_rows(seg, tau, len(l1))
            rows.append(r2)
            cols.append(c2)
            vals.append(v2)
            ls.append(l2)
            us.append(u2)
        rows_a = np.concatenate(rows)
        cols_a = np.concatenate(cols)
        vals_a = np.concatenate(vals)
        keep = vals_a != 0.0
        rows_a, cols_a, vals_a = rows_a[keep], cols_a[keep], vals_a[keep]
        m_ineq = sum(len(x) for x in ls)
        on_coef = cols_a < self.ncoef
        self.shift = np.bincount(rows_a[on_coef], weights=vals_a[on_coef]
                                 * self.offset[cols_a[on_coef]], minlength=m_ineq)
        pat = self.eq_pattern  # the equality entries in row order (as Aeq.tocoo() gives them)
        A = sp.coo_matrix(
            (np.concatenate([self.Aeq.data, vals_a]),
             (np.concatenate([pat.entry_row, rows_a + n_eq]),
              np.concatenate([pat.indices, cols_a]))),
            shape=(n_eq + m_ineq, N)).tocsc()
        l = np.concatenate([self.beq, np.concatenate(ls) - self.shift])
        u = np.concatenate([self.beq, np.concatenate(us) - self.shift])
        return A, l, u

    def bounds_only(self, seg: np.ndarray, tau: np.ndarray, rho: np.ndarray,
                    lat: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """New ``l, u`` for the same rows as the last :meth:`assemble` (no paper rows)."""
        pos, tan = self.ref.frame(self.sample_s(seg, tau))
        nor = np.stack([-tan[:, 1], tan[:, 0]], axis=1)
        lo, hi = self._sample_bounds(len(seg), pos, tan, nor, rho, lat)
        l = np.concatenate([self.beq, lo.ravel() - self.shift])
        u = np.concatenate([self.beq, hi.ravel() - self.shift])
        return l, u

    def aux_values(self, zc: np.ndarray, seg: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Auxiliary accelerations ``r''(tau_j)`` consistent with coefficient deviations zc."""
        if not self.aux_per_sample:
            return np.zeros(0)
        b = (self.offset + zc).reshape(self.k, self.n + 1, 2)
        b2 = _basis(tau, self.n, 2) @ self.M / self.T[seg][:, None] ** 2
        return (b2[:, None, :] @ b[seg])[:, 0, :].ravel()

    def to_monomial(self, zc: np.ndarray) -> np.ndarray:
        b = (self.offset + zc).reshape(self.k, self.n + 1, 2)
        return self.M @ b

    def from_monomial(self, coeffs: np.ndarray) -> np.ndarray:
        b = np.linalg.solve(self.M, coeffs.transpose(1, 0, 2).reshape(self.n + 1, -1))
        return b.reshape(self.n + 1, self.k, 2).transpose(1, 0, 2).ravel() - self.offset

    # -- projection on the equalities ---------------------------------------------------------
    def projector(self) -> Callable[[np.ndarray], np.ndarray]:
        """Minimum-norm correction ``z - A'(AA')^-1 (Az - b)`` onto the equalities. The x and y
        rows carry the same coefficients on the even / odd columns, so ``AA'`` is two copies of
        one small dense block: one Cholesky factor serves both coordinates."""
        Aeq = self.Aeq
        if Aeq.shape[0] == 0:
            return lambda z: z
        pat = self.eq_pattern
        mx = len(pat.x_rows)
        nb, width = pat.blocks.shape
        d = Aeq.data
        gram = np.bincount(pat.gram_at, weights=d[pat.gram_a] * d[pat.gram_b],
                           minlength=nb * width * width)
        gram[pat.pad_at] = 1.0
        try:  # the small blocks of A_x A_x', inverted at once (no threaded LAPACK call)
            inv = np.linalg.inv(gram.reshape(nb, width, width))
            if not np.all(np.isfinite(inv)):
                raise np.linalg.LinAlgError("singular")
        except np.linalg.LinAlgError:  # redundant equalities: least squares
            dense = Aeq.toarray()

            def proj_lstsq(z: np.ndarray) -> np.ndarray:
                return z - np.linalg.lstsq(dense, dense @ z - self.beq, rcond=None)[0]

            return proj_lstsq
        xr, yr, blocks = pat.x_rows, pat.y_rows, pat.blocks
        AeqT = Aeq.T
        w_full = np.zeros(Aeq.shape[0])
        rb = np.zeros((mx + 1, 2))  # the last row: the padding's (zero) residual
        wb = np.zeros((mx + 1, 2))

        def proj(z: np.ndarray) -> np.ndarray:
            r = Aeq @ z - self.beq
            rb[:mx, 0], rb[:mx, 1] = r[xr], r[yr]
            wb[blocks] = inv @ rb[blocks]  # (b, B, B) @ (b, B, 2)
            w_full[xr], w_full[yr] = wb[:mx, 0], wb[:mx, 1]
            return z - AeqT @ w_full

        return proj

    # -- dense verification ---------------------------------------------------------------------
    def check(self, coeffs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact curvature and corridor violation on a dense grid: (tau (C,), kappa (k, C), viol)."""
        C = self.st.check_points_per_segment
        tau = self.basis.check_tau
        b0, b1, b2 = self.basis.check_rows  # (C, n1) monomial rows of d^r/dtau^r, r = 0, 1, 2
        p = b0 @ coeffs  # (k, C, 2)
        v = (b1 @ coeffs) / self.T[:, None, None]
        a = (b2 @ coeffs) / self.T[:, None, None] ** 2
        spd = np.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2)
        cross = np.abs(v[..., 0] * a[..., 1] - v[..., 1] * a[..., 0])
        with np.errstate(divide="ignore", invalid="ignore"):
            kappa = np.where(spd > 1e-12, cross / np.maximum(spd, 1e-300) ** 3, np.inf)
        viol = np.zeros((self.k, C))
        if self.has_corridor:
            if self.check_frame is None:  # the grid and its corridor are the same every round
                s = self.S[:-1, None] + tau[None, :] * np.diff(self.S)[:, None]
                pos, tan = self.ref.frame(s)
                bounds = None
                if not self.axis and self.has_lat:
                    right, left = self.corridor_bounds(s.ravel())
                    bounds = (right.reshape(s.shape), left.reshape(s.shape))
                self.check_frame = (pos, tan, bounds)
            pos, tan, bounds = self.check_frame
            dp = p - pos
            hs = float(self.st.corridor_half_size_m)
            if self.axis:
                viol = np.max(np.abs(dp) - hs, axis=2)
            else:
                if self.has_lat:
                    lat = dp[..., 1] * tan[..., 0] - dp[..., 0] * tan[..., 1]
                    right, left = bounds
                    viol = np.maximum(lat - left, -right - lat)
                if self.has_lon:
                    lon = np.abs(dp[..., 0] * tan[..., 0] + dp[..., 1] * tan[..., 1]) - hs
                    viol = np.maximum(viol, lon)
            viol = np.maximum(viol, 0.0)
        return tau, kappa, viol


def _peaks(values: np.ndarray, threshold: float) -> list[tuple[int, float]]:
    """(segment, tau) of local maxima above threshold on each segment's uniform grid, with a
    parabolic refinement of the peak position."""
    k, C = values.shape
    h = 1.0 / (C - 1)
    out = []
    left = np.concatenate([np.full((k, 1), -np.inf), values[:, :-1]], axis=1)
    right = np.concatenate([values[:, 1:], np.full((k, 1), -np.inf)], axis=1)
    mask = (values > threshold) & (values >= left) & (values >= right)
    for i, c in np.argwhere(mask):
        tau = c * h
        if 0 < c < C - 1:
            e0, em, ep = values[i, c], values[i, c - 1], values[i, c + 1]
            den = em - 2 * e0 + ep
            if np.isfinite(den) and den < 0:
                tau += h * float(np.clip(0.5 * (em - ep) / den, -1.0, 1.0))
        out.append((int(i), float(np.clip(tau, 0.0, 1.0))))
    return out


def _coefficients_from(warm: object, shape: tuple[int, int, int]) -> np.ndarray | None:
    if warm is None:
        return None
    c = warm.coefficients if isinstance(warm, MinSnapResult) else np.asarray(warm, dtype=float)
    if c.shape != shape:
        raise ValueError(f"warm_start coefficients must have shape {shape}, got {c.shape}")
    if not np.all(np.isfinite(c)):
        return None
    return c


def build_qp(
    waypoints: np.ndarray,
    *,
    durations: np.ndarray | None = None,
    start_tangent: np.ndarray | None = None,
    end_tangent: np.ndarray | None = None,
    reference: np.ndarray | None = None,
    lateral_bounds: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
    settings: MinSnapSettings = MinSnapSettings(),
    fix_interior: bool = False,
    basis: PolynomialBasis | None = None,
    knot_arclength: np.ndarray | None = None,
) -> MinSnapQP:
    """The QP :func:`minimum_snap` solves first (before any refinement), for other backends."""
    pb = _Problem(waypoints, durations, start_tangent, end_tangent, reference, lateral_bounds,
                  settings, fix_interior, basis, knot_arclength)
    seg, tau = pb.initial_samples()
    rho, lat = _initial_bounds(pb, seg, tau)
    A, l, u = pb.assemble(seg, tau, rho, lat)
    return MinSnapQP(
        P=pb.padded_P(len(seg)), A=A, l=l, u=u, n_coef=pb.ncoef, n_eq=pb.Aeq.shape[0],
        rows_per_sample=pb.rows_per_sample, sample_segment=seg, sample_tau=tau,
        sample_s=pb.sample_s(seg, tau), objective_weight=pb.objective_weight,
        offset=pb.offset.copy(), bernstein_to_monomial=pb.M.copy(), shape=(pb.k, pb.n + 1, 2),
    )


def _tighten(lat: tuple[np.ndarray, np.ndarray], margin_m: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """Lateral bounds moved ``margin_m`` inwards on both sides (never past their middle)."""
    lo, hi = lat
    mid = 0.5 * (lo + hi)
    return np.minimum(lo + margin_m, mid), np.maximum(hi - margin_m, mid)


def _initial_bounds(pb: _Problem, seg: np.ndarray, tau: np.ndarray
                    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    m = len(seg)
    rho = np.full(m, (pb.kmax or 0.0) * pb.st.speed_floor**2)
    hs = float(pb.st.corridor_half_size_m)
    if pb.axis:
        lat = (np.full((m, 2), -hs), np.full((m, 2), hs))
    elif pb.has_lat:
        right, left = pb.corridor_bounds(pb.sample_s(seg, tau))
        lat = (-np.asarray(right, dtype=float).copy(), np.asarray(left, dtype=float).copy())
    else:
        lat = (np.zeros(m), np.zeros(m))
    return rho, lat


def minimum_snap(
    waypoints: np.ndarray,
    *,
    durations: np.ndarray | None = None,
    start_tangent: np.ndarray | None = None,
    end_tangent: np.ndarray | None = None,
    reference: np.ndarray | None = None,
    lateral_bounds: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
    settings: MinSnapSettings = MinSnapSettings(),
    warm_start: MinSnapResult | np.ndarray | None = None,
    fix_interior: bool = False,
    basis: PolynomialBasis | None = None,
    knot_arclength: np.ndarray | None = None,
    iteration_budget: int | None = None,
) -> MinSnapResult:
    """Minimum-snap path through / near ``waypoints`` (see the module docstring).

    waypoints: (N >= 2, 2) knots, on ``reference`` if one is given (default: their polyline).
    durations: (N-1,) segment parameter lengths ``T_i``; default the reference arc length between
        knots (arc-length parametrisation, which the curvature rows assume for tightness).
    start_tangent / end_tangent: direction vectors (normalised here); None leaves that end's
        derivatives free.  Ends are always pinned to the first / last knot.
    lateral_bounds: ``f(s) -> (right_m, left_m)`` allowed offsets in the path frame.
    warm_start: a previous result (or its coefficients) of the same shape.
    fix_interior: pin the interior knots (classic min-snap through waypoints).
    basis: the degree's constants (:class:`PolynomialBasis`), reused by a caller that solves many.
    knot_arclength: (N,) arc lengths of the knots along ``reference`` when the caller knows them
        (skips the projection; still checked against ``knot_tolerance_m``).
    iteration_budget: most OSQP iterations over all refinement rounds (each solve also stops at
        ``settings.max_iter``); spent, the status says so (a failure, never an unchecked result).
    Raises ValueError on bad input; solver trouble is reported in ``status``, never raised.
    Timings: ``build_time_ms`` (problem, rows, OSQP set-up / update), ``solve_time_ms`` (OSQP),
    ``check_time_ms`` (projection onto the equalities, dense checks, refinement bookkeeping).
    """
    t_start = time.perf_counter()
    pb = _Problem(waypoints, durations, start_tangent, end_tangent, reference, lateral_bounds,
                  settings, fix_interior, basis, knot_arclength)
    st = settings
    shape = (pb.k, pb.n + 1, 2)
    warm = _coefficients_from(warm_start, shape)
    seg, tau = pb.initial_samples()
    rho, lat = _initial_bounds(pb, seg, tau)
    project: Callable[[np.ndarray], np.ndarray] | None = None
    opts = dict(
        eps_abs=st.eps_abs, eps_rel=st.eps_rel, max_iter=st.max_iter, polishing=False,
        warm_starting=True, verbose=False, scaling=st.osqp_scaling, rho=st.osqp_rho,
        alpha=st.osqp_alpha, check_termination=st.osqp_check_termination,
        check_dualgap=int(st.osqp_check_dualgap),
    )
    build_s = time.perf_counter() - t_start
    solve_s = 0.0
    check_s = 0.0
    iterations = 0
    zc_prev = None if warm is None else pb.from_monomial(warm)
    y_prev: np.ndarray | None = None
    solver: osqp.OSQP | None = None
    n_con = 0
    need_setup = True
    refinements = 0
    last: dict[str, float] = {}
    coeffs = np.full(shape, np.nan)
    margin_m = 0.0

    def result(status: str, kmax_found: float, viol: float, obj: float, eq_res: float
               ) -> MinSnapResult:
        return MinSnapResult(
            status=status, coefficients=coeffs, durations=pb.T.copy(), iterations=iterations,
            refinements=refinements, solve_time_ms=1e3 * solve_s, build_time_ms=1e3 * build_s,
            check_time_ms=1e3 * check_s,
            n_variables=pb.n_total(len(seg)), n_constraints=n_con, objective=obj,
            max_curvature=kmax_found, max_corridor_violation_m=viol,
            reference_arclength=pb.S.copy(), n_samples=len(seg), equality_residual=eq_res,
            curvature_max=pb.kmax,
        )

    kmax_lim = None if pb.kmax is None else pb.kmax * (1.0 + st.curvature_tolerance)
    for round_ in range(st.max_refinements + 1):
        refinements = round_
        left = st.max_iter if iteration_budget is None else min(st.max_iter,
                                                                iteration_budget - iterations)
        if left <= 0:
            return result(f"iteration budget exhausted: {iterations} OSQP iterations spent of "
                          f"{iteration_budget}", math.inf, math.inf, math.inf, math.inf)
        t0 = time.perf_counter()
        if need_setup:
            A, l, u = pb.assemble(seg, tau, rho, lat)
            n_con = int(A.shape[0])
            solver = osqp.OSQP(algebra=_OSQP_ALGEBRA)
            solver.setup(pb.padded_P(len(seg)), np.zeros(A.shape[1]), A, l, u,
                         **{**opts, "max_iter": left})
            if zc_prev is not None:
                x0 = np.concatenate([zc_prev, pb.aux_values(zc_prev, seg, tau)])
                if y_prev is not None and len(y_prev) == n_con:
                    solver.warm_start(x=x0, y=y_prev)
                else:
                    solver.warm_start(x=x0)
        else:
            l, u = pb.bounds_only(seg, tau, rho, lat)
            solver.update(l=l, u=u)
            solver.update_settings(max_iter=left)
        t1 = time.perf_counter()
        build_s += t1 - t0
        res = solver.solve(raise_error=False)
        solve_s += time.perf_counter() - t1
        iterations += int(res.info.iter)
        if res.info.status != "solved":
            x = None if res.x is None else np.array(res.x, dtype=float)
            if x is not None and np.all(np.isfinite(x)):
                coeffs = pb.to_monomial(x[: pb.ncoef])
            return result(f"osqp: {res.info.status}", math.inf, math.inf, math.inf, math.inf)
        t2 = time.perf_counter()
        x = np.array(res.x, dtype=float)
        if project is None:
            project = pb.projector()
        zc = project(x[: pb.ncoef])
        coeffs = pb.to_monomial(zc)
        eq_res = float(np.max(np.abs(pb.Aeq @ zc - pb.beq))) if pb.Aeq.shape[0] else 0.0
        obj = float(0.5 * zc @ (pb.P @ zc + pb.P.T @ zc - pb.P.diagonal() * zc)
                    * pb.objective_weight)
        tau_c, kappa, viol = pb.check(coeffs)
        kap_found = float(np.max(kappa))
        viol_found = float(np.max(viol))
        curv_bad = kmax_lim is not None and kap_found > kmax_lim
        corr_bad = viol_found > st.corridor_tolerance_m
        last = dict(kap=kap_found, viol=viol_found, obj=obj, eq=eq_res)
        check_s += time.perf_counter() - t2
        if not curv_bad and not corr_bad:
            return result("solved", kap_found, viol_found, obj, eq_res)
        if pb.paper or round_ == st.max_refinements:
            break
        # ---- tighten locally and re-solve ----
        t3 = time.perf_counter()
        new_seg: list[int] = []
        new_tau: list[float] = []
        changed_bounds = False
        grid = len(tau_c) - 1
        for bad, values, limit in ((curv_bad, kappa, kmax_lim),
                                   (corr_bad, viol, st.corridor_tolerance_m)):
            if not bad:
                continue
            for i, tv in _peaks(values, limit):
                mine = np.flatnonzero(seg == i)
                dist = np.abs(tau[mine] - tv) * pb.T[i]
                j = int(np.argmin(dist))
                if dist[j] > 1e-6:  # no sample there yet: add one
                    new_seg.append(i)
                    new_tau.append(tv)
                    continue
                found = float(values[i, int(np.clip(round(tv * grid), 0, grid))])
                jj = mine[j]
                if values is kappa:  # a sample is there: shrink its polygon
                    rho[jj] *= (pb.kmax / max(found, pb.kmax)) * (1.0 - 1e-3)
                else:  # shrink its corridor
                    shrink = 2.0 * found + 1e-5
                    lo, hi = lat
                    mid = 0.5 * (lo[jj] + hi[jj])
                    lo[jj] = np.minimum(lo[jj] + shrink, mid)
                    hi[jj] = np.maximum(hi[jj] - shrink, mid)
                changed_bounds = True
        zc_prev = zc
        y_prev = np.array(res.y, dtype=float)
        if corr_bad and round_ >= st.corridor_margin_round:
            step_m = viol_found + 1e-4
            margin_m += step_m
            lat = _tighten(lat, step_m)
            pb.lon_margin_m = min(margin_m, 0.5 * st.corridor_half_size_m)
            changed_bounds = True
        if new_seg:
            ns = np.asarray(new_seg, dtype=int)
            nt = np.asarray(new_tau, dtype=float)
            rho_new, lat_new = _initial_bounds(pb, ns, nt)
            if margin_m > 0.0:
                lat_new = _tighten(lat_new, margin_m)
            seg = np.concatenate([seg, ns])
            tau = np.concatenate([tau, nt])
            rho = np.concatenate([rho, rho_new])
            lat = (np.concatenate([lat[0], lat_new[0]]), np.concatenate([lat[1], lat_new[1]]))
            y_prev = np.concatenate([y_prev, np.zeros(len(ns) * pb.rows_per_sample)])
            need_setup = True
        elif changed_bounds:
            need_setup = False
        check_s += time.perf_counter() - t3
        if not new_seg and not changed_bounds:  # nothing left to tighten: stop honestly
            break

    reasons = []
    if kmax_lim is not None and last["kap"] > kmax_lim:
        how = ("(curvature_method='paper' bounds no curvature)" if pb.paper
               else f"after {refinements} refinements")
        reasons.append(f"curvature not met {how}: max {last['kap']:.6g} > K_max {pb.kmax:.6g}")
    if last["viol"] > st.corridor_tolerance_m:
        reasons.append(f"corridor not met after {refinements} refinements: "
                       f"max violation {last['viol']:.4g} m")
    return result("; ".join(reasons) or "not converged", last["kap"], last["viol"], last["obj"],
                  last["eq"])

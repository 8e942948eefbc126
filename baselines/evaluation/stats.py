"""Leaderboard statistics in plain numpy (floor 7; no pandas, no rliable).

Everything here is a pure function of its inputs; randomness comes from a seed argument (a fixed
default), so two calls with the same arguments return the same numbers.

- :func:`wilson_interval`: Wilson score 95 % interval of a binomial rate.
- :func:`iqm`: interquartile mean (the 25 %-trimmed mean of rliable / ``scipy.stats.trim_mean``).
- :func:`bootstrap_ci`: stratified percentile-bootstrap interval of a statistic (mean, IQM, rate).
- :func:`paired_bootstrap_diff`: stratified paired bootstrap of ``stat(a) - stat(b)`` over the
  same episodes.
- :func:`probability_of_improvement`: ``P(X_a < X_b) + 0.5 P(X_a = X_b)`` over paired episodes
  (lower is better), with a paired bootstrap interval.
- :func:`performance_profile`: fraction of episodes whose value is below each threshold.

Values may be 1-D (one per episode) or 2-D ``(n_episodes, n_members)``: the rows are the unit of
resampling (a scenario) and the columns are pooled (e.g. the training seeds of a learned agent,
all evaluated on the same scenarios). NaN values are dropped from a statistic; an all-NaN
input gives NaN statistics (never a silent number).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "DEFAULT_RESAMPLES",
    "DEFAULT_SEED",
    "STATISTICS",
    "bootstrap_ci",
    "iqm",
    "paired_bootstrap_diff",
    "performance_profile",
    "probability_of_improvement",
    "stratified_indices",
    "wilson_interval",
]

DEFAULT_RESAMPLES = 2000
DEFAULT_SEED = 0
Z95 = 1.959963984540054  # two-sided 95 % normal quantile


# --------------------------------------------------------------------------------------- rates
def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (default 95 %).

    ``(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)``; ``n == 0`` gives (nan, nan).
    """
    if isinstance(k, bool) or isinstance(n, bool):
        raise ValueError(f"k and n must be integers, got k={k!r}, n={n!r}")
    k, n = int(k), int(n)
    if n < 0 or k < 0 or k > n:
        raise ValueError(f"wilson_interval needs 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n)) / denom
    lo = 0.0 if k == 0 else max(0.0, centre - half)  # exact at the edges (no rounding residue)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


# ----------------------------------------------------------------------------------- statistics
def _trim_count(n: int) -> int:
    return math.floor(0.25 * n)


def iqm(values: ArrayLike) -> float:
    """Interquartile mean: the mean of the values left after removing ``floor(n/4)`` of the
    smallest and of the largest (``scipy.stats.trim_mean(x, 0.25)``). NaNs are dropped."""
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan
    x = np.sort(x)
    k = _trim_count(x.size)
    return float(x[k : x.size - k].mean())


def _mean(values: ArrayLike) -> float:
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else math.nan


STATISTICS: dict[str, Callable[[ArrayLike], float]] = {"mean": _mean, "iqm": iqm}


def _rowwise(stat: str, m: np.ndarray) -> np.ndarray:
    """The statistic of every row of a (B, n) matrix (NaN-aware, vectorised)."""
    if stat not in STATISTICS:
        raise ValueError(f"stat must be one of {sorted(STATISTICS)}, got {stat!r}")
    finite = np.isfinite(m)
    if finite.all():
        if stat == "mean":
            return m.mean(axis=1)
        s = np.sort(m, axis=1)
        k = _trim_count(m.shape[1])
        return s[:, k : m.shape[1] - k].mean(axis=1)
    # rows with NaNs: the per-row finite count differs, so fall back to a loop over rows
    fn = STATISTICS[stat]
    return np.array([fn(row) for row in m])


# ------------------------------------------------------------------------------------ bootstrap
def _as_matrix(values: ArrayLike, name: str = "values") -> np.ndarray:
    x = np.asarray(values, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2:
        raise ValueError(f"{name} must be 1-D (episodes) or 2-D (episodes, members), got {x.shape}")
    return x


def stratified_indices(
    strata: Sequence[Any] | None, n: int, resamples: int, rng: np.random.Generator
) -> np.ndarray:
    """A (resamples, n) matrix of row indices, resampled with replacement *within* each stratum
    (every resample keeps each stratum's size). ``strata=None``: one stratum."""
    if strata is None:
        return rng.integers(0, n, size=(resamples, n))
    labels = np.asarray([str(s) for s in strata])
    if labels.shape != (n,):
        raise ValueError(f"strata must have one label per episode ({n}), got {labels.shape}")
    out = np.empty((resamples, n), dtype=np.int64)
    col = 0
    for lab in sorted(set(labels.tolist())):  # sorted: independent of the episodes' order
        idx = np.flatnonzero(labels == lab)
        draw = rng.integers(0, idx.size, size=(resamples, idx.size))
        out[:, col : col + idx.size] = idx[draw]
        col += idx.size
    return out


def _percentile_ci(samples: np.ndarray, level: float) -> tuple[float, float]:
    s = samples[np.isfinite(samples)]
    if s.size == 0:
        return (math.nan, math.nan)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(s, [alpha, 1.0 - alpha])
    return (float(lo), float(hi))


def _resampled_stat(stat: str, x: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """stat over the pooled members of the resampled rows, for every resample."""
    b = idx.shape[0]
    m = x[idx].reshape(b, -1)  # (B, n * members)
    return _rowwise(stat, m)


def bootstrap_ci(
    values: ArrayLike,
    stat: str = "mean",
    strata: Sequence[Any] | None = None,
    resamples: int = DEFAULT_RESAMPLES,
    seed: int = DEFAULT_SEED,
    level: float = 0.95,
) -> tuple[float, float]:
    """Percentile-bootstrap interval of ``stat`` ("mean" or "iqm") of ``values``.

    Episodes (rows) are resampled with replacement within ``strata`` (one label per row; e.g. the
    scenario's difficulty), members (columns) are pooled. Fixed ``seed``: reproducible.
    """
    x = _as_matrix(values)
    if x.shape[0] == 0 or not np.isfinite(x).any():
        return (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    idx = stratified_indices(strata, x.shape[0], int(resamples), rng)
    return _percentile_ci(_resampled_stat(stat, x, idx), level)


def paired_bootstrap_diff(
    a: ArrayLike,
    b: ArrayLike,
    stat: str = "mean",
    strata: Sequence[Any] | None = None,
    resamples: int = DEFAULT_RESAMPLES,
    seed: int = DEFAULT_SEED,
    level: float = 0.95,
) -> dict[str, Any]:
    """Paired bootstrap of ``stat(a) - stat(b)``: rows of ``a`` and ``b`` are the same episodes
    (scenarios), resampled jointly (within ``strata``). Returns ``{"diff", "ci95"}``; ``diff`` is
    the point estimate on the original episodes. Rows where either side is all-NaN are dropped
    (and their stratum labels with them).
    """
    xa, xb = _as_matrix(a, "a"), _as_matrix(b, "b")
    if xa.shape[0] != xb.shape[0]:
        raise ValueError(
            f"paired samples need the same episodes, got {xa.shape[0]} and {xb.shape[0]}"
        )
    keep = np.isfinite(xa).any(axis=1) & np.isfinite(xb).any(axis=1)
    xa, xb = xa[keep], xb[keep]
    labels = None if strata is None else [s for s, k in zip(strata, keep) if k]
    if xa.shape[0] == 0:
        return {"diff": math.nan, "ci95": [math.nan, math.nan], "n": 0}
    fn = STATISTICS[stat]
    diff = fn(xa) - fn(xb)
    rng = np.random.default_rng(seed)
    idx = stratified_indices(labels, xa.shape[0], int(resamples), rng)
    samples = _resampled_stat(stat, xa, idx) - _resampled_stat(stat, xb, idx)
    lo, hi = _percentile_ci(samples, level)
    return {"diff": float(diff), "ci95": [lo, hi], "n": int(xa.shape[0])}


def _poi_rows(xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
    """Per-episode P(X_a < X_b) + 0.5 P(=) over all member pairs of that episode."""
    da = xa[:, :, None]
    db = xb[:, None, :]
    valid = np.isfinite(da) & np.isfinite(db)
    score = np.where(da < db, 1.0, np.where(da == db, 0.5, 0.0))
    score = np.where(valid, score, 0.0)
    count = valid.sum(axis=(1, 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, score.sum(axis=(1, 2)) / np.maximum(count, 1), np.nan)


def probability_of_improvement(
    a: ArrayLike,
    b: ArrayLike,
    strata: Sequence[Any] | None = None,
    resamples: int = DEFAULT_RESAMPLES,
    seed: int = DEFAULT_SEED,
    level: float = 0.95,
) -> dict[str, Any]:
    """Probability that agent ``a`` does better (lower) than ``b`` on the same episode:
    ``mean over episodes of [x_a < x_b] + 0.5 [x_a == x_b]`` (members of an episode compared
    pairwise). Returns ``{"value", "ci95"}`` (paired, stratified bootstrap over episodes)."""
    xa, xb = _as_matrix(a, "a"), _as_matrix(b, "b")
    if xa.shape[0] != xb.shape[0]:
        raise ValueError(
            f"paired samples need the same episodes, got {xa.shape[0]} and {xb.shape[0]}"
        )
    rows = _poi_rows(xa, xb)
    keep = np.isfinite(rows)
    rows = rows[keep]
    if rows.size == 0:
        return {"value": math.nan, "ci95": [math.nan, math.nan]}
    labels = None if strata is None else [s for s, k in zip(strata, keep) if k]
    rng = np.random.default_rng(seed)
    idx = stratified_indices(labels, rows.size, int(resamples), rng)
    lo, hi = _percentile_ci(rows[idx].mean(axis=1), level)
    return {"value": float(rows.mean()), "ci95": [lo, hi]}


def performance_profile(values: ArrayLike, thresholds: ArrayLike) -> np.ndarray:
    """Fraction of episodes with value strictly below each threshold (NaN episodes count as not
    below: an episode without a value never passes)."""
    x = np.asarray(values, dtype=float).ravel()
    t = np.asarray(thresholds, dtype=float).ravel()
    if x.size == 0:
        return np.full(t.shape, math.nan)
    xf = np.where(np.isfinite(x), x, np.inf)
    return (xf[None, :] < t[:, None]).mean(axis=1)


def t_interval(values: Iterable[float], level: float = 0.95) -> tuple[float, float, float]:
    """(mean, lo, hi): Student-t interval of the mean; NaN bounds for fewer than 2 values."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], float)
    if x.size == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(x.mean())
    if x.size < 2:
        return (mean, math.nan, math.nan)
    from scipy import stats as sps

    half = float(sps.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    return (mean, mean - half, mean + half)

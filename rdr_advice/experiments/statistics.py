"""Means with 95% confidence intervals over independent runs, for summaries, claims and plots.

Every interval here is Student's t interval of a mean over runs, computed by
``scipy.stats.t.interval`` with ``n - 1`` degrees of freedom and the standard error
``scipy.stats.sem`` (sample standard deviation, ``ddof=1``, over ``sqrt(n)``). It is exact
arithmetic on the inputs, with no random draw, so the same runs always give the same bytes.

Two cases have no interval to estimate, and are never given an invented one:

- **one run**: the interval is ``[mean, mean]`` and :attr:`Interval.exists` is false; reports
  must label it as "1 run: no interval";
- **runs that all agree** (standard error 0): the interval is ``[mean, mean]``; it exists
  (``n >= 2``), the runs simply do not vary.

Definitions used by the summaries (one value per run, then a mean and interval over runs):

``final``
    a run's mean over its last :func:`final_window` episodes (the last 10%, at least 1);
``run``
    a run's mean *per episode* over the whole run (not its total: totals are
    ``total_steps``/``total_interactions`` in the summary);
``converged``
    :func:`convergence_episodes`: the first episode at which a run's moving average of reward
    covers 90% of the way from its first window to its final level.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["CONFIDENCE", "Interval", "mean_interval", "interval_band", "final_window",
           "final_means", "run_means", "convergence_episodes", "intervals_overlap"]

#: the confidence level of every interval
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Interval:
    """A mean over ``n`` runs and its 95% confidence interval ``[lo, hi]``.

    With ``n == 1`` the interval is ``[mean, mean]`` and :attr:`exists` is false.
    """

    mean: float
    lo: float
    hi: float
    n: int

    @property
    def exists(self) -> bool:
        """Whether there is an interval at all (two runs or more)."""
        return self.n >= 2

    def to_json(self, digits: int = 6) -> dict:
        """``{"mean": x, "ci95": [lo, hi]}``, rounded to ``digits`` decimals."""
        return {"mean": _round(self.mean, digits),
                "ci95": [_round(self.lo, digits), _round(self.hi, digits)]}

    @classmethod
    def from_json(cls, data: dict, n: int) -> "Interval":
        """The interval of a ``{"mean", "ci95"}`` object over ``n`` runs."""
        try:
            lo, hi = data["ci95"]
            return cls(float(data["mean"]), float(lo), float(hi), int(n))
        except (KeyError, TypeError, ValueError) as err:
            raise ConfigError(f"not a mean with an interval: {data!r} ({err})") from None


def _round(x: float, digits: int) -> float:
    value = round(float(x), digits)
    return 0.0 if value == 0 else value  # no "-0.0" in the files


def _finite_rows(values, what: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.size == 0 or array.shape[0] == 0:
        raise ConfigError(f"{what}: no runs to average (got an empty array)")
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{what}: the values hold NaN or infinity; an interval needs finite "
                          "values from every run")
    return array


def mean_interval(values: Sequence[float], *, confidence: float = CONFIDENCE,
                  what: str = "mean_interval") -> Interval:
    """The mean of one value per run and its t interval (see the module docstring).

    ``values`` must be finite and non-empty (:class:`ConfigError` otherwise).

    >>> mean_interval([1.0, 2.0, 3.0, 4.0])                          # doctest: +ELLIPSIS
    Interval(mean=2.5, lo=0.44573..., hi=4.55426..., n=4)
    >>> mean_interval([7.0])
    Interval(mean=7.0, lo=7.0, hi=7.0, n=1)
    """
    array = _finite_rows(values, what)
    if array.ndim != 1:
        raise ConfigError(f"{what}: expected one value per run, got shape {array.shape}")
    mean, lo, hi = interval_band(array[:, None], confidence=confidence, what=what)
    return Interval(float(mean[0]), float(lo[0]), float(hi[0]), int(array.shape[0]))


def interval_band(matrix, *, confidence: float = CONFIDENCE, nan_policy: str = "raise",
                  what: str = "interval_band") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column of a ``(runs, points)`` matrix: the mean over runs and its t interval.

    Returns ``(mean, lo, hi)``, each of shape ``(points,)``; where a column has one value, or
    its values agree, ``lo == hi == mean``. With ``nan_policy="raise"`` (the default) every value
    must be finite; with ``"omit"`` NaN marks a run without a value at that point: each column
    uses the runs that have one (its own ``n``), and a column with none gives NaN.
    """
    if not 0.0 < confidence < 1.0:
        raise ConfigError(f"confidence must be in (0, 1), got {confidence!r}")
    if nan_policy not in ("raise", "omit"):
        raise ConfigError(f"nan_policy must be 'raise' or 'omit', got {nan_policy!r}")
    from scipy import stats

    if nan_policy == "raise":
        array = _finite_rows(matrix, what)
    else:
        array = np.asarray(matrix, dtype=float)
        if array.size == 0 or np.any(np.isinf(array)):
            raise ConfigError(f"{what}: expected a non-empty matrix without infinities")
    if array.ndim != 2:
        raise ConfigError(f"{what}: expected a (runs, points) matrix, got shape {array.shape}")
    present = ~np.isnan(array)
    n = present.sum(axis=0)
    total = np.where(present, array, 0.0).sum(axis=0)
    mean = np.divide(total, n, out=np.full(array.shape[1], np.nan), where=n > 0)
    if array.shape[0] < 2:
        return mean, mean.copy(), mean.copy()
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore")  # columns with fewer than two values: handled below
        sem = np.asarray(stats.sem(array, axis=0, ddof=1, nan_policy="omit"), dtype=float)
    varies = (n >= 2) & np.isfinite(sem) & (sem > 0)
    df = np.maximum(n - 1, 1)
    lo, hi = stats.t.interval(confidence, df, loc=np.where(varies, mean, 0.0),
                              scale=np.where(varies, sem, 1.0))
    return mean, np.where(varies, lo, mean), np.where(varies, hi, mean)


def final_window(episodes: int) -> int:
    """How many final episodes make "the final performance": 10% of them (rounded down), at
    least 1."""
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ConfigError(f"episodes must be a positive integer, got {episodes!r}")
    return max(1, int(episodes) // 10)


def final_means(matrix) -> np.ndarray:
    """Each run's (row's) mean over its last :func:`final_window` episodes (columns)."""
    array = np.asarray(matrix, dtype=float)
    if array.ndim != 2 or array.shape[1] == 0:
        raise ConfigError(f"expected a (runs, episodes) matrix, got shape {array.shape}")
    return array[:, -final_window(array.shape[1]):].mean(axis=1)


def run_means(matrix) -> np.ndarray:
    """Each run's (row's) mean per episode over the whole run."""
    array = np.asarray(matrix, dtype=float)
    if array.ndim != 2 or array.shape[1] == 0:
        raise ConfigError(f"expected a (runs, episodes) matrix, got shape {array.shape}")
    return array.mean(axis=1)


def convergence_episodes(reward, *, fraction: float = 0.9) -> np.ndarray:
    """Per run (row of a ``(runs, episodes)`` reward matrix): the episode (1-based) at which it
    converged.

    With ``w = final_window(episodes)``, a run's trailing moving average over ``w`` episodes
    starts at ``start`` (the mean of its first ``w`` episodes) and ends at ``final`` (the mean
    of its last ``w``, the final performance). The run converged at the first episode whose
    moving average has covered ``fraction`` of the way from ``start`` to ``final``
    (``average >= start + fraction * (final - start)``). The last window always qualifies, so
    every run has an episode; a run that did not improve (``final <= start``) converged at
    episode ``w``, its first full window. Lower is earlier.
    """
    if not 0.0 < fraction <= 1.0:
        raise ConfigError(f"fraction must be in (0, 1], got {fraction!r}")
    array = np.asarray(reward, dtype=float)
    if array.ndim != 2 or array.shape[1] == 0:
        raise ConfigError(f"expected a (runs, episodes) matrix, got shape {array.shape}")
    w = final_window(array.shape[1])
    sums = np.cumsum(np.concatenate([np.zeros((array.shape[0], 1)), array], axis=1), axis=1)
    average = (sums[:, w:] - sums[:, :-w]) / w          # (runs, episodes - w + 1)
    start, final = average[:, :1], average[:, -1:]
    target = start + fraction * (final - start)
    # a relative tolerance: the last window must qualify despite rounding in the sums
    reached = average >= target - 1e-9 * np.maximum(1.0, np.abs(target))
    return (np.argmax(reached, axis=1) + w).astype(float)


def intervals_overlap(a: Interval, b: Interval) -> bool:
    """Whether two intervals share a point (touching ends count as overlapping)."""
    if any(math.isnan(x) for x in (a.lo, a.hi, b.lo, b.hi)):
        raise ConfigError("an interval holds NaN")
    return a.lo <= b.hi and b.lo <= a.hi

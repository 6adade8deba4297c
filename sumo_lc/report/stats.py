"""Pure statistics for sweep reports: Wilson score intervals and paired bootstrap intervals.

No pandas here: numbers and numpy arrays in, frozen :class:`Interval` out.

Wilson score interval for a binomial proportion (Wilson 1927), with ``p = k/n`` and
``z`` the standard normal quantile of ``(1 + confidence) / 2``::

    centre = (p + z²/(2n)) / (1 + z²/n)
    half   = z / (1 + z²/n) * sqrt(p(1-p)/n + z²/(4n²))

It stays inside [0, 1] and is sensible at ``k = 0`` or ``k = n``, where the normal (Wald)
interval collapses to a point.

The bootstrap interval of a mean of paired differences is the percentile interval of the
means of ``n_resamples`` resamples drawn with replacement from a ``numpy.random.Generator``
seeded with ``seed``: the same data and seed give the same interval.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from statistics import NormalDist

import numpy as np


@dataclasses.dataclass(frozen=True)
class Interval:
    """A point estimate with a two-sided confidence interval.

    Attributes:
        estimate: the point estimate (a proportion, a mean difference...).
        low, high: interval bounds, ``low <= estimate <= high`` (NaN when undefined).
        confidence: nominal coverage, e.g. 0.95.
    """

    estimate: float
    low: float
    high: float
    confidence: float = 0.95

    @property
    def half_width(self) -> float:
        """Half the interval's width."""
        return 0.5 * (self.high - self.low)

    def contains(self, value: float) -> bool:
        """Whether ``low <= value <= high``."""
        return self.low <= value <= self.high


NAN_INTERVAL = Interval(math.nan, math.nan, math.nan)


def _z(confidence: float) -> float:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence = {confidence!r}: expected a number in (0, 1)")
    return NormalDist().inv_cdf(0.5 * (1.0 + confidence))


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> Interval:
    """Wilson score interval of the proportion ``successes / trials``.

    ``trials == 0`` gives an all-NaN interval (no information). Raises ``ValueError`` for
    negative counts or ``successes > trials``.
    """
    k, n = int(successes), int(trials)
    if n < 0 or k < 0 or k > n:
        raise ValueError(f"wilson_interval({successes}, {trials}): need 0 <= successes <= trials")
    z = _z(confidence)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, confidence)
    p = k / n
    z2n = z * z / n
    centre = (p + 0.5 * z2n) / (1.0 + z2n)
    half = z / (1.0 + z2n) * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n))
    # Clip rounding only: the exact bounds are 0 at k = 0 and 1 at k = n.
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return Interval(p, min(low, p), max(high, p), confidence)


def bootstrap_mean_interval(
    values: Sequence[float] | np.ndarray,
    *,
    seed: int,
    n_resamples: int = 2000,
    confidence: float = 0.95,
) -> Interval:
    """Percentile bootstrap interval of the mean of ``values`` (e.g. paired differences).

    Non-finite values are dropped first. An empty input gives an all-NaN interval; a single
    value gives a zero-width interval at that value.
    """
    if n_resamples < 1:
        raise ValueError(f"n_resamples = {n_resamples!r}: expected >= 1")
    _z(confidence)  # validates confidence
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return Interval(math.nan, math.nan, math.nan, confidence)
    mean = float(x.mean())
    if x.size == 1 or np.all(x == x[0]):
        return Interval(mean, mean, mean, confidence)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, x.size, size=(n_resamples, x.size))
    means = x[idx].mean(axis=1)
    alpha = 1.0 - confidence
    low, high = np.quantile(means, [0.5 * alpha, 1.0 - 0.5 * alpha])
    return Interval(mean, float(low), float(high), confidence)


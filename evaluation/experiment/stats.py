"""Statistics over worlds.

- Rates (success, error, precision, the recalls): the pooled rate, successes / trials summed
  over the worlds, with Wilson's score interval. A rate's interval then stays inside [0, 1]
  and means something with two worlds: mean ± t over two worlds' rates once printed
  "56.6 ± 95.9 %". Pooling treats each fruit (attempt, positive) as a trial; the worlds'
  differences widen the truth beyond it, which the per-world rows show.
- Counts and seconds: the mean with its 95 % Student's t interval over the worlds (each world's
  figure one draw). With fewer than `MIN_WORLDS` worlds the text gives each world's value, not
  a mean ± interval: t(0.975, 1) = 12.7 makes two worlds' interval a figure no one can use.
- Paired differences of two systems run on the same worlds, as the t interval (the same rule).
- The run-to-run noise of one world run again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

CONFIDENCE = 0.95
MIN_WORLDS = 3  # fewer: each world's value instead of a mean ± t interval


@dataclass(frozen=True)
class Interval:
    mean: float
    low: float | None  # None with fewer than two samples: no interval
    high: float | None
    n: int  # worlds
    by_world: tuple[float, ...] = ()  # a t interval's samples
    trials: int | None = None  # a Wilson interval's pooled trials (None: a t interval)
    successes: int | None = None

    def as_dict(self, name: str) -> dict:
        columns = {f"{name}_mean": _round(self.mean), f"{name}_low": _round(self.low),
                   f"{name}_high": _round(self.high)}
        if self.trials is not None:
            return columns | {f"{name}_successes": self.successes, f"{name}_trials": self.trials}
        return columns | {f"{name}_by_world": [_round(v) for v in self.by_world]}

    def text(self, scale: float = 1.0, digits: int = 1) -> str:
        if math.isnan(self.mean):
            return "-"
        if self.trials is None and 1 < len(self.by_world) < MIN_WORLDS:
            return " / ".join(f"{v * scale:.{digits}f}" for v in self.by_world)
        if self.low is None or self.high is None:
            return f"{self.mean * scale:.{digits}f}"
        if self.trials is not None:  # asymmetric: its bounds, not a half width
            return (f"{self.mean * scale:.{digits}f} ({self.low * scale:.{digits}f}-"
                    f"{self.high * scale:.{digits}f})")
        half = (self.high - self.low) / 2 * scale
        return f"{self.mean * scale:.{digits}f} ± {half:.{digits}f}"


def wilson_interval(successes: int, trials: int, confidence: float = CONFIDENCE) -> Interval:
    """successes / trials with Wilson's score interval: the p whose score
    |p_hat - p| / sqrt(p (1 - p) / n) is within the normal quantile z, in closed form."""
    if trials <= 0:
        return Interval(float("nan"), None, None, 0, trials=0, successes=0)
    z = float(stats.norm.ppf((1 + confidence) / 2))
    share = min(successes / trials, 1.0)  # failed attempts may outnumber the fruits
    denominator = 1 + z * z / trials
    centre = (share + z * z / (2 * trials)) / denominator
    half = z / denominator * math.sqrt(share * (1 - share) / trials + z * z / (4 * trials ** 2))
    # the interval holds p_hat, and 0 or 1 exactly where p_hat is (not 1e-17 off: rounding)
    return Interval(share, max(min(centre - half, share), 0.0),
                    min(max(centre + half, share), 1.0), 0,
                    trials=trials, successes=successes)


def pooled_rate(counts, confidence: float = CONFIDENCE) -> Interval:
    """The rate of (successes, trials) pairs, one a world (None left out), pooled."""
    pairs = [c for c in counts if c is not None]
    pooled = wilson_interval(sum(s for s, _ in pairs), sum(t for _, t in pairs), confidence)
    return Interval(pooled.mean, pooled.low, pooled.high, len(pairs), trials=pooled.trials,
                    successes=pooled.successes)


def mean_interval(values, confidence: float = CONFIDENCE) -> Interval:
    """The mean of `values` (None left out) and its t interval: mean ± t(n-1) s / sqrt(n)."""
    sample = np.array([v for v in values if v is not None], float)
    n, by_world = len(sample), tuple(float(v) for v in sample)
    if n == 0:
        return Interval(float("nan"), None, None, 0)
    mean = float(sample.mean())
    if n < 2:
        return Interval(mean, None, None, n, by_world)
    half = float(stats.t.ppf((1 + confidence) / 2, n - 1) * sample.std(ddof=1) / math.sqrt(n))
    return Interval(mean, mean - half, mean + half, n, by_world)


def paired_difference(a: dict, b: dict, confidence: float = CONFIDENCE) -> Interval:
    """a - b over the worlds both have (dicts world → value): the paired t interval."""
    common = sorted(set(a) & set(b))
    return mean_interval([a[w] - b[w] for w in common
                          if a[w] is not None and b[w] is not None], confidence)


def noise(values) -> dict:
    """Run-to-run spread of one world's figure over repeated runs: sample standard deviation
    and range."""
    sample = np.array(values, float)
    return {"runs": len(sample), "mean": _round(float(sample.mean())) if len(sample) else None,
            "sd": _round(float(sample.std(ddof=1))) if len(sample) > 1 else None,
            "range": _round(float(np.ptp(sample))) if len(sample) else None}


def _round(value: float | None) -> float | None:
    return None if value is None or math.isnan(value) else round(value, 4)

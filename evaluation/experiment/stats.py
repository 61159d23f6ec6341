"""Statistics over worlds: a mean with its 95 % interval (Student's t over the worlds, which
are the independent samples: each world's figure is one draw), paired differences of two
systems run on the same worlds, and the run-to-run noise of one world run again."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

CONFIDENCE = 0.95


@dataclass(frozen=True)
class Interval:
    mean: float
    low: float | None  # None with fewer than two samples: no interval
    high: float | None
    n: int

    def as_dict(self, name: str) -> dict:
        return {f"{name}_mean": _round(self.mean), f"{name}_low": _round(self.low),
                f"{name}_high": _round(self.high)}

    def text(self, scale: float = 1.0, digits: int = 1) -> str:
        if math.isnan(self.mean):
            return "-"
        if self.low is None or self.high is None:
            return f"{self.mean * scale:.{digits}f}"
        half = (self.high - self.low) / 2 * scale
        return f"{self.mean * scale:.{digits}f} ± {half:.{digits}f}"


def mean_interval(values, confidence: float = CONFIDENCE) -> Interval:
    """The mean of `values` (None left out) and its t interval: mean ± t(n-1) s / sqrt(n)."""
    sample = np.array([v for v in values if v is not None], float)
    n = len(sample)
    if n == 0:
        return Interval(float("nan"), None, None, 0)
    mean = float(sample.mean())
    if n < 2:
        return Interval(mean, None, None, n)
    half = float(stats.t.ppf((1 + confidence) / 2, n - 1) * sample.std(ddof=1) / math.sqrt(n))
    return Interval(mean, mean - half, mean + half, n)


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

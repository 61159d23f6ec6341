"""The statistics against scipy's own on known samples."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from evaluation.experiment.stats import mean_interval, noise, paired_difference

SAMPLE = [0.62, 0.71, 0.55, 0.80, 0.66, 0.74]


def test_the_mean_interval_is_students_t() -> None:
    interval = mean_interval(SAMPLE)
    expected = stats.ttest_1samp(SAMPLE, 0.0).confidence_interval(0.95)
    assert interval.mean == pytest.approx(np.mean(SAMPLE))
    assert (interval.low, interval.high) == pytest.approx((expected.low, expected.high))
    assert interval.n == 6


def test_one_sample_has_a_mean_but_no_interval_and_none_are_left_out() -> None:
    interval = mean_interval([0.5, None])
    assert interval.mean == 0.5 and interval.low is None and interval.n == 1
    assert np.isnan(mean_interval([]).mean)


def test_the_paired_difference_is_the_paired_t_test_on_common_worlds() -> None:
    a = {1: 0.9, 2: 0.8, 3: 0.85, 4: 0.7, 5: 0.95}
    b = {1: 0.6, 2: 0.65, 3: 0.5, 4: 0.6, 6: 0.1}  # world 5 and 6 are not in both
    interval = paired_difference(a, b)
    common = [1, 2, 3, 4]
    expected = stats.ttest_rel([a[w] for w in common],
                               [b[w] for w in common]).confidence_interval(0.95)
    assert interval.n == 4
    assert (interval.low, interval.high) == pytest.approx((expected.low, expected.high))


def test_noise_is_the_sample_sd_and_range() -> None:
    spread = noise([30, 32, 31])
    assert spread["sd"] == pytest.approx(np.std([30, 32, 31], ddof=1), abs=1e-4)
    assert spread["range"] == 2 and spread["runs"] == 3

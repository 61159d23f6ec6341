"""The statistics against scipy's own on known samples."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from evaluation.experiment.stats import (
    Interval,
    mean_interval,
    noise,
    paired_difference,
    pooled_rate,
    wilson_interval,
)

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


# Student's t quantiles from the printed tables: t(0.975, 1 dof) and t(0.95, 1 dof)
T975_1 = 12.7062047
T95_1 = 6.3137515


def test_two_samples_give_the_interval_of_the_printed_t_table() -> None:
    # [1, 3]: mean 2, s = sqrt(2), s / sqrt(2) = 1, so the half width is t itself
    interval = mean_interval([1.0, 3.0])
    assert interval.mean == 2.0 and interval.n == 2
    assert interval.low == pytest.approx(2 - T975_1) and interval.high == pytest.approx(2 + T975_1)
    narrower = mean_interval([1.0, 3.0], confidence=0.90)
    assert (narrower.low, narrower.high) == pytest.approx((2 - T95_1, 2 + T95_1))


def test_the_paired_difference_leaves_out_worlds_with_a_missing_figure() -> None:
    a = {1: 1.0, 2: None, 3: 3.0}
    b = {1: 0.0, 2: 1.0, 3: 1.0, 4: 5.0}
    interval = paired_difference(a, b)  # differences 1 and 2: mean 1.5, s / sqrt(2) = 0.5
    assert interval.n == 2 and interval.mean == pytest.approx(1.5)
    assert interval.high == pytest.approx(1.5 + T975_1 * 0.5)
    narrower = paired_difference(a, b, confidence=0.90)
    assert narrower.high == pytest.approx(1.5 + T95_1 * 0.5)


def test_noise_of_one_run_and_of_none() -> None:
    assert noise([]) == {"runs": 0, "mean": None, "sd": None, "range": None}
    assert noise([5.0]) == {"runs": 1, "mean": 5.0, "sd": None, "range": 0.0}
    assert noise([30, 32, 31]) == {"runs": 3, "mean": 31.0, "sd": 1.0, "range": 2.0}


def test_noise_figures_are_rounded_to_four_places() -> None:
    spread = noise([0.123456, 0.123456, 0.323456])
    # mean 0.1901227, sd 0.2 / sqrt(3) = 0.1154701, range 0.2
    assert spread == {"runs": 3, "mean": 0.1901, "sd": 0.1155, "range": 0.2}


def test_an_interval_as_columns_is_rounded_and_keeps_none() -> None:
    assert Interval(0.123456, 0.1, None, 2, (0.1, 0.146912)).as_dict("x") == {
        "x_mean": 0.1235, "x_low": 0.1, "x_high": None, "x_by_world": [0.1, 0.1469]}
    assert Interval(float("nan"), None, None, 0).as_dict("y") == {
        "y_mean": None, "y_low": None, "y_high": None, "y_by_world": []}
    assert wilson_interval(8, 10).as_dict("r") == {
        "r_mean": 0.8, "r_low": 0.4902, "r_high": 0.9433, "r_successes": 8, "r_trials": 10}


def test_an_interval_as_text() -> None:
    assert Interval(float("nan"), None, None, 0).text() == "-"
    assert Interval(0.5, None, None, 1).text(100) == "50.0"
    assert Interval(0.5, 0.4, None, 2).text(100) == "50.0"
    assert Interval(0.5, None, 0.6, 2).text(100) == "50.0"
    assert Interval(0.5, 0.4, 0.6, 3).text(100) == "50.0 ± 10.0"
    assert Interval(12.345, 10.0, 14.0, 3).text(digits=0) == "12 ± 2"
    assert Interval(1.23456, 1.0, 1.5, 3).text(digits=2) == "1.23 ± 0.25"
    assert Interval(1.23456, 1.0, 1.5, 3).text() == "1.2 ± 0.2"
    # fewer than three worlds: each world's value; three: the mean ± the t interval
    assert mean_interval([340.0, 352.4]).text(digits=0) == "340 / 352"
    assert mean_interval([1.0, 2.0, 3.0]).text() == "2.0 ± 2.5"
    # a rate: its Wilson bounds, which need not be symmetric
    assert wilson_interval(8, 10).text(100) == "80.0 (49.0-94.3)"


def test_the_noise_of_two_runs_has_a_spread_and_a_missing_figure_has_none() -> None:
    # 1 and 3: sd sqrt(2) = 1.4142
    assert noise([1, 3]) == {"runs": 2, "mean": 2.0, "sd": 1.4142, "range": 2.0}
    assert noise([1.0, None, 3.0]) == {"runs": 3, "mean": None, "sd": None, "range": None}


Z975 = 1.959963984540054  # the normal quantile at 0.975, from the printed table


def _wilson_by_inversion(successes: int, trials: int) -> tuple[float, float]:
    """Wilson's interval as its definition has it, found numerically, not by its closed form:
    the p at which the score test |p_hat - p| / sqrt(p (1 - p) / n) reaches z, one each side
    of p_hat (bisection on a function that grows away from p_hat)."""
    share = successes / trials

    def score(p: float) -> float:
        return abs(share - p) / np.sqrt(p * (1 - p) / trials) - Z975

    def root(a: float, b: float) -> float:  # score(a) and score(b) of opposite signs
        for _ in range(200):
            middle = (a + b) / 2
            a, b = (a, middle) if np.sign(score(middle)) != np.sign(score(a)) else (middle, b)
        return (a + b) / 2

    low = 0.0 if successes == 0 else root(1e-15, min(share, 1 - 1e-12))
    high = 1.0 if successes == trials else root(max(share, 1e-12), 1 - 1e-15)
    return low, high


@pytest.mark.parametrize(("successes", "trials"), [(8, 10), (0, 12), (12, 12), (57, 100),
                                                   (1, 3), (283, 500)])
def test_wilson_matches_the_score_tests_inversion(successes, trials) -> None:
    interval = wilson_interval(successes, trials)
    assert interval.mean == successes / trials
    assert (interval.low, interval.high) == pytest.approx(
        _wilson_by_inversion(successes, trials), abs=1e-9)
    assert 0.0 <= interval.low <= interval.mean <= interval.high <= 1.0


def test_wilson_of_8_in_10_by_hand() -> None:
    # z^2 = 3.8415; centre (0.8 + 0.19207) / 1.38415 = 0.71680; half width
    # 1.95996 / 1.38415 * sqrt(0.016 + 0.0096037) = 0.22657
    interval = wilson_interval(8, 10)
    assert (interval.low, interval.high) == pytest.approx((0.49016, 0.94332), abs=1e-5)


def test_a_rate_pools_the_worlds_counts_and_stays_in_the_unit_interval() -> None:
    # two worlds, 30 of 50 and 27 of 51 fruits: the t interval of the two rates was
    # 56.6 ± 95.9 %-like nonsense; pooled, 57 of 101 with Wilson's bounds
    pooled = pooled_rate([(30, 50), (27, 51), None])
    assert pooled.n == 2 and pooled.mean == pytest.approx(57 / 101)
    assert (pooled.low, pooled.high) == pytest.approx(_wilson_by_inversion(57, 101), abs=1e-9)
    assert 0 < pooled.low < pooled.high < 1
    nothing = pooled_rate([(0, 0)])
    assert np.isnan(nothing.mean) and nothing.low is None and nothing.text() == "-"

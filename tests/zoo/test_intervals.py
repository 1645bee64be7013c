"""The study reports' intervals hold their coverage at the seed counts studies run (3 to 10), and Holm's adjustment
is the step-down rule."""

import numpy as np
import pytest

from sgpo_sb3.zoo.study_report import difference_interval, holm, mean_interval, p_value

TRIALS = 4000  # the coverage's standard error is about 0.0035: 93-97% leaves five of them each side


@pytest.mark.parametrize("n", [3, 5, 10])
def test_the_mean_interval_covers_95_percent_of_normal_means(n):
    rng = np.random.default_rng(n)
    samples = rng.normal(2.0, 3.0, size=(TRIALS, n))
    covered = 0
    for sample in samples:
        low, high = mean_interval(list(sample))
        covered += low <= 2.0 <= high
    assert 0.93 <= covered / TRIALS <= 0.97


@pytest.mark.parametrize("n, m", [(3, 3), (5, 5), (10, 10), (3, 5)])
def test_the_welch_interval_covers_95_percent_of_differences_with_unequal_spreads(n, m):
    rng = np.random.default_rng(100 * n + m)
    covered = 0
    for _ in range(TRIALS):
        x, y = rng.normal(1.0, 1.0, size=n), rng.normal(0.0, 2.5, size=m)
        low, high = difference_interval(list(x), list(y))
        covered += low <= 1.0 <= high
    assert 0.93 <= covered / TRIALS <= 0.97


def test_the_interval_and_the_p_value_judge_alike():
    rng = np.random.default_rng(7)
    for _ in range(200):
        gains = list(rng.normal(0.8, 1.0, size=4))
        low, high = mean_interval(gains)
        assert (low > 0 or high < 0) == (p_value(gains) < 0.05)
        x, y = list(rng.normal(1.0, 1.0, size=5)), list(rng.normal(0.0, 1.0, size=3))
        low, high = difference_interval(x, y)
        assert (low > 0 or high < 0) == (p_value(x, y) < 0.05)


def test_fewer_than_three_seeds_give_no_interval_and_no_p_value():
    assert mean_interval([1.0, 2.0]) is None and p_value([1.0, 2.0]) is None
    assert difference_interval([1.0, 2.0, 3.0], [1.0, 2.0]) is None and p_value([1.0, 2.0, 3.0], [1.0, 2.0]) is None


def test_holm_is_the_step_down_rule_and_skips_missing_claims():
    adjusted = holm([0.01, None, 0.04, 0.03])
    # sorted 0.01, 0.03, 0.04 over a family of three: 0.03, max(0.03, 0.06), max(0.06, 0.04) = 0.03, 0.06, 0.06
    assert adjusted == pytest.approx([0.03, None, 0.06, 0.06]) and adjusted[1] is None
    assert holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])

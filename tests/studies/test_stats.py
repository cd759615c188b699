"""The statistics against published worked examples (Wikipedia's, for Cohen's and Fleiss' kappa)."""

from __future__ import annotations

import pytest

from vlmnav_app.studies.stats import BootstrapSettings, bootstrap, cohen_kappa, fleiss_kappa, mean_angle


def test_cohen_kappa_of_the_worked_example_is_0_4():
    # 50 pairs: both yes 20, A yes / B no 5, A no / B yes 10, both no 15.
    pairs = [(1, 1)] * 20 + [(1, 0)] * 5 + [(0, 1)] * 10 + [(0, 0)] * 15
    assert cohen_kappa(pairs) == pytest.approx(0.4)


def test_cohen_kappa_is_undefined_when_both_always_say_the_same_one_thing():
    assert cohen_kappa([(3, 3)] * 5) is None


FLEISS_TABLE = [  # 10 subjects, 14 raters, 5 categories (counts per category)
    [0, 0, 0, 0, 14], [0, 2, 6, 4, 2], [0, 0, 3, 5, 6], [0, 3, 9, 2, 0], [2, 2, 8, 1, 1],
    [7, 7, 0, 0, 0], [3, 2, 6, 3, 0], [2, 5, 3, 2, 2], [6, 5, 2, 1, 0], [0, 2, 2, 3, 7],
]


def test_fleiss_kappa_of_the_worked_example_is_0_210():
    subjects = [[category for category, count in enumerate(row) for _ in range(count)] for row in FLEISS_TABLE]
    assert fleiss_kappa(subjects) == pytest.approx(0.20993, abs=1e-4)


def test_fleiss_kappa_leaves_out_probes_with_one_rater():
    assert fleiss_kappa([[1, 1, 2], [5]]) == pytest.approx(fleiss_kappa([[1, 1, 2]]))


def test_a_bootstrap_interval_contains_the_estimate_and_is_repeatable():
    data = [0, 1, 1, 0, 1, 1, 1, 0, 1, 1]
    mean = lambda xs: sum(xs) / len(xs)  # noqa: E731
    interval = bootstrap(data, mean, BootstrapSettings(resamples=500))
    assert interval.low < mean(data) < interval.high and interval.dropped == 0
    assert interval == bootstrap(data, mean, BootstrapSettings(resamples=500))
    assert (bootstrap([1], mean).low, bootstrap([1], mean).high) == (None, None)


def test_mean_angle_skips_unknown_angles():
    assert mean_angle([10.0, None, 30.0]) == 20.0 and mean_angle([None]) is None

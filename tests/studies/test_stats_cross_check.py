"""Every statistic of the study report against an independent implementation, on random data
and on the edge cases: Cohen's kappa and top-1 agreement against scikit-learn, Fleiss' kappa
against statsmodels, Krippendorff's alpha against the `krippendorff` package and the worked
example of Krippendorff (2011), the percentile bootstrap against scipy.stats.bootstrap, the
mean angle against numpy. Where ours says "undefined" (None) theirs says nan (or raises)."""

from __future__ import annotations

import math
import warnings

import krippendorff
import numpy as np
import pytest
import scipy.stats
from sklearn.metrics import accuracy_score, cohen_kappa_score
from statsmodels.stats.inter_rater import aggregate_raters, fleiss_kappa as sm_fleiss_kappa

from vlmnav_app.studies.stats import (BootstrapSettings, agreement, agreement_counts, angle_counts, bootstrap,
                                      cohen_kappa, estimate, estimate_counts, fleiss_kappa, kappa_counts,
                                      krippendorff_alpha, mean_angle)

SEEDS = range(40)
CHOICES = np.arange(-1, 6)  # STOP is -1, actions 0..5


def random_pairs(rng) -> list[tuple[int, int]]:
    n = int(rng.integers(2, 60))
    skew = rng.dirichlet(np.ones(len(CHOICES)) * rng.choice([0.3, 1.0, 5.0]))
    human = rng.choice(CHOICES, size=n, p=skew)
    agree = rng.random(n) < rng.random()  # from mostly disagreeing to mostly agreeing raters
    vlm = np.where(agree, human, rng.choice(CHOICES, size=n, p=skew))
    return list(zip(human.tolist(), vlm.tolist()))


def theirs_or_none(function, *args):
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # theirs warns where a figure is undefined
        try:
            value = float(function(*args))
        except (ValueError, ZeroDivisionError):
            return None
    return None if math.isnan(value) else value


# -- Cohen's kappa and agreement ------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_cohen_kappa_and_agreement_equal_scikit_learn_on_random_pairs(seed):
    pairs = random_pairs(np.random.default_rng(seed))
    human, vlm = zip(*pairs)
    expected = theirs_or_none(cohen_kappa_score, human, vlm)
    assert cohen_kappa(pairs) == (None if expected is None else pytest.approx(expected, abs=1e-12))
    assert agreement(pairs) == pytest.approx(accuracy_score(human, vlm), abs=1e-12)


@pytest.mark.parametrize("pairs", [
    [(1, 1), (2, 2), (3, 3)],  # perfect agreement: 1
    [(1, 2), (2, 1)] * 4,  # systematic disagreement: -1
    [(1, 1), (1, 2), (1, 3)],  # one rater always the same: 0
    [(-1, -1), (2, 2), (-1, 2)],  # STOP is a category like any other
    [(4, 4)] * 5,  # one category only: undefined
    [(0, 1)],  # a single pair
], ids=["perfect", "opposite", "constant-rater", "stop", "one-category", "single"])
def test_cohen_kappa_edge_cases_equal_scikit_learn(pairs):
    human, vlm = zip(*pairs)
    expected = theirs_or_none(cohen_kappa_score, human, vlm)
    assert cohen_kappa(pairs) == (None if expected is None else pytest.approx(expected, abs=1e-12))


# -- Fleiss' kappa ---------------------------------------------------------------------------------


def random_subjects(rng, raters: int | None = None) -> list[list[int]]:
    subjects = int(rng.integers(2, 25))
    raters = raters or int(rng.integers(2, 9))
    base = rng.choice(CHOICES, size=subjects)
    keep = rng.random((subjects, raters)) < rng.random()
    noise = rng.choice(CHOICES, size=(subjects, raters))
    return np.where(keep, base[:, None], noise).tolist()


def statsmodels_fleiss(subjects):
    table, _ = aggregate_raters(np.array(subjects))
    return theirs_or_none(sm_fleiss_kappa, table)


@pytest.mark.parametrize("seed", SEEDS)
def test_fleiss_kappa_equals_statsmodels_on_random_ratings(seed):
    subjects = random_subjects(np.random.default_rng(seed))
    expected = statsmodels_fleiss(subjects)
    assert fleiss_kappa(subjects) == (None if expected is None else pytest.approx(expected, abs=1e-12))


@pytest.mark.parametrize("subjects", [
    [[1, 1, 1], [2, 2, 2], [0, 0, 0]],  # perfect: 1
    [[1, 1, 1], [1, 1, 1]],  # one category only: undefined
    [[1, 2], [2, 1], [1, 2]],  # every pair disagrees: -1
    [[-1, 3, 3, 3], [3, 3, -1, -1]],
], ids=["perfect", "one-category", "always-split", "stop"])
def test_fleiss_kappa_edge_cases_equal_statsmodels(subjects):
    expected = statsmodels_fleiss(subjects)
    assert fleiss_kappa(subjects) == (None if expected is None else pytest.approx(expected, abs=1e-12))


# -- Krippendorff's alpha ---------------------------------------------------------------------------

# Krippendorff (2011), "Computing Krippendorff's alpha-reliability", section C: 4 observers,
# 12 units, nominal values, missing ones as None; alpha = 0.743.
KRIPPENDORFF_2011 = [
    [1, 2, 3, 3, 2, 1, 4, 1, 2, None, None, None],
    [1, 2, 3, 3, 2, 2, 4, 1, 2, 5, None, 3],
    [None, 3, 3, 3, 2, 3, 4, 2, 2, 5, 1, None],
    [1, 2, 3, 3, 2, 4, 4, 1, 2, 5, 1, None],
]


def units_of(observers) -> list[list[int]]:
    """observers x units (None = missing) -> each unit's values."""
    return [[row[u] for row in observers if row[u] is not None] for u in range(len(observers[0]))]


def package_alpha(observers):
    data = np.array([[np.nan if v is None else v for v in row] for row in observers], float)
    return theirs_or_none(lambda: krippendorff.alpha(reliability_data=data, level_of_measurement="nominal"))


def test_krippendorff_alpha_of_the_worked_example_is_0_743():
    assert krippendorff_alpha(units_of(KRIPPENDORFF_2011)) == pytest.approx(0.743, abs=5e-4)
    assert krippendorff_alpha(units_of(KRIPPENDORFF_2011)) == pytest.approx(package_alpha(KRIPPENDORFF_2011), abs=1e-12)


@pytest.mark.parametrize("seed", SEEDS)
def test_krippendorff_alpha_equals_the_package_on_random_ratings_with_gaps(seed):
    rng = np.random.default_rng(seed)
    subjects = random_subjects(rng)
    observers = [[value if rng.random() > 0.25 else None for value in row] for row in np.array(subjects).T.tolist()]
    expected = package_alpha(observers)
    ours = krippendorff_alpha(units_of(observers))
    assert ours == (None if expected is None else pytest.approx(expected, abs=1e-9))


def test_krippendorff_alpha_edge_cases():
    assert krippendorff_alpha([[2, 2], [2, 2, 2]]) is None  # one value only: undefined
    assert package_alpha([[2, 2], [2, 2]]) is None
    assert krippendorff_alpha([[1], [2]]) is None  # nothing pairable
    perfect = [[1, 2, 3], [1, 2, 3]]
    assert krippendorff_alpha(units_of(perfect)) == pytest.approx(1.0) == package_alpha(perfect)


# -- mean angle and the bootstrap ----------------------------------------------------------------


@pytest.mark.parametrize("seed", range(5))
def test_mean_angle_equals_numpy(seed):
    rng = np.random.default_rng(seed)
    angles = [None if rng.random() < 0.2 else float(a) for a in rng.uniform(0, 180, 30)]
    assert mean_angle(angles) == pytest.approx(np.nanmean([np.nan if a is None else a for a in angles]))


@pytest.mark.parametrize("seed", range(4))
def test_the_percentile_bootstrap_agrees_with_scipy(seed):
    """Different generators: the two intervals differ by Monte Carlo error only."""
    data = np.random.default_rng(seed).random(40).tolist()
    ours = bootstrap(data, lambda xs: float(np.mean(xs)), BootstrapSettings(resamples=4000, seed=seed))
    theirs = scipy.stats.bootstrap((np.array(data),), np.mean, n_resamples=4000, method="percentile",
                                   confidence_level=0.95, random_state=seed + 100).confidence_interval
    spread = np.std(data) / math.sqrt(len(data))
    assert abs(ours.low - theirs.low) < 0.15 * spread and abs(ours.high - theirs.high) < 0.15 * spread


def test_undefined_resamples_are_counted_and_flagged():
    """Two units, and a statistic undefined when a resample picks one unit twice: about half
    of the resamples (P = 1/2) are undefined, and the estimate says how many."""
    settings = BootstrapSettings(resamples=2000)
    figure = estimate(["a", "b"], lambda units: None if len(set(units)) < 2 else 1.0, settings)
    assert 850 < figure.dropped < 1150 and figure.resamples == 2000
    assert f"{figure.dropped} of 2000 resamples undefined, left out" in figure.flags
    assert "n=2 < 10: interval too narrow to trust" in figure.flags
    assert "zero-width interval: every resample gave the same value" in figure.flags


def test_an_estimate_from_enough_varied_units_has_no_caveat():
    data = np.random.default_rng(1).random(30).tolist()
    figure = estimate(data, lambda xs: float(np.mean(xs)))
    assert figure.flags == () and figure.dropped == 0 and figure.low < figure.value < figure.high


# -- the report's count-based bootstrap is the row-wise one, faster ------------------------------


@pytest.mark.parametrize("seed", range(12))
def test_figures_from_counts_equal_the_row_wise_statistics_resample_for_resample(seed):
    """Pooled participants (units = lists of pairs) with the same seed: the same value, the
    same interval and the same number of undefined resamples as recomputing each figure on
    each resample's pooled rows."""
    rng = np.random.default_rng(seed)
    units = [random_pairs(rng)[: int(rng.integers(1, 12))] for _ in range(int(rng.integers(2, 9)))]
    if seed % 3 == 0:  # some participants agree on one category only: undefined resamples
        units = [[(2, 2)] * len(u) if i % 2 else u for i, u in enumerate(units)]
    settings = BootstrapSettings(resamples=400, seed=seed)
    labels = sorted({c for u in units for pair in u for c in pair})
    pooled = lambda us: [pair for u in us for pair in u]  # noqa: E731
    for counts, statistic in ((agreement_counts(), agreement), (kappa_counts(labels), cohen_kappa)):
        fast = estimate_counts(units, counts, settings)
        slow = estimate(units, lambda us: statistic(pooled(us)), settings)
        assert (fast.dropped, fast.n, fast.flags) == (slow.dropped, slow.n, slow.flags)
        for a, b in ((fast.value, slow.value), (fast.low, slow.low), (fast.high, slow.high)):
            assert a == (None if b is None else pytest.approx(b, abs=1e-12))
    angles = [[None if rng.random() < 0.3 else float(a) for a in rng.uniform(0, 180, len(u))] for u in units]
    fast = estimate_counts(angles, angle_counts(), settings)
    slow = estimate(angles, lambda us: mean_angle([a for u in us for a in u]), settings)
    assert (fast.value, fast.low, fast.high) == pytest.approx((slow.value, slow.low, slow.high), abs=1e-9)


def test_figures_from_counts_are_undefined_where_the_row_wise_ones_are():
    units = [[(3, 3)] * 2, [(3, 3)], []]
    fast = estimate_counts(units, kappa_counts([3]), BootstrapSettings(resamples=50))
    assert fast.value is None and fast.low is None and fast.dropped == 50
    assert estimate_counts([[], []], agreement_counts()).value is None
    assert estimate_counts([], angle_counts()).value is None

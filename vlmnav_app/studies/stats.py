"""Agreement statistics for a study's decisions, plain numpy.

- top-1 agreement: the share of decisions where the human chose what the VLM chose;
- Cohen's kappa (human vs VLM): (p_o - p_e) / (1 - p_e), p_e from each rater's own marginal
  shares of the choices (action numbers, STOP = -1); None where p_e = 1 (one category only);
- Fleiss' kappa (human-human, on probes): subjects are the probes, raters the participants who
  answered them; with n_i raters of probe i, P_i = sum_j n_ij (n_ij - 1) / (n_i (n_i - 1)),
  P = mean P_i, p_j = sum_i n_ij / sum_i n_i, P_e = sum_j p_j^2, kappa = (P - P_e) / (1 - P_e)
  (the usual generalisation to unequal n_i; probes with fewer than two raters are left out);
- Krippendorff's alpha (nominal, human-human on probes, beside Fleiss' kappa): from the
  coincidence matrix of the pairable values (probes with two or more answers),
  alpha = 1 - (n - 1) * sum_{c != k} o_ck / sum_{c != k} n_c n_k (Krippendorff 2011, "Computing
  Krippendorff's alpha-reliability"); None where every value is one category;
- mean angular difference (degrees) between the two chosen headings;
- 95% intervals: percentile bootstrap, `BootstrapSettings.resamples` resamples with a fixed
  seed. Human-vs-VLM figures resample decisions within one participant, and whole participants
  (each with all their decisions) when several are pooled, since one person's decisions are
  not independent; Fleiss' kappa and alpha resample probes.

An interval is reported with what weakens it (`Estimate.flags`): fewer units than
`BootstrapSettings.min_units` (a percentile bootstrap over a handful of units cannot reach
past their range, so it is too narrow), resamples on which the figure was undefined (left
out: the interval describes the rest only, and how many is said), and an interval of zero
width (every resample gave the same value: no evidence of precision, only of few distinct units).
Every figure is cross-checked against scikit-learn, statsmodels, scipy and the `krippendorff`
package in tests/studies/test_stats_cross_check.py.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np


@dataclass(frozen=True)
class BootstrapSettings:
    resamples: int = 2000
    seed: int = 0
    level: float = 0.95
    min_units: int = 10  # fewer units (participants, decisions, probes): the interval is flagged


@dataclass(frozen=True)
class Interval:
    low: float | None
    high: float | None
    dropped: int = 0  # resamples on which the statistic was undefined (left out)
    resamples: int = 0


@dataclass(frozen=True)
class Estimate:
    value: float | None
    low: float | None
    high: float | None
    n: int
    dropped: int = 0
    resamples: int = 0
    flags: tuple[str, ...] = ()

    def as_row(self, name: str) -> dict:
        return {name: self.value, f"{name}_low": self.low, f"{name}_high": self.high, f"{name}_n": self.n,
                f"{name}_dropped_resamples": self.dropped, f"{name}_flags": "; ".join(self.flags) or None}


def agreement(pairs: Sequence[tuple[int, int]]) -> float | None:
    return sum(h == v for h, v in pairs) / len(pairs) if pairs else None


def cohen_kappa(pairs: Sequence[tuple[int, int]]) -> float | None:
    if not pairs:
        return None
    n = len(pairs)
    observed = sum(h == v for h, v in pairs) / n
    humans, vlms = Counter(h for h, _ in pairs), Counter(v for _, v in pairs)
    expected = sum(humans[k] * vlms[k] for k in humans) / (n * n)
    return None if math.isclose(expected, 1.0) else (observed - expected) / (1.0 - expected)


def fleiss_kappa(subjects: Sequence[Sequence[int]]) -> float | None:
    """`subjects`: for each probe, the choices of the participants who answered it."""
    rated = [list(s) for s in subjects if len(s) >= 2]
    if not rated:
        return None
    agreement_per_subject: list[float] = []
    totals: Counter[int] = Counter()
    for choices in rated:
        counts = Counter(choices)
        n = len(choices)
        agreement_per_subject.append(sum(c * (c - 1) for c in counts.values()) / (n * (n - 1)))
        totals.update(counts)
    observed = sum(agreement_per_subject) / len(agreement_per_subject)
    all_ratings = sum(totals.values())
    expected = sum((c / all_ratings) ** 2 for c in totals.values())
    return None if math.isclose(expected, 1.0) else (observed - expected) / (1.0 - expected)


def krippendorff_alpha(units: Sequence[Sequence[int]]) -> float | None:
    """Nominal alpha; `units`: for each probe, the values given to it (any number of raters)."""
    pairable = [list(u) for u in units if len(u) >= 2]
    # Float weights: a Counter counts ints (its += starts at 0 just as this does at 0.0).
    coincidence: defaultdict[tuple[int, int], float] = defaultdict(float)
    for values in pairable:
        counts, m = Counter(values), len(values)
        for c, n_c in counts.items():
            for k, n_k in counts.items():
                coincidence[c, k] += n_c * (n_k - (c == k)) / (m - 1)
    totals: defaultdict[int, float] = defaultdict(float)
    for (c, _), value in coincidence.items():
        totals[c] += value
    n = sum(totals.values())
    expected = sum(totals[c] * totals[k] for c in totals for k in totals if c != k)
    if n == 0 or math.isclose(expected, 0.0, abs_tol=1e-12):
        return None
    observed = sum(value for (c, k), value in coincidence.items() if c != k)
    return 1.0 - (n - 1) * observed / expected


def mean_angle(angles: Sequence[float | None]) -> float | None:
    values = [a for a in angles if a is not None]
    return sum(values) / len(values) if values else None


def bootstrap(units: Sequence, statistic: Callable[[list], float | None],
              settings: BootstrapSettings = BootstrapSettings()) -> Interval:
    """Percentile interval of `statistic` over resamples (with replacement) of `units`.
    Resamples where the statistic is undefined are left out, and counted."""
    return _resample(len(units), lambda picks: statistic([units[i] for i in picks]), settings)


def _resample(n: int, evaluate: Callable[[np.ndarray], float | None], settings: BootstrapSettings) -> Interval:
    """`evaluate(picks)`: the statistic on the units at indices `picks` (one resample)."""
    if n < 2:
        return Interval(None, None)
    values = [evaluate(picks) for picks in _draws(n, settings)]
    return _percentiles([v for v in values if v is not None], settings)


def _draws(n: int, settings: BootstrapSettings) -> np.ndarray:
    """(resamples, n) unit indices: the same stream as one rng.integers(0, n, n) per resample."""
    return np.random.default_rng(settings.seed).integers(0, n, size=(settings.resamples, n))


def _percentiles(values: Sequence[float], settings: BootstrapSettings) -> Interval:
    dropped = settings.resamples - len(values)
    if not len(values):
        return Interval(None, None, dropped, settings.resamples)
    tail = (1.0 - settings.level) / 2 * 100
    low, high = np.percentile(values, [tail, 100 - tail])
    return Interval(float(low), float(high), dropped, settings.resamples)


def estimate(units: Sequence, statistic: Callable[[list], float | None],
             settings: BootstrapSettings = BootstrapSettings()) -> Estimate:
    interval = bootstrap(units, statistic, settings)
    value = statistic(list(units))
    return Estimate(value, interval.low, interval.high, len(units), interval.dropped, interval.resamples,
                    caveats(value, interval, len(units), settings))


# -- the same figures from counts: what the report's human-vs-VLM bootstrap runs ------------------


@dataclass(frozen=True)
class Counts:
    """A statistic that depends on its rows only through counts that add up over units: each
    unit becomes a vector once, a resample is the sum of its units' vectors (a product with how
    often it drew each unit), and `finish` turns many such sums into the figures at once (NaN
    where undefined). The figure is the one the row-wise statistic gives on the resample's
    pooled rows, for the same resamples, without pooling thousands of rows 2,000 times."""

    of_unit: Callable[[Any], np.ndarray]  # each statistic's own unit (its pairs, its labels)
    finish: Callable[[np.ndarray], np.ndarray]  # (m, d) sums -> (m,) figures


def estimate_counts(units: Sequence, counts: Counts, settings: BootstrapSettings = BootstrapSettings()) -> Estimate:
    n = len(units)
    table = np.array([counts.of_unit(u) for u in units], dtype=float)
    value = _finite(counts.finish(table.sum(axis=0, keepdims=True))[0]) if n else None
    interval = Interval(None, None)
    if n >= 2:
        draws = _draws(n, settings)
        weights = np.zeros((settings.resamples, n))
        np.add.at(weights, (np.arange(settings.resamples)[:, None], draws), 1.0)
        figures = counts.finish(weights @ table)
        interval = _percentiles(figures[np.isfinite(figures)], settings)
    return Estimate(value, interval.low, interval.high, n, interval.dropped, interval.resamples,
                    caveats(value, interval, n, settings))


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _ratio(sums: np.ndarray) -> np.ndarray:
    """sums[:, 0] / sums[:, 1], NaN where the denominator is 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(sums[:, 1] > 0, sums[:, 0] / np.maximum(sums[:, 1], 1), np.nan)


def agreement_counts() -> Counts:
    """Over (human, vlm) pairs: [agreeing pairs, pairs]."""
    return Counts(lambda pairs: np.array([sum(h == v for h, v in pairs), len(pairs)]), _ratio)


def kappa_counts(labels: Sequence[int]) -> Counts:
    """Over (human, vlm) pairs: their confusion matrix over `labels` (every label in the data).
    Undefined (NaN) with no pairs or where p_e = 1, as `cohen_kappa`."""
    index = {label: i for i, label in enumerate(labels)}
    k = len(labels)

    def of_unit(pairs) -> np.ndarray:
        matrix = np.zeros((k, k))
        for h, v in pairs:
            matrix[index[h], index[v]] += 1
        return matrix.ravel()

    def finish(sums: np.ndarray) -> np.ndarray:
        matrices = sums.reshape(-1, k, k)
        n = matrices.sum(axis=(1, 2))
        safe = np.maximum(n, 1)
        observed = np.trace(matrices, axis1=1, axis2=2) / safe
        expected = np.einsum("mi,mi->m", matrices.sum(axis=2), matrices.sum(axis=1)) / (safe * safe)
        undefined = (n == 0) | np.isclose(expected, 1.0, rtol=1e-9, atol=0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(undefined, np.nan, (observed - expected) / (1.0 - expected))

    return Counts(of_unit, finish)


def angle_counts() -> Counts:
    """Over angles (None where unknown): [sum of the known, how many]."""
    def of_unit(angles) -> np.ndarray:
        known = [a for a in angles if a is not None]
        return np.array([sum(known), len(known)])

    return Counts(of_unit, _ratio)


def caveats(value: float | None, interval: Interval, n: int, settings: BootstrapSettings) -> tuple[str, ...]:
    """What a reader must know before trusting the interval (empty: nothing)."""
    if value is None:
        return ()
    flags = []
    if n < 2:
        flags.append(f"n={n}: no interval")
    elif n < settings.min_units:
        flags.append(f"n={n} < {settings.min_units}: interval too narrow to trust")
    if interval.dropped:
        flags.append(f"{interval.dropped} of {interval.resamples} resamples undefined, left out")
    if interval.low is not None and interval.high is not None \
            and math.isclose(interval.low, interval.high, abs_tol=1e-12):
        flags.append("zero-width interval: every resample gave the same value")
    return tuple(flags)

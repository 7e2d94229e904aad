"""95% intervals by the bootstrap over items (the test segments), and paired comparisons.

An item is the unit the test set is drawn in: a segment, with all its evaluator windows and its
per-segment metrics. A resample draws as many items as there are, with replacement; the interval
is the 2.5th to 97.5th percentile of the statistic over the resamples (the percentile bootstrap,
Efron & Tibshirani, An Introduction to the Bootstrap, 1993, ch. 13).

Every method is resampled with the SAME index rows (`resamples` is seeded), which is what makes a
comparison paired: a segment that is hard for one method is hard for the other, and the
difference of two methods on the same resample cancels that item-to-item spread.
"""
from dataclasses import asdict, dataclass
from typing import Callable

import torch

CONFIDENCE = 0.95
RESAMPLES = 1000


@dataclass
class Interval:
    """A statistic on all items (`value`) with its 95% bootstrap interval [low, high]."""

    value: float
    low: float
    high: float

    def to_dict(self) -> dict:
        return asdict(self)

    def contains(self, x: float) -> bool:
        return self.low <= x <= self.high


def resamples(items: int, count: int = RESAMPLES, seed: int = 0, strata: torch.Tensor | None = None) -> torch.Tensor:
    """[count, items] item indices, each row a draw of `items` items with replacement; the same
    arguments give the same rows (torch's CPU generator, for a given torch version). With
    `strata` [items] (each segment's skill), a row draws within each stratum as many items as it
    holds: a per-skill statistic then sees the test set's own skill counts in every resample,
    rather than resamples with two segments of a skill that has nine."""
    strata = torch.zeros(items, dtype=torch.long) if strata is None else torch.as_tensor(strata)
    generator = torch.Generator().manual_seed(seed)
    rows = torch.empty(count, items, dtype=torch.long)
    for stratum in strata.unique():
        members = (strata == stratum).nonzero().squeeze(1)
        rows[:, members] = members[torch.randint(len(members), (count, len(members)), generator=generator)]
    return rows


def percentile_interval(value: float, replicates: torch.Tensor) -> Interval:
    """`value` with the central 95% of the resamples' `replicates` [R]; NaN replicates (a
    resample with nothing to measure) are left out."""
    tail = (1 - CONFIDENCE) / 2
    low, high = torch.nanquantile(replicates.double(), torch.tensor([tail, 1 - tail], dtype=torch.float64))
    return Interval(float(value), float(low), float(high))


def resampled_means(values, indices: torch.Tensor) -> torch.Tensor:
    """[R] NaN-skipping means of per-item `values` [N] over each row of `indices` [R, N]."""
    return torch.as_tensor(values, dtype=torch.float64)[indices].nanmean(dim=-1)


def mean_interval(values, indices: torch.Tensor) -> Interval:
    """The mean of per-item `values` [N] with its interval; NaN items (nothing to measure, e.g.
    no contact event) are skipped, in the value and in every resample."""
    identity = torch.arange(indices.shape[1])
    return percentile_interval(resampled_means(values, identity), resampled_means(values, indices))


def statistic_interval(statistic: Callable[[torch.Tensor], float], indices: torch.Tensor) -> Interval:
    """Any `statistic` of an item index tensor [N] (repeats allowed: an item drawn twice counts
    twice), e.g. FID over the windows of the drawn segments. One call per resample: for many
    resamples of an expensive statistic, batch it over the rows (as smgdiff.eval.fid does)."""
    replicates = torch.tensor([statistic(row) for row in indices], dtype=torch.float64)
    return percentile_interval(statistic(torch.arange(indices.shape[1])), replicates)


def paired_difference(values_a, values_b, indices: torch.Tensor) -> Interval:
    """mean(a) - mean(b) of two methods' per-item values [N] (the same items in the same order),
    with its interval under the same resamples."""
    identity = torch.arange(indices.shape[1])
    return percentile_interval(resampled_means(values_a, identity) - resampled_means(values_b, identity),
                               resampled_means(values_a, indices) - resampled_means(values_b, indices))


def paired_statistic_difference(statistic_a: Callable[[torch.Tensor], float],
                                statistic_b: Callable[[torch.Tensor], float], indices: torch.Tensor) -> Interval:
    """statistic_a - statistic_b (as `statistic_interval` takes them) under the same resamples."""
    return statistic_interval(lambda items: statistic_a(items) - statistic_b(items), indices)


def separable(interval: Interval) -> bool:
    """Whether a difference's interval excludes 0: the two methods differ at the 95% level."""
    return not interval.contains(0.0)

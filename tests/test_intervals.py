"""Bootstrap intervals over items: the textbook interval on a known distribution, paired against
unpaired comparisons, seeding, strata and NaN items."""
import math

import pytest
import torch

from smgdiff.eval.intervals import (Interval, mean_interval, paired_difference, paired_statistic_difference,
                                    percentile_interval, resampled_means, resamples, separable, statistic_interval)


def test_mean_interval_is_the_textbook_interval_of_a_normal_mean():
    n, mu, sigma = 400, 3.0, 2.0
    values = mu + sigma * torch.randn(n, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    interval = mean_interval(values, resamples(n, 2000, seed=0))
    # The bootstrap standard error is the plug-in one, s * sqrt((n - 1) / n) / sqrt(n).
    half_width = 1.96 * values.std() * math.sqrt((n - 1) / n) / math.sqrt(n)
    assert interval.value == pytest.approx(float(values.mean()))
    # With 2000 resamples an estimated 2.5% or 97.5% point has a standard error of
    # sqrt(0.025 * 0.975 / 2000) / phi(1.96) = 0.06 bootstrap standard errors, 3% of the half
    # width: 10% of it is over three such errors for each end.
    assert (interval.high - interval.low) / 2 == pytest.approx(float(half_width), rel=0.1)
    assert (interval.high + interval.low) / 2 == pytest.approx(interval.value, abs=0.1 * float(half_width))


def spread_items(items: int = 144, seed: int = 2) -> torch.Tensor:
    """Per-item values whose item-to-item spread (sd 1) dwarfs the shifts compared below."""
    return torch.randn(items, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)


def test_pairing_separates_a_shift_far_inside_the_spread_across_items():
    base = spread_items()
    jitter = 0.01 * torch.randn(len(base), generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    better, worse = base + jitter, base + 0.05
    indices = resamples(len(base), 1000, seed=0)
    paired = paired_difference(worse, better, indices)
    assert separable(paired) and paired.contains(paired.value)
    assert paired.value == pytest.approx(0.05 - float(jitter.mean()))
    # Unpaired, the same shift is lost in the spread: each method's own interval holds the other's
    # mean, and a difference of independently resampled means straddles 0.
    assert mean_interval(worse, indices).contains(float(better.mean()))
    unpaired = percentile_interval(paired.value, resampled_means(worse, indices)
                                   - resampled_means(better, resamples(len(base), 1000, seed=1)))
    assert not separable(unpaired)


def test_no_shift_is_not_separable():
    base = spread_items()
    noise = torch.randn(2, len(base), generator=torch.Generator().manual_seed(4), dtype=torch.float64)
    indices = resamples(len(base), 1000, seed=0)
    assert not separable(paired_difference(base + 0.1 * noise[0], base + 0.1 * noise[1], indices))
    assert paired_difference(base, base, indices) == Interval(0.0, 0.0, 0.0)


def test_the_same_seed_gives_the_same_indices():
    first = resamples(144, 100, seed=7)
    assert first.shape == (100, 144) and first.dtype == torch.long
    assert torch.equal(first, resamples(144, 100, seed=7))
    assert not torch.equal(first, resamples(144, 100, seed=8))
    assert int(first.min()) >= 0 and int(first.max()) < 144


def test_strata_keep_their_counts_in_every_resample():
    strata = torch.tensor([0] * 9 + [1] * 30 + [2] * 5)
    rows = resamples(len(strata), 200, seed=0, strata=strata)
    assert torch.equal(strata[rows], strata.expand(200, -1))
    assert torch.equal(rows, resamples(len(strata), 200, seed=0, strata=strata))


def test_nan_items_are_skipped():
    values = torch.tensor([5.0] + [math.nan] * 9)
    # About a third of these resamples draw only NaN items: they are left out, not NaN.
    assert mean_interval(values, resamples(10, 1000)) == Interval(5.0, 5.0, 5.0)
    mixed = torch.tensor([1.0, math.nan, 3.0, math.nan])
    indices = torch.tensor([[0, 1, 1, 3], [2, 2, 0, 1]])
    assert resampled_means(mixed, indices).tolist() == [1.0, 7 / 3]
    assert mean_interval(mixed, indices).value == 2.0


def test_a_statistic_of_the_items_agrees_with_the_mean_it_computes():
    values, other = spread_items(50, seed=5), spread_items(50, seed=6)
    indices = resamples(50, 300, seed=0)
    mean = statistic_interval(lambda items: float(values[items].mean()), indices)
    assert mean.to_dict() == pytest.approx(mean_interval(values, indices).to_dict())
    difference = paired_statistic_difference(lambda items: float(values[items].mean()),
                                             lambda items: float(other[items].mean()), indices)
    assert difference.to_dict() == pytest.approx(paired_difference(values, other, indices).to_dict())

"""FID in a fixed feature space: the Frechet distance against its closed form, the fitted space,
the multiplicity-weighted bootstrap against materialised resamples, paired differences and the
real-against-real floors."""
import pytest
import torch

from smgdiff.eval import fid
from smgdiff.eval.fid import FeatureSpace, Windows
from smgdiff.eval.intervals import Interval, resamples, separable


def generator(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def exact_gaussian_sample(mean: torch.Tensor, covariance: torch.Tensor, rows: int, seed: int) -> torch.Tensor:
    """[rows, K] points whose sample mean and (unbiased) covariance are exactly `mean` and
    `covariance`: whitened noise, coloured."""
    noise = torch.randn(rows, len(mean), generator=generator(seed), dtype=torch.float64)
    noise = noise - noise.mean(0)
    noise = noise @ torch.linalg.inv(torch.linalg.cholesky(torch.cov(noise.T))).T
    return mean + noise @ torch.linalg.cholesky(covariance).T


def labelled_windows(items: int, per_item: int, dimension: int, seed: int, shift: float = 0.0) -> Windows:
    """Gaussian windows of 3 skills, items of one skill each with an item effect shared by its
    windows (as a segment's overlapping windows share its motion)."""
    g = generator(seed)
    skill = torch.arange(items) % 3
    item_effect = torch.randn(items, dimension, generator=g, dtype=torch.float64)
    features = (item_effect + skill[:, None]).repeat_interleave(per_item, 0)
    features = features + 0.5 * torch.randn(items * per_item, dimension, generator=g, dtype=torch.float64) + shift
    return Windows.case_major(features, skill.repeat_interleave(per_item), items)


def test_fid_of_a_set_with_itself_is_zero():
    windows = labelled_windows(30, 5, 6, seed=0)
    assert fid.fid(windows.features, windows.features) == pytest.approx(0.0, abs=1e-9)
    scores = fid.fid_per_skill(windows.features, windows.skill, windows.features, windows.skill)
    assert sorted(scores) == [0, 1, 2] and max(scores.values()) == pytest.approx(0.0, abs=1e-9)


def test_frechet_distance_matches_the_closed_form():
    # Covariances sharing eigenvectors: the trace term is sum (sqrt(a_i) - sqrt(b_i))^2.
    rotation = torch.linalg.qr(torch.randn(4, 4, generator=generator(1), dtype=torch.float64)).Q
    a = torch.tensor([4.0, 1.0, 0.25, 9.0], dtype=torch.float64)
    b = torch.ones(4, dtype=torch.float64)
    mean_a, mean_b = torch.tensor([1.0, 0.0, -2.0, 0.5], dtype=torch.float64), torch.zeros(4, dtype=torch.float64)
    first = exact_gaussian_sample(mean_a, rotation @ torch.diag(a) @ rotation.T, 50, seed=2)
    second = exact_gaussian_sample(mean_b, rotation @ torch.diag(b) @ rotation.T, 80, seed=3)
    expected = float((mean_a - mean_b).square().sum() + (a.sqrt() - b.sqrt()).square().sum())
    assert fid.frechet_distance(first, second) == pytest.approx(expected, rel=1e-9)
    assert fid.fid(first, second) == pytest.approx(expected / 4, rel=1e-9)


def test_the_feature_space_finds_the_dominant_direction_and_whitens():
    g = generator(4)
    direction = torch.nn.functional.normalize(torch.tensor([1.0, -2.0, 0.5, 3.0, 0.0, 1.0]), dim=0)
    features = 0.1 * torch.randn(2000, 6, generator=g) + 5.0 * torch.randn(2000, 1, generator=g) * direction + 7.0
    space = fid.fit_feature_space(features, 2)
    found = torch.nn.functional.normalize(space.components[:, 0].float(), dim=0)
    assert abs(float(found @ direction)) > 0.999
    assert float(found[found.abs().argmax()]) > 0                     # the sign rule
    projected = space.project(features)
    assert projected.shape == (2000, 2)
    assert torch.allclose(torch.cov(projected.T), torch.eye(2, dtype=torch.float64), atol=1e-9)
    state = space.to_state()
    assert set(state) == {"mean", "components"}
    assert torch.equal(FeatureSpace.from_state(state).project(features), projected)


def test_a_feature_space_cannot_reach_past_the_features_rank():
    features = torch.randn(100, 4, generator=generator(5))
    features[:, 3] = 0.0                                             # a dead unit
    assert fid.fit_feature_space(features, 3).dimension == 3
    with pytest.raises(ValueError, match="vary in 3 directions"):
        fid.fit_feature_space(features, 4)


def materialised(windows: Windows, items: torch.Tensor) -> Windows:
    """The windows of the drawn items, an item's windows repeated as often as it was drawn."""
    rows = torch.cat([(windows.item == item).nonzero().squeeze(1) for item in items.tolist()])
    return Windows(windows.features[rows], windows.skill[rows], windows.item[rows])


def test_the_multiplicity_weighted_fid_is_the_fid_of_the_materialised_resample():
    generated = labelled_windows(24, 5, 4, seed=6, shift=0.3)
    reference = labelled_windows(24, 5, 4, seed=7)
    indices = resamples(24, 3, seed=0)
    weighted = fid.resampled_fid(generated, reference, indices)
    for row, value in zip(indices, weighted.tolist()):
        mine, theirs = materialised(generated, row), materialised(reference, row)
        scores = fid.fid_per_skill(mine.features, mine.skill, theirs.features, theirs.skill)
        assert value == pytest.approx(sum(scores.values()) / len(scores), rel=1e-9)


def test_fid_interval_holds_the_fid_of_all_items():
    generated = labelled_windows(60, 5, 4, seed=8, shift=0.5)
    reference = labelled_windows(60, 5, 4, seed=9)
    interval = fid.fid_interval(generated, reference, resamples(60, 200, seed=0))
    scores = fid.fid_per_skill(generated.features, generated.skill, reference.features, reference.skill)
    assert interval.value == pytest.approx(sum(scores.values()) / 3, rel=1e-9)
    assert interval.low < interval.high


def test_a_method_against_itself_differs_by_exactly_zero():
    method = labelled_windows(40, 5, 4, seed=10, shift=0.2)
    reference = labelled_windows(40, 5, 4, seed=11)
    difference = fid.fid_paired_difference(method, method, reference, resamples(40, 200, seed=0))
    assert difference == Interval(0.0, 0.0, 0.0) and not separable(difference)


def test_a_shifted_method_is_separable_from_the_unshifted_one():
    reference = labelled_windows(60, 5, 4, seed=12)
    close, far = labelled_windows(60, 5, 4, seed=13), labelled_windows(60, 5, 4, seed=13, shift=1.0)
    difference = fid.fid_paired_difference(far, close, reference, resamples(60, 200, seed=0))
    assert difference.value > 0 and separable(difference)


def test_the_half_split_floor_vanishes_with_a_huge_sample_and_grows_as_it_shrinks():
    floors = [fid.half_split_floor(labelled_windows(items, 2, 4, seed=14), draws=50) for items in (3000, 300, 60)]
    assert floors[0].value < 0.01
    assert floors[0].value < floors[1].value < floors[2].value
    assert all(floor.low <= floor.value <= floor.high for floor in floors)


def test_the_group_floor_draws_as_many_training_windows_as_the_reference_has():
    reference = labelled_windows(30, 5, 4, seed=15)
    # A training pool that is the reference itself: every draw takes all of a skill's windows.
    itself = fid.group_floor(reference.features, reference.skill, reference, draws=5)
    assert list(itself.to_dict().values()) == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    other = labelled_windows(300, 5, 4, seed=16)
    floor = fid.group_floor(other.features, other.skill, reference, draws=50)
    assert 0 < floor.low < floor.value < floor.high


def test_floors_report_both_floors_and_the_windows_per_skill():
    reference = labelled_windows(30, 5, 4, seed=17)
    train = labelled_windows(300, 5, 4, seed=18)
    report = fid.floors(reference, train.features, train.skill, draws=20)
    assert report["dimension"] == 4
    assert list(report["windows_per_skill"].values())[:3] == [50, 50, 50]
    assert set(report["half_split"]) == set(report["train_vs_test"]) == {"value", "low", "high"}

"""FID that can resolve differences: a fixed whitened low-dimensional feature space, batched
bootstrap intervals and paired differences, and the real-against-real floors that say what "no
difference" looks like.

The rule (CAMDM's, in a fixed space): evaluator features [M, 128] are projected on the first K
principal directions of the TRAINING players' real windows, each scaled to unit variance
(`FeatureSpace`; never fitted on test or generated windows, so every method and every test set is
measured in the same space); per skill, the Frechet distance between Gaussians fitted to the
generated and the real projected windows, divided by K (so it reads per dimension, as CAMDM
reports it); the FID is the mean over the skills, each counting once whatever its share.

Why: with a few hundred windows a skill against 128 feature dimensions, unscaled FID is decided
by its first two principal directions and a handful of outlying segments, so real windows score
against real windows as far apart as the differences read from it. Whitened, every kept direction
counts alike; keeping the first K drops the dead units and the directions that are mostly
estimation noise (python_server/docs/evaluation.md, "Why a whitened space, and how K was chosen", has the figures).

Bootstrap without copies: a resample of items gives each window a multiplicity (how often its
item was drawn); Gaussians are fitted with those multiplicities as frequency weights, which is
exactly the fit to the materialised resample, and the eigendecompositions of all resamples run in
one batched call. The generated and the reference windows are weighted by the SAME items: the
reference is the segments' own ground truth, segment i's real windows going with segment i's
generated ones.
"""
from dataclasses import dataclass

import torch

from ..skills import SKILLS
from .intervals import Interval, percentile_interval

# K, the dimension FID is measured in: the one that best told a known difference (a share of
# windows of the wrong skill) from the real-against-real floor (python_server/docs/evaluation.md, "how K was chosen").
DEFAULT_DIMENSION = 16
FLOOR_DRAWS = 200
# Directions with less than this share of the largest variance are numerically none.
RANK_TOLERANCE = 1e-9


@dataclass
class FeatureSpace:
    """A fixed whitened projection of evaluator features: x -> (x - mean) @ components, whose K
    coordinates are uncorrelated with unit variance on the windows it was fitted to."""

    mean: torch.Tensor          # [D]
    components: torch.Tensor    # [D, K]: principal directions by decreasing variance, each / its std

    @property
    def dimension(self) -> int:
        return self.components.shape[1]

    def project(self, features: torch.Tensor) -> torch.Tensor:
        """Evaluator features [M, D] -> [M, K]."""
        return (features.to(self.mean.dtype) - self.mean) @ self.components

    def to_state(self) -> dict:
        """Plain tensors, for torch.save and a weights_only load."""
        return {"mean": self.mean, "components": self.components}

    @staticmethod
    def from_state(state: dict) -> "FeatureSpace":
        return FeatureSpace(state["mean"], state["components"])


def fit_feature_space(features: torch.Tensor, k: int = DEFAULT_DIMENSION) -> FeatureSpace:
    """PCA of (the training players' real) features [M, D]: their mean and the first `k`
    principal directions, each divided by its standard deviation (whitened: the module docstring
    says why). Each direction's sign is fixed (its largest entry positive), so the same data give
    the same space wherever it is fitted."""
    data = features.double()
    variances, directions = torch.linalg.eigh(torch.cov(data.T))
    # The evaluator's ReLU features have dead units: directions past their rank carry no variance.
    rank = int((variances > RANK_TOLERANCE * variances.max()).sum())
    if not 1 <= k <= rank:
        raise ValueError(f"these features vary in {rank} directions; a feature space needs 1 <= k <= {rank}, got {k}")
    variances, directions = variances.flip(-1)[:k], directions.flip(-1)[:, :k]
    largest = directions.gather(0, directions.abs().argmax(0, keepdim=True))
    return FeatureSpace(data.mean(0), directions * largest.sign() / variances.sqrt())


@dataclass
class Windows:
    """Evaluator windows: features [W, K] (projected or not), the skill each was made for [W] and
    the item (segment) each belongs to [W], numbered 0..N-1 alike on every side compared."""

    features: torch.Tensor
    skill: torch.Tensor
    item: torch.Tensor

    @staticmethod
    def case_major(features: torch.Tensor, skill: torch.Tensor, items: int) -> "Windows":
        """Windows listed item by item, each item with the same number of them (as
        smgdiff.eval.harness.embed_windows lists them)."""
        return Windows(features, skill, torch.arange(items).repeat_interleave(len(features) // items))

    @staticmethod
    def single(features: torch.Tensor, skill: torch.Tensor) -> "Windows":
        """Windows that are each their own item (drawn one by one, not by segment)."""
        return Windows(features, skill, torch.arange(len(skill)))

    @property
    def items(self) -> int:
        return int(self.item.max()) + 1 if len(self.item) else 0


def gaussian_moments(features: torch.Tensor, weight: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean [..., K] and unbiased covariance [..., K, K] of features [W, K] counted with frequency
    weights [..., W] (window multiplicities): the same as the mean and covariance of the rows
    repeated that often. Float64, and centred on the plain mean first so that the one-pass
    second moment loses no precision. The covariance is NaN where the weights sum to less than 2.
    Holds W x K x K numbers at once: meant for the windows of a skill in a projected space."""
    centre = features.double().mean(0)
    data, weight = features.double() - centre, weight.double()
    total = weight.sum(-1)[..., None]
    mean = weight @ data / total
    # One matrix product for all weightings: the weights against every window's outer product.
    second = (weight @ (data[:, :, None] * data[:, None, :]).flatten(1)).unflatten(-1, data.shape[1:] * 2)
    covariance = (second - total[..., None] * mean[..., :, None] * mean[..., None, :]) / (total[..., None] - 1)
    return mean + centre, torch.where(total[..., None] >= 2, covariance, torch.nan)


def _symmetric_sqrt(matrix: torch.Tensor) -> torch.Tensor:
    values, vectors = torch.linalg.eigh(matrix)
    return (vectors * values.clamp_min(0).sqrt()[..., None, :]) @ vectors.mT


def gaussian_frechet(mean_a, covariance_a, mean_b, covariance_b) -> torch.Tensor:
    """|mu_a - mu_b|^2 + Tr(S_a + S_b - 2 (S_b^1/2 S_a S_b^1/2)^1/2), batched over leading dims,
    through symmetric eigendecompositions (exact for rank-deficient covariances). NaN where
    either covariance is."""
    finite = ~(covariance_a.isnan().any((-1, -2)) | covariance_b.isnan().any((-1, -2)))
    a = torch.where(finite[..., None, None], covariance_a, 0.0)
    b = torch.where(finite[..., None, None], covariance_b, 0.0)
    root_b = _symmetric_sqrt(b)
    cross = torch.linalg.eigvalsh(root_b @ a @ root_b).clamp_min(0).sqrt().sum(-1)
    traces = a.diagonal(0, -2, -1).sum(-1) + b.diagonal(0, -2, -1).sum(-1)
    distance = (mean_a - mean_b).square().sum(-1) + traces - 2 * cross
    return torch.where(finite, distance, torch.nan)


def frechet_distance(generated: torch.Tensor, real: torch.Tensor) -> float:
    """Frechet distance between Gaussians fitted to two feature sets [N, D] and [M, D], in
    squared feature units."""
    return float(gaussian_frechet(*gaussian_moments(generated, torch.ones(len(generated))),
                                  *gaussian_moments(real, torch.ones(len(real)))))


def fid(generated: torch.Tensor, real: torch.Tensor) -> float:
    """FID as CAMDM reports it: the Frechet distance of features [N, D] vs [M, D] divided by the
    dimension D (so it reads per feature, whatever the space's size). 0 for identical sets;
    needs at least 2 rows in each."""
    return frechet_distance(generated, real) / generated.shape[1]


def skill_fids(generated: Windows, generated_weight: torch.Tensor, reference: Windows,
               reference_weight: torch.Tensor) -> dict[int, torch.Tensor]:
    """{skill index: [R] FID of that skill's generated windows against its reference ones}, every
    window counted by its weight ([R, W] per side, or [1, W] for one weighting shared by all R:
    bootstrap multiplicities, the 0/1 of a split, ones). NaN where a side's windows of the skill
    weigh less than 2; skills missing from either side are left out."""
    scores = {}
    for skill in sorted(set(generated.skill.tolist()) & set(reference.skill.tolist())):
        mine, theirs = generated.skill == skill, reference.skill == skill
        distance = gaussian_frechet(*gaussian_moments(generated.features[mine], generated_weight[:, mine]),
                                    *gaussian_moments(reference.features[theirs], reference_weight[:, theirs]))
        scores[skill] = distance / generated.features.shape[1]
    return scores


def weighted_fid(generated: Windows, generated_weight: torch.Tensor, reference: Windows,
                 reference_weight: torch.Tensor) -> torch.Tensor:
    """[R] FID: the mean of `skill_fids` over the skills that have one (CAMDM's per-class
    measure: each skill counts once whatever its share of windows); NaN where none has."""
    scores = skill_fids(generated, generated_weight, reference, reference_weight)
    if not scores:
        return torch.full((max(len(generated_weight), len(reference_weight)),), torch.nan, dtype=torch.float64)
    return torch.stack(list(scores.values()), -1).nanmean(-1)


def fid_per_skill(generated: torch.Tensor, generated_skill: torch.Tensor, real: torch.Tensor,
                  real_skill: torch.Tensor) -> dict[int, float]:
    """{skill index: FID of that skill's generated windows [N, D] against its real ones [M, D]},
    for every skill with at least 2 windows on both sides; the FID is the mean of these."""
    scores = skill_fids(Windows.single(generated, generated_skill), torch.ones(1, len(generated)),
                        Windows.single(real, real_skill), torch.ones(1, len(real)))
    return {skill: float(score) for skill, score in scores.items() if not score.isnan()}


def item_weights(windows: Windows, indices: torch.Tensor) -> torch.Tensor:
    """[R, W] multiplicity of every window under item resamples [R, N]: how often its item was
    drawn."""
    ones = torch.ones(indices.shape, dtype=torch.float64)
    drawn = torch.zeros(indices.shape, dtype=torch.float64).scatter_add_(1, indices, ones)
    return drawn[:, windows.item]


def resampled_fid(generated: Windows, reference: Windows, indices: torch.Tensor) -> torch.Tensor:
    """[R] FID (per-skill mean) of each resample [R, N] of the items, the same items drawn on
    both sides."""
    return weighted_fid(generated, item_weights(generated, indices), reference, item_weights(reference, indices))


def _all_items(indices: torch.Tensor) -> torch.Tensor:
    return torch.arange(indices.shape[1])[None]


def fid_interval(generated: Windows, reference: Windows, indices: torch.Tensor) -> Interval:
    """FID of all items with its 95% bootstrap interval over the item resamples [R, N]
    (smgdiff.eval.intervals.resamples, stratified by skill). FID is biased upward in small samples
    and a resample holds about 63% distinct items, so the interval can sit above the value
    (an example in python_server/docs/evaluation.md): read a method's level against the floors, and compare methods by
    fid_paired_difference, where that bias falls on both alike. For many methods, compute
    `resampled_fid` once each and combine with intervals.percentile_interval."""
    return percentile_interval(float(resampled_fid(generated, reference, _all_items(indices))[0]),
                               resampled_fid(generated, reference, indices))


def fid_paired_difference(method_a: Windows, method_b: Windows, reference: Windows, indices: torch.Tensor) -> Interval:
    """FID(a) - FID(b) with its interval, both methods and the reference drawn by the same
    item resamples [R, N]."""
    def difference(rows):
        return resampled_fid(method_a, reference, rows) - resampled_fid(method_b, reference, rows)
    return percentile_interval(float(difference(_all_items(indices))[0]), difference(indices))


def _draws_summary(scores: torch.Tensor) -> Interval:
    """A floor: the mean FID over the draws, with their 2.5th and 97.5th percentiles."""
    return percentile_interval(float(scores.nanmean()), scores)


def half_split_floor(reference: Windows, draws: int = FLOOR_DRAWS, seed: int = 0) -> Interval:
    """FID of real windows against real windows of the same players: per draw, the items are split
    into two random halves (by item, so no segment's windows are on both sides) and one half is
    scored against the other. Value: the mean over the draws; low, high: their 2.5th and 97.5th
    percentiles. What "no difference" scores with half the reference's windows a side."""
    generator = torch.Generator().manual_seed(seed)
    rank = torch.rand(draws, reference.items, generator=generator).argsort(-1).argsort(-1)
    first_half = (rank < reference.items // 2).double()[:, reference.item]
    return _draws_summary(weighted_fid(reference, first_half, reference, 1 - first_half))


def group_floor(train_features: torch.Tensor, train_skill: torch.Tensor, reference: Windows,
                draws: int = FLOOR_DRAWS, seed: int = 0) -> Interval:
    """FID of the training players' real windows against the reference (the test players'): per
    draw and skill, as many training windows as the reference has (all when there are fewer),
    drawn without replacement. Summarised as half_split_floor's. What "as real as real motion of
    other players" scores."""
    generator = torch.Generator().manual_seed(seed)
    weight = torch.zeros(draws, len(train_skill), dtype=torch.float64)
    for skill in reference.skill.unique():
        pool = (train_skill == skill).nonzero().squeeze(1)
        wanted = min(len(pool), int((reference.skill == skill).sum()))
        chosen = pool[torch.rand(draws, len(pool), generator=generator).argsort(-1)[:, :wanted]]
        weight.scatter_(1, chosen, 1.0)
    train = Windows.single(train_features, train_skill)
    return _draws_summary(weighted_fid(train, weight, reference, torch.ones(1, len(reference.skill))))


def floors(reference: Windows, train_features: torch.Tensor, train_skill: torch.Tensor,
           draws: int = FLOOR_DRAWS, seed: int = 0) -> dict:
    """Both floors of a (projected) reference, for a report: {"dimension", "windows_per_skill",
    "half_split", "train_vs_test"}, each floor as {"value" (mean over draws), "low", "high"}."""
    counts = torch.bincount(reference.skill, minlength=len(SKILLS))
    return {"dimension": reference.features.shape[1],
            "windows_per_skill": {SKILLS[skill]: int(count) for skill, count in enumerate(counts)},
            "half_split": half_split_floor(reference, draws, seed).to_dict(),
            "train_vs_test": group_floor(train_features, train_skill, reference, draws, seed).to_dict()}

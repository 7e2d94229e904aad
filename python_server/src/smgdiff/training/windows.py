"""How a run draws its training windows and holds out its validation windows: the data's own
mix, or weighted by skill and by kicks, split between processes under torchrun."""
import math
import sys
from pathlib import Path

import torch
from torch.utils.data import DataLoader, DistributedSampler, Sampler, Subset

from ..data.soccerx import read_tree
from ..data.splits import load_split
from ..data.windows import WindowDataset
from ..errors import UserError
from ..motion.layout import Slices
from ..motion.window import PAST, WINDOW
from ..skills import SKILL_INDEX
from .distributed import Distributed
from .settings import TrainSettings

# Validation windows overlap less than training ones: the same players, fewer near-duplicates.
VALIDATION_STRIDE = 8
VALIDATION_SEED = 0


def load_windows(data: Path, stride: int, progress: bool) -> tuple[WindowDataset, WindowDataset]:
    """(training windows, validation windows): the validation players' (data.splits), never the
    test players'. With `progress`, lists on stderr the files it leaves out and warns when there
    is nothing to validate on; an empty training split is an error."""
    report = read_tree(data, progress=progress)
    if progress:
        report.print_left_out(data, "training")
    if not report.clips:
        raise UserError(f"no usable clips in {data}; `smgdiff data check {data}` says why")
    split = load_split(data, report.clips)
    if progress:
        print(f"{len(split.train)} training clips, {len(split.validation)} validation clips "
              f"(split by {split.rule}; the {len(split.test)} test clips are left out): cutting windows")
    if not split.train:
        raise UserError(f"the training split of {data} is empty: its {len(report.clips)} usable clips are all "
                        f"validation or test players' (split by {split.rule}); add clips of training players "
                        "or name them in the manifest's split")
    train_set = WindowDataset(split.train, stride=stride)
    if len(train_set) == 0:
        raise UserError(f"no training windows in {data}: the training clips need at least {WINDOW} frames each")
    val_set = WindowDataset(split.validation, stride=VALIDATION_STRIDE)
    if progress and len(val_set) == 0:
        held = (f"its {len(split.validation)} validation clips are shorter than {WINDOW} frames"
                if split.validation else "it has no validation clips")
        print(f"WARNING: nothing to validate on in {data}: {held} (split by {split.rule}), so this run reports "
              "no validation loss and nothing shows overfitting; add validation players (the manifest's "
              "split.validation, or more performers)", file=sys.stderr)
    return train_set, val_set


def skill_weights(dataset: WindowDataset, balance: float) -> torch.Tensor:
    """Sampling weight per window: its skill's window count to the power -`balance`, so 0 keeps
    the data's mix and 1 draws every skill equally often (the built-in set has three times as
    many dribble windows as shot windows)."""
    skills = torch.tensor([SKILL_INDEX[dataset.clips[clip].skill] for clip, _ in dataset.windows])
    counts = torch.bincount(skills).double()
    return counts[skills].pow(-balance)


# A kick: the ball's speed changes by more than this between two frames (m/s). Dribble touches
# and trick cuts change it by 1.5-2.6 m/s in the built-in set, shots by 15-29.
KICK_SPEED_CHANGE = 6.0


def kick_windows(dataset: WindowDataset, threshold: float = KICK_SPEED_CHANGE) -> torch.Tensor:
    """[windows] bool: the window's future frames hold a kick (see KICK_SPEED_CHANGE)."""
    flags = []
    for clip_index, start in dataset.windows:
        speed = dataset.features[clip_index][start + PAST - 1:start + WINDOW, Slices.BALL_VEL].norm(dim=-1)
        flags.append(bool(((speed[1:] - speed[:-1]).abs() > threshold).any()))
    return torch.tensor(flags, dtype=torch.bool)


def sampling_weights(dataset: WindowDataset, balance: float, kick_weight: float) -> torch.Tensor:
    """skill_weights, times `kick_weight` for the windows whose future holds a kick."""
    weights = skill_weights(dataset, balance)
    if kick_weight != 1.0:
        weights = torch.where(kick_windows(dataset), weights * kick_weight, weights)
    return weights


class WeightedDistributedSampler(Sampler):
    """Each epoch, len(weights) windows drawn with replacement in proportion to `weights` (the
    same draw in every process for a seed and epoch), split between processes as
    DistributedSampler splits: process r takes every world_size-th from the r-th."""

    def __init__(self, weights: torch.Tensor, num_replicas: int = 1, rank: int = 0, seed: int = 0):
        self.weights, self.num_replicas, self.rank, self.seed, self.epoch = weights, num_replicas, rank, seed, 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return math.ceil(len(self.weights) / self.num_replicas)

    def __iter__(self):
        generator = torch.Generator().manual_seed(self.seed + self.epoch)
        drawn = torch.multinomial(self.weights, len(self) * self.num_replicas, replacement=True, generator=generator)
        return iter(drawn[self.rank::self.num_replicas].tolist())


def make_sampler(dataset: WindowDataset, settings: TrainSettings, distributed: Distributed):
    if settings.balance_skills == 0 and settings.kick_weight == 1.0:
        return DistributedSampler(dataset, num_replicas=distributed.world_size, rank=distributed.rank,
                                  shuffle=True, seed=settings.seed)
    weights = sampling_weights(dataset, settings.balance_skills, settings.kick_weight)
    return WeightedDistributedSampler(weights, distributed.world_size, distributed.rank, settings.seed)


def batches(loader: DataLoader, sampler: DistributedSampler, dataset: WindowDataset, seed: int, epoch: int):
    """Endless batches, a fresh shuffle and fresh trajectory smoothing choices each epoch."""
    while True:
        sampler.set_epoch(epoch)
        dataset.seed = seed + epoch
        yield from loader
        epoch += 1


def to_device(batch: dict, device: torch.device) -> dict:
    return {name: value.to(device, non_blocking=True) for name, value in batch.items()}


def validation_loader(dataset: WindowDataset, settings: TrainSettings) -> DataLoader | None:
    """A fixed random subset of `val_batches` batches (the windows come ordered by clip)."""
    if len(dataset) == 0:
        return None
    order = torch.randperm(len(dataset), generator=torch.Generator().manual_seed(VALIDATION_SEED))
    subset = Subset(dataset, order[:settings.val_batches * settings.batch_size].tolist())
    return DataLoader(subset, batch_size=settings.batch_size, num_workers=settings.workers)

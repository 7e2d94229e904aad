"""Feature statistics: the per-dimension mean and std every model normalises its inputs with.

Computed from training windows (smgdiff.data.windows.compute_stats) and stored in each
checkpoint, so a checkpoint alone is enough to serve.
"""
from dataclasses import dataclass

import torch

from ..atomic import atomic_torch_save
from ..errors import UserError
from ..safe_load import UnreadableFile, load_torch_file


@dataclass
class FeatureStats:
    """Per-dimension mean and std of the last dim, for 160-dim features or 4-dim trajectories."""

    mean: torch.Tensor
    std: torch.Tensor

    def to(self, device) -> "FeatureStats":
        """These statistics on `device` (a pipeline keeps them where its models run, so that
        normalising there copies nothing between devices)."""
        return FeatureStats(self.mean.to(device), self.std.to(device))

    def normalise(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean.to(x)) / self.std.to(x)

    def denormalise(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.std.to(x) + self.mean.to(x)

    def save(self, path) -> None:
        atomic_torch_save({"mean": self.mean, "std": self.std}, path)

    @staticmethod
    def load(path) -> "FeatureStats":
        try:
            state = load_torch_file(path)
            return FeatureStats(state["mean"], state["std"])
        except UnreadableFile as unreadable:
            reason = unreadable.reason
        except (KeyError, TypeError, IndexError) as error:
            reason = f"not a statistics file ({type(error).__name__}: {error})"
        raise UserError(f"cannot read statistics from {path}: {reason}; recompute them from the training data")

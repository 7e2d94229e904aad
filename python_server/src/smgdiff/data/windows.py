"""Training windows (smgdiff.motion.window: 10 past + 45 future frames) in the canonical frame and
their statistics.

Each clip is encoded and its trajectory smoothed once; a window is then only a slice and a
canonical transform, so an item costs little and any stride is cheap.
"""
import numpy as np
import torch
from torch.utils.data import Dataset

from ..errors import UserError
from ..motion.canonical import to_canonical
from ..motion.clip import Clip
from ..motion.features import encode_clip
from ..motion.layout import FEATURE_DIM, Slices
from ..motion.stats import FeatureStats
from ..motion.trajectory import (TRAJECTORY_DIM, gaussian_smooth, to_canonical_trajectory,
                                 trajectory_from_features, waypoints_from_trajectory)
from ..motion.window import ANCHOR_FRAME, PAST, WINDOW, window_starts
from ..skills import SKILL_INDEX

# Training mixes raw and smoothed future trajectories (the authors' 50/25/25) so that the smooth
# trajectories the controller produces at runtime are not out of distribution.
SMOOTHING_SIGMAS = (0.0, 5.0, 10.0)
SMOOTHING_PROBABILITIES = (0.5, 0.25, 0.25)


class WindowDataset(Dataset):
    """Windows of a list of clips. An item is a dict of tensors:

    features [55, 160] canonical; past_trajectory [10, 4] and future_trajectory [45, 4] in the
    same frame (the past raw, the future raw or smoothed, chosen per item); waypoints [3, 4] of
    that future; skill, clip_index, player_index (-1 without a player) and start (frame in clip).
    The smoothing choice depends only on (seed, index): set `seed` per epoch for fresh choices.
    """

    def __init__(self, clips: list[Clip], stride: int = 1, seed: int = 0):
        if stride < 1:
            raise UserError(f"window stride must be at least 1, got {stride}")
        self.clips, self.stride, self.seed = clips, stride, seed
        self.players = tuple(sorted({clip.player for clip in clips if clip.player is not None}))
        self._player_index = {player: index for index, player in enumerate(self.players)}
        self.features = [encode_clip(clip) for clip in clips]
        # trajectories[clip][k] is the world trajectory smoothed with SMOOTHING_SIGMAS[k].
        self.trajectories = []
        for features in self.features:
            raw = trajectory_from_features(features)
            self.trajectories.append([gaussian_smooth(raw, sigma) for sigma in SMOOTHING_SIGMAS])
        self.windows = [(clip_index, start) for clip_index, clip in enumerate(clips)
                        for start in window_starts(clip.frames, stride)]

    def __len__(self) -> int:
        return len(self.windows)

    def smoothing_choice(self, index: int) -> int:
        """Which of SMOOTHING_SIGMAS item `index` uses; reproducible across workers and runs."""
        rng = np.random.default_rng((self.seed, index))
        return int(rng.choice(len(SMOOTHING_SIGMAS), p=SMOOTHING_PROBABILITIES))

    def __getitem__(self, index: int) -> dict:
        batch = self.batch([index])
        return {name: value[0] for name, value in batch.items()}

    def __getitems__(self, indices: list[int]) -> list[dict]:
        """The items `indices` names, cut in one batched transform (a DataLoader calls this for
        a whole batch; item by item, the canonical transform's small tensor operations cost ten
        times as much)."""
        batch = self.batch(indices)
        return [{name: value[row] for name, value in batch.items()} for row in range(len(indices))]

    def batch(self, indices: list[int]) -> dict:
        """The items `indices` names, stacked: each value gets a leading batch dimension."""
        windows = [self.windows[index] for index in indices]
        frames = [slice(start, start + WINDOW) for _, start in windows]
        features, anchor = to_canonical(torch.stack([self.features[clip][cut] for (clip, _), cut in
                                                     zip(windows, frames)]), ANCHOR_FRAME)
        raw = torch.stack([self.trajectories[clip][0][cut] for (clip, _), cut in zip(windows, frames)])
        chosen = torch.stack([self.trajectories[clip][self.smoothing_choice(index)][cut]
                              for index, (clip, _), cut in zip(indices, windows, frames)])
        raw, chosen = (to_canonical_trajectory(trajectory, anchor) for trajectory in (raw, chosen))
        future = chosen[:, PAST:]
        clips = [self.clips[clip] for clip, _ in windows]
        return {
            "features": features,
            "past_trajectory": raw[:, :PAST],
            "future_trajectory": future,
            "waypoints": waypoints_from_trajectory(future),
            "skill": torch.tensor([SKILL_INDEX[clip.skill] for clip in clips]),
            "clip_index": torch.tensor([clip for clip, _ in windows]),
            "player_index": torch.tensor([self._player_index.get(clip.player, -1) for clip in clips]),
            "start": torch.tensor([start for _, start in windows]),
        }

    def canonical_windows(self, clip_index: int, batch: int = 1024):
        """Yield the clip's windows as canonical features [W, 55, 160] and raw trajectories
        [W, 55, 4], `batch` windows at a time (for statistics without one item at a time)."""
        starts = window_starts(self.clips[clip_index].frames, self.stride)
        features = self.features[clip_index]
        trajectory = self.trajectories[clip_index][0]
        for first in range(0, len(starts), batch):
            index = torch.tensor(starts[first:first + batch])[:, None] + torch.arange(WINDOW)
            canonical, anchor = to_canonical(features[index], ANCHOR_FRAME)
            yield canonical, to_canonical_trajectory(trajectory[index], anchor)


# Below this a dimension barely varies; dividing by its std would blow up noise in it.
MIN_STD = 1e-2


class _Moments:
    """Sums of x and x^2 over rows of the last dim, in float64 so millions of frames add up."""

    def __init__(self, dim: int):
        self.count = 0
        self.total = torch.zeros(dim, dtype=torch.float64)
        self.total_squares = torch.zeros(dim, dtype=torch.float64)

    def add(self, values: torch.Tensor) -> None:
        rows = values.double().flatten(0, -2)
        self.count += rows.shape[0]
        self.total += rows.sum(0)
        self.total_squares += (rows**2).sum(0)

    def stats(self) -> FeatureStats:
        mean = self.total / self.count
        std = (self.total_squares / self.count - mean**2).clamp_min(0).sqrt().clamp_min(MIN_STD)
        return FeatureStats(mean.float(), std.float())


def compute_stats(train: WindowDataset) -> tuple[FeatureStats, FeatureStats]:
    """(feature stats [160], trajectory stats [4]) over every frame of the canonical windows of
    a training set (trajectories unsmoothed).

    Contact labels keep mean 0 / std 1, so normalised they are still 0/1 labels.
    """
    if len(train) == 0:
        raise UserError("no training windows to compute statistics from: "
                        f"clips need at least {WINDOW} frames")
    features, trajectories = _Moments(FEATURE_DIM), _Moments(TRAJECTORY_DIM)
    for clip_index in range(len(train.clips)):
        for window_features, window_trajectories in train.canonical_windows(clip_index):
            features.add(window_features)
            trajectories.add(window_trajectories)
    feature_stats = features.stats()
    feature_stats.mean[Slices.CONTACTS] = 0.0
    feature_stats.std[Slices.CONTACTS] = 1.0
    return feature_stats, trajectories.stats()

"""The pose a session starts from: ten frames of a player standing with the ball at their feet.

The model needs ten past frames before it can generate. They come from the dataset generator's
own standing motion (on the default skeleton), so the first generation starts from a pose the
model has seen, not from a T-pose it has not.
"""
import dataclasses
from functools import lru_cache

import numpy as np
import torch

from ..data.synth.generate import build_clip
from ..data.synth.players import sample_players
from ..data.windows import ANCHOR_FRAME, PAST
from ..motion.canonical import to_canonical
from ..motion.features import encode_clip
from ..motion.layout import Slices

_CANDIDATE_SEEDS = range(32)


@lru_cache(maxsize=1)
def standing_start() -> torch.Tensor:
    """[10, 160] world features: standing at the origin facing +Z at the last frame, ball at the
    feet. Deterministic (the first standing clip of a fixed player that keeps the ball close)."""
    player = dataclasses.replace(sample_players(1, np.random.default_rng(0))[0], bone_scale=1.0)
    for seed in _CANDIDATE_SEEDS:
        clip, _ = build_clip("start", "stand", player, np.random.default_rng(seed))
        features = encode_clip(clip)
        middle = clip.frames // 2
        window = features[middle - PAST:middle]
        if bool((window[:, Slices.BALL_WEIGHT] > 0.5).all()):
            canonical, _ = to_canonical(window[None].float(), ANCHOR_FRAME)
            return canonical[0]
    raise RuntimeError("no standing clip with the ball at the feet among the candidate seeds")

"""The standing start the server ships (smgdiff/control/standing_start.npy), made from the
dataset generator's own standing motion: ten frames of a player standing with the ball at their
feet.

The model needs ten past frames before it can generate; taking them from the motion it was trained
on makes the first generation start from a pose it has seen, not from a T-pose. The server loads
the shipped frames (smgdiff.control.start) instead of running the generator at start-up;
tests/test_controller.py checks that they are what this module makes. After a generator change,
remake them with `python -m smgdiff.data.synth.standing python_server/src/smgdiff/control/standing_start.npy`.
"""
import dataclasses
import sys

import numpy as np
import torch

from ...motion.canonical import to_canonical
from ...motion.features import encode_clip
from ...motion.layout import Slices
from ...motion.window import ANCHOR_FRAME, PAST
from .generate import build_clip
from .players import sample_players

_CANDIDATE_SEEDS = range(32)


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


if __name__ == "__main__":
    if len(sys.argv) != 2 or not sys.argv[1].endswith(".npy"):
        sys.exit("usage: python -m smgdiff.data.synth.standing OUT.npy")
    np.save(sys.argv[1], standing_start().numpy())
    print(f"wrote {sys.argv[1]}", file=sys.stderr)

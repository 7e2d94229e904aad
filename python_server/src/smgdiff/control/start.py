"""The pose a session starts from: ten frames of a player standing with the ball at their feet.

Shipped as data (standing_start.npy, [10, 160] canonical features: standing at the origin facing
+Z at the last frame), made from the dataset generator's own standing motion by
smgdiff.data.synth.standing, so the server needs no generator to start.
"""
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch

STANDING_START = Path(__file__).with_name("standing_start.npy")


@lru_cache(maxsize=1)
def standing_start() -> torch.Tensor:
    """[10, 160] world features: standing at the origin facing +Z at the last frame, ball at the
    feet. Read once; every session shares it."""
    return torch.from_numpy(np.load(STANDING_START))

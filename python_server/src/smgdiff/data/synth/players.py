"""Synthetic players: body size and the style parameters that make each one move differently."""
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class Player:
    player_id: str
    bone_scale: float        # uniform bone scale, 0.9-1.1 (body height)
    preferred_foot: int      # 0 left, 1 right; touches and shots favour it
    stride_scale: float      # longer strides at the same speed (lower cadence)
    arm_swing: float         # arm swing amplitude factor
    top_speed: float         # sprint speed, m/s
    lean: float              # forward lean into speed and acceleration
    step_width: float        # lateral foot placement, metres (half the distance between feet)
    touch_rate: float        # dribble touch frequency factor
    shot_power: float        # ball speed of a full shot, m/s
    split: str               # "train", "validation" or "test"

    def to_json(self) -> dict:
        return asdict(self)


def split_of(index: int, count: int, held_out_fraction: float) -> str:
    """The group of player `index` of `count`: the last `held_out_fraction` (at least one) are
    test players, as many before them validation players (when three or more), the rest train.
    By position alone, so the players' draws do not depend on the split."""
    held = max(1, int(round(count * held_out_fraction))) if count > 1 else 0
    validation = held if count - 2 * held >= 1 else 0
    if index >= count - held:
        return "test"
    return "validation" if index >= count - held - validation else "train"


def sample_players(count: int, rng: np.random.Generator, held_out_fraction: float = 1 / 6) -> list[Player]:
    """`count` players in three disjoint groups (`split_of`): 60 give 40 train, 10 validation and
    10 test players."""
    players = []
    for index in range(count):
        players.append(Player(
            player_id=f"p{index:02d}",
            bone_scale=float(rng.uniform(0.9, 1.1)),
            preferred_foot=int(rng.random() < 0.78),  # about four in five players are right-footed
            stride_scale=float(rng.uniform(0.92, 1.08)),
            arm_swing=float(rng.uniform(0.7, 1.3)),
            top_speed=float(rng.uniform(6.2, 7.4)),
            lean=float(rng.uniform(0.75, 1.25)),
            step_width=float(rng.uniform(0.07, 0.11)),
            touch_rate=float(rng.uniform(0.8, 1.2)),
            shot_power=float(rng.uniform(18.0, 30.0)),
            split=split_of(index, count, held_out_fraction),
        ))
    return players

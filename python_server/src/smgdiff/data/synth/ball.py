"""The ball of a clip: rolling on grass between foot touches, free physics after a shot.

The ball's velocity changes sharply only at touches. Between two ground touches the ball rolls in
a straight line with a steady deceleration, and the touch velocity is solved so that it arrives
exactly where the next touching foot will be (the keyframe); a touch with an explicit velocity
(a shot) sends it off under free physics.
"""
from dataclasses import dataclass

import numpy as np
import torch

from ...motion.clip import BALL_RADIUS, FPS
from ...motion.physics import free_flight, roll_velocity
from ...rotations import axis_angle_to_matrix, matrix_to_axis_angle


@dataclass
class Touch:
    frame: int
    foot: int                          # 0 left, 1 right
    part: str                          # instep, inside, outside, sole
    position: np.ndarray               # ball centre at the touch, metres
    velocity: np.ndarray | None = None  # explicit outgoing velocity; None = roll to the next touch


@dataclass
class BallTrack:
    position: np.ndarray     # [N, 3]
    orientation: np.ndarray  # [N, 3] axis-angle


def _roll(start: np.ndarray, velocity: np.ndarray, seconds: np.ndarray, deceleration: float) -> np.ndarray:
    """Ground positions of a ball rolling from `start` with `velocity` after `seconds`."""
    speed = np.linalg.norm(velocity[[0, 2]])
    if speed < 1e-9:
        return np.repeat(start[None], len(seconds), 0)
    direction = velocity / speed
    stop = speed / deceleration
    t = np.minimum(seconds, stop)
    distance = speed * t - 0.5 * deceleration * t * t
    return start[None] + distance[:, None] * direction[None]


def simulate_ball(frames: int, touches: list[Touch], deceleration: float,
                  rest_position: np.ndarray | None = None, incoming_velocity: np.ndarray | None = None) -> BallTrack:
    """The ball over a clip.

    With no touches the ball rests at `rest_position`. Before the first touch it rests at that
    touch's position, or, given `incoming_velocity`, rolls into it. A touch without velocity must
    be followed by another touch (the keyframe it rolls to).
    """
    position = np.empty((frames, 3))
    touches = sorted(touches, key=lambda t: t.frame)
    if not touches:
        position[:] = rest_position
        return BallTrack(position, _rolling_orientation(position))
    first = touches[0]
    before = np.arange(first.frame + 1)
    if incoming_velocity is None or np.linalg.norm(incoming_velocity) < 1e-6:
        position[: first.frame + 1] = first.position
    else:  # rolling in: run the roll backwards in time (faster the earlier)
        tau = (first.frame - before) / FPS
        direction = incoming_velocity / np.linalg.norm(incoming_velocity)
        speed = np.linalg.norm(incoming_velocity)
        position[: first.frame + 1] = first.position - (speed * tau + 0.5 * deceleration * tau**2)[:, None] * direction
    for index, touch in enumerate(touches):
        start, stop = touch.frame, frames if index + 1 == len(touches) else min(touches[index + 1].frame, frames - 1)
        if touch.velocity is not None:
            position[start + 1:] = free_flight(touch.position, touch.velocity, frames - 1 - start, deceleration)
            break
        if index + 1 == len(touches):
            raise ValueError("the last touch needs an explicit velocity")
        following = touches[index + 1]
        velocity = roll_velocity(touch.position, following.position, (following.frame - touch.frame) / FPS, deceleration)
        seconds = (np.arange(start, stop + 1) - start) / FPS
        position[start:stop + 1] = _roll(touch.position, velocity, seconds, deceleration)
        position[start:stop + 1, 1] = BALL_RADIUS
    return BallTrack(position, _rolling_orientation(position))


def _rolling_orientation(position: np.ndarray) -> np.ndarray:
    """Axis-angle orientation of a ball that rolls without slipping along `position`."""
    steps = np.diff(position, axis=0)
    # Rolling over the ground: rotation axis = up x motion, angle = distance / radius.
    spins = torch.from_numpy(np.stack([steps[:, 2], np.zeros(len(steps)), -steps[:, 0]], -1) / BALL_RADIUS)
    rotation = torch.eye(3, dtype=torch.float64)
    rotations = [rotation]
    for spin in axis_angle_to_matrix(spins):
        rotation = spin @ rotation
        rotations.append(rotation)
    return matrix_to_axis_angle(torch.stack(rotations)).numpy()

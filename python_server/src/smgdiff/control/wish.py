"""Player input -> the wished path and the TGM's waypoints, in the canonical frame.

The canonical frame puts the current root at the origin facing +Z. The wished path starts at the
current velocity and moves it towards direction * speed with the feel's acceleration, braking and
turn rate, so a keyboard's instant direction changes become a path a body can follow.
"""
import math

import numpy as np
import torch

from ..motion.clip import FPS
from ..motion.trajectory import WAYPOINT_FRAMES, waypoints_from_trajectory
from .feel import ControlFeel

FUTURE = 45
_MOVING = 0.3  # m/s: slower than this the path keeps its heading


def wished_trajectory(direction: torch.Tensor, speed: torch.Tensor, velocity: torch.Tensor,
                      feel: ControlFeel, frames: int = FUTURE) -> torch.Tensor:
    """direction [B, 2] (x, z; unit or zero), speed [B] m/s (or [B, frames]: the speed wished at
    each future frame), current velocity [B, 2] m/s -> [B, frames, 4] (x, z, sin heading, cos
    heading)."""
    # A 45-step loop over [B, 2] values: numpy does it in a tenth of the time torch's per-op
    # dispatch takes, and it runs once per generation on the server's critical path.
    dt = 1.0 / FPS
    d = direction.detach().cpu().double().numpy()
    d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-6)
    speeds = speed.detach().cpu().double().numpy()
    speeds = np.repeat(speeds[:, None], frames, axis=1) if speeds.ndim == 1 else speeds
    if speeds.shape != (len(d), frames):
        raise ValueError(f"speed must be [B] or [B, {frames}], got {tuple(speed.shape)}")
    v = velocity.detach().cpu().double().numpy().copy()
    position = np.zeros_like(v)
    heading = np.zeros(len(v))
    wanted_heading = np.arctan2(d[:, 0], d[:, 1])
    horizon = int(round(feel.waypoint_horizon * FPS))
    turn_step = feel.turn_rate * dt
    out = np.empty((len(v), frames, 4))
    for frame in range(frames):
        if frame >= horizon:
            v = np.zeros_like(v)
        else:
            target = d * speeds[:, frame, None]
            speeding_up = np.linalg.norm(target, axis=-1) >= np.linalg.norm(v, axis=-1)
            limit = np.where(speeding_up, feel.acceleration, feel.deceleration) * dt
            change = target - v
            v = v + change * np.minimum(limit / np.maximum(np.linalg.norm(change, axis=-1), 1e-9), 1.0)[:, None]
        position = position + v * dt
        moving = np.linalg.norm(v, axis=-1) > _MOVING
        goal = np.where(moving, np.arctan2(v[:, 0], v[:, 1]), np.where(speeds[:, 0] > 0, heading, wanted_heading))
        turn = np.remainder(goal - heading + math.pi, 2 * math.pi) - math.pi
        heading = heading + np.clip(turn, -turn_step, turn_step)
        out[:, frame] = np.stack([position[:, 0], position[:, 1], np.sin(heading), np.cos(heading)], -1)
    return torch.from_numpy(out).to(dtype=direction.dtype, device=direction.device)


def waypoints(wished: torch.Tensor) -> torch.Tensor:
    """[B, 45, 4] wished path -> [B, K, 4] TGM waypoints at WAYPOINT_FRAMES."""
    return waypoints_from_trajectory(wished, WAYPOINT_FRAMES)

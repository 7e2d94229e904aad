"""Player input -> the wished path and the TGM's waypoints, in the canonical frame.

The canonical frame puts the current root at the origin facing +Z. The wished path starts at the
current velocity and moves it towards direction * speed with the feel's acceleration, braking and
turn rate, so a keyboard's instant direction changes become a path a body can follow.
"""
import math

import torch

from ..motion.clip import FPS
from ..motion.trajectory import WAYPOINT_FRAMES, waypoints_from_trajectory
from .feel import ControlFeel

FUTURE = 45
_MOVING = 0.3  # m/s: slower than this the path keeps its heading


def wished_trajectory(direction: torch.Tensor, speed: torch.Tensor, velocity: torch.Tensor,
                      feel: ControlFeel, frames: int = FUTURE) -> torch.Tensor:
    """direction [B, 2] (x, z; unit or zero), speed [B] m/s, current velocity [B, 2] m/s ->
    [B, frames, 4] (x, z, sin heading, cos heading)."""
    dt = 1.0 / FPS
    direction = direction / direction.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    target = direction * speed[:, None]
    v = velocity.clone()
    position = torch.zeros_like(v)
    heading = torch.zeros(v.shape[0], dtype=v.dtype, device=v.device)
    wanted_heading = torch.atan2(direction[:, 0], direction[:, 1])
    horizon = int(round(feel.waypoint_horizon * FPS))
    out = []
    for frame in range(frames):
        if frame >= horizon:
            v = torch.zeros_like(v)
        else:
            speeding_up = target.norm(dim=-1) >= v.norm(dim=-1)
            limit = torch.where(speeding_up, torch.full_like(speed, feel.acceleration),
                                torch.full_like(speed, feel.deceleration)) * dt
            change = target - v
            v = v + change * (limit / change.norm(dim=-1).clamp_min(1e-9)).clamp(max=1.0)[:, None]
        position = position + v * dt
        moving = v.norm(dim=-1) > _MOVING
        goal = torch.where(moving, torch.atan2(v[:, 0], v[:, 1]),
                           torch.where(speed > 0, heading, wanted_heading))
        turn = torch.remainder(goal - heading + math.pi, 2 * math.pi) - math.pi
        heading = heading + turn.clamp(-feel.turn_rate * dt, feel.turn_rate * dt)
        out.append(torch.stack([position[:, 0], position[:, 1], torch.sin(heading), torch.cos(heading)], -1))
    return torch.stack(out, dim=1)


def waypoints(wished: torch.Tensor) -> torch.Tensor:
    """[B, 45, 4] wished path -> [B, K, 4] TGM waypoints at WAYPOINT_FRAMES."""
    return waypoints_from_trajectory(wished, WAYPOINT_FRAMES)

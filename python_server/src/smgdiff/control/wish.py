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
                      feel: ControlFeel | list, frames: int = FUTURE) -> torch.Tensor:
    """direction [B, 2] (x, z; unit or zero), speed [B] m/s (or [B, frames]: the speed wished at
    each future frame), current velocity [B, 2] m/s, the feel (or one per item) -> [B, frames, 4]
    (x, z, sin heading, cos heading)."""
    feels = list(feel) if isinstance(feel, (list, tuple)) else [feel] * len(direction)
    if len(feels) != len(direction):
        raise ValueError(f"{len(feels)} feels for {len(direction)} items")
    speeds = speed.detach().cpu().double()
    speeds = speeds[:, None].expand(-1, frames) if speeds.dim() == 1 else speeds
    if tuple(speeds.shape) != (len(direction), frames):
        raise ValueError(f"speed must be [B] or [B, {frames}], got {tuple(speed.shape)}")
    paths = [_wished_path(d, s, v, f, frames) for d, s, v, f in zip(
        direction.detach().cpu().double().tolist(), speeds.tolist(), velocity.detach().cpu().double().tolist(), feels)]
    return torch.tensor(paths, dtype=direction.dtype, device=direction.device).reshape(len(paths), frames, 4)


def _wished_path(direction: list, speeds: list, velocity: list, feel: ControlFeel, frames: int) -> list:
    """One item's wished path, frame by frame: [frames] of (x, z, sin heading, cos heading). A
    45-step loop over a few numbers, on Python floats: at this size numpy's per-call overhead
    made it ten times slower, and it runs once per generation on the server's critical path."""
    dt = 1.0 / FPS
    x, z = direction
    length = max(math.sqrt(x * x + z * z), 1e-6)
    x, z = x / length, z / length
    vx, vz = velocity
    px = pz = heading = 0.0
    wanted_heading = math.atan2(x, z)
    horizon = int(round(feel.waypoint_horizon * FPS))
    turn_step = feel.turn_rate * dt
    out = []
    for frame in range(frames):
        if frame >= horizon:
            vx = vz = 0.0
        else:
            target_x, target_z = x * speeds[frame], z * speeds[frame]
            speeding_up = math.sqrt(target_x * target_x + target_z * target_z) >= math.sqrt(vx * vx + vz * vz)
            limit = (feel.acceleration if speeding_up else feel.deceleration) * dt
            change_x, change_z = target_x - vx, target_z - vz
            share = min(limit / max(math.sqrt(change_x * change_x + change_z * change_z), 1e-9), 1.0)
            vx, vz = vx + change_x * share, vz + change_z * share
        px, pz = px + vx * dt, pz + vz * dt
        if math.sqrt(vx * vx + vz * vz) > _MOVING:
            goal = math.atan2(vx, vz)
        else:
            goal = heading if speeds[0] > 0 else wanted_heading
        turn = (goal - heading + math.pi) % (2 * math.pi) - math.pi
        heading = heading + min(max(turn, -turn_step), turn_step)
        out.append((px, pz, math.sin(heading), math.cos(heading)))
    return out


def waypoints(wished: torch.Tensor) -> torch.Tensor:
    """[B, 45, 4] wished path -> [B, K, 4] TGM waypoints at WAYPOINT_FRAMES."""
    return waypoints_from_trajectory(wished, WAYPOINT_FRAMES)

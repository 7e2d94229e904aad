"""The root trajectory: per frame (x, z, sin heading, cos heading), its smoothing and waypoints,
and the target (direction, speed, heading) a future trajectory implies.

Heading is stored as a unit (sin, cos) pair rather than an angle so it has no wrap-around, and
because that pair is the forward direction on the ground it rotates exactly like a position.
"""
import math

import torch
import torch.nn.functional as F

from ..rotations import heading_of, rotation_6d_to_matrix, yaw_matrix
from .canonical import Anchor
from .clip import FPS
from .layout import Slices


class TrajectorySlices:
    POS = slice(0, 2)        # root x, z on the ground, metres
    HEADING = slice(2, 4)    # (sin, cos) of the root heading, forward +Z = (0, 1)


TRAJECTORY_DIM = 4
# Future frames (1-based, of the 45 generated) whose position and heading become waypoints.
WAYPOINT_FRAMES = (15, 30, 45)

_GROUND = [0, 2]  # x and z of a 3-vector


class TargetSlices:
    """The control a CAMDM-style model follows instead of a trajectory: where to go, how fast,
    and which way to face at the end."""

    DIRECTION = slice(0, 2)  # unit (x, z) on the ground from the current root to the target
    SPEED = slice(2, 3)      # m/s of the straight path there
    HEADING = slice(3, 5)    # (sin, cos) of the heading at the target


TARGET_DIM = 5
# Below this distance to the target the direction fades to 0 (it is divided by this instead of the
# distance): the few centimetres a standing player drifts are no direction.
TARGET_DIRECTION_FADE = 0.05


def trajectory_from_features(features: torch.Tensor) -> torch.Tensor:
    """[..., T, 160] features -> [..., T, 4] trajectory of the root (joint 0)."""
    root_rotation = rotation_6d_to_matrix(features[..., Slices.ROTATIONS][..., :6])
    heading = heading_of(root_rotation)
    position = features[..., Slices.ROOT_POS][..., _GROUND]
    return torch.cat([position, torch.sin(heading)[..., None], torch.cos(heading)[..., None]], dim=-1)


def _rotate_ground(vectors: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """Rotate [..., T, 2] (x, z) vectors by yaw [...] about +Y, as yaw_matrix rotates 3-vectors."""
    rotation = yaw_matrix(yaw)[..., _GROUND, :][..., _GROUND]
    return (rotation[..., None, :, :] @ vectors[..., None])[..., 0]


def to_canonical_trajectory(trajectory: torch.Tensor, anchor: Anchor) -> torch.Tensor:
    """World [..., T, 4] trajectory into the anchor's frame, the same map as canonical.to_canonical."""
    position = trajectory[..., TrajectorySlices.POS] - anchor.origin[..., None, _GROUND]
    return torch.cat([_rotate_ground(position, -anchor.yaw),
                      _rotate_ground(trajectory[..., TrajectorySlices.HEADING], -anchor.yaw)], dim=-1)


def to_world_trajectory(trajectory: torch.Tensor, anchor: Anchor) -> torch.Tensor:
    """Inverse of `to_canonical_trajectory`."""
    position = _rotate_ground(trajectory[..., TrajectorySlices.POS], anchor.yaw)
    return torch.cat([position + anchor.origin[..., None, _GROUND],
                      _rotate_ground(trajectory[..., TrajectorySlices.HEADING], anchor.yaw)], dim=-1)


def gaussian_kernel(sigma: float, like: torch.Tensor) -> torch.Tensor:
    """A normalised Gaussian of `sigma` frames, radius ceil(3 sigma) (at least 1), in like's dtype
    and device."""
    radius = max(1, math.ceil(3 * sigma))
    offsets = torch.arange(-radius, radius + 1, dtype=like.dtype, device=like.device)
    kernel = torch.exp(-0.5 * (offsets / sigma) ** 2)
    return kernel / kernel.sum()


def gaussian_smooth(trajectory: torch.Tensor, sigma: float) -> torch.Tensor:
    """Gaussian filter along time (dim -2), ends padded by repeating the end frames.

    Headings are averaged as (sin, cos) and put back on the unit circle, which is the mean
    direction and never jumps at +-pi the way averaging angles would.
    """
    if sigma <= 0:
        return trajectory.clone()
    kernel = gaussian_kernel(sigma, trajectory)
    radius = (kernel.shape[0] - 1) // 2
    lead, frames = trajectory.shape[:-2], trajectory.shape[-2]
    channels = trajectory.reshape((-1, frames, TRAJECTORY_DIM)).transpose(1, 2)  # [N, 4, T]
    padded = F.pad(channels, (radius, radius), mode="replicate")
    smoothed = F.conv1d(padded.reshape(-1, 1, frames + 2 * radius), kernel.view(1, 1, -1))
    smoothed = smoothed.reshape(channels.shape).transpose(1, 2).reshape(lead + (frames, TRAJECTORY_DIM))
    heading = smoothed[..., TrajectorySlices.HEADING]
    heading = heading / heading.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    return torch.cat([smoothed[..., TrajectorySlices.POS], heading], dim=-1)


def waypoints_from_trajectory(future_trajectory: torch.Tensor, times=WAYPOINT_FRAMES) -> torch.Tensor:
    """[..., 45, 4] future trajectory -> [..., K, 4] at the given 1-based future frames."""
    return future_trajectory[..., [t - 1 for t in times], :]


def target_from_trajectory(future_trajectory: torch.Tensor) -> torch.Tensor:
    """[..., T, 4] canonical future trajectory (the current root at the origin) -> [..., 5]
    target: the straight path from the current root to its last frame, at the speed that gets
    there in T frames, facing its last heading (TargetSlices)."""
    displacement = future_trajectory[..., -1, TrajectorySlices.POS]
    distance = displacement.norm(dim=-1, keepdim=True)
    seconds = future_trajectory.shape[-2] / FPS
    return torch.cat([displacement / distance.clamp_min(TARGET_DIRECTION_FADE), distance / seconds,
                      future_trajectory[..., -1, TrajectorySlices.HEADING]], dim=-1)


def straight_trajectory(start: torch.Tensor, end: torch.Tensor, frames: int) -> torch.Tensor:
    """[..., 4] start and end frames -> [..., frames, 4]: frames 1..`frames` of the straight path
    from start to end at constant speed, facing the end's heading all the way (the path a user
    wishes for)."""
    fraction = torch.arange(1, frames + 1, dtype=end.dtype, device=end.device)[:, None] / frames
    path = end[..., None, :].repeat_interleave(frames, dim=-2)
    path[..., TrajectorySlices.POS] = torch.lerp(start[..., None, TrajectorySlices.POS], end[..., None, TrajectorySlices.POS],
                                                 fraction)
    return path

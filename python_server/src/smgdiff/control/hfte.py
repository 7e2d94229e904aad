"""HFTE: blend a new future trajectory into the one being followed, near points first following
the old and far points the new, so speed and heading never jump."""
import torch

from ..motion.trajectory import TrajectorySlices


def blend_weights(frames: int, bias: float, like: torch.Tensor) -> torch.Tensor:
    """w_i = 1 - (1 - i / frames) ** bias for i = 1..frames: 0 -> keep old, 1 -> take new."""
    i = torch.arange(1, frames + 1, dtype=like.dtype, device=like.device)
    return 1 - (1 - i / frames) ** bias


def hfte_blend(old: torch.Tensor, new: torch.Tensor, bias: float, heading_exponent: float) -> torch.Tensor:
    """[B, T, 4] trajectories in the same frame -> the blended [B, T, 4]."""
    frames = old.shape[-2]
    position = blend_weights(frames, bias, old)[:, None]
    heading = blend_weights(frames, heading_exponent, old)[:, None]
    out = old.clone()
    out[..., TrajectorySlices.POS] = torch.lerp(old[..., TrajectorySlices.POS], new[..., TrajectorySlices.POS], position)
    mixed = torch.lerp(old[..., TrajectorySlices.HEADING], new[..., TrajectorySlices.HEADING], heading)
    out[..., TrajectorySlices.HEADING] = mixed / mixed.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    return out

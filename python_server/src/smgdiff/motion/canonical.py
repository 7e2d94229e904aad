"""Windows in a canonical frame: origin at an anchor frame's root on the ground, facing +Z.

Rotating into the anchor heading (not only translating) makes every window start the same way
round, so the model need not learn each behaviour at every world heading.
"""
from dataclasses import dataclass

import torch

from ..rotations import heading_of, matrix_to_6d, rotation_6d_to_matrix, yaw_matrix
from .layout import Slices


@dataclass
class Anchor:
    origin: torch.Tensor   # [..., 3] root position at the anchor frame, y = 0
    yaw: torch.Tensor      # [...] root heading at the anchor frame, radians


def anchor_of(features: torch.Tensor, index: int) -> Anchor:
    """The anchor of frame `index` of [..., T, 160] features."""
    frame = features[..., index, :]
    origin = frame[..., Slices.ROOT_POS] * torch.tensor([1.0, 0.0, 1.0], dtype=frame.dtype, device=frame.device)
    root_rotation = rotation_6d_to_matrix(frame[..., Slices.ROTATIONS][..., :6])
    return Anchor(origin, heading_of(root_rotation))


def _transform(features: torch.Tensor, rotation: torch.Tensor, shift_before: torch.Tensor | None,
               shift_after: torch.Tensor | None) -> torch.Tensor:
    """Apply p -> rotation @ (p - shift_before) + shift_after to positions, rotation to vectors
    and the root orientation. rotation: [..., 3, 3], broadcast over time."""
    out = features.clone()
    r = rotation[..., None, :, :]
    root = features[..., Slices.ROOT_POS]
    if shift_before is not None:
        root = root - shift_before[..., None, :]
    root = (r @ root[..., None])[..., 0]
    if shift_after is not None:
        root = root + shift_after[..., None, :]
    out[..., Slices.ROOT_POS] = root
    for vectors in (Slices.BALL_REL, Slices.BALL_VEL):
        out[..., vectors] = (r @ features[..., vectors][..., None])[..., 0]
    root_rotation = rotation_6d_to_matrix(features[..., Slices.ROTATIONS.start:Slices.ROTATIONS.start + 6])
    out[..., Slices.ROTATIONS.start:Slices.ROTATIONS.start + 6] = matrix_to_6d(r @ root_rotation)
    return out


def to_canonical(features: torch.Tensor, index: int) -> tuple[torch.Tensor, Anchor]:
    """[..., T, 160] world features -> canonical features and the anchor to go back."""
    anchor = anchor_of(features, index)
    return _transform(features, yaw_matrix(-anchor.yaw), anchor.origin, None), anchor


def to_world(features: torch.Tensor, anchor: Anchor) -> torch.Tensor:
    """Inverse of `to_canonical`."""
    return _transform(features, yaw_matrix(anchor.yaw), None, anchor.origin)

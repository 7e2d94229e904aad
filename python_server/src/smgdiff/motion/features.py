"""Clip <-> 160-dim features: 6D rotations, contacts, ball control weight, relative ball.

All functions take batched tensors [..., T, ...] with time on the dim before the per-frame data.
"""
from dataclasses import dataclass

import torch

from ..rotations import matrix_to_6d, rotation_6d_to_matrix
from ..skeleton import FOOT_JOINTS, LEFT_FOOT_JOINTS, NUM_JOINTS, RIGHT_FOOT_JOINTS, Skeleton
from .clip import FPS, Clip
from .layout import FEATURE_DIM, Slices


@dataclass(frozen=True)
class ContactParams:
    """Contact label thresholds (the authors' values), metres and metres per frame."""

    ankle_height: float = 0.10
    foot_height: float = 0.05
    ground_speed: float = 0.01           # displacement per frame below which a foot is still
    ball_distance: float = 0.15          # ball centre to ankle, foot or their midpoint
    lifted_ball_distance: float = 0.30   # the same while that foot is off the ground
    control_radius: float = 2.0          # w_b reaches 0 at this ground distance from the pelvis


def ball_control_weight(ball: torch.Tensor, root: torch.Tensor, radius: float = 2.0) -> torch.Tensor:
    """w_b = clip(1 - |b_xz - h_xz| / radius, 0, 1), shape [..., T]."""
    ground = (ball - root)[..., ::2].norm(dim=-1)   # x and z (a slice: the server calls this every frame)
    return (1.0 - ground / radius).clamp(0.0, 1.0)


def ball_in_reach(ball: torch.Tensor, root: torch.Tensor, radius: float = 2.0) -> torch.Tensor:
    """[...] bool: the ball is within the control radius of the pelvis (w_b > 0), so the model
    moves it. The played ball and the controller use this; contact guidance reads the same rule
    off the encoded w_b row (Pipeline.contact_guided)."""
    return ball_control_weight(ball, root, radius) > 0


def frame_displacement(x: torch.Tensor) -> torch.Tensor:
    """|x[t] - x[t-1]| along the time dim (-3 for [..., T, J, 3]); frame 0 copies frame 1."""
    step = (x[..., 1:, :, :] - x[..., :-1, :, :]).norm(dim=-1)
    return torch.cat([step[..., :1, :], step], dim=-2)


def feet_low(joints: torch.Tensor, params: ContactParams = ContactParams()) -> torch.Tensor:
    """[..., 4] bool for l_ankle, r_ankle, l_foot, r_foot of joints [..., 24, 3]: below their
    contact heights."""
    limit = torch.tensor([params.ankle_height, params.ankle_height, params.foot_height, params.foot_height],
                         dtype=joints.dtype, device=joints.device)
    return joints[..., FOOT_JOINTS, 1] < limit


def foot_ground_contacts(joints: torch.Tensor, params: ContactParams = ContactParams()) -> torch.Tensor:
    """[..., T, 4] labels for l_ankle, r_ankle, l_foot, r_foot: low and still."""
    still = frame_displacement(joints[..., FOOT_JOINTS, :]) < params.ground_speed
    return (feet_low(joints, params) & still).to(joints.dtype)


def foot_ball_contacts(joints: torch.Tensor, ball: torch.Tensor, ground: torch.Tensor,
                       params: ContactParams = ContactParams()) -> torch.Tensor:
    """[..., T, 2] labels for the left and right foot touching the ball.

    A foot touches when the ball centre is within `ball_distance` of its ankle, foot joint or
    their midpoint, or within `lifted_ball_distance` while neither of its joints is on the ground.
    """
    labels = []
    for side, (ankle, foot) in enumerate((LEFT_FOOT_JOINTS, RIGHT_FOOT_JOINTS)):
        points = torch.stack([joints[..., ankle, :], joints[..., foot, :],
                              0.5 * (joints[..., ankle, :] + joints[..., foot, :])], dim=-2)
        nearest = (points - ball[..., None, :]).norm(dim=-1).min(dim=-1).values
        lifted = (ground[..., side] + ground[..., side + 2]) == 0
        touching = (nearest < params.ball_distance) | (lifted & (nearest < params.lifted_ball_distance))
        labels.append(touching)
    return torch.stack(labels, dim=-1).to(joints.dtype)


def ball_velocity(ball: torch.Tensor, fps: int = FPS) -> torch.Tensor:
    """Backward difference in m/s along the time dim (-2); frame 0 copies frame 1."""
    step = (ball[..., 1:, :] - ball[..., :-1, :]) * fps
    return torch.cat([step[..., :1, :], step], dim=-2)


def encode(root: torch.Tensor, rotations: torch.Tensor, ball: torch.Tensor, skeleton: Skeleton,
           params: ContactParams = ContactParams(), fps: int = FPS) -> torch.Tensor:
    """Features [..., T, 160] from root [..., T, 3], local rotation matrices [..., T, 24, 3, 3]
    and ball centre [..., T, 3]."""
    joints, _ = skeleton.forward_kinematics(rotations, root)
    weight = ball_control_weight(ball, root, params.control_radius)
    ground = foot_ground_contacts(joints, params)
    features = torch.empty(root.shape[:-1] + (FEATURE_DIM,), dtype=root.dtype, device=root.device)
    features[..., Slices.ROOT_POS] = root
    features[..., Slices.ROTATIONS] = matrix_to_6d(rotations).flatten(-2)
    features[..., Slices.BALL_REL] = (ball - root) * weight[..., None]
    features[..., Slices.BALL_VEL] = ball_velocity(ball, fps)
    features[..., Slices.BALL_WEIGHT] = weight[..., None]
    features[..., Slices.FOOT_GROUND] = ground
    features[..., Slices.FOOT_BALL] = foot_ball_contacts(joints, ball, ground, params)
    return features


def encode_clip(clip: Clip, params: ContactParams = ContactParams()) -> torch.Tensor:
    """[N, 160] world-frame features of a clip."""
    return encode(clip.root_translation, clip.local_rotation_matrices(), clip.ball_position, clip.skeleton, params)


@dataclass
class DecodedMotion:
    root: torch.Tensor            # [..., T, 3]
    rotations: torch.Tensor       # [..., T, 24, 3, 3] local
    joints: torch.Tensor          # [..., T, 24, 3] global positions
    ball: torch.Tensor            # [..., T, 3] global ball centre; NaN where w_b == 0
    ball_known: torch.Tensor      # [..., T] bool, w_b > min_weight
    ball_weight: torch.Tensor     # [..., T]
    foot_ground: torch.Tensor     # [..., T, 4]
    foot_ball: torch.Tensor       # [..., T, 2]


def decode_ball(features: torch.Tensor, min_weight: float = 1e-3):
    """(ball [..., 3] in the world, NaN where unknown; known [...] bool, w_b > min_weight; w_b
    clamped to [0, 1]) of features [..., 160]."""
    weight = features[..., Slices.BALL_WEIGHT][..., 0].clamp(0.0, 1.0)
    known = weight > min_weight
    safe_weight = torch.where(known, weight, torch.ones_like(weight))
    ball = features[..., Slices.ROOT_POS] + features[..., Slices.BALL_REL] / safe_weight[..., None]
    return torch.where(known[..., None], ball, torch.full_like(ball, float("nan"))), known, weight


def decode_features(features: torch.Tensor, skeleton: Skeleton, min_weight: float = 1e-3) -> DecodedMotion:
    """Features [..., T, 160] back to root, rotations, joint positions and the global ball.

    The ball is only recoverable where w_b > 0: the relative ball is stored times w_b, so it
    carries no position once the ball leaves the control radius.
    """
    root = features[..., Slices.ROOT_POS]
    rotations = rotation_6d_to_matrix(features[..., Slices.ROTATIONS].unflatten(-1, (NUM_JOINTS, 6)))
    joints, _ = skeleton.forward_kinematics(rotations, root)
    ball, known, weight = decode_ball(features, min_weight)
    return DecodedMotion(root, rotations, joints, ball, known, weight,
                         features[..., Slices.FOOT_GROUND], features[..., Slices.FOOT_BALL])

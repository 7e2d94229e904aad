"""Motion matching, the baseline commercial soccer games use: play the database frames whose
current pose and future trajectory best match the player's, with inertialized transitions.

The database is every frame of the training players' clips that has 9 frames before it and 45
after (a training window's anchor frame). Each entry is described by matching features in its
canonical frame (smgdiff.motion.canonical: its root on the ground at the origin, facing +Z):
- current pose: the toe positions and velocities, the root velocity and the relative ball;
- future trajectory: root position and heading at the waypoint frames (15, 30, 45 ahead).
Each feature is divided by its spread over the database, so that no unit dominates.

A search takes the nearest entry of the same skill, then plays the 45 frames after it, expressed
in the canonical frame of the last frame played: the entry's frame and the last frame played both
sit at the origin facing +Z, so the root carries on without a jump in position or heading. What
still differs (the pose, the root height, the velocities) is removed by inertialization: the
difference at the seam, and its rate of change, decay to zero as a critically damped spring, so
the body moves into the new motion without a jump in pose or velocity.

`MotionMatching.future_motion` has the motion denoiser's signature, so the rollout and the
controller drive it in the same way as the diffusion model.
"""
import math

import torch

from ..data.windows import WindowDataset
from ..motion.window import ANCHOR_FRAME, PAST, WINDOW
from ..motion.canonical import to_canonical
from ..motion.clip import FPS, Clip
from ..motion.features import decode_features
from ..motion.layout import Slices
from ..motion.trajectory import TrajectorySlices, waypoints_from_trajectory
from ..rotations import axis_angle_to_matrix, matrix_to_6d, matrix_to_axis_angle, rotation_6d_to_matrix
from ..skeleton import NUM_JOINTS, Skeleton
from ..skills import SKILL_INDEX
from .metrics import TOE_JOINTS

# Seconds for the seam's remaining difference to halve: most of it is gone in 0.3 s.
TRANSITION_HALFLIFE = 0.1
# Parts of the frame that are positions in the canonical frame, inertialized like one.
_POSITIONS = (Slices.ROOT_POS, Slices.BALL_REL, Slices.BALL_WEIGHT)


def matching_features(past: torch.Tensor, waypoints: torch.Tensor,
                      skeleton: Skeleton | None = None) -> torch.Tensor:
    """Canonical past frames [B, >=2, 160] and waypoints [B, K, 4] -> matching features [B, 15 + 4K]:
    toe positions (6) and velocities (6, m/s), root velocity (3, m/s), relative ball (3; 0 out of
    reach), then the waypoints' positions and headings."""
    last_two = past[:, -2:]
    joints = decode_features(last_two, skeleton or Skeleton.default()).joints
    toes = joints[:, :, TOE_JOINTS]
    root = last_two[..., Slices.ROOT_POS]
    return torch.cat([toes[:, -1].flatten(1), ((toes[:, -1] - toes[:, 0]) * FPS).flatten(1),
                      (root[:, -1] - root[:, 0]) * FPS, last_two[:, -1, Slices.BALL_REL],
                      waypoints[..., TrajectorySlices.POS].flatten(1), waypoints[..., TrajectorySlices.HEADING].flatten(1)],
                     dim=1)


class MotionDatabase:
    """Every anchor frame of the given clips (training players' only, for a fair test) with its
    matching features and skill."""

    def __init__(self, clips: list[Clip]):
        self.windows = WindowDataset(clips, stride=1)
        if len(self.windows) == 0:
            raise ValueError(f"motion matching needs clips of at least {WINDOW} frames")
        features = []
        for clip_index in range(len(clips)):
            for canonical, trajectory in self.windows.canonical_windows(clip_index):
                features.append(matching_features(canonical[:, :PAST], waypoints_from_trajectory(trajectory[:, PAST:])))
        self.features = torch.cat(features)
        self.scale = self.features.std(0).clamp_min(1e-3)
        # windows lists (clip, start) in the order canonical_windows yields them
        self.skill = torch.tensor([SKILL_INDEX[clips[clip].skill] for clip, _ in self.windows.windows])

    def __len__(self) -> int:
        return len(self.features)

    def search(self, query: torch.Tensor, skill: torch.Tensor) -> torch.Tensor:
        """Entry index [B] nearest to each query [B, D] among entries of its skill (any entry
        when the database has none of that skill)."""
        distance = torch.cdist(query / self.scale, self.features / self.scale)
        other_skill = self.skill[None, :] != skill[:, None]
        has_skill = (~other_skill).any(dim=1, keepdim=True)
        distance = distance.masked_fill(other_skill & has_skill, math.inf)
        return distance.argmin(dim=1)

    def window(self, entries: torch.Tensor) -> torch.Tensor:
        """Canonical features [B, 55, 160] of the entries' windows: 9 frames before the entry, the
        entry frame (index 9, at the origin facing +Z) and the 45 after it."""
        frames = []
        for entry in entries.tolist():
            clip, start = self.windows.windows[entry]
            frames.append(self.windows.features[clip][start:start + WINDOW])
        return to_canonical(torch.stack(frames), ANCHOR_FRAME)[0]


def spring_decay(offset: torch.Tensor, velocity: torch.Tensor, frames: int, halflife: float,
                 fps: int = FPS) -> torch.Tensor:
    """A critically damped spring from `offset` moving at `velocity` (per frame) to zero:
    x(t) = (x0 + (v0 + y x0) t) exp(-y t), y = 2 ln 2 / halflife, at t = 1..frames.
    [B, ...] -> [B, frames, ...]."""
    rate = 2 * math.log(2) / (halflife * fps)
    t = torch.arange(1, frames + 1, dtype=offset.dtype).reshape((1, frames) + (1,) * (offset.dim() - 1))
    x0, v0 = offset[:, None], velocity[:, None]
    return (x0 + (v0 + rate * x0) * t) * torch.exp(-rate * t)


def _rotations(features: torch.Tensor) -> torch.Tensor:
    return rotation_6d_to_matrix(features[..., Slices.ROTATIONS].unflatten(-1, (NUM_JOINTS, 6)))


def inertialize(played: torch.Tensor, window: torch.Tensor, halflife: float = TRANSITION_HALFLIFE) -> torch.Tensor:
    """The frames to play after `played` [B, >=2, 160] when switching to `window` [B, 2 + F, 160]
    (its first two frames are the ones matched to the last two played, the F after are what to
    play), with the seam's difference in value and velocity decaying to zero. Both in the same
    frame. Returns [B, F, 160]."""
    source, target, future = played[:, -2:], window[:, :2], window[:, 2:].clone()
    frames = future.shape[1]
    for part in _POSITIONS:
        offset = source[:, 1, part] - target[:, 1, part]
        velocity = (source[:, 1, part] - source[:, 0, part]) - (target[:, 1, part] - target[:, 0, part])
        future[..., part] += spring_decay(offset, velocity, frames, halflife)
    future[..., Slices.BALL_WEIGHT] = future[..., Slices.BALL_WEIGHT].clamp(0.0, 1.0)
    # Rotations: the offset is the rotation from the target's pose to the played one, per joint,
    # as an axis-angle vector (and its rate from the two frames' angular velocities), applied on
    # the left of each played target rotation as it decays.
    source_rotation, target_rotation = _rotations(source), _rotations(target)
    offset = matrix_to_axis_angle(source_rotation[:, 1] @ target_rotation[:, 1].transpose(-1, -2))
    velocity = (matrix_to_axis_angle(source_rotation[:, 1] @ source_rotation[:, 0].transpose(-1, -2)) -
                matrix_to_axis_angle(target_rotation[:, 1] @ target_rotation[:, 0].transpose(-1, -2)))
    correction = axis_angle_to_matrix(spring_decay(offset, velocity, frames, halflife))
    future[..., Slices.ROTATIONS] = matrix_to_6d(correction @ _rotations(future)).flatten(-2)
    return future


class MotionMatching:
    """Motion matching behind the motion denoiser's interface (see the module docstring)."""

    def __init__(self, database: MotionDatabase, halflife: float = TRANSITION_HALFLIFE):
        self.database, self.halflife = database, halflife

    def search(self, skill: torch.Tensor, past: torch.Tensor, future_trajectory: torch.Tensor) -> torch.Tensor:
        """Database entries [B] for canonical past frames [B, 10, 160] and the wished future
        trajectory [B, 45, 4] (only its waypoints are matched)."""
        return self.database.search(matching_features(past, waypoints_from_trajectory(future_trajectory)), skill)

    def future_motion(self, skill: torch.Tensor, past: torch.Tensor, future_trajectory: torch.Tensor,
                      generator=None) -> torch.Tensor:
        """[B] skills, [B, 10, 160] canonical past, [B, 45, 4] trajectory -> [B, 45, 160] frames.
        Deterministic: `generator` is accepted for the denoiser's signature and not used."""
        window = self.database.window(self.search(skill, past, future_trajectory))
        return inertialize(past, window[:, ANCHOR_FRAME - 1:], self.halflife)

"""A motion clip as Soccer-X stores it: root translation, SMPL axis-angle poses and the ball."""
from dataclasses import dataclass, field

import torch

from ..rotations import axis_angle_to_matrix
from ..skeleton import NUM_JOINTS, Skeleton

FPS = 30
BALL_RADIUS = 0.11


@dataclass
class Clip:
    name: str
    skill: str
    root_translation: torch.Tensor      # [N, 3] metres
    poses: torch.Tensor                 # [N, 24, 3] axis-angle, joint 0 = global orientation
    ball_position: torch.Tensor         # [N, 3] ball centre, metres
    ball_orientation: torch.Tensor      # [N, 3] axis-angle
    skeleton: Skeleton = field(default_factory=Skeleton.default)
    player: str | None = None
    source: str | None = None           # file path it was read from, if any

    def __post_init__(self):
        n = self.root_translation.shape[0]
        shapes = {"root_translation": (n, 3), "poses": (n, NUM_JOINTS, 3),
                  "ball_position": (n, 3), "ball_orientation": (n, 3)}
        for key, shape in shapes.items():
            if tuple(getattr(self, key).shape) != shape:
                raise ValueError(f"clip {self.name}: {key} has shape {tuple(getattr(self, key).shape)}, expected {shape}")

    @property
    def frames(self) -> int:
        return self.root_translation.shape[0]

    def local_rotation_matrices(self) -> torch.Tensor:
        return axis_angle_to_matrix(self.poses)

    def joint_positions(self) -> torch.Tensor:
        """[N, 24, 3] global joint positions by forward kinematics."""
        positions, _ = self.skeleton.forward_kinematics(self.local_rotation_matrices(), self.root_translation)
        return positions

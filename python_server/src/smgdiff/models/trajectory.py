"""The trajectory generation model (TGM): skill + waypoints + past trajectory + noise -> the
45-frame future trajectory (root x/z, heading as sin/cos), in one forward pass.

Tokens: [skill][K waypoints][10 past trajectory frames][45 noise tokens], a pre-LN transformer
encoder, the outputs of the 45 noise tokens read as the trajectory. Waypoints are positions and
headings at a few future frames (smgdiff.motion.trajectory.WAYPOINT_FRAMES): what a controller
derives from a direction and a press intensity.

One pass from pure noise trained with plain MSE would learn to ignore the noise (the best guess
under MSE is the mean trajectory). So training draws `hypotheses` noise samples per item and
takes the loss of the best one (a variety loss): each noise region then learns its own plausible
trajectory, and different noise gives different trajectories for the same control.
"""
from dataclasses import dataclass

import torch
from torch import nn

from ..motion.trajectory import WAYPOINT_FRAMES
from .diffusion import Generators, standard_normal
from .transformer import Block, TransformerConfig


@dataclass
class TrajectoryConfig(TransformerConfig):
    trajectory_dim: int = 4
    waypoints: int = len(WAYPOINT_FRAMES)
    skills: int = 6
    hypotheses: int = 4           # noise samples per item in the variety loss
    loss_velocity: float = 1.0    # weight of the frame-to-frame difference MSE
    # Waypoint corruption in training, so keyboard-rough waypoints are in distribution.
    waypoint_noise: float = 0.15  # std of added noise, in normalised units
    waypoint_drop: float = 0.1    # chance per waypoint of being replaced by the null token


@dataclass
class TrajectoryCondition:
    skill: torch.Tensor         # [B] long
    waypoints: torch.Tensor     # [B, K, 4] normalised
    past: torch.Tensor          # [B, 10, 4] normalised
    keep_waypoint: torch.Tensor  # [B, K] bool

    @staticmethod
    def of(skill, waypoints, past) -> "TrajectoryCondition":
        keep = torch.ones(waypoints.shape[:2], dtype=torch.bool, device=waypoints.device)
        return TrajectoryCondition(skill, waypoints, past, keep)


class TrajectoryModel(nn.Module):
    def __init__(self, config: TrajectoryConfig):
        super().__init__()
        self.config = config
        d = config.width
        self.skill = nn.Embedding(config.skills, d)
        self.waypoint = nn.Linear(config.trajectory_dim, d)
        self.waypoint_time = nn.Parameter(torch.randn(config.waypoints, d) * 0.02)
        self.null_waypoint = nn.Parameter(torch.zeros(d))
        self.past = nn.Linear(config.trajectory_dim, d)
        self.past_position = nn.Parameter(torch.randn(config.past_frames, d) * 0.02)
        self.noise = nn.Linear(config.trajectory_dim, d)
        self.future_position = nn.Parameter(torch.randn(config.future_frames, d) * 0.02)
        self.blocks = nn.ModuleList(Block(d, config.heads, config.ff, config.dropout, True) for _ in range(config.layers))
        self.norm = nn.LayerNorm(d)
        self.head = nn.Linear(d, config.trajectory_dim)

    def forward(self, noise: torch.Tensor, condition: TrajectoryCondition) -> torch.Tensor:
        """noise [B, 45, 4] -> future trajectory [B, 45, 4] (normalised)."""
        waypoints = torch.where(condition.keep_waypoint[..., None], self.waypoint(condition.waypoints),
                                self.null_waypoint) + self.waypoint_time
        h = torch.cat([self.skill(condition.skill)[:, None], waypoints,
                       self.past(condition.past) + self.past_position,
                       self.noise(noise) + self.future_position], dim=1)
        for block in self.blocks:
            h = block(h)
        return self.head(self.norm(h[:, -self.config.future_frames:]))

    def sample(self, condition: TrajectoryCondition, generator: Generators = None, network=None) -> torch.Tensor:
        """A trajectory from fresh noise; `network`: what runs this model's forward (default
        itself; the pipeline's fixed-shape wrapper)."""
        shape = (condition.skill.shape[0], self.config.future_frames, self.config.trajectory_dim)
        noise = standard_normal(shape, generator, condition.skill.device)
        return (self if network is None else network)(noise, condition)

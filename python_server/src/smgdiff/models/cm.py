"""The CM baseline: a CAMDM-style motion denoiser, steered by a target instead of a trajectory.

CAMDM is steered by the user's input, a direction and a speed: the wish of a straight path at
constant velocity (its runtime blends that wish into the path the body is on, by HFTE), with no
trajectory model and no contact guidance. The CM model takes that control itself: it is the
project's motion denoiser with `condition="target"`, conditioned on the skill, the 10 past frames
and one target token (direction, speed, heading at the end: TargetSlices), trained by
`smgdiff train cm` (smgdiff.training.tasks.CMTask has the recipe).

`CMPipeline` puts it behind the interface the rollout and the controller drive: future_trajectory
returns the straight path to the last waypoint (CAMDM's wish), and future_motion reads the target
off whatever future trajectory it is given (that path, or the controller's HFTE blend of it),
so the target always comes from the same place as the trajectory the other methods follow.
"""
from pathlib import Path

import torch

from ..errors import UserError
from ..motion.trajectory import straight_trajectory, target_from_trajectory
from .checkpoint import load_checkpoint, model_from_checkpoint, stats_of
from .diffusion import Generators, Sampler, Schedule
from .motion import MotionCondition

CM_FILE = "cm.pt"


class CMPipeline:
    """The CM model of a checkpoint payload, sampled with the diffusion steps it was trained with
    (CAMDM ships 4); no guidance of any kind."""

    def __init__(self, payload: dict, device="cpu"):
        self.device = torch.device(device)
        self.denoiser = model_from_checkpoint(payload).to(self.device)
        self.feature_stats = stats_of(payload, "feature_stats")
        self.steps = self.denoiser.config.steps
        self.sampler = Sampler(Schedule(self.steps))

    def future_trajectory(self, skill: torch.Tensor, waypoints: torch.Tensor, past_trajectory: torch.Tensor,
                          generator: Generators = None) -> torch.Tensor:
        """[B] skills, [B, K, 4] waypoints, [B, 10, 4] past -> [B, 45, 4]: the straight path from
        the current root to the last waypoint at constant speed, facing the waypoint's heading."""
        return straight_trajectory(past_trajectory[:, -1], waypoints[:, -1], self.denoiser.config.future_frames)

    @torch.no_grad()
    def future_motion(self, skill: torch.Tensor, past_features: torch.Tensor, future_trajectory: torch.Tensor,
                      generator: Generators = None) -> torch.Tensor:
        """[B] skills, [B, 10, 160] past frames, [B, 45, 4] canonical trajectory -> [B, 45, 160]
        frames for the target of the trajectory's last frame."""
        condition = MotionCondition.of(skill.to(self.device), self.feature_stats.normalise(past_features.to(self.device)),
                                       target=target_from_trajectory(future_trajectory.to(self.device)))
        config = self.denoiser.config
        x0 = self.sampler.sample(self.denoiser, (skill.shape[0], config.future_frames, config.feature_dim),
                                 self.denoiser.encode(condition), generator=generator, device=self.device)
        return self.feature_stats.denormalise(x0)


def load_cm(folder, device="cpu") -> CMPipeline | None:
    """The CM baseline of `folder`/cm.pt; None for no folder (the evaluation then keeps its CM
    row on the SMGDiff denoiser)."""
    if folder is None:
        return None
    path = Path(folder) / CM_FILE
    if not path.is_file():
        raise UserError(f"no CM model at {path}; train one with `smgdiff train cm --data DIR --out {folder}` "
                        "(`make train-cm`)")
    return CMPipeline(load_checkpoint(path, "cm"), device)

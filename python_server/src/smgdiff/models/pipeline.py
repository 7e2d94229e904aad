"""Both stages together: waypoints -> trajectory (TGM) -> motion (denoiser + sampler).

Everything here is batched and in the canonical frame of each item (the last past frame's root
on the ground, facing +Z), in real units; normalisation happens inside.
"""
import argparse
from pathlib import Path

import torch

from ..motion.trajectory import TrajectorySlices, gaussian_smooth
from .checkpoint import load_checkpoint, model_from_checkpoint, stats_of
from .diffusion import GuidanceBatch, Generators, RescaledSteps, Sampler, Schedule
from .fastpath import EXECUTION_PATHS, compiled
from .guidance import ContactGuidance, GuidanceConfig
from .motion import MotionCondition
from .trajectory import TrajectoryCondition

TRAJECTORY_FILE = "trajectory.pt"
MOTION_FILE = "motion.pt"
# Frames (Gaussian sigma) the TGM's trajectory is smoothed over, its past included; see
# Pipeline.future_trajectory.
TRAJECTORY_SMOOTHING = 3.0


def add_skill_guidance_option(parser) -> None:
    """`--skill-guidance W` for the commands that sample (serve, sample, eval, bench model)."""
    def weight(text: str) -> float:
        value = float(text)
        if not value >= 0:
            raise argparse.ArgumentTypeError(f"must be a number >= 0 (1: no guidance), got {text}")
        return value
    parser.add_argument("--skill-guidance", metavar="W", type=weight,
                        help="classifier-free guidance weight on the skill: 1 turns it off, more makes each "
                             "skill more itself and costs one more denoiser pass per step (default: the "
                             "model's own, in its card)")


class Pipeline:
    def __init__(self, trajectory_payload: dict, motion_payload: dict, device="cpu", steps: int | None = None,
                 guidance_weight: float = 1.0, execution: str = "eager", contact_guidance: GuidanceConfig | None = None,
                 trajectory_smoothing: float = TRAJECTORY_SMOOTHING, skill_guidance: float | None = None):
        """`execution`: "eager", or "compile" for the compiled path (smgdiff.models.fastpath).
        `contact_guidance`: CGM settings; None (the default) samples without it.
        `trajectory_smoothing`: Gaussian sigma in frames for the TGM's output (0: none).
        `guidance_weight`, `skill_guidance`: classifier-free guidance weights on the past motion and
        on the skill (1: none; each other value costs one more denoiser pass per step); None takes
        the motion model's own `skill_guidance`."""
        if skill_guidance is not None and not skill_guidance >= 0:
            raise ValueError(f"skill_guidance must be >= 0 (1: none), got {skill_guidance}")
        if trajectory_smoothing < 0:
            raise ValueError(f"trajectory_smoothing must be >= 0 frames, got {trajectory_smoothing}")
        if execution not in EXECUTION_PATHS:
            raise ValueError(f"execution must be one of {EXECUTION_PATHS}, got {execution!r}")
        self.device = torch.device(device)
        self.trajectory_model = model_from_checkpoint(trajectory_payload).to(self.device)
        self.denoiser = model_from_checkpoint(motion_payload).to(self.device)
        if execution == "compile":
            compiled(self.trajectory_model)
            compiled(self.denoiser, "encode")
        self.feature_stats = stats_of(motion_payload, "feature_stats")
        self.trajectory_stats = stats_of(trajectory_payload, "trajectory_stats")
        self.motion_trajectory_stats = stats_of(motion_payload, "trajectory_stats")
        self.contact_guidance = contact_guidance
        self.trajectory_smoothing = trajectory_smoothing
        self.guidance_weight = guidance_weight
        self.skill_guidance = self.denoiser.config.skill_guidance if skill_guidance is None else skill_guidance
        self.set_steps(steps or motion_payload["config"]["steps"])
        self.meta = {"trajectory": trajectory_payload.get("meta", {}), "motion": motion_payload.get("meta", {})}

    def set_steps(self, steps: int) -> None:
        """Sample with `steps` denoising steps from now on (the denoiser is told the noise level it
        was trained with at each); contact guidance keeps its last steps."""
        self.sampler = Sampler(Schedule(steps), self.guidance_weight, self.skill_guidance)
        trained = self.denoiser.config.steps
        self.step_denoiser = self.denoiser if steps == trained else RescaledSteps(self.denoiser, trained, steps)
        if self.contact_guidance is not None:
            ContactGuidance(self.feature_stats, config=self.contact_guidance).attach(self.sampler)

    @staticmethod
    def load(model_dir, **options) -> "Pipeline":
        model_dir = Path(model_dir)
        return Pipeline(load_checkpoint(model_dir / TRAJECTORY_FILE, "trajectory"),
                        load_checkpoint(model_dir / MOTION_FILE, "motion"), **options)

    @torch.no_grad()
    def future_trajectory(self, skill: torch.Tensor, waypoints: torch.Tensor, past_trajectory: torch.Tensor,
                          generator: Generators = None) -> torch.Tensor:
        """[B] skills, [B, K, 4] waypoints, [B, 10, 4] past -> [B, 45, 4] future trajectory.

        The TGM's samples are smoothed over time (`trajectory_smoothing`) together with the past,
        so they also start where the past ends: the CPU-trained TGM's frame-to-frame noise
        (root acceleration 37 m/s^2 where the data has 0.8) would otherwise shake the body the
        motion model puts on the trajectory. The motion model was trained on smoothed
        trajectories as well (smgdiff.data.windows)."""
        stats = self.trajectory_stats
        condition = TrajectoryCondition.of(skill.to(self.device), stats.normalise(waypoints.to(self.device)),
                                           stats.normalise(past_trajectory.to(self.device)))
        future = stats.denormalise(self.trajectory_model.sample(condition, generator))
        heading = future[..., TrajectorySlices.HEADING]
        future[..., TrajectorySlices.HEADING] = heading / heading.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        if self.trajectory_smoothing > 0:
            past = past_trajectory.to(future)
            future = gaussian_smooth(torch.cat([past, future], dim=-2), self.trajectory_smoothing)[..., past.shape[-2]:, :]
        return future

    def future_motion(self, skill: torch.Tensor, past_features: torch.Tensor, future_trajectory: torch.Tensor,
                      generator: Generators = None) -> torch.Tensor:
        """[B] skills, [B, 10, 160] past frames, [B, 45, 4] trajectory -> [B, 45, 160] frames."""
        condition = MotionCondition.of(skill.to(self.device), self.feature_stats.normalise(past_features.to(self.device)),
                                       self.motion_trajectory_stats.normalise(future_trajectory.to(self.device)))
        guided = {"past": condition.drop_past, "skill": condition.drop_skill}
        terms = tuple(term for term, weight in self.sampler.weights.items() if weight != 1.0)
        with torch.no_grad():
            if terms:  # one stacked batch: the conditional items and each guided variant
                stacked = MotionCondition.cat([condition] + [guided[term]() for term in terms])
                encoded = GuidanceBatch(self.denoiser.encode(stacked), terms)
            else:
                encoded = self.denoiser.encode(condition)
        shape = (skill.shape[0], self.denoiser.config.future_frames, self.denoiser.config.feature_dim)
        x0 = self.sampler.sample(self.step_denoiser, shape, encoded, generator=generator, device=self.device)
        return self.feature_stats.denormalise(x0)

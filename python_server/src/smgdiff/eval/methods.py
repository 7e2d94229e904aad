"""The methods the evaluation compares, all behind the Pipeline interface (future_trajectory from
waypoints, future_motion from a trajectory), so one rollout or one controller drives each of them
with the same conditions.

- SMGDiff: the shipped TGM + motion denoiser + contact guidance (CGM) + motion cleanup, as the
  server runs it.
- w/o cleanup: the same without the motion cleanup (smgdiff.motion.cleanup): the models' raw frames.
- w/o TGM: straight lines through the waypoints instead of the TGM's trajectory.
- w/o CGM: the TGM and the denoiser without contact guidance.
- CM (CAMDM-style): a model of its own (smgdiff.models.cm, `make train-cm`): a motion denoiser
  conditioned as CAMDM is, on the past motion, the skill and a target direction, speed and
  heading (read off the waypoints) instead of a trajectory, trained with CAMDM's recipe, sampled
  in 4 steps, no ball guidance. Without a trained one its row is "CM (SMGDiff denoiser)":
  SMGDiff's own denoiser on CAMDM's hand-made trajectory (the path the body is on, blended by
  HFTE into a straight path to where the input points), which is not CAMDM.
- Motion matching: database search with inertialized transitions (smgdiff.eval.motion_matching),
  on the same straight lines through the waypoints, with the same cleanup (foot lock) as every
  diffusion row, so the comparison is of the motion and not of the post-processing; "Motion
  matching (raw)" shows its frames without it, beside SMGDiff's "w/o cleanup".
The ablations (w/o TGM, w/o CGM, CM) and the step counts keep the cleanup, so each row differs from
SMGDiff by the one part it names.
- SMGDiff at 2/4/8/16/32 denoising steps (the runtime table).
"""
import copy
from dataclasses import dataclass, replace

import torch

from ..control.feel import ControlFeel
from ..control.hfte import hfte_blend
from ..motion.window import FUTURE
from ..models.guidance import NO_DRIBBLES, GuidanceConfig
from ..models.pipeline import Pipeline
from ..models.rollout import rollout
from ..motion.cleanup import CleanupConfig
from ..motion.played_ball import DEFAULT_BALL_RULE
from ..motion.trajectory import WAYPOINT_FRAMES, TrajectorySlices
from ..skills import SKILLS
from .motion_matching import MotionDatabase, MotionMatching

# Frames played from each generation before the next (the controller's default apply_frames).
KEEP = ControlFeel().apply_frames
# The current velocity is the root's mean velocity over this many past frames (as the controller's).
VELOCITY_FRAMES = 3


def _unit_headings(trajectory: torch.Tensor) -> torch.Tensor:
    heading = trajectory[..., TrajectorySlices.HEADING]
    trajectory[..., TrajectorySlices.HEADING] = heading / heading.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    return trajectory


def polyline_trajectory(waypoints: torch.Tensor, past_trajectory: torch.Tensor) -> torch.Tensor:
    """Straight lines from the current root through the waypoints (w/o TGM): [B, K, 4] waypoints
    at WAYPOINT_FRAMES and [B, 10, 4] past -> [B, 45, 4]; headings interpolated the same way."""
    knots = torch.cat([past_trajectory[:, -1:], waypoints], dim=1)
    frames = torch.tensor((0,) + WAYPOINT_FRAMES, dtype=waypoints.dtype)
    future = torch.arange(1, FUTURE + 1, dtype=waypoints.dtype)
    segment = (torch.searchsorted(frames, future, right=False) - 1).clamp(0, len(frames) - 2)
    fraction = ((future - frames[segment]) / (frames[segment + 1] - frames[segment]))[None, :, None]
    return _unit_headings(torch.lerp(knots[:, segment], knots[:, segment + 1], fraction))


def camdm_trajectory(waypoints: torch.Tensor, past_trajectory: torch.Tensor,
                     feel: ControlFeel = ControlFeel()) -> torch.Tensor:
    """CAMDM's hand-made trajectory: the user's wish is a straight path from the current root at
    constant speed to where the input points (the last waypoint, facing its heading), and the
    path fed to the model is HFTE's blend of the path the body is already on (the current velocity
    and heading held) into that wish: near frames follow the body, far ones the wish."""
    current = past_trajectory[:, -1:]
    velocity = (current[..., TrajectorySlices.POS] - past_trajectory[:, -1 - VELOCITY_FRAMES:-VELOCITY_FRAMES,
                                                                     TrajectorySlices.POS]) / VELOCITY_FRAMES
    steps = torch.arange(1, FUTURE + 1, dtype=waypoints.dtype)[None, :, None]
    held = current.repeat(1, FUTURE, 1)
    held[..., TrajectorySlices.POS] = current[..., TrajectorySlices.POS] + velocity * steps
    target = waypoints[:, -1:]
    wish = target.repeat(1, FUTURE, 1)
    wish[..., TrajectorySlices.POS] = torch.lerp(current[..., TrajectorySlices.POS], target[..., TrajectorySlices.POS],
                                                 steps / FUTURE)
    return hfte_blend(held, wish, feel.hfte_bias, feel.hfte_heading_exponent)


class PlannedTrajectory:
    """A pipeline (or motion matching) whose future trajectory is made from the waypoints by
    `planner(waypoints, past_trajectory)` instead of by the TGM."""

    def __init__(self, motion, planner):
        self.motion, self.planner = motion, planner

    def future_trajectory(self, skill, waypoints, past_trajectory, generator=None) -> torch.Tensor:
        return self.planner(waypoints, past_trajectory)

    def future_motion(self, skill, past, future_trajectory, generator=None) -> torch.Tensor:
        return self.motion.future_motion(skill, past, future_trajectory, generator)


def sampling_view(pipeline: Pipeline, steps: int, guidance: GuidanceConfig | None,
                  skill_guidance: float | None = None) -> Pipeline:
    """The pipeline's models with their own sampler: `steps` denoising steps, the given contact
    guidance (None: none) and skill guidance weight (None: the pipeline's). The models are shared,
    not copied."""
    view = copy.copy(pipeline)
    view.contact_guidance = guidance
    if skill_guidance is not None:
        view.skill_guidance = skill_guidance
    view.set_steps(steps)
    return view


@dataclass
class Method:
    name: str
    model: object              # a Pipeline, or anything with its future_trajectory and future_motion
    stochastic: bool = True    # False: the same condition always gives the same motion
    steps: int | None = None   # denoising steps, for the runtime table
    cleanup: CleanupConfig | None = CleanupConfig()   # None: the raw frames
    # True: the rollout follows the true trajectory itself, not one the model or a planner makes
    # from its waypoints (what `smgdiff sample` shows); protocol 1 only, as the recorded inputs
    # have no true trajectory.
    true_trajectory: bool = False
    ball_rule: str = DEFAULT_BALL_RULE   # how the ball is played (smgdiff.motion.played_ball.BALL_RULES)

    def generate(self, start: torch.Tensor, trajectory: torch.Tensor, skill: torch.Tensor, frames: int,
                 generator=None, skeleton=None, ball=None) -> tuple[torch.Tensor, torch.Tensor]:
        """(World features [B, frames, 160], the ball's world centre [B, frames, 3]: NaN where
        not known, in the start frames beyond the control radius) from the first 10 frames
        [B, 10, 160], following the
        world trajectory [B, T, 4]. Every method but one with `true_trajectory` is given only the
        trajectory's waypoints: the rollout's use_tgm path hands them to the model's
        future_trajectory (the TGM for SMGDiff, a planner for the others). `skeleton`: the bodies
        the cleanup's foot lock works on; `ball`: [B, 3] the ball's world centre at the last start
        frame (None: from the start's features). The ball is played as the server plays it
        (smgdiff.motion.played_ball)."""
        return rollout(self.model, start, trajectory, skill, frames, KEEP, generator,
                       use_tgm=not self.true_trajectory, cleanup=self.cleanup, skeleton=skeleton, ball_start=ball,
                       with_ball_path=True, ball_rule=self.ball_rule)


TRUE_TRAJECTORY = "on the true trajectory"


def guidance_contrast(guidance: GuidanceConfig) -> tuple[str, GuidanceConfig]:
    """The row that contact guidance's choice of skills is judged against: without dribbles when
    it guides every skill (GuidanceConfig.skills has the measurements), else on every skill."""
    if guidance.guides_every_skill():
        return "CGM w/o dribbles", replace(guidance, skills=NO_DRIBBLES)
    return "CGM on every skill", replace(guidance, skills=SKILLS)


def comparison_methods(pipeline: Pipeline, database: MotionDatabase,
                       guidance: GuidanceConfig = GuidanceConfig(), cm=None) -> list[Method]:
    """SMGDiff first, then its ablations and the baselines. (`smgdiff eval contacts` compares the
    guidance's own variants.) "w/o skill guidance" is there when the pipeline guides on the skill;
    `guidance_contrast` names the row of contact guidance on another set of skills. `cm`: the
    trained CM baseline (smgdiff.models.cm.load_cm) for the "CM" row; without it that row is
    SMGDiff's own denoiser on CAMDM's hand-made trajectory, named "CM (SMGDiff denoiser)"."""
    steps = pipeline.denoiser.config.steps
    guided, unguided = sampling_view(pipeline, steps, guidance), sampling_view(pipeline, steps, None)
    skill_ablation = [Method("w/o skill guidance", sampling_view(pipeline, steps, guidance, 1.0), steps=steps)] \
        if pipeline.skill_guidance != 1.0 else []
    contrast, contrast_guidance = guidance_contrast(guidance)
    matching = PlannedTrajectory(MotionMatching(database), polyline_trajectory)
    camdm = Method("CM", cm, steps=cm.steps) if cm is not None else \
        Method("CM (SMGDiff denoiser)", PlannedTrajectory(unguided, camdm_trajectory), steps=steps)
    return [Method("SMGDiff", guided, steps=steps),
            *skill_ablation,
            Method(contrast, sampling_view(pipeline, steps, contrast_guidance), steps=steps),
            Method("w/o cleanup", guided, steps=steps, cleanup=None),
            Method("w/o TGM", PlannedTrajectory(guided, polyline_trajectory), steps=steps),
            Method(TRUE_TRAJECTORY, guided, steps=steps, true_trajectory=True),
            Method("w/o CGM", unguided, steps=steps),
            camdm,
            Method("Motion matching", matching, stochastic=False),
            Method("Motion matching (raw)", matching, stochastic=False, cleanup=None)]


def step_methods(pipeline: Pipeline, steps: tuple[int, ...], guidance: GuidanceConfig = GuidanceConfig()) -> list[Method]:
    """SMGDiff at each number of denoising steps."""
    return [Method(f"SMGDiff, {count} steps", sampling_view(pipeline, count, guidance), steps=count) for count in steps]

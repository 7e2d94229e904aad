"""Contact guidance (CGM): pull a foot to the ball where the ball is kicked, during sampling.

- Contact events: frames where the generated ball accelerates faster than tau_a = 2 m/s^2 (a
  ball rolling on grass decelerates gently and steadily, so only a touch exceeds it) while it is
  under control (w_b > 0); optionally only where the model itself also predicts a foot-ball
  contact (GuidanceConfig.require_contact_label; why it is off: python_server/docs/models.md).
- Contact distance: d = min over the 4 foot joints of dist(f_j, ball) * (1 + (w_d - 1) c_g_j),
  w_d = 2, so a foot in the air is preferred over a planted one. The distance is to the ball's
  surface: a foot joint sits a few centimetres outside the ball at a real touch, so a distance to
  the centre would never fall under tau_d.
- Loss: sum over frames of d_i * I(d_i > tau_d) * c_i / (I(d_i > tau_d) + delta), tau_d = 0.1 m:
  only contact frames where the foot is not there yet pull.
- Step: DSG (spherical Gaussian constraint). The plain step is mean + sigma * noise; the guided
  step keeps the distance sigma * sqrt(n) from the posterior mean and turns the direction towards
  the descent direction: direction = noise_dir + w_r * (descent_dir - noise_dir), w_r = 0.5.
  The final step adds no noise, so it has no sphere: there the step is Polyak's (the gradient
  step that would zero the loss if it were linear). `step_rule="polyak"` takes that step on
  every guided step and adds the usual noise: the DSG step keeps its full length even when the
  gradient lies in a few dimensions (one leg at one frame), which can overshoot.
- By default on the last 2 of 8 steps; earlier, at high noise, the prediction is too rough for a
  contact to mean anything.
- Only generations that begin with the ball in reach are guided (`only_with_ball`, the played
  ball's rule): without it the model's ball is never shown.
- Only the skills in `skills` are guided, by default all of them; leaving dribbles out, where
  the paper's events fire on the generated ball's jitter on most frames, costs the tricks and
  shots that follow a dribble (python_server/docs/models.md).

Two ways to take the gradient: with respect to the predicted x0 only (`wrt="x0"`, cheap: FK and
the loss) or through the denoiser with respect to x_t (`wrt="x_t"`, one backward pass through
the network per guided step).
"""
import argparse
from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F

from ..data.windows import FeatureStats
from ..motion.cleanup import smooth_weighted
from ..motion.clip import BALL_RADIUS, FPS
from ..motion.features import decode_features
from ..motion.layout import Slices
from ..physics import GRAVITY
from ..skeleton import FOOT_JOINTS, Skeleton
from ..skills import SKILL_INDEX, SKILLS, skills_among
from .diffusion import GuidanceContext, Sampler


@dataclass
class GuidanceConfig:
    enabled: bool = True
    last_steps: int = 2               # guide the last this-many denoising steps
    acceleration_threshold: float = 2.0   # tau_a, m/s^2
    distance_threshold: float = 0.1   # tau_d, m from the ball surface
    planted_weight: float = 2.0       # w_d: a planted foot counts this much farther away
    step_weight: float = 0.5          # w_r: how far the DSG step turns towards the gradient
    delta: float = 1e-6
    # Each default below is the one measured best when it was chosen: python_server/docs/models.md,
    # "Contact guidance: measurements behind the defaults", has the figures.
    # "x0" or "x_t" (through the denoiser): x_t brings the foot closer but costs over twice the time.
    wrt: str = "x0"
    # "polyak" (a gradient step sized to zero the linearised loss, plus the usual noise) or "dsg"
    # (the sphere-constrained step, whose full-noise-length step overshoots on one leg's rotations).
    step_rule: str = "polyak"
    # True: events also need the model's own foot-ball contact prediction (> 0.5 on either foot).
    # The paper's rule (False) takes acceleration alone; with the label guidance almost never
    # fires, since the model seldom predicts a foot-ball contact.
    require_contact_label: bool = False
    # Frames (Gaussian sigma) the predicted ball is smoothed over before events and distances are
    # taken from it, as the motion cleanup smooths the ball that is shown; 0 is the paper's rule
    # on the raw prediction, which left the foot closer to the ball.
    event_sigma: float = 0.0
    # True: only generations that begin with the ball in reach (w_b > 0 on the last past frame, the
    # played ball's rule: smgdiff.motion.played_ball) are guided. Without the ball the model's ball
    # rows are never shown (physics moves the ball), yet its noisy prediction passes tau_a and
    # guidance bent the legs of moves and celebrations towards a ball that is not there. False is
    # the paper's rule (every item).
    only_with_ball: bool = True
    # The skills whose generations are guided; SKILLS, the default, is the paper's rule. Leaving
    # dribbles out (the evaluation's "CGM w/o dribbles" row) reads more dribbles as dribbles but
    # costs the tricks and shots that come out of a dribble in play, so every skill is guided.
    skills: tuple = SKILLS

    def __post_init__(self):
        self.skills = tuple(self.skills)
        unknown = [name for name in self.skills if name not in SKILL_INDEX]
        if unknown:
            raise ValueError(f"unknown skill(s) {', '.join(map(str, unknown))} for contact guidance; "
                             f"skills are {', '.join(SKILLS)}")

    def to_dict(self) -> dict:
        return asdict(self)

    def guides_every_skill(self) -> bool:
        return set(self.skills) == set(SKILLS)

    def describe_skills(self) -> str:
        """"every skill", "all but dribble", or the guided skills' names."""
        if self.guides_every_skill():
            return "every skill"
        left_out = [name for name in SKILLS if name not in self.skills]
        return f"all but {','.join(left_out)}" if len(left_out) < len(self.skills) else ",".join(self.skills)

    def guided_skills(self, skill: torch.Tensor) -> torch.Tensor:
        """[B] bool: which of the skill indices [B] this guidance guides."""
        return skills_among(skill, self.skills)


def contact_guidance_skills(text: str) -> tuple:
    """`--contact-guidance-skills`: `shoot,trick` -> ("shoot", "trick"); "all" -> every skill."""
    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if names == ("all",):
        return SKILLS
    if not names:
        raise argparse.ArgumentTypeError("give the skills to guide, comma-separated, or all")
    try:
        return GuidanceConfig(skills=names).skills
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"{error} (or all)") from None


def add_contact_guidance_option(parser, no_guidance: str | None = None) -> None:
    """`--contact-guidance-skills S,..` for the commands that sample with contact guidance, and
    `--no-guidance` (with the help text `no_guidance`) where it can be turned off."""
    if no_guidance:
        parser.add_argument("--no-guidance", action="store_true", help=no_guidance)
    parser.add_argument("--contact-guidance-skills", metavar="S,..", type=contact_guidance_skills,
                        help="the skills whose generations contact guidance guides, comma-separated, or 'all' "
                             "(default: all, the paper's rule)")


def contact_guidance_option(args) -> "GuidanceConfig | None":
    """The GuidanceConfig of `add_contact_guidance_option`'s arguments (None: --no-guidance)."""
    if getattr(args, "no_guidance", False):
        return None
    return GuidanceConfig() if args.contact_guidance_skills is None else GuidanceConfig(skills=args.contact_guidance_skills)


# A ball whose centre is this high is off the ground (2 cm above resting on it).
AIRBORNE_HEIGHT = BALL_RADIUS + 0.02


def contact_events(ball: torch.Tensor, ball_known: torch.Tensor, threshold: float = GuidanceConfig.acceleration_threshold,
                   fps: int = FPS) -> torch.Tensor:
    """[..., T] bool: frames where something other than gravity accelerates the ball by more than
    `threshold` (tau_a, m/s^2): a touch, as the contact guidance detects it, where rolling on grass
    decelerates the ball far more gently. Gravity is taken off while the ball is in the air (free
    flight is not a touch), and the ball must be known (w_b > 0) on the frame and both neighbours
    (a ball coming into reach is not a jump in its path). First and last frames: no event. The
    guidance and the evaluation's contact error both use this definition."""
    second = (ball[..., 2:, :] - 2 * ball[..., 1:-1, :] + ball[..., :-2, :]) * fps * fps
    airborne = ball[..., 1:-1, 1] > AIRBORNE_HEIGHT
    second[..., 1] = second[..., 1] + GRAVITY * airborne.to(second.dtype)
    known = ball_known[..., :-2] & ball_known[..., 1:-1] & ball_known[..., 2:]
    inner = (second.norm(dim=-1) > threshold) & known
    return F.pad(inner, (1, 1), value=False)


def contact_distance(joints: torch.Tensor, ball: torch.Tensor, foot_ground: torch.Tensor,
                     planted_weight: float) -> torch.Tensor:
    """[..., T] weighted distance from the nearest foot joint to the ball surface, metres."""
    feet = joints[..., FOOT_JOINTS, :]
    surface = ((feet - ball[..., None, :]).norm(dim=-1) - BALL_RADIUS).clamp_min(0.0)
    return (surface * (1 + (planted_weight - 1) * foot_ground.clamp(0, 1))).min(dim=-1).values


class ContactGuidance:
    def __init__(self, feature_stats: FeatureStats, skeleton: Skeleton | None = None,
                 config: GuidanceConfig = GuidanceConfig()):
        self.stats, self.skeleton, self.config = feature_stats, skeleton or Skeleton.default(), config

    def attach(self, sampler: Sampler):
        if self.config.enabled:
            steps = range(min(self.config.last_steps, sampler.schedule.steps))
            sampler.attach(steps, self)

    def events_and_distance(self, x0_normalised: torch.Tensor):
        """Contact events [B, T] (0/1) and contact distances [B, T] of a normalised prediction."""
        motion = decode_features(self.stats.denormalise(x0_normalised), self.skeleton)
        ball = torch.where(motion.ball_known[..., None], motion.ball, motion.root)
        if self.config.event_sigma > 0:
            trust = torch.where(motion.ball_known, motion.ball_weight ** 2, torch.zeros_like(motion.ball_weight))
            ball = torch.where(motion.ball_known[..., None], smooth_weighted(ball, trust, self.config.event_sigma)[0],
                               motion.root)
        events = contact_events(ball, motion.ball_known, self.config.acceleration_threshold)
        if self.config.require_contact_label:
            events = events & (motion.foot_ball.max(dim=-1).values > 0.5)
        distance = contact_distance(motion.joints, ball, motion.foot_ground, self.config.planted_weight)
        return events.to(distance.dtype), distance

    def loss(self, x0_normalised: torch.Tensor) -> torch.Tensor:
        """Per-item guidance loss [B]."""
        events, distance = self.events_and_distance(x0_normalised)
        far = (distance > self.config.distance_threshold).to(distance.dtype)
        return (distance * far * events / (far + self.config.delta)).sum(-1)

    def loss_and_descent(self, context: GuidanceContext):
        """Per-item loss [B] and its descent direction (minus the gradient) in x-space."""
        with torch.enable_grad():
            if self.config.wrt == "x_t":
                x = context.x_t.detach().requires_grad_(True)
                loss = self.loss(context.denoise(x))
            else:
                x = context.x0.detach().requires_grad_(True)
                loss = self.loss(x)
            (gradient,) = torch.autograd.grad(loss.sum(), x)
        # Only the joint rotations move: the leg reaches for the ball. Moving the root or the
        # relative ball at one frame would move the ball there too, a jolt in its path that
        # reads as a new contact.
        descent = torch.zeros_like(gradient)
        descent[..., Slices.ROTATIONS] = -gradient[..., Slices.ROTATIONS]
        return loss.detach(), descent

    def __call__(self, context: GuidanceContext) -> torch.Tensor:
        loss, descent = self.loss_and_descent(context)
        shape = (-1,) + (1,) * (descent.dim() - 1)
        norm = lambda v: v.flatten(1).norm(dim=1).clamp_min(1e-12).reshape(shape)  # noqa: E731
        step = context.variance.sqrt() * context.noise
        # Polyak's step size: the gradient step that would bring the loss to zero if it were linear.
        polyak = (loss.reshape(shape) / norm(descent) ** 2) * descent
        if self.config.step_rule == "dsg" and float(context.variance.max()) > 0:
            # DSG: keep the step's length on the sphere, turn its direction towards the descent.
            radius = context.variance.sqrt() * context.mean[0].numel() ** 0.5
            direction = step / norm(step)
            direction = direction + self.config.step_weight * (descent / norm(descent) - direction)
            guided = context.mean + radius * direction / norm(direction)
        else:
            # The final step adds no noise, so it has no sphere to keep to: DSG takes the Polyak
            # step there too.
            guided = context.mean + polyak + step
        # Items with no contact to fix keep the plain step.
        needs_guidance = (loss > 0).reshape(shape)
        return torch.where(needs_guidance, guided, context.mean + step)

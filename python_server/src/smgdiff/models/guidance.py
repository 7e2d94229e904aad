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
- Only the skills in `skills` are guided: by default every skill but the dribble (the paper
  guides every skill). In a dribble the paper's events fire on the generated ball's jitter on
  most frames; on the validation players the shipped pair without guided dribbles reads better
  on foot slide, skill accuracy and the ball on a foot, separably, at an FID that cannot be told
  apart (python_server/docs/evaluation.md).

Two ways to take the gradient: with respect to the predicted x0 only (`wrt="x0"`, cheap: FK and
the loss) or through the denoiser with respect to x_t (`wrt="x_t"`, one backward pass through
the network per guided step).
"""
from dataclasses import asdict, dataclass

import torch

from ..motion.cleanup import smooth_weighted
from ..motion.clip import BALL_RADIUS
from ..motion.contact import CONTACT_ACCELERATION, contact_events, feet_distances
from ..motion.features import decode_ball
from ..motion.layout import FEATURE_DIM, Slices
from ..motion.stats import FeatureStats
from ..rotations import rotation_6d_to_matrix
from ..skeleton import FOOT_JOINTS, LEG_CHAIN, NUM_JOINTS, PARENTS, Skeleton
from ..skills import SKILL_INDEX, SKILLS, skills_among

NO_DRIBBLES = tuple(name for name in SKILLS if name != "dribble")
from .diffusion import GuidanceContext, Sampler


GUIDANCE_TARGETS = ("played", "model")


@dataclass
class GuidanceConfig:
    enabled: bool = True
    last_steps: int = 2               # guide the last this-many denoising steps
    acceleration_threshold: float = CONTACT_ACCELERATION   # tau_a, m/s^2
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
    # The skills whose generations are guided; SKILLS is the paper's rule. The default leaves
    # dribbles out, chosen on the validation players with the shipped pair (the evaluation's
    # contrast row is then "CGM on every skill"); a dribble's generation also costs less without.
    skills: tuple = NO_DRIBBLES
    # What the foot is pulled to at a contact event: "model", the paper's and the default, the
    # model's own predicted ball; "played", the ball as it is played (its free roll from the last
    # past frame; the model's own ball lies 10 cm to 1 m off it at a new generation). Pulling to
    # the played ball keeps the ball longer in closed-loop play but makes the motion worse on the
    # validation players (python_server/docs/ball-physics.md has both).
    target: str = "model"

    def __post_init__(self):
        self.skills = tuple(self.skills)
        unknown = [name for name in self.skills if name not in SKILL_INDEX]
        if unknown:
            raise ValueError(f"unknown skill(s) {', '.join(map(str, unknown))} for contact guidance; "
                             f"skills are {', '.join(SKILLS)}")
        if self.target not in GUIDANCE_TARGETS:
            raise ValueError(f"contact guidance target must be one of {GUIDANCE_TARGETS}, got {self.target!r}")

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


def _chain_constants():
    """For LEG_CHAIN: where the foot joints sit in it, each joint's parent in it (-1: the pelvis),
    and [9, 4] which chain joints' rotations move which foot joint (its proper ancestors)."""
    at = {joint: i for i, joint in enumerate(LEG_CHAIN)}

    def above(ancestor, joint):
        while joint > 0:
            joint = PARENTS[joint]
            if joint == ancestor:
                return True
        return False
    moves = torch.tensor([[float(above(k, j)) for j in FOOT_JOINTS] for k in LEG_CHAIN])
    return [at[j] for j in FOOT_JOINTS], [at[PARENTS[k]] if k else -1 for k in LEG_CHAIN], moves


_FEET_IN_CHAIN, _PARENT_IN_CHAIN, _MOVES = _chain_constants()
# The feature columns of the 6D rotations of the LEG_CHAIN joints, in chain order.
_CHAIN_COLUMNS = torch.tensor([Slices.ROTATIONS.start + 6 * joint + row for joint in LEG_CHAIN for row in range(6)])


@dataclass
class _ContactTerms:
    """What the loss of one prediction is made of, and what its gradient needs."""

    events: torch.Tensor       # [B, T] 0/1
    distance: torch.Tensor     # [B, T] the contact distance (nearest foot)
    nearest: torch.Tensor      # [B, T] which foot joint (FOOT_JOINTS order) is nearest
    feet: torch.Tensor         # [B, T, 4, 3] foot joint positions
    ball: torch.Tensor         # [B, T, 3] the ball the distance is taken to
    weight: torch.Tensor       # [B, T, 4] the planted weight of each foot joint
    six_d: torch.Tensor        # [B, T, 9, 6] the LEG_CHAIN joints' 6D rotations
    positions: torch.Tensor    # [B, T, 9, 3] and global rotations [B, T, 9, 3, 3] of the chain
    rotations: torch.Tensor


def _normalised_backward(gradient, vector, unit, norm):
    """The gradient with respect to `vector` of unit = vector / max(|vector|, 1e-8), given the
    gradient with respect to `unit` (rotation_6d_to_matrix's normalisation)."""
    along = torch.where(norm > 1e-8, (gradient * unit).sum(-1, keepdim=True), torch.zeros_like(norm))
    return (gradient - along * unit) / norm.clamp_min(1e-8)


def six_d_backward(six_d: torch.Tensor, matrix_gradient: torch.Tensor) -> torch.Tensor:
    """[..., 6] gradient of a loss with respect to the 6D rotation `six_d` [..., 6], given its
    gradient [..., 3, 3] with respect to rotation_6d_to_matrix(six_d): Gram-Schmidt's chain rule
    written out (one pass instead of autograd's graph)."""
    a, b = six_d[..., :3], six_d[..., 3:]
    a_norm = a.norm(dim=-1, keepdim=True)
    row0 = a / a_norm.clamp_min(1e-8)
    along = (row0 * b).sum(-1, keepdim=True)
    b_ortho = b - along * row0
    b_norm = b_ortho.norm(dim=-1, keepdim=True)
    row1 = b_ortho / b_norm.clamp_min(1e-8)
    g0, g1, g2 = matrix_gradient.unbind(-2)
    # row2 = row0 x row1
    g_row0 = g0 + torch.cross(row1, g2, dim=-1)
    g_row1 = g1 + torch.cross(g2, row0, dim=-1)
    g_ortho = _normalised_backward(g_row1, b_ortho, row1, b_norm)
    # b_ortho = b - (row0 . b) row0
    g_ortho_along = (row0 * g_ortho).sum(-1, keepdim=True)
    g_b = g_ortho - g_ortho_along * row0
    g_row0 = g_row0 - g_ortho_along * b - along * g_ortho
    return torch.cat([_normalised_backward(g_row0, a, row0, a_norm), g_b], dim=-1)


class ContactGuidance:
    def __init__(self, feature_stats: FeatureStats, skeleton: Skeleton | None = None,
                 config: GuidanceConfig = GuidanceConfig()):
        self.stats, self.skeleton, self.config = feature_stats, skeleton or Skeleton.default(), config

    def attach(self, sampler: Sampler):
        if self.config.enabled:
            steps = range(min(self.config.last_steps, sampler.schedule.steps))
            sampler.attach(steps, self)

    def _terms(self, x0_normalised: torch.Tensor, ball_path: torch.Tensor | None = None) -> _ContactTerms:
        """The contact terms of a normalised prediction [B, T, 160]: the feet posed by the leg
        chain alone (all the loss sees of the body), differentiable. With the config's "played"
        target the distances are to `ball_path` [B, T, 3] where it is known (finite), else to the
        predicted ball; the events are always the predicted ball's."""
        features = self.stats.denormalise(x0_normalised)
        root = features[..., Slices.ROOT_POS]
        six_d = features[..., Slices.ROTATIONS].unflatten(-1, (NUM_JOINTS, 6))[..., LEG_CHAIN, :]
        positions, rotations = self.skeleton.forward_kinematics(rotation_6d_to_matrix(six_d), root, LEG_CHAIN)
        ball, known, ball_weight = decode_ball(features)
        ball = torch.where(known[..., None], ball, root)
        if self.config.event_sigma > 0:
            trust = torch.where(known, ball_weight ** 2, torch.zeros_like(ball_weight))
            ball = torch.where(known[..., None], smooth_weighted(ball, trust, self.config.event_sigma)[0], root)
        events = contact_events(ball, known, self.config.acceleration_threshold)
        if self.config.require_contact_label:
            events = events & (features[..., Slices.FOOT_BALL].max(dim=-1).values > 0.5)
        if self.config.target == "played" and ball_path is not None:
            played = torch.isfinite(ball_path).all(dim=-1, keepdim=True).to(ball.device)
            ball = torch.where(played, torch.nan_to_num(ball_path).to(ball), ball)
        feet = positions[..., _FEET_IN_CHAIN, :]
        foot_ground = features[..., Slices.FOOT_GROUND]
        distance, nearest = feet_distances(feet, ball, foot_ground, self.config.planted_weight).min(dim=-1)
        weight = 1 + (self.config.planted_weight - 1) * foot_ground.clamp(0, 1)
        return _ContactTerms(events.to(distance.dtype), distance, nearest, feet, ball, weight, six_d, positions,
                             rotations)

    def events_and_distance(self, x0_normalised: torch.Tensor, ball_path: torch.Tensor | None = None):
        """Contact events [B, T] (0/1) and contact distances [B, T] of a normalised prediction
        (`ball_path`: see _terms)."""
        terms = self._terms(x0_normalised, ball_path)
        return terms.events, terms.distance

    def _frame_weights(self, terms: _ContactTerms) -> torch.Tensor:
        """[B, T]: the loss is the sum of these times the distances (only contact frames where
        the foot is not there yet count)."""
        far = (terms.distance > self.config.distance_threshold).to(terms.distance.dtype)
        return terms.events * far / (far + self.config.delta)

    def loss(self, x0_normalised: torch.Tensor, ball_path: torch.Tensor | None = None) -> torch.Tensor:
        """Per-item guidance loss [B] (`ball_path`: see _terms)."""
        terms = self._terms(x0_normalised, ball_path)
        return (terms.distance * self._frame_weights(terms)).sum(-1)

    def loss_and_descent(self, context: GuidanceContext):
        """Per-item loss [B] and its descent direction (minus the gradient) in x-space."""
        if self.config.wrt == "x_t":
            with torch.enable_grad():
                x = context.x_t.detach().requires_grad_(True)
                loss = self.loss(context.denoise(x), context.ball_path)
                (gradient,) = torch.autograd.grad(loss.sum(), x)
            # Only the joint rotations move: the leg reaches for the ball. Moving the root or the
            # relative ball at one frame would move the ball there too, a jolt in its path that
            # reads as a new contact.
            descent = torch.zeros_like(gradient)
            descent[..., Slices.ROTATIONS] = -gradient[..., Slices.ROTATIONS]
            return loss.detach(), descent
        with torch.no_grad():
            terms = self._terms(context.x0, context.ball_path)
            frame_weights = self._frame_weights(terms)
            return (terms.distance * frame_weights).sum(-1), self._rotation_descent(terms, frame_weights)

    def _rotation_descent(self, terms: _ContactTerms, frame_weights: torch.Tensor) -> torch.Tensor:
        """Minus the gradient of the loss with respect to the normalised joint rotation rows of
        the prediction (every other row 0: only the leg reaches for the ball, see above), in
        closed form. The loss moves the nearest foot joint towards the ball, so the gradient is
        a unit vector at that joint, carried up the leg: for a joint k above foot joint j, with
        G the global rotations and p the positions, dL/dR_k = G_parent(k)^T g_j (p_j - p_k)^T G_k;
        then through the 6D decoding (`six_d_backward`). The same as autograd's, to rounding."""
        offset = terms.feet - terms.ball[..., None, :]
        length = offset.norm(dim=-1, keepdim=True)
        # (not F.one_hot, which checks its indices' range at a millisecond's cost)
        nearest = (terms.nearest[..., None] == torch.arange(len(FOOT_JOINTS), device=offset.device)).to(offset.dtype)
        touching_surface = (length[..., 0] - BALL_RADIUS >= 0).to(offset.dtype)      # clamp_min's gradient
        scale = frame_weights[..., None] * nearest * terms.weight * touching_surface
        feet_gradient = scale[..., None] * offset / length.clamp_min(1e-12)          # [B, T, 4, 3]
        relative = terms.feet[..., None, :, :] - terms.positions[..., :, None, :]    # [B, T, 9, 4, 3]
        # sum over the foot joints j that chain joint k moves of g_j (p_j - p_k)^T: [B, T, 9, 3, 3]
        moved = _MOVES.to(offset)[..., None] * feet_gradient[..., None, :, :]       # [B, T, 9, 4, 3]
        outer = moved.transpose(-1, -2) @ relative
        identity = torch.eye(3, dtype=offset.dtype, device=offset.device).expand(terms.rotations[..., :1, :, :].shape)
        parents = torch.cat([identity, terms.rotations[..., _PARENT_IN_CHAIN[1:], :, :]], dim=-3)
        local_gradient = parents.transpose(-1, -2) @ outer @ terms.rotations
        six_d_gradient = six_d_backward(terms.six_d, local_gradient) * self.stats.std.to(offset)[_CHAIN_COLUMNS].view(
            len(LEG_CHAIN), 6)
        descent = torch.zeros(terms.distance.shape + (FEATURE_DIM,), dtype=offset.dtype, device=offset.device)
        descent[..., _CHAIN_COLUMNS] = -six_d_gradient.flatten(-2)
        return descent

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

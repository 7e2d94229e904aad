"""The ball as it is played: the model's while the generation that moves it began with the ball in
reach and keeps it (w_b above BALL_KNOWN), free-ball physics from the moment it lets go (the
ball leaving with the velocity the model gives it on that frame), or for a whole generation that
began without it, or that plays a skill off the ball (OFF_BALL_SKILLS: the model is shown its
past without the ball, `without_ball`, and physics moves the ball). One exception, the still ball: a ball lying on the pitch stays where it lies
until a foot touches it, whatever the model does with it (the model, with a player standing near
a ball, lets it creep to his feet; a ball in the data never moves untouched). The server's
controller plays every frame this way, and offline rollouts (`smgdiff eval`, `smgdiff sample`)
do the same, so they show what a player sees. The frames kept as the next generation's past
carry the ball where it really is.
"""
import numpy as np
import torch

from .clip import BALL_RADIUS, FPS
from .features import (ContactParams, ball_control_weight, ball_in_reach, decode_ball, decode_features,
                       feet_low, foot_ball_contacts)
from .layout import Slices
from .physics import advance_free_ball
from ..skeleton import Skeleton
from ..skills import OFF_BALL_SKILLS, skills_among

BALL_KNOWN = 1e-3      # w_b above this: the model places the ball
# Where a ball whose position the features do not hold (beyond the control radius) is put: far
# enough that no player reaches it, so physics carries only its velocity.
UNKNOWN_DISTANCE = 1000.0
# m/s: the fastest a released ball leaves the foot (a hard shot is about 30).
MAX_RELEASE_SPEED = 40.0
# m/s: a ball on the pitch moving slower than this lies still until a foot touches it: above the
# model's creep, below nearly every rolling frame of the data (python_server/docs/models.md, "The played ball"),
# and the data played this way keeps its ball (tests/test_played_ball.py).
REST_SPEED = 0.5
# m: a touch hands a still ball back to the model only where the model's ball, on the frame before
# the touch, was this near the ball as it lies (the ball then jumps by that much as the foot meets
# it); a model whose ball crept further away waits for the next generation, which starts from the
# ball where it lies, instead of jumping it. Measured against the model's ball after the touch,
# a kick's first frame alone would be too far for any handover: no still ball could be shot.
HANDOVER_DISTANCE = 0.1
ON_PITCH = BALL_RADIUS + 1e-3   # m: a ball centre this low lies on the pitch


def foot_touches(joints: np.ndarray, ball: np.ndarray, params: ContactParams = ContactParams()) -> np.ndarray:
    """[...] bool: a foot touches the ball on this frame, joints [..., 24, 3] and ball [..., 3]
    (world, metres). The dataset's labelling rule (smgdiff.motion.features.foot_ball_contacts) on
    one frame, a foot on the ground by its height alone (one frame shows no speed)."""
    joints = torch.as_tensor(np.asarray(joints, np.float64))
    on_ground = feet_low(joints, params).to(joints.dtype)
    touching = foot_ball_contacts(joints, torch.as_tensor(np.asarray(ball, np.float64)), on_ground, params)
    return (touching.amax(dim=-1) > 0).numpy()


def lies_still(position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """[...] bool: a ball at `position` moving at `velocity` ([..., 3]) lies on the pitch, slower
    than REST_SPEED."""
    return (np.asarray(position)[..., 1] <= ON_PITCH) & (np.linalg.norm(velocity, axis=-1) < REST_SPEED)


def _capped(velocity: np.ndarray) -> np.ndarray:
    speed = np.linalg.norm(velocity, axis=-1, keepdims=True)
    return velocity * np.minimum(1.0, MAX_RELEASE_SPEED / np.maximum(speed, 1e-9))


def next_ball(in_reach, weight, model_position, model_velocity, position, velocity, still=None, touched=None,
              model_before=None):
    """One frame. Arrays [..., 3] (float64) and [...] (`in_reach` bool, `weight` the model's w_b;
    `still` bool: the ball lay still on the frame before, as the last call returned it; `touched`
    bool: a foot touches the ball as it lies on this frame, `foot_touches`; `model_before`: the
    model's ball on the frame before, or the ball as it lies on a generation's first frame) ->
    (position, velocity, control: w_b where the model has the ball, moved or held still, else 0,
    in_reach: False from the frame physics took over, still). Without `still`, `touched` and
    `model_before` no ball is held (the rule before the still ball)."""
    in_reach = np.asarray(in_reach)
    position, velocity = np.asarray(position, np.float64), np.asarray(velocity, np.float64)
    placed = np.array(model_position, np.float64)
    placed[..., 1] = np.maximum(placed[..., 1], BALL_RADIUS)     # the model's ball may dip into the pitch
    wanted = in_reach & (np.asarray(weight) > BALL_KNOWN)
    held = np.zeros_like(wanted)
    if still is not None and touched is not None and model_before is not None:
        near = np.linalg.norm(np.asarray(model_before, np.float64) - position, axis=-1) <= HANDOVER_DISTANCE
        held = wanted & np.asarray(still) & ~(np.asarray(touched) & near)
    model = wanted & ~held
    if model.all():     # physics is only worked out where it moves a ball
        free_position, free_velocity = position, velocity
    else:
        # On the frame the model lets go the ball leaves with the model's velocity there: a
        # strike the model placed just after the frames shown of the last generation.
        released = (in_reach & ~wanted)[..., None]
        start = np.where(released, _capped(np.asarray(model_velocity, np.float64)), velocity)
        free_position, free_velocity = advance_free_ball(position, start)
        free_position = np.where(held[..., None], position, free_position)
        free_velocity = np.where(held[..., None], 0.0, free_velocity)
    keep = model[..., None]
    new_position = np.where(keep, placed, free_position)
    # A ball the model moves lies still when it moved less than REST_SPEED over the frame (its
    # velocity rows need not agree with its positions).
    moved = np.where(keep, (placed - position) * FPS, free_velocity)
    return (new_position, np.where(keep, np.asarray(model_velocity, np.float64), free_velocity),
            np.where(model | held, weight, 0.0), model | held, lies_still(new_position, moved))


def off_ball(skill: torch.Tensor) -> torch.Tensor:
    """[B] bool: the skill indices `skill` [B] are played off the ball (OFF_BALL_SKILLS)."""
    return skills_among(skill.reshape(-1).cpu(), OFF_BALL_SKILLS)


def without_ball(features: torch.Tensor, items: torch.Tensor) -> torch.Tensor:
    """Features [B, ..., 160] with the items `items` ([B] bool) shown as the data shows a ball out
    of reach: w_b, the relative ball and the foot-ball contacts 0 (the ball's velocity kept)."""
    if not bool(items.any()):
        return features
    out = features.clone()
    where = items.to(features.device)
    for rows in (Slices.BALL_REL, Slices.BALL_WEIGHT, Slices.FOOT_BALL):
        out[where, ..., rows] = 0.0
    return out


def with_ball(features: torch.Tensor, position, velocity) -> torch.Tensor:
    """Features [..., 160] with their ball rows (w_b, relative ball, velocity) made from the ball
    at `position` moving at `velocity` ([..., 3])."""
    out = features.clone()
    ball = torch.as_tensor(position).to(features)
    reach = ball_control_weight(ball, features[..., Slices.ROOT_POS])
    out[..., Slices.BALL_WEIGHT] = reach[..., None]
    out[..., Slices.BALL_REL] = (ball - features[..., Slices.ROOT_POS]) * reach[..., None]
    out[..., Slices.BALL_VEL] = torch.as_tensor(velocity).to(features)
    return out


class PlayedBalls:
    """The played ball of each item of a batch, for a rollout."""

    def __init__(self, last_frame: torch.Tensor, position: torch.Tensor | None = None,
                 skeleton: Skeleton | None = None):
        """From the last frame shown [B, 160] and the ball's world centre there [B, 3]; without
        it, the centre the features hold, and a ball beyond the control radius is put
        UNKNOWN_DISTANCE ahead on the ground. `skeleton` (default: the default one) poses the
        frames played, for the touches that free a still ball."""
        if position is None:
            ball, known, _ = decode_ball(last_frame.detach().cpu().double(), BALL_KNOWN)
            far = last_frame[..., Slices.ROOT_POS].detach().cpu().double().clone()
            far[..., 2] += UNKNOWN_DISTANCE
            far[..., 1] = BALL_RADIUS
            position = torch.where(known[..., None], ball, far)
        self.position = torch.as_tensor(position).detach().cpu().double().numpy().copy()
        self.velocity = last_frame[..., Slices.BALL_VEL].detach().cpu().double().numpy()
        self.in_reach = np.zeros(len(self.position), bool)
        self.still = lies_still(self.position, self.velocity)
        self.skeleton = skeleton or Skeleton.default()

    def start_generation(self, last_frame: torch.Tensor, off: torch.Tensor | None = None) -> None:
        """A new generation from the frame [B, 160] last shown: the model moves the ball only
        where it is within reach now and the item's skill is not played off the ball (`off` [B]
        bool, `off_ball`)."""
        root = last_frame[..., Slices.ROOT_POS].detach().cpu().double()
        self.in_reach = ball_in_reach(torch.from_numpy(self.position), root).numpy()
        if off is not None:
            self.in_reach &= ~off.cpu().numpy()

    def play(self, frames: torch.Tensor, with_positions: bool = False):
        """The generated frames [B, K, 160] about to be shown, in order, with the played ball's
        rows; with `with_positions`, also the ball's world centre on each [B, K, 3] (float64
        numpy; the features hold none beyond the control radius)."""
        decoded = decode_features(frames.detach().cpu().double(), self.skeleton, BALL_KNOWN)
        joints = decoded.joints.double().numpy()
        ball, weight = decoded.ball.double().numpy(), decoded.ball_weight.double().numpy()
        velocity = frames[..., Slices.BALL_VEL].detach().cpu().double().numpy()
        out, positions = [], []
        for k in range(frames.shape[1]):
            touched = foot_touches(joints[:, k], self.position)
            before = np.nan_to_num(ball[:, k - 1]) if k > 0 else self.position
            self.position, self.velocity, _, self.in_reach, self.still = next_ball(
                self.in_reach, weight[:, k], np.nan_to_num(ball[:, k]), velocity[:, k],
                self.position, self.velocity, self.still, touched, before)
            out.append(with_ball(frames[:, k], self.position, self.velocity))
            positions.append(self.position)
        played = torch.stack(out, dim=1)
        return (played, np.stack(positions, axis=1)) if with_positions else played

"""The ball as it is played: the model's while the generation that moves it began with the ball in
reach and keeps it (w_b above BALL_KNOWN), free-ball physics from the moment it lets go (the
ball leaving with the velocity the model gives it on that frame), or for a whole generation that
began without it. The server's controller plays every frame this way,
and offline rollouts (`smgdiff eval`, `smgdiff sample`) do the same, so they show what a player
sees. The frames kept as the next generation's past carry the ball where it really is.
"""
import numpy as np
import torch

from .clip import BALL_RADIUS
from .features import ball_control_weight, ball_in_reach, decode_ball
from .layout import Slices
from ..physics import advance_free_ball

BALL_KNOWN = 1e-3      # w_b above this: the model places the ball
# Where a ball whose position the features do not hold (beyond the control radius) is put: far
# enough that no player reaches it, so physics carries only its velocity.
UNKNOWN_DISTANCE = 1000.0
# m/s: the fastest a released ball leaves the foot (a hard shot is about 30).
MAX_RELEASE_SPEED = 40.0


def _capped(velocity: np.ndarray) -> np.ndarray:
    speed = np.linalg.norm(velocity, axis=-1, keepdims=True)
    return velocity * np.minimum(1.0, MAX_RELEASE_SPEED / np.maximum(speed, 1e-9))


def next_ball(in_reach, weight, model_position, model_velocity, position, velocity):
    """One frame. Arrays [..., 3] (float64) and [...] (`in_reach` bool, `weight` the model's w_b)
    -> (position, velocity, control: w_b where the model moved the ball, else 0, in_reach: False
    from the frame physics took over)."""
    model = np.asarray(in_reach) & (np.asarray(weight) > BALL_KNOWN)
    if model.all():     # physics is only worked out where it moves a ball
        free_position, free_velocity = position, velocity
    else:
        # On the frame the model lets go the ball leaves with the model's velocity there: a
        # strike the model placed just after the frames shown of the last generation.
        released = (np.asarray(in_reach) & ~model)[..., None]
        start = np.where(released, _capped(np.asarray(model_velocity, np.float64)), velocity)
        free_position, free_velocity = advance_free_ball(position, start)
    placed = np.array(model_position, np.float64)
    placed[..., 1] = np.maximum(placed[..., 1], BALL_RADIUS)     # the model's ball may dip into the pitch
    keep = model[..., None]
    return (np.where(keep, placed, free_position), np.where(keep, np.asarray(model_velocity, np.float64), free_velocity),
            np.where(model, weight, 0.0), model)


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

    def __init__(self, last_frame: torch.Tensor, position: torch.Tensor | None = None):
        """From the last frame shown [B, 160] and the ball's world centre there [B, 3]; without
        it, the centre the features hold, and a ball beyond the control radius is put
        UNKNOWN_DISTANCE ahead on the ground."""
        if position is None:
            ball, known, _ = decode_ball(last_frame.detach().cpu().double(), BALL_KNOWN)
            far = last_frame[..., Slices.ROOT_POS].detach().cpu().double().clone()
            far[..., 2] += UNKNOWN_DISTANCE
            far[..., 1] = BALL_RADIUS
            position = torch.where(known[..., None], ball, far)
        self.position = torch.as_tensor(position).detach().cpu().double().numpy().copy()
        self.velocity = last_frame[..., Slices.BALL_VEL].detach().cpu().double().numpy()
        self.in_reach = np.zeros(len(self.position), bool)

    def start_generation(self, last_frame: torch.Tensor) -> None:
        """A new generation from the frame [B, 160] last shown: the model moves the ball only
        where it is within reach now."""
        root = last_frame[..., Slices.ROOT_POS].detach().cpu().double()
        self.in_reach = ball_in_reach(torch.from_numpy(self.position), root).numpy()

    def play(self, frames: torch.Tensor) -> torch.Tensor:
        """The generated frames [B, K, 160] about to be shown, in order, with the played ball's
        rows."""
        ball, _, weight = decode_ball(frames.detach().cpu().double(), BALL_KNOWN)
        velocity = frames[..., Slices.BALL_VEL].detach().cpu().double().numpy()
        out = []
        for k in range(frames.shape[1]):
            self.position, self.velocity, _, self.in_reach = next_ball(
                self.in_reach, weight[:, k].numpy(), np.nan_to_num(ball[:, k].numpy()), velocity[:, k],
                self.position, self.velocity)
            out.append(with_ball(frames[:, k], self.position, self.velocity))
        return torch.stack(out, dim=1)

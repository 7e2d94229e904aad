"""Training losses of both stages, on batches of normalised tensors.

Motion: L_simple (x0 MSE on normalised features) + velocity MSE + FK joint positions (metres) +
foot velocity on frames where the ground truth has the foot planted (the prediction's feet should
not slide there). Trajectory: the variety loss of smgdiff.models.trajectory: the best of several
noise samples per item, so the noise keeps meaning something.
"""
from contextlib import contextmanager

import torch
import torch.nn.functional as F

from ..motion.stats import FeatureStats
from ..motion.features import decode_features
from ..motion.layout import BALL_ROWS
from ..skeleton import FOOT_JOINTS, Skeleton
from ..models.motion import MotionConfig
from ..models.trajectory import TrajectoryCondition, TrajectoryConfig

# Contact labels are 0/1 in the data; a predicted or averaged label counts from one half.
CONTACT_THRESHOLD = 0.5


def foot_contact_velocity(joints: torch.Tensor, contacts: torch.Tensor) -> torch.Tensor:
    """Mean squared velocity (m/frame)^2 of the foot joints over the steps that end on a frame
    labelled as ground contact. joints [B, T, 24, 3], contacts [B, T, 4] (FOOT_JOINTS order).

    A label at frame t says the foot is still between t - 1 and t (as foot_ground_contacts
    measures it), so it weighs the step into t."""
    speed_squared = joints[:, :, FOOT_JOINTS].diff(dim=1).square().sum(-1)
    planted = (contacts[:, 1:] > CONTACT_THRESHOLD).to(speed_squared)
    return (speed_squared * planted).sum() / planted.sum().clamp_min(1.0)


def motion_losses(predicted: torch.Tensor, target: torch.Tensor, feature_stats: FeatureStats,
                  config: MotionConfig, skeleton: Skeleton | None = None) -> dict[str, torch.Tensor]:
    """Loss terms and their weighted `total` for predicted and true x0, [B, 45, 160] normalised.

    Joint positions come from FK on the denormalised frames with one skeleton for both sides
    (the default body unless given): the loss is about the pose, not the player's size."""
    skeleton = skeleton or Skeleton.default()
    predicted_motion = decode_features(feature_stats.denormalise(predicted), skeleton)
    with torch.no_grad():
        true_motion = decode_features(feature_stats.denormalise(target), skeleton)
    terms = {
        "simple": F.mse_loss(predicted, target),
        "velocity": F.mse_loss(predicted.diff(dim=1), target.diff(dim=1)),
        "position": F.mse_loss(predicted_motion.joints, true_motion.joints),
        "foot": foot_contact_velocity(predicted_motion.joints, true_motion.foot_ground),
        "ball": F.mse_loss(predicted[..., BALL_ROWS], target[..., BALL_ROWS]),
    }
    weights = {"simple": config.loss_simple, "velocity": config.loss_velocity,
               "position": config.loss_position, "foot": config.loss_foot, "ball": config.loss_ball}
    terms["total"] = sum(weights[name] * terms[name] for name in weights)
    return terms


def repeat_condition(condition: TrajectoryCondition, times: int) -> TrajectoryCondition:
    """Each item `times` times in a row: [B, ...] -> [B * times, ...]."""
    return TrajectoryCondition(*(value.repeat_interleave(times, dim=0) for value in
                                 (condition.skill, condition.waypoints, condition.past, condition.keep_waypoint)))


@contextmanager
def without_dropout(model: torch.nn.Module):
    training = model.training
    model.eval()
    try:
        yield
    finally:
        model.train(training)


def trajectory_errors(predicted: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per trajectory (the last two dims are [45, 4]): x0 MSE and frame-difference MSE."""
    x0 = (predicted - target).square().mean((-2, -1))
    velocity = (predicted.diff(dim=-2) - target.diff(dim=-2)).square().mean((-2, -1))
    return x0, velocity


def trajectory_losses(model, condition: TrajectoryCondition, target: torch.Tensor, config: TrajectoryConfig,
                      generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
    """Variety loss: per item, the lowest of `config.hypotheses` losses (x0 MSE + weighted
    velocity MSE), each from its own noise; target [B, 45, 4] normalised.

    The gradient of a minimum is the gradient of the winner alone, so the hypotheses are compared
    without gradients and only the winners run again to train: less than half the cost of
    backpropagating through all of them. The comparison runs without dropout, so the model picks
    its winner rather than a dropout draw (and dropout costs as much as the rest of a CPU pass)."""
    batch, hypotheses = target.shape[0], config.hypotheses
    noise = torch.randn((batch, hypotheses) + target.shape[1:], generator=generator,
                        device=target.device, dtype=target.dtype)
    with torch.no_grad(), without_dropout(model):
        candidates = model(noise.flatten(0, 1), repeat_condition(condition, hypotheses)).unflatten(0, (batch, hypotheses))
        x0, velocity = trajectory_errors(candidates, target[:, None])
        best = (x0 + config.loss_velocity * velocity).argmin(dim=1)
    x0, velocity = trajectory_errors(model(noise[torch.arange(batch), best], condition), target)
    return {"x0": x0.mean(), "velocity": velocity.mean(), "total": (x0 + config.loss_velocity * velocity).mean()}

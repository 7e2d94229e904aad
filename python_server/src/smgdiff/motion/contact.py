"""Measures of foot-ball contact and foot slide on generated motion, in world units.

The contact guidance detects touches with `contact_events` and pulls a foot by
`contact_distance`; the evaluation (smgdiff.eval.metrics, smgdiff.eval.scoring) and the replay
report (smgdiff.server.replay) read `contact_error` and `foot_slide` from the same definitions,
so they live here, below all three.
"""
import math

import torch
import torch.nn.functional as F

from ..skeleton import FOOT_JOINTS, JOINT_INDEX
from .clip import BALL_RADIUS, FPS
from .features import ContactParams
from .physics import GRAVITY

TOE_JOINTS = (JOINT_INDEX["l_foot"], JOINT_INDEX["r_foot"])
# A toe this low is on the ground (the contact labels' foot threshold; a planted foot joint of the
# built-in skeleton sits at 0.025 m).
TOE_CONTACT_HEIGHT = ContactParams().foot_height
# tau_a, m/s^2: a ball rolling on grass decelerates far more gently, so only a touch exceeds it.
CONTACT_ACCELERATION = 2.0
# A ball whose centre is this high is off the ground (2 cm above resting on it).
AIRBORNE_HEIGHT = BALL_RADIUS + 0.02


def contact_events(ball: torch.Tensor, ball_known: torch.Tensor, threshold: float = CONTACT_ACCELERATION,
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
    return feet_distances(joints[..., FOOT_JOINTS, :], ball, foot_ground, planted_weight).min(dim=-1).values


def feet_distances(feet: torch.Tensor, ball: torch.Tensor, foot_ground: torch.Tensor,
                   planted_weight: float) -> torch.Tensor:
    """[..., T, 4] weighted distance from each foot joint [..., T, 4, 3] (FOOT_JOINTS) to the ball
    surface, metres: `contact_distance` before the nearest is taken."""
    surface = ((feet - ball[..., None, :]).norm(dim=-1) - BALL_RADIUS).clamp_min(0.0)
    return surface * (1 + (planted_weight - 1) * foot_ground.clamp(0, 1))


def foot_slide(joints: torch.Tensor, contact_height: float = TOE_CONTACT_HEIGHT) -> float:
    """Toe slide, this project's own measure (not CAMDM's: `camdm_foot_slide` is), dimensionless:
    the mean horizontal displacement of a toe (l_foot, r_foot joints) per frame step in which it
    stays below `contact_height` (5 cm, the contact labels' foot height, no grounding) at both
    ends, pooled over every item and frame, divided by the mean horizontal root displacement per
    frame step. 0 for feet that never slide; a toe dragged on the ground at the root's speed gives
    1. Normalising by the root makes fast motion comparable with slow; NaN when the root never
    moves."""
    toes = joints[..., TOE_JOINTS, :]
    toe_step = (toes[..., 1:, :, :] - toes[..., :-1, :, :])[..., [0, 2]].norm(dim=-1)
    low = toes[..., 1] < contact_height
    on_ground = low[..., 1:, :] & low[..., :-1, :]
    root_step = (joints[..., 1:, 0, :] - joints[..., :-1, 0, :])[..., [0, 2]].norm(dim=-1).mean()
    if float(root_step) == 0.0:
        return math.nan
    slide = toe_step[on_ground].mean() if bool(on_ground.any()) else toe_step.new_zeros(())
    return float(slide / root_step)


def contact_error(joints: torch.Tensor, ball: torch.Tensor, ball_known: torch.Tensor,
                  threshold: float = CONTACT_ACCELERATION) -> tuple[float, int]:
    """(mean foot-ball distance at contact events in metres, number of events).

    Events are `contact_events`; the distance is from the nearest foot joint (ankles and toes) to
    the ball's surface, unweighted: 0 when a foot is at the ball. NaN with no events.
    joints [..., T, 24, 3], ball [..., T, 3] (anything where unknown), ball_known [..., T] bool."""
    ball = torch.where(ball_known[..., None], ball, torch.zeros_like(ball))   # decoded: NaN where unknown
    events = contact_events(ball, ball_known, threshold)
    count = int(events.sum())
    if count == 0:
        return math.nan, 0
    planted = torch.zeros(joints.shape[:-2] + (len(FOOT_JOINTS),), dtype=joints.dtype)
    distance = contact_distance(joints, ball, planted, planted_weight=1.0)
    return float(distance[events].mean()), count

"""The evaluation metrics: plain functions on tensors, each pooled over every leading dim.

Motion comes as world-frame joint positions [..., T, 24, 3] (metres, Y up, ground y = 0, 30
fps), trajectories as [..., T, 4] (x, z, sin heading, cos heading; smgdiff.motion.trajectory),
evaluator features as [N, D] (smgdiff.eval.features). Each function says what it measures, in
which units and whose definition it follows; "pooled" means one mean over all items and frames.
The evaluation applies each to one segment at a time and averages the segments
(smgdiff.eval.scoring); FID lives in smgdiff.eval.fid, the ball's physics checks in
smgdiff.motion.ball_checks, foot slide and the contact error in smgdiff.motion.contact (the guidance
and the replay report share their definitions).
"""
import math

import torch

from ..motion.clip import BALL_RADIUS, FPS
from ..motion.contact import TOE_JOINTS
from ..motion.features import foot_ball_contacts, foot_ground_contacts
from ..motion.trajectory import TrajectorySlices
from ..rotations import wrap_angle
from ..skeleton import FOOT_JOINTS

# Direction of travel is measured over this many frames: a single frame's root step sways with
# the gait, a third of a second is where the player is going.
DIRECTION_FRAMES = 10
# Frames whose wished displacement over DIRECTION_FRAMES is shorter than this (0.3 m/s) have no
# direction of travel to miss.
MOVING_DISTANCE = 0.1


# CAMDM's contact threshold: 1 cm (their BVH units are centimetres, the threshold 1).
CAMDM_CONTACT_HEIGHT = 0.01


def camdm_foot_slide_per_clip(joints: torch.Tensor, contact_height: float = CAMDM_CONTACT_HEIGHT) -> torch.Tensor:
    """[N] foot slide of each clip as CAMDM's evaluation computes it (Evaluation/
    eval_motion_quality.py with utils/motion_modules.py of the CAMDM repository, followed step by
    step; shared/reference/anchors.md): (1) the clip is grounded by subtracting the lowest height
    any toe (l_foot, r_foot) reaches over it; (2) a toe is in contact on frame t when its grounded
    height is below `contact_height` (1 cm); (3) its slide on frame t is its horizontal
    displacement from t to t+1 (0 on the last frame); (4) the clip's value is the mean slide over
    its contact toe-frames divided by the root's mean horizontal displacement per frame (by 1
    when the root does not move), 0 when no toe is in contact. Dimensionless. joints
    [N, T, 24, 3]."""
    toes = joints[:, :, TOE_JOINTS, :].double()
    height = toes[..., 1] - toes[..., 1].amin(dim=(1, 2), keepdim=True)
    contact = height < contact_height
    step = torch.zeros_like(height)
    step[:, :-1] = (toes[:, 1:] - toes[:, :-1])[..., [0, 2]].norm(dim=-1)
    contacts = contact.sum(dim=(1, 2))
    slide = (step * contact).sum(dim=(1, 2)) / contacts.clamp_min(1)
    root = joints[:, :, 0, :].double()
    root_step = (root[:, 1:] - root[:, :-1])[..., [0, 2]].norm(dim=-1).mean(dim=1)
    return torch.where(contacts > 0, slide / torch.where(root_step > 0, root_step, torch.ones_like(root_step)),
                       torch.zeros_like(slide))


def camdm_foot_slide(joints: torch.Tensor, contact_height: float = CAMDM_CONTACT_HEIGHT) -> float:
    """CAMDM's foot slide of a set of clips: the mean over clips of `camdm_foot_slide_per_clip`
    (step 5 of their definition: each clip one value)."""
    return float(camdm_foot_slide_per_clip(joints, contact_height).mean())


def acceleration(joints: torch.Tensor, fps: int = FPS) -> float:
    """Mean joint acceleration, m/s^2: |p[t+1] - 2 p[t] + p[t-1]| * fps^2 over all joints and
    inner frames. Jitter raises it; compare with the ground truth's (natural motion is not 0)."""
    second = joints[..., 2:, :, :] - 2 * joints[..., 1:-1, :, :] + joints[..., :-2, :, :]
    return float(second.norm(dim=-1).mean() * fps * fps)


def diversity(features: torch.Tensor, other_features: torch.Tensor) -> float:
    """Mean Euclidean distance, in evaluator feature units, between row i of two feature sets
    [N, D]: two samples generated under the same condition (the same window of the same test
    case). 0 for a method that gives the same motion every time."""
    return float((features - other_features).norm(dim=-1).mean())


def _headings(trajectory: torch.Tensor) -> torch.Tensor:
    heading = trajectory[..., TrajectorySlices.HEADING]
    return torch.atan2(heading[..., 0], heading[..., 1])


def orientation_error(trajectory: torch.Tensor, wished: torch.Tensor) -> float:
    """The paper's "Orient. Error" (SMGDiff, Table 1; CAMDM's orientation error, which the paper
    follows): mean absolute wrapped difference between the root heading and the wished heading, in
    degrees as both report it, over all frames of [..., T, 4] trajectories. Absolute: CAMDM's
    code averages signed differences, which cancel (shared/reference/anchors.md)."""
    return float(wrap_angle(_headings(trajectory) - _headings(wished)).abs().mean() * 180 / math.pi)


def trajectory_error(trajectory: torch.Tensor, wished: torch.Tensor, frames: int = DIRECTION_FRAMES,
                     moving_distance: float = MOVING_DISTANCE) -> float:
    """The paper's "Traj. Error" (SMGDiff, Table 1; CAMDM's trajectory error: the angle between the
    wished and the actual direction of motion, in degrees): mean absolute wrapped angle between the
    direction the root travels and the wished direction of travel. Directions are root
    displacements over `frames` frames (a single frame's step sways with the gait); only
    steps where the wished root travels at least `moving_distance` metres count (standing still
    has no direction). NaN when no step does."""
    def displacement(path):
        position = path[..., TrajectorySlices.POS]
        return position[..., frames:, :] - position[..., :-frames, :]

    actual, target = displacement(trajectory), displacement(wished)
    moving = target.norm(dim=-1) >= moving_distance
    if not bool(moving.any()):
        return math.nan
    angle = torch.atan2(actual[..., 0], actual[..., 1]) - torch.atan2(target[..., 0], target[..., 1])
    return float(wrap_angle(angle)[moving].abs().mean() * 180 / math.pi)


def root_position_error(trajectory: torch.Tensor, wished: torch.Tensor) -> float:
    """Mean ground-plane distance between the root and the wished root, metres."""
    return float((trajectory[..., TrajectorySlices.POS] - wished[..., TrajectorySlices.POS]).norm(dim=-1).mean())


def skill_accuracy(logits: torch.Tensor, skill: torch.Tensor) -> float:
    """Share (0..1) of windows whose evaluator prediction (argmax of logits [N, S]) is the skill
    the motion was generated for ([N] indices)."""
    return float((logits.argmax(-1) == skill).float().mean())


def ball_touch_share(joints: torch.Tensor, ball: torch.Tensor, ball_known: torch.Tensor) -> float:
    """Share (0..1) of the frames with the ball under control on which a foot touches it, by the
    dataset's own labelling rule (smgdiff.motion.features.foot_ball_contacts): how often the ball
    sits on a foot. It says what the contact error cannot: a ball glued to the foot has no gap at
    any contact event. NaN with no ball under control. Arguments as for smgdiff.motion.contact.contact_error."""
    if not bool(ball_known.any()):
        return math.nan
    ball = torch.where(ball_known[..., None], ball, torch.zeros_like(ball))
    touching = foot_ball_contacts(joints, ball, foot_ground_contacts(joints)).amax(dim=-1) > 0
    return float(touching[ball_known].float().mean())


def foot_penetration(joints: torch.Tensor) -> float:
    """Mean depth of the lowest foot joint (ankles, toes) below the ground, metres, over all
    frames (a frame above ground counts 0): how often and how deep the feet sink."""
    lowest = joints[..., FOOT_JOINTS, 1].amin(dim=-1)
    return float((-lowest).clamp_min(0).mean())


def ball_penetration(ball: torch.Tensor, ball_known: torch.Tensor, radius: float = BALL_RADIUS) -> float:
    """Mean depth of the ball's bottom below the ground, metres, over the frames where the ball
    is known (w_b > 0); 0 with none."""
    if not bool(ball_known.any()):
        return 0.0
    return float((radius - ball[..., 1][ball_known]).clamp_min(0).mean())


def ball_acceleration(ball: torch.Tensor, ball_known: torch.Tensor, fps: int = FPS) -> float:
    """Mean acceleration of the ball, m/s^2, |b[t+1] - 2 b[t] + b[t-1]| * fps^2 over the frames
    where it is known (w_b > 0) on all three frames: how steadily the ball moves under control.
    ball [..., T, 3] (anything where unknown), ball_known [..., T] bool; NaN with no such frame."""
    known = ball_known[..., 2:] & ball_known[..., 1:-1] & ball_known[..., :-2]
    if not bool(known.any()):
        return math.nan
    ball = torch.where(ball_known[..., None], ball, torch.zeros_like(ball))
    second = (ball[..., 2:, :] - 2 * ball[..., 1:-1, :] + ball[..., :-2, :]).norm(dim=-1) * fps**2
    return float(second[known].mean())


def strike_speed_jump(ball_velocity: torch.Tensor) -> float:
    """Mean over items of the largest rise of ball speed from one frame to the next, m/s: how
    sharp a shot's strike is (a real one takes the ball from rest to 20 m/s or so in one frame; a
    blurred one ramps up over several). ball_velocity [..., T, 3]; NaN with no items."""
    if ball_velocity.numel() == 0:
        return math.nan
    return float(ball_velocity.norm(dim=-1).diff(dim=-1).amax(dim=-1).mean())

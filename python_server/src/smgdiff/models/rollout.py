"""Autoregressive rollout: generate 45 frames, keep the first k, slide the 10-frame past, repeat.

Each generation runs in the canonical frame of its last past frame and is put back in the world,
so the rollout can run for as long as there is a trajectory to follow. The trajectory is given in
world coordinates (a test clip's true one, for offline sampling and evaluation); with
`use_tgm` the TGM regenerates it from the waypoints of that trajectory instead, as the server does
from the controller's waypoints.
"""
import math

import torch

from ..motion.window import ANCHOR_FRAME, FUTURE, PAST
from ..motion.canonical import to_canonical, to_world
from ..motion.cleanup import CleanupConfig, MotionCleanup
from ..motion.features import decode_ball, decode_features
from ..motion.played_ball import BALL_KNOWN, DEFAULT_BALL_RULE, PlayedBalls, off_ball, touch_plan, without_ball
from ..motion.trajectory import (to_canonical_trajectory, to_world_trajectory, trajectory_from_features,
                                 waypoints_from_trajectory)
from ..progress import Progress
from ..skeleton import Skeleton
from .pipeline import Pipeline


def future_window(trajectory: torch.Tensor, start: int) -> torch.Tensor:
    """Frames start .. start+44 of a [B, T, 4] trajectory; past its end the last frame repeats
    (the player stands where the trajectory stops)."""
    window = trajectory[:, start:start + FUTURE]
    missing = FUTURE - window.shape[1]
    return torch.cat([window, trajectory[:, -1:].expand(-1, missing, -1)], dim=1) if missing else window


def generations_needed(frames: int, keep: int) -> int:
    return math.ceil(max(frames - PAST, 0) / keep)


def rollout(pipeline: Pipeline, start: torch.Tensor, trajectory: torch.Tensor, skill: torch.Tensor, frames: int,
            keep: int = 15, generator: torch.Generator | None = None, use_tgm: bool = False,
            progress: bool = False, cleanup: CleanupConfig | None = None,
            skeleton: Skeleton | None = None, played_ball: bool = True,
            ball_start: torch.Tensor | None = None, with_ball_path: bool = False,
            ball_rule: str = DEFAULT_BALL_RULE):
    """World features [B, frames, 160], beginning with `start`; with `with_ball_path`, also the
    ball's world centre on every frame [B, frames, 3] (the features hold none beyond the control
    radius): the played ball's from the last start frame on, the features' before (NaN where they
    hold none).

    start: [B, 10, 160] world features of the first frames; trajectory: [B, T, 4] world root
    trajectory, its frame 0 at start's frame 0 (frames 10 on are followed; past its end the
    player stops); skill: [B]; keep: frames kept of each 45 generated (1..45); cleanup: the
    motion cleanup each generation goes through before its frames are kept (None: the model's raw
    output), with the bodies `skeleton` (default: the default skeleton; [B, 24, 3] offsets for one
    body per item); played_ball: the kept frames carry the ball as the server plays it
    (smgdiff.motion.played_ball, by `ball_rule`: physics always, the model touching it where a foot
    is at it, by default; skills played off the ball shown their past without it), else the
    model's ball rows as they come; ball_start: [B, 3] the ball's world centre at start's last
    frame (None: from its features, which hold no position beyond the control radius).
    """
    if not 1 <= keep <= FUTURE:
        raise ValueError(f"keep must be in 1..{FUTURE}, got {keep}")
    motion = start
    cleaner = MotionCleanup(cleanup, skeleton) if cleanup is not None else None
    lock_state, continuation = None, None
    balls = PlayedBalls(start[:, -1], ball_start, skeleton, ball_rule) if played_ball else None
    # skills played off the ball see their past without it, as the server's controller shows it
    off = off_ball(skill) if played_ball else torch.zeros(len(start), dtype=torch.bool)
    bar = Progress(generations_needed(frames, keep), "generating") if progress else None
    path = [start_ball_path(start, balls)] if with_ball_path else None
    while motion.shape[1] < frames:
        length = motion.shape[1]
        past, anchor = to_canonical(motion[:, -PAST:], ANCHOR_FRAME)
        past = without_ball(past, off)
        future_trajectory = to_canonical_trajectory(future_window(trajectory, length), anchor)
        if use_tgm:
            future_trajectory = pipeline.future_trajectory(skill, waypoints_from_trajectory(future_trajectory),
                                                           trajectory_from_features(past), generator)
        future = to_world(pipeline.future_motion(skill, past, future_trajectory, generator).to(start.device), anchor)
        kept = min(keep, frames - length)
        if cleaner is not None:
            cleaned = cleaner(future, motion[:, -PAST:], to_world_trajectory(future_trajectory.to(start.device), anchor),
                              lock_state, continuation, skill)
            future, lock_state = cleaned.features, cleaned.state_after(kept)
            continuation = future[:, kept:kept + 2] if kept + 2 <= FUTURE else None
        shown = future[:, :kept]
        if balls is not None:
            generated = decode_features(future.detach().cpu().double(), balls.skeleton, BALL_KNOWN)
            balls.start_generation(motion[:, -1], off, touch_plan(generated.joints.numpy(), generated.ball.numpy(),
                                                                  generated.ball_weight.numpy()))
            shown, positions = balls.play(shown, with_positions=True)
            shown = shown.to(motion)
        if path is not None:
            path.append(torch.from_numpy(positions).to(motion) if balls is not None else decoded_ball(shown))
        motion = torch.cat([motion, shown], dim=1)
        if bar:
            bar.update(note=f"{motion.shape[1]}/{frames} frames")
    if bar:
        bar.close()
    if path is not None:
        return motion[:, :frames], torch.cat(path, dim=1)[:, :frames]
    return motion[:, :frames]


def decoded_ball(features: torch.Tensor) -> torch.Tensor:
    """[..., 3] the ball centre the features [..., 160] hold, NaN where they hold none."""
    return decode_ball(features.detach().double(), BALL_KNOWN)[0].to(features)


def start_ball_path(start: torch.Tensor, balls: PlayedBalls | None) -> torch.Tensor:
    """[B, 10, 3] the ball over the start frames: the features' ball, and on the last one the
    played ball's start (which knows a ball beyond the control radius)."""
    path = decoded_ball(start)
    if balls is not None:
        path[:, -1] = torch.from_numpy(balls.position).to(path)
    return path

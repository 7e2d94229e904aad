"""The root path: a smooth trajectory from piecewise speed, heading and facing targets.

Speed follows its target with limited acceleration, the heading of motion turns with a rate
limited by the lateral grip a runner has, and the body faces the heading plus an offset
(0 forward, pi backpedal, +-pi/2 side-step) that turns at a limited rate.
"""
from dataclasses import dataclass, field

import numpy as np

from ...motion.clip import FPS

ACCELERATION = 4.5       # m/s^2, speeding up
DECELERATION = 6.5       # m/s^2, braking
LATERAL_GRIP = 7.0       # m/s^2, the most centripetal acceleration a runner holds in a turn
STANDING_TURN_RATE = 3.0  # rad/s, turning on the spot
FACING_TURN_RATE = 5.0   # rad/s


@dataclass
class Segment:
    seconds: float
    speed: float                # target speed, m/s
    turn: float = 0.0           # heading change over the segment, radians (+ = to the left)
    facing_offset: float = 0.0  # body facing relative to the direction of motion


@dataclass
class Path:
    position: np.ndarray   # [N, 2] root x/z on the ground
    velocity: np.ndarray   # [N, 2] m/s
    heading: np.ndarray    # [N] direction of motion, radians (atan2(vx, vz))
    facing: np.ndarray     # [N] body facing, radians
    speed: np.ndarray      # [N]
    turn_rate: np.ndarray  # [N] rad/s of the heading
    acceleration: np.ndarray = field(default=None)  # [N] forward acceleration, m/s^2

    @property
    def frames(self) -> int:
        return len(self.speed)

    def forward(self, frame) -> np.ndarray:
        yaw = self.facing[np.clip(np.asarray(frame, int), 0, self.frames - 1)]
        return np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], -1)

    def left(self, frame) -> np.ndarray:
        yaw = self.facing[np.clip(np.asarray(frame, int), 0, self.frames - 1)]
        return np.stack([np.cos(yaw), np.zeros_like(yaw), -np.sin(yaw)], -1)

    def ground(self, frame) -> np.ndarray:
        """Root on the ground (y = 0) at a (possibly fractional) frame, [.., 3]."""
        frame = np.clip(np.asarray(frame, float), 0, self.frames - 1)
        x = np.interp(frame, np.arange(self.frames), self.position[:, 0])
        z = np.interp(frame, np.arange(self.frames), self.position[:, 1])
        return np.stack([x, np.zeros_like(x), z], -1)


def segments_to_frames(segments: list[Segment]) -> int:
    return int(round(sum(s.seconds for s in segments) * FPS))


def integrate(segments: list[Segment], start_heading: float, top_speed: float, frames: int | None = None,
              start_speed: float = 0.0, start_position=(0.0, 0.0)) -> Path:
    frames = frames or segments_to_frames(segments)
    dt = 1.0 / FPS
    target_speed, target_heading, target_offset = np.empty(frames), np.empty(frames), np.empty(frames)
    heading_goal, frame = start_heading, 0
    for segment in segments:
        count = int(round(segment.seconds * FPS))
        span = slice(frame, min(frame + count, frames))
        n = span.stop - span.start
        # Spread the turn over the segment so the heading target moves smoothly.
        target_heading[span] = heading_goal + segment.turn * np.linspace(1.0 / max(n, 1), 1.0, n)
        heading_goal += segment.turn
        target_speed[span] = min(segment.speed, top_speed)
        target_offset[span] = segment.facing_offset
        frame += count
    if frame < frames:
        target_speed[frame:], target_heading[frame:], target_offset[frame:] = target_speed[frame - 1], heading_goal, target_offset[frame - 1]

    speed, heading, rate = start_speed, start_heading, 0.0
    position = np.asarray(start_position, float).copy()
    out_pos, out_speed, out_heading, out_rate, out_acc = (np.empty((frames, 2)), np.empty(frames),
                                                          np.empty(frames), np.empty(frames), np.empty(frames))
    for i in range(frames):
        wanted = 2.5 * (target_speed[i] - speed)
        accel = float(np.clip(wanted, -DECELERATION, ACCELERATION))
        speed = max(speed + accel * dt, 0.0)
        max_rate = STANDING_TURN_RATE if speed < 0.6 else min(STANDING_TURN_RATE, LATERAL_GRIP / speed)
        wanted_rate = float(np.clip(4.0 * (target_heading[i] - heading), -max_rate, max_rate))
        rate += float(np.clip(wanted_rate - rate, -12.0 * dt, 12.0 * dt))  # smooth curvature
        heading += rate * dt
        position = position + speed * dt * np.array([np.sin(heading), np.cos(heading)])
        out_pos[i], out_speed[i], out_heading[i], out_rate[i], out_acc[i] = position, speed, heading, rate, accel
    velocity = out_speed[:, None] * np.stack([np.sin(out_heading), np.cos(out_heading)], -1)

    facing = np.empty(frames)
    current = out_heading[0] + target_offset[0]
    for i in range(frames):
        goal = out_heading[i] + target_offset[i]
        delta = (goal - current + np.pi) % (2 * np.pi) - np.pi
        current += float(np.clip(delta, -FACING_TURN_RATE * dt, FACING_TURN_RATE * dt))
        facing[i] = current
    return Path(out_pos, velocity, out_heading, facing, out_speed, out_rate, out_acc)

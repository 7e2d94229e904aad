"""Footsteps and foot trajectories.

Locomotion is planned as discrete steps: each step lifts one foot at a frame and plants it at a
footprint placed where the root will be at mid-stance. Between steps a foot does not move, so
ground-truth foot slide is zero by construction. Cadence, stance fraction and swing height follow
speed as in human gait (walk about 1.8 steps/s and 0.8 m steps at 1.4 m/s; sprint about 3.6 steps/s
and 2 m steps at 7.5 m/s). Scripted moves (touches, shots, tricks, jumps) add steps with
via-points that the swing passes through at given frames.
"""
from dataclasses import dataclass, field

import numpy as np

from ...motion.clip import FPS
from .path import Path
from .players import Player

FOOT_HEIGHT = 0.025          # the foot joint (ball of the foot) above the ground when planted
MOVING_SPEED = 0.35          # m/s: below this the player stands and only adjusts the feet
MAX_BEHIND = 0.38            # metres the root may pass a planted foot before that foot must lift

_SPEEDS = [0.0, 0.5, 1.4, 2.5, 4.0, 5.5, 7.5]
_CADENCE = [1.5, 1.6, 1.85, 2.45, 2.75, 3.1, 3.6]  # steps per second at those speeds


def cadence(speed: float, player: Player) -> float:
    return float(np.interp(speed, _SPEEDS, _CADENCE)) / player.stride_scale / np.sqrt(player.bone_scale)


def duty_factor(speed: float) -> float:
    """Fraction of a foot's cycle spent on the ground: over 0.5 walking, under 0.5 running."""
    return float(np.interp(speed, [0.0, 1.5, 2.3, 4.0, 7.0], [0.66, 0.6, 0.42, 0.36, 0.3]))


def swing_clearance(speed: float, player: Player) -> float:
    return float(np.interp(speed, [0.0, 1.5, 3.0, 5.0, 7.0], [0.05, 0.08, 0.16, 0.24, 0.3])) * player.bone_scale


def toe_off_pitch(speed: float) -> float:
    """Heel-rise angle at lift-off, radians."""
    return float(np.interp(speed, [0.0, 1.5, 4.0, 7.0], [0.15, 0.4, 0.6, 0.75]))


@dataclass
class Step:
    foot: int                 # 0 left, 1 right
    lift: float               # frame the foot leaves the ground
    land: float               # frame it is planted again
    start: np.ndarray         # foot joint position at lift
    start_yaw: float
    end: np.ndarray           # footprint: foot joint position when planted
    end_yaw: float
    clearance: float
    toe_off: float = 0.3
    via: list = field(default_factory=list)  # (frame, position [3], pitch) the swing passes through


@dataclass
class FootState:
    position: np.ndarray
    yaw: float
    landed: float             # frame it was (or will be) planted


def stance_position(path: Path, frame: float, side: int, width: float, player: Player) -> np.ndarray:
    """Where a foot is planted for the root at `frame`: beside it and a little ahead."""
    i = int(np.clip(round(frame), 0, path.frames - 1))
    lateral = width if side == 0 else -width
    point = path.ground(frame) + lateral * path.left(i) + 0.06 * player.bone_scale * path.forward(i)
    point[1] = FOOT_HEIGHT
    return point


def _toe_out(side: int) -> float:
    return 0.08 if side == 0 else -0.08  # feet point slightly outwards


def initial_feet(path: Path, player: Player) -> list[FootState]:
    width = 0.12 * player.bone_scale
    return [FootState(stance_position(path, 0, side, width, player), path.facing[0] + _toe_out(side), -10.0)
            for side in (0, 1)]


def _leave_by(path: Path, foot: FootState, t: float, behind: float) -> float:
    """First frame from t at which the root is `behind` metres past a planted foot."""
    frames = np.arange(int(t), min(int(t) + 90, path.frames))
    if len(frames) == 0:
        return float("inf")
    passed = ((path.ground(frames) - foot.position) * path.forward(frames)).sum(-1)
    over = np.nonzero(passed > behind)[0]
    return float(frames[over[0]]) if len(over) else float("inf")


def regular_step(path: Path, player: Player, feet: list[FootState], foot: int, t: float,
                 speed: float | None = None) -> Step:
    """The next gait step of `foot`, lifting no earlier than frame t; updates `feet`."""
    other = 1 - foot
    if speed is None:
        speed = max(path.speed[int(min(t, path.frames - 1))], MOVING_SPEED)
    # Step to the speed the body will have over this step, not the speed at the decision: while
    # accelerating, a period taken from the earlier speed would plant the foot too far ahead.
    for _ in range(3):
        period = FPS / cadence(speed, player)
        swing = float(np.clip((1 - duty_factor(speed)) * 2 * period, 0.2 * FPS, 0.55 * FPS))
        land = max(feet[other].landed + period, t + swing)
        lift = max(land - swing, feet[foot].landed + 3)
        land = lift + swing
        stance = duty_factor(speed) * 2 * period
        span = path.speed[int(min(lift, path.frames - 1)):int(min(land + stance, path.frames - 1)) + 1]
        speed = max(float(span.mean()), MOVING_SPEED)
    # A planted foot must leave before the body has passed it by more than the leg can reach back.
    deadline = _leave_by(path, feet[foot], t, MAX_BEHIND * player.bone_scale)
    if lift > deadline:
        lift = max(deadline, t, feet[foot].landed + 3)
        land = lift + swing
    width = player.step_width * float(np.interp(speed, [0.0, 2.0, 6.0], [1.2, 1.0, 0.55])) * player.bone_scale
    target = stance_position(path, land + 0.5 * stance, foot, width, player)
    yaw = path.facing[int(min(land, path.frames - 1))] + _toe_out(foot)
    step = Step(foot, lift, land, feet[foot].position.copy(), feet[foot].yaw, target, yaw,
                swing_clearance(speed, player), toe_off_pitch(speed))
    feet[foot] = FootState(target, yaw, land)
    return step


def plan_locomotion(path: Path, player: Player, feet: list[FootState], next_foot: int,
                    start: float, end: float) -> tuple[list[Step], int]:
    """Steps for frames [start, end): walking, running, stopping and standing adjustments.

    `feet` is updated in place to the state after the last planned step.
    """
    steps = []
    t = start
    while t < end:
        i = int(min(t, path.frames - 1))
        ahead = int(min(t + 8, path.frames - 1))
        speed = max(path.speed[i], path.speed[ahead])
        if speed > MOVING_SPEED:
            step = regular_step(path, player, feet, next_foot, t, speed)
            steps.append(step)
            next_foot = 1 - next_foot
            t = step.lift + 1
            continue
        # Standing: step only when a foot is far from where it should be (drift, turning on the spot).
        width = 0.12 * player.bone_scale
        look = t + 0.3 * FPS
        errors = []
        for side in (0, 1):
            wanted = stance_position(path, look, side, width, player)
            yaw_error = abs((path.facing[int(min(look, path.frames - 1))] + _toe_out(side) - feet[side].yaw + np.pi) % (2 * np.pi) - np.pi)
            errors.append(max(np.linalg.norm(wanted - feet[side].position) / 0.12, yaw_error / 0.4))
        foot = int(np.argmax(errors))
        if errors[foot] < 1.0:
            t += 1
            continue
        other = 1 - foot
        lift = max(t, feet[foot].landed + 3, feet[other].landed + 2)
        land = lift + 0.38 * FPS
        target = stance_position(path, land + 0.2 * FPS, foot, width, player)
        yaw = path.facing[int(min(land, path.frames - 1))] + _toe_out(foot)
        steps.append(Step(foot, lift, land, feet[foot].position.copy(), feet[foot].yaw, target, yaw,
                          0.05 * player.bone_scale, 0.15))
        feet[foot] = FootState(target, yaw, land)
        next_foot = other
        t = land
    return steps, next_foot


def _smooth(s):
    return s * s * s * (10 - 15 * s + 6 * s * s)  # minimum-jerk profile: zero velocity at both ends


def _hermite(times: np.ndarray, values: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Cubic Hermite spline through (times, values) with zero end velocity."""
    tangents = np.zeros_like(values)
    tangents[1:-1] = (values[2:] - values[:-2]) / (times[2:] - times[:-2])[:, None]
    index = np.clip(np.searchsorted(times, query, side="right") - 1, 0, len(times) - 2)
    t0, t1 = times[index], times[index + 1]
    h = (t1 - t0)[:, None]
    s = ((query - t0) / (t1 - t0))[:, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * values[index] + h10 * h * tangents[index] + h01 * values[index + 1] + h11 * h * tangents[index + 1]


@dataclass
class FootTrack:
    position: np.ndarray   # [N, 3] foot joint
    yaw: np.ndarray        # [N]
    pitch: np.ndarray      # [N] heel up positive
    planted: np.ndarray    # [N] bool


def foot_tracks(frames: int, steps: list[Step], feet_at_start: list[FootState]) -> list[FootTrack]:
    """Per-frame foot joint position, yaw and pitch for both feet."""
    tracks = []
    frame_index = np.arange(frames, dtype=float)
    for side in (0, 1):
        own = sorted((s for s in steps if s.foot == side), key=lambda s: s.lift)
        position = np.repeat(feet_at_start[side].position[None], frames, 0)
        yaw = np.full(frames, feet_at_start[side].yaw)
        pitch = np.zeros(frames)
        planted = np.ones(frames, bool)
        for step in own:
            # Planted from this step's landing on (later steps overwrite their own spans).
            after = frame_index >= step.land
            position[after], yaw[after], pitch[after], planted[after] = step.end, step.end_yaw, 0.0, True
            swing = (frame_index > step.lift) & (frame_index < step.land)
            s = (frame_index[swing] - step.lift) / (step.land - step.lift)
            if step.via:
                times = np.array([step.lift] + [v[0] for v in step.via] + [step.land])
                points = np.array([step.start] + [v[1] for v in step.via] + [step.end])
                pitches = np.array([step.toe_off] + [v[2] for v in step.via] + [0.0])
                position[swing] = _hermite(times, points, frame_index[swing])
                pitch[swing] = _hermite(times, pitches[:, None], frame_index[swing])[:, 0]
            else:
                position[swing] = _plain_swing(step, s)
                pitch[swing] = step.toe_off * (1 - s) ** 2 - 0.25 * np.sin(np.pi * s) ** 2 * s
            turn = (step.end_yaw - step.start_yaw + np.pi) % (2 * np.pi) - np.pi
            yaw[swing] = step.start_yaw + turn * _smooth(np.clip(s * 1.2, 0, 1))
            planted[swing] = False
            # Heel rise over the last frames of stance before lift-off, the ball of the foot fixed.
            rise = (frame_index > step.lift - 5) & (frame_index <= step.lift)
            pitch[rise] = step.toe_off * (1 - (step.lift - frame_index[rise]) / 5)
        tracks.append(FootTrack(position, yaw, pitch, planted))
    return tracks


def _plain_swing(step: Step, s: np.ndarray) -> np.ndarray:
    """Foot positions along a via-less swing at phases s in [0, 1]: minimum-jerk over the ground,
    lifted by the clearance with the peak a little before mid-swing."""
    blend = _smooth(s)[:, None]
    position = step.start + (step.end - step.start) * blend
    position[:, 1] += step.clearance * np.sin(np.pi * s**0.8)
    return position


def swing_point(step: Step, frame: float) -> np.ndarray:
    """Where a via-less step's swing puts the foot at `frame`."""
    s = np.clip(np.array([(frame - step.lift) / (step.land - step.lift)]), 0.0, 1.0)
    return _plain_swing(step, s)[0]

"""Skill scripts: what each skill does with the path, the feet and the ball.

A clip is a list of phases (one skill each; several make a transition clip). Each phase gives
path segments and, for scripted moves, a hook that places its own steps and touches when the
footstep planner reaches it. Every touch is put where the touching foot is at that frame, and
the ball physics solves the roll from one touch to the next, so a foot is at the ball exactly when
the ball's velocity changes.
"""
from dataclasses import dataclass, field

import numpy as np

from ...motion.clip import BALL_RADIUS, FPS
from .ball import Touch
from .body import BodyStyle, standing_height
from .gait import FOOT_HEIGHT, FootState, Step, initial_feet, plan_locomotion, regular_step, stance_position, swing_point
from .path import Path, Segment
from .players import Player

TOUCH_HEIGHT = 0.09      # foot joint height at a ground touch: the foot meets the ball's middle
TOUCH_GAP = BALL_RADIUS + 0.025  # foot joint to ball centre at a touch
TRICK_MOVES = ("stepover", "dragback", "elastico")
CELEBRATIONS = ("arms_run", "jump")


def _side(foot: int) -> float:
    return 1.0 if foot == 0 else -1.0   # +left axis for the left foot


def ball_beside(foot_point: np.ndarray, yaw: float, foot: int, part: str) -> np.ndarray:
    """Ball centre on the ground touching `part` of a foot whose foot joint is at `foot_point`.

    The ball sits TOUCH_GAP from the foot joint (a few centimetres off the ball's surface): to
    the front for the instep, to the medial or lateral side for inside and outside, under the
    sole for a sole touch.
    """
    ball = np.array(foot_point, float)
    ball[1] = BALL_RADIUS
    if part == "sole":
        return ball
    forward = np.array([np.sin(yaw), 0.0, np.cos(yaw)])
    medial = -_side(foot) * np.array([np.cos(yaw), 0.0, -np.sin(yaw)])
    direction = {"instep": forward, "inside": medial, "outside": -medial}[part]
    rise = foot_point[1] - BALL_RADIUS
    along = np.sqrt(max(TOUCH_GAP**2 - rise**2, 0.0))  # a high foot has the ball right under it
    return ball + along * direction


@dataclass
class Phase:
    skill: str
    segments: list
    variant: str = ""
    ball: bool = True            # the ball is under this player's control in this phase
    start: int = 0               # frames, filled in when the clip is laid out
    end: int = 0


@dataclass
class Builder:
    """Mutable state while a clip's steps, touches and body overlays are laid down."""

    path: Path
    player: Player
    rng: np.random.Generator
    style: BodyStyle = None
    feet: list = None
    feet_at_start: list = None
    next_foot: int = 0
    steps: list = field(default_factory=list)
    touches: list = field(default_factory=list)
    touch_steps: set = field(default_factory=set)   # ids of steps that already carry a touch
    t: float = 0.0

    def __post_init__(self):
        self.style = BodyStyle.neutral(self.path.frames)
        self.feet = initial_feet(self.path, self.player)
        self.feet_at_start = [FootState(f.position.copy(), f.yaw, f.landed) for f in self.feet]
        self.next_foot = int(self.rng.integers(2))

    def locomote(self, until: float):
        steps, self.next_foot = plan_locomotion(self.path, self.player, self.feet, self.next_foot, self.t, until)
        self.steps += steps
        self.t = max(self.t, until)

    def step(self, foot: int) -> Step:
        step = regular_step(self.path, self.player, self.feet, foot, self.t)
        self.steps.append(step)
        self.next_foot = 1 - foot
        self.t = step.lift + 1
        return step

    def add(self, step: Step):
        self.steps.append(step)
        self.feet[step.foot] = FootState(step.end, step.end_yaw, step.land)
        self.next_foot = 1 - step.foot
        self.t = max(self.t, step.lift + 1)

    def frame(self, t: float) -> int:
        return int(np.clip(round(t), 0, self.path.frames - 1))

    def ground_touch(self, frame: int, foot: int, part: str, foot_point: np.ndarray, yaw: float,
                     velocity=None) -> Touch:
        """A touch by `part` of the foot at `foot_point`; the ball sits beside that part."""
        touch = Touch(frame, foot, part, ball_beside(foot_point, yaw, foot, part),
                      None if velocity is None else np.asarray(velocity, float))
        self.touches.append(touch)
        return touch

    def bump(self, values: np.ndarray, centre: float, width: float, height, column=None):
        """Add a smooth bump (raised cosine) of `height` centred at a frame."""
        t = np.arange(self.path.frames)
        shape = np.where(np.abs(t - centre) < width, 0.5 * (1 + np.cos(np.pi * (t - centre) / width)), 0.0)
        if column is None:
            values += height * shape
        else:
            values[:, column] += height * shape


# ---------------------------------------------------------------------------------------------
# Path segments per skill

def _speed(player: Player, fraction: float) -> float:
    return fraction * player.top_speed


def move_segments(rng, player, seconds) -> list:
    """Off-the-ball movement: walk, jog, sprint, stops, curves, sharp cuts, backpedal, side-steps."""
    segments, total = [], 0.0
    while total < seconds:
        kind = rng.choice(["walk", "jog", "sprint", "stop", "curve", "cut", "backpedal", "side"],
                          p=[0.14, 0.2, 0.14, 0.1, 0.16, 0.12, 0.07, 0.07])
        if kind == "walk":
            new = [Segment(rng.uniform(1.5, 3.0), rng.uniform(1.0, 1.8), rng.uniform(-0.6, 0.6))]
        elif kind == "jog":
            new = [Segment(rng.uniform(1.5, 3.0), rng.uniform(2.5, 4.0), rng.uniform(-0.8, 0.8))]
        elif kind == "sprint":
            new = [Segment(rng.uniform(2.0, 3.5), player.top_speed * rng.uniform(0.85, 1.0), rng.uniform(-0.3, 0.3))]
        elif kind == "stop":
            new = [Segment(rng.uniform(0.8, 1.8), 0.0, rng.uniform(-0.6, 0.6))]
        elif kind == "curve":
            new = [Segment(rng.uniform(2.0, 3.5), rng.uniform(2.0, 5.0), rng.choice([-1, 1]) * rng.uniform(1.0, 2.5))]
        elif kind == "cut":  # brake, plant and go off at a sharp angle
            angle = rng.choice([-1, 1]) * rng.uniform(1.0, 2.2)
            new = [Segment(0.6, rng.uniform(1.5, 2.5)), Segment(0.6, rng.uniform(1.0, 2.0), angle),
                   Segment(rng.uniform(1.0, 2.0), rng.uniform(3.5, 5.5))]
        elif kind == "backpedal":
            new = [Segment(0.8, 0.8), Segment(rng.uniform(1.5, 2.5), rng.uniform(1.0, 2.3), rng.uniform(-0.4, 0.4), np.pi),
                   Segment(0.8, 0.6, 0.0, 0.0)]
        else:
            offset = rng.choice([-1, 1]) * np.pi / 2
            new = [Segment(0.8, 0.8), Segment(rng.uniform(1.2, 2.2), rng.uniform(0.8, 1.8), 0.0, offset),
                   Segment(0.8, 0.6, 0.0, 0.0)]
        segments += new
        total += sum(s.seconds for s in new)
    return segments


def dribble_segments(rng, player, seconds) -> list:
    """Dribbling: varied speed, curves and cuts, slower than a free sprint."""
    segments, total = [], 0.0
    while total < seconds:
        kind = rng.choice(["slow", "run", "fast", "curve", "cut"], p=[0.2, 0.25, 0.15, 0.25, 0.15])
        if kind == "slow":
            new = [Segment(rng.uniform(1.5, 3.0), rng.uniform(0.8, 1.8), rng.uniform(-0.8, 0.8))]
        elif kind == "run":
            new = [Segment(rng.uniform(1.5, 3.0), rng.uniform(2.5, 4.0), rng.uniform(-0.6, 0.6))]
        elif kind == "fast":
            new = [Segment(rng.uniform(1.5, 3.0), _speed(player, rng.uniform(0.7, 0.85)), rng.uniform(-0.3, 0.3))]
        elif kind == "curve":
            new = [Segment(rng.uniform(2.0, 3.5), rng.uniform(1.5, 4.0), rng.choice([-1, 1]) * rng.uniform(1.0, 2.5))]
        else:
            new = [Segment(0.6, 1.5), Segment(0.7, 1.2, rng.choice([-1, 1]) * rng.uniform(0.9, 1.8)),
                   Segment(rng.uniform(1.0, 2.0), rng.uniform(3.0, 4.5))]
        segments += new
        total += sum(s.seconds for s in new)
    return segments


def stand_segments(rng, player, seconds) -> list:
    segments, total = [], 0.0
    while total < seconds:
        new = Segment(rng.uniform(1.0, 2.5), 0.0, rng.uniform(-0.9, 0.9) if rng.random() < 0.5 else 0.0)
        segments.append(new)
        total += new.seconds
    return segments


# Scripted windows: the path segments around a move and the hook that lays its steps down.

def trick_segments(rng, player, move) -> list:
    away = rng.choice([-1, 1])  # the side the player escapes to: + left
    approach = [Segment(rng.uniform(1.5, 2.5), rng.uniform(2.0, 3.2), rng.uniform(-0.4, 0.4)),
                Segment(0.7, 1.0)]
    # The slow middle lasts as long as the move's steps (up to about 1.3 s with a set-up step), so
    # the body only accelerates away once the feet have done the move.
    if move == "stepover":
        middle = [Segment(1.4, 0.5)]
        exit_turn = away * rng.uniform(0.7, 1.1)
    elif move == "dragback":
        middle = [Segment(0.7, 0.3), Segment(1.2, 0.0, away * np.pi)]
        exit_turn = 0.0
    else:
        middle = [Segment(1.3, 0.6)]
        exit_turn = away * rng.uniform(0.7, 1.1)
    leave = [Segment(0.8, rng.uniform(2.5, 3.5), exit_turn), Segment(rng.uniform(1.0, 2.0), rng.uniform(3.0, 4.5))]
    return approach + middle + leave, float(away)


def shoot_segments(rng, player, run_up: bool) -> list:
    approach_speed = rng.uniform(2.8, 4.0) if run_up else rng.uniform(2.2, 3.4)
    # The approach brakes into the plant; the body all but stops over the strike and recovers.
    return [Segment(rng.uniform(1.5, 3.0), approach_speed, rng.uniform(-0.3, 0.3)),
            Segment(0.6, approach_speed * 0.55), Segment(0.6, 0.6),
            Segment(rng.uniform(1.2, 2.0), rng.uniform(0.0, 1.5))]


def celebrate_segments(rng, player, variant) -> list:
    if variant == "arms_run":
        return [Segment(rng.uniform(3.0, 5.0), rng.uniform(3.0, 5.0), rng.choice([-1, 1]) * rng.uniform(0.8, 2.5)),
                Segment(1.0, rng.uniform(1.0, 2.0))]
    return [Segment(rng.uniform(1.5, 2.5), rng.uniform(3.0, 4.5)), Segment(0.6, 1.2),
            Segment(1.6, 0.4), Segment(rng.uniform(1.0, 2.0), 0.0)]


# ---------------------------------------------------------------------------------------------
# Hooks: steps and touches for the scripted moves. Each starts at frame `at` of the builder.

def _foot_frame(path: Path, frame: int):
    return path.forward(frame), path.left(frame)


def do_weight_shifts(b: Builder, start: int, end: int):
    """Standing idle: the pelvis drifts slowly over one leg and then the other."""
    frames = np.arange(start, min(end, b.path.frames))
    if len(frames) < 2:
        return
    amplitude = b.rng.uniform(0.02, 0.05) * b.player.bone_scale
    period = b.rng.uniform(2.5, 5.0) * FPS
    phase = b.rng.uniform(0, 2 * np.pi)
    # Fade in and out over half a second so the shift starts and ends at rest.
    fade = np.clip(np.minimum(frames - start, end - frames) / (0.5 * FPS), 0.0, 1.0)
    shift = amplitude * fade * np.sin(2 * np.pi * (frames - start) / period + phase)
    b.style.root_offset[frames] += shift[:, None] * b.path.left(frames)[:, [0, 2]]


def do_dribble_touches(b: Builder, start: float, end: float, exclude=()):
    """Pick touches among the swing steps lifting in [start, end): more often at speed and in
    turns, more with the preferred foot."""
    # The scripted moves (a trick, a shot) put their touches in first, so touches later than this
    # range are already there: only the ones before it set the rhythm.
    last = max([t.frame for t in b.touches if t.frame < start], default=start - 60)
    candidates = sorted((s for s in b.steps if start <= s.lift < end and not s.via and id(s) not in b.touch_steps),
                        key=lambda s: s.lift)
    for step in candidates:
        frame = int(round(step.lift + 0.65 * (step.land - step.lift)))
        if frame >= b.path.frames - 2 or any(a <= frame <= z for a, z in exclude):
            continue
        speed, turning = b.path.speed[frame], abs(b.path.turn_rate[frame])
        interval = float(np.clip(1.25 - 0.11 * speed - 0.35 * turning, 0.45, 1.4)) / b.player.touch_rate
        if (frame - last) / FPS < interval:
            continue
        if step.foot != b.player.preferred_foot and b.rng.random() < 0.4:
            continue  # wait a step for the better foot
        point = swing_point(step, frame)
        point[1] = TOUCH_HEIGHT
        yaw = b.path.facing[frame]
        part = "instep" if turning < 0.4 else ("outside" if np.sign(b.path.turn_rate[frame]) == _side(step.foot) else "inside")
        if b.rng.random() < 0.3:
            part = b.rng.choice(["instep", "inside", "outside"])
        step.via = [(frame, point, 0.35)]
        b.touch_steps.add(id(step))
        b.ground_touch(frame, step.foot, part, point, yaw)
        last = frame


def do_shot(b: Builder, at: float):
    """Plant beside the ball, backswing, strike with the instep, follow through, recover."""
    path, player, rng = b.path, b.player, b.rng
    kick = player.preferred_foot if rng.random() < 0.85 else 1 - player.preferred_foot
    plant = 1 - kick
    b.locomote(at)
    if b.next_foot != plant:
        b.step(kick)
    scale = player.bone_scale
    lift_plant = max(b.t, b.feet[plant].landed + 3)
    land_plant = lift_plant + 0.3 * FPS
    strike = b.frame(land_plant + 0.13 * FPS)
    forward, left = _foot_frame(path, strike)
    ball = path.ground(strike) + 0.32 * scale * forward + _side(kick) * 0.12 * left
    ball[1] = BALL_RADIUS
    plant_point = ball + _side(plant) * 0.24 * left - 0.06 * forward
    plant_point[1] = FOOT_HEIGHT
    yaw = path.facing[strike]
    b.add(Step(plant, lift_plant, land_plant, b.feet[plant].position.copy(), b.feet[plant].yaw, plant_point,
               yaw, 0.12 * scale, 0.6))
    aim = yaw + rng.uniform(-0.15, 0.15)
    direction = np.array([np.sin(aim), 0.0, np.cos(aim)])
    elevation = rng.uniform(0.06, 0.42)
    speed = max(15.0, player.shot_power * rng.uniform(0.8, 1.0))
    velocity = speed * (np.cos(elevation) * direction + np.array([0.0, np.sin(elevation), 0.0]))
    contact = ball - TOUCH_GAP * direction
    contact[1] = TOUCH_HEIGHT
    backswing = path.ground(land_plant) - 0.38 * scale * forward + _side(kick) * 0.1 * left
    backswing[1] = 0.42 * scale
    follow = ball + 0.6 * direction
    follow[1] = (0.35 + 0.5 * elevation) * scale
    kick_lift = max(b.feet[kick].landed + 3, land_plant - 0.14 * FPS)
    land_kick = strike + 0.32 * FPS
    landing = stance_position(path, land_kick + 4, kick, player.step_width * scale, player)
    b.add(Step(kick, kick_lift, land_kick, b.feet[kick].position.copy(), b.feet[kick].yaw, landing,
               path.facing[b.frame(land_kick)], 0.2, 0.7,
               via=[(land_plant + 1, backswing, 0.9), (strike, contact, 1.0), (strike + 0.16 * FPS, follow, 0.6)]))
    b.touches.append(Touch(strike, kick, "instep", ball, velocity))
    b.bump(b.style.arm_balance, strike, 0.45 * FPS, 1.0, column=plant)
    b.bump(b.style.lean_offset, strike, 0.3 * FPS, -0.12 - 0.3 * elevation)
    b.t = land_kick + 1
    return strike


def do_stepover(b: Builder, at: float, away: float):
    """One foot circles over the front of the ball and plants beyond it (the feint); the other
    foot takes the ball away with its outside to the escape side."""
    path, player = b.path, b.player
    b.locomote(at)
    over = 0 if away < 0 else 1          # the foot on the far side from the escape
    push = 1 - over
    if b.next_foot != over:
        b.step(push)
    lift = max(b.t, b.feet[over].landed + 3)
    land = lift + 0.5 * FPS
    touch_frame = b.frame(land + 0.32 * FPS)
    forward, left = _foot_frame(path, b.frame(lift))
    ball = path.ground(touch_frame) + 0.3 * forward
    ball[1] = BALL_RADIUS
    around_front = ball + 0.16 * forward - _side(over) * 0.1 * left + np.array([0, 0.2, 0])
    around_side = ball + 0.1 * forward + _side(over) * 0.2 * left + np.array([0, 0.14, 0])
    plant = ball + _side(over) * 0.3 * left - 0.05 * forward
    plant[1] = FOOT_HEIGHT
    b.add(Step(over, lift, land, b.feet[over].position.copy(), b.feet[over].yaw, plant, path.facing[b.frame(land)],
               0.15, 0.3, via=[(lift + 0.22 * FPS, around_front, -0.1), (lift + 0.38 * FPS, around_side, 0.0)]))
    b.bump(b.style.root_offset, land, 0.35 * FPS, _side(over) * 0.08 * left[0], column=0)
    b.bump(b.style.root_offset, land, 0.35 * FPS, _side(over) * 0.08 * left[2], column=1)
    push_lift = max(land - 0.05 * FPS, b.feet[push].landed + 3)
    contact = ball + _side(over) * TOUCH_GAP * left
    contact[1] = TOUCH_HEIGHT
    push_land = touch_frame + 0.3 * FPS
    landing = stance_position(path, push_land + 4, push, player.step_width * player.bone_scale, player)
    b.add(Step(push, push_lift, push_land, b.feet[push].position.copy(), b.feet[push].yaw, landing,
               path.facing[b.frame(push_land)], 0.1, 0.3, via=[(touch_frame, contact, 0.1)]))
    b.ground_touch(touch_frame, push, "outside", contact, path.facing[b.frame(lift)])
    b.t = push_land + 1
    return touch_frame


def do_dragback(b: Builder, at: float, away: float):
    """The sole goes on top of the ball and rolls it back; the player turns after it."""
    path = b.path
    b.locomote(at)
    foot = b.next_foot
    lift = max(b.t, b.feet[foot].landed + 3)
    touch_frame = b.frame(lift + 0.3 * FPS)
    forward, left = _foot_frame(path, touch_frame)
    ball = path.ground(touch_frame) + 0.45 * forward + _side(foot) * 0.05 * left
    ball[1] = BALL_RADIUS
    on_top = ball - 0.02 * forward + np.array([0.0, BALL_RADIUS + 0.03, 0.0])
    pulled = ball - 0.3 * forward + np.array([0.0, 0.1, 0.0])
    land = touch_frame + 0.35 * FPS
    landing = path.ground(land) - 0.05 * forward + _side(foot) * 0.13 * left
    landing[1] = FOOT_HEIGHT
    b.add(Step(foot, lift, land, b.feet[foot].position.copy(), b.feet[foot].yaw, landing, path.facing[b.frame(land)],
               0.15, 0.3, via=[(touch_frame, on_top, -0.15), (touch_frame + 0.18 * FPS, pulled, -0.05)]))
    touch = Touch(touch_frame, foot, "sole", ball)
    b.touches.append(touch)
    b.t = land + 1
    return touch_frame


def do_elastico(b: Builder, at: float, away: float):
    """Outside of the foot pushes the ball one way, the foot wraps round it and the inside of the
    same foot cuts it back the other way (an outside-inside cut)."""
    path, player = b.path, b.player
    b.locomote(at)
    foot = 0 if away < 0 else 1  # cut back across the body to the escape side
    if b.next_foot != foot:
        b.step(1 - foot)
    lift = max(b.t, b.feet[foot].landed + 3)
    first = b.frame(lift + 0.22 * FPS)
    second = b.frame(first + 0.22 * FPS)
    forward, left = _foot_frame(path, first)
    side = _side(foot) * left
    ball1 = path.ground(first) + 0.35 * forward
    ball2 = ball1 + 0.18 * side + 0.08 * forward
    contact1 = ball1 - TOUCH_GAP * side
    contact2 = ball2 + TOUCH_GAP * side
    around = ball1 + 0.1 * side - 0.2 * forward
    for point in (contact1, contact2):
        point[1] = TOUCH_HEIGHT
    around[1] = 0.07
    land = second + 0.3 * FPS
    landing = stance_position(path, land + 4, foot, player.step_width * player.bone_scale, player)
    b.add(Step(foot, lift, land, b.feet[foot].position.copy(), b.feet[foot].yaw, landing, path.facing[b.frame(land)],
               0.1, 0.3, via=[(first, contact1, 0.1), (0.5 * (first + second), around, 0.0), (second, contact2, 0.0)]))
    yaw = path.facing[first]
    b.ground_touch(first, foot, "outside", contact1, yaw)
    b.ground_touch(second, foot, "inside", contact2, yaw)
    b.t = land + 1
    return second


def do_jump(b: Builder, at: float):
    """Gather both feet, crouch, jump with arms up, land and absorb."""
    path, player = b.path, b.player
    scale = player.bone_scale
    b.locomote(at)
    foot = b.next_foot
    lift = max(b.t, b.feet[foot].landed + 3)
    gather = lift + 0.3 * FPS
    forward, left = _foot_frame(path, b.frame(gather))
    width = 0.13 * scale
    other = b.feet[1 - foot].position
    beside = other + (_side(foot) - _side(1 - foot)) * width * left
    beside[1] = FOOT_HEIGHT
    b.add(Step(foot, lift, gather, b.feet[foot].position.copy(), b.feet[foot].yaw, beside, b.feet[1 - foot].yaw, 0.08, 0.3))
    take_off = gather + 0.35 * FPS
    height = b.rng.uniform(0.3, 0.45)
    flight = 2 * np.sqrt(2 * height / 9.81) * FPS
    touch_down = take_off + flight
    b.bump(b.style.pelvis_offset, gather + 0.18 * FPS, 0.2 * FPS, -0.2 * scale)
    b.bump(b.style.pelvis_offset, touch_down + 0.12 * FPS, 0.3 * FPS, -0.22 * scale)
    stand = standing_height(player.bone_scale) + 0.03  # on the toes at take-off
    frames = np.arange(path.frames)
    airborne = (frames > take_off) & (frames < touch_down)
    seconds = (frames[airborne] - take_off) / FPS
    b.style.root_height[airborne] = stand + np.sqrt(2 * 9.81 * height) * seconds - 0.5 * 9.81 * seconds**2
    b.bump(b.style.arm_raise, touch_down - 0.3 * FPS, 0.9 * FPS, 1.0, column=0)
    b.bump(b.style.arm_raise, touch_down - 0.3 * FPS, 0.9 * FPS, 1.0, column=1)
    for side in (0, 1):
        start = b.feet[side].position.copy()
        via = []
        for t in np.arange(take_off + 3, touch_down - 2, 3.0):
            s = (t - take_off) / FPS
            rise = np.sqrt(2 * 9.81 * height) * s - 0.5 * 9.81 * s * s
            point = path.ground(t) + _side(side) * width * left + 0.05 * forward
            point[1] = FOOT_HEIGHT + rise - 0.12 * np.sin(np.pi * (t - take_off) / flight)
            via.append((t, point, 0.4))
        end = stance_position(path, touch_down, side, width, player)
        b.add(Step(side, take_off, touch_down, start, b.feet[side].yaw, end, path.facing[b.frame(touch_down)],
                   0.1, 0.6, via=via))
    b.t = touch_down + 0.5 * FPS
    return int(take_off)

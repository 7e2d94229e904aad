"""The ball as it is played, one frame at a time, by one of two rules (BALL_RULES).

"touches" (the default): free-ball physics (smgdiff.motion.physics) always moves the ball, and the model
decides only where it touches it. On a frame where a foot of the pose shown is at the ball
(TOUCH_REACH: a foot joint within that of the ball's surface, on the frame before with the ball
where it lies, or on this frame with the ball where the touch puts it) and the model's own ball
was at the played ball on the frame before (HANDOVER_DISTANCE), the ball leaves that frame for
where the model puts it, with the velocity that takes it there (capped at MAX_RELEASE_SPEED);
every other frame it flies, rolls or lies by physics alone, whatever the model does with its ball
rows. So by construction the ball's velocity changes only with a foot at it (no ghost touches) and
a flight is ballistic from the touch that began it (no bent flights); a ball the model carries
in the air with no foot under it falls.

"carried" (the rule before, kept to be measured against): the model's ball while the
generation that moves it began with the ball in reach and keeps it (w_b above BALL_KNOWN),
free-ball physics from the moment it lets go (the ball leaving with the velocity the model gives
it on that frame), and the still ball: a ball lying on the pitch stays where it lies until a foot
touches it (HANDOVER_DISTANCE).

Under both, a generation that began without the ball in reach, or that plays a skill off the
ball (OFF_BALL_SKILLS: the model is shown its past without the ball, `without_ball`), never moves
it. The server's controller plays every frame through `PlayedBalls.step`, and offline rollouts
(`smgdiff eval`, `smgdiff sample`) through `PlayedBalls.play`, so they show what a player sees.
The frames kept as the next generation's past carry the ball where it really is.
"""
import numpy as np
import torch

from .canonical import anchor_of
from .clip import BALL_RADIUS, FPS
from .features import (ContactParams, ball_control_weight, ball_in_reach, decode_ball, decode_features,
                       feet_low, foot_ball_contacts)
from .layout import Slices
from .physics import advance_free_ball, on_the_ground, resting_point, roll_velocity
from ..skeleton import FOOT_JOINTS, Skeleton
from ..skills import OFF_BALL_SKILLS, skills_among

BALL_RULES = ("touches", "carried")
DEFAULT_BALL_RULE = "touches"
BALL_KNOWN = 1e-3      # w_b above this: the model places the ball
# m from a foot joint (ankles, toes) to the ball's surface within which the foot is at the ball and
# can touch it ("touches" rule): every touch of the built-in data has a foot joint this near, and it
# is under the evaluation's 6 cm (python_server/docs/ball-physics.md has the figures).
TOUCH_REACH = 0.055
# Where a ball whose position the features do not hold (beyond the control radius) is put: far
# enough that no player reaches it, so physics carries only its velocity.
UNKNOWN_DISTANCE = 1000.0
# m/s: the fastest a released ball leaves the foot (a hard shot is about 30).
MAX_RELEASE_SPEED = 40.0
# m/s: a foot at the ball kicks it only where the model's velocity rows differ from the ball's own
# velocity by more than this: above the rows' creep by a standing player's ball, and a rolling
# ball whose rows agree with physics rolls on by physics.
KICK_CHANGE = 0.5
# A kick rolls the ball to where the model's next touch will meet it (its ball at the first frame of
# its next foot-ball contact) when that touch is at least NEXT_TOUCH_FRAMES frames ahead and the
# roll is no faster than MAX_ROLL_SPEED m/s (faster than any dribble touch of the data); otherwise,
# as for a shot or a long touch with no next one in the generation, with the model's velocity rows.
NEXT_TOUCH_FRAMES = 3
MAX_ROLL_SPEED = 8.0
# m: a model ball at most this far above the radius height at its next touch lies on the pitch, so
# the kick can roll the played ball there; a ball in the air there takes the rows.
ROLLED_HEIGHT = 0.02
# m/s ("carried" rule): a ball on the pitch moving slower than this lies still until a foot touches
# it: above the model's creep, below nearly every rolling frame of the data
# (python_server/docs/models.md, "The played ball"), and the data played this way keeps its ball
# (tests/test_played_ball.py).
REST_SPEED = 0.5
# m: a touch hands the ball to the model only where the model's ball, on the frame before the
# touch, was this near the ball as it lies (the "touches" rule: any ball; "carried": a still
# ball), so a foot cannot send the played ball to where the model's own ball has wandered (the
# ball would jump by that much as the foot meets it); a model whose ball went further waits for
# the next generation, which starts from the ball where it lies. Measured against the model's
# ball after the touch, a kick's first frame alone would be too far for any handover.
HANDOVER_DISTANCE = 0.1
ON_PITCH = BALL_RADIUS + 1e-3   # m: a ball centre this low lies on the pitch
# m ahead of the pelvis on the ground, along its heading, where a new ball is put (`ball_at_feet`):
# where the built-in data's dribblers have the ball when a foot is at it (the median of the
# validation players' 5491 dribble frames with a foot-ball contact and the ball on the pitch:
# 0.57 m ahead and 0.02 m to the right, which is the mid-line within the data's spread;
# python_server/docs/ball-physics.md, "A new ball").
NEW_BALL_AHEAD = 0.57
# m from the pelvis (on the ground) beyond which a ball on the pitch that will come to rest there
# (physics.resting_point) is out of play (`out_of_play`): between the furthest a dribble's ball of
# the built-in data heads (29.5 m: the validation players' 13625 dribble frames with the ball on
# the pitch, their resting points at the rolling deceleration played here) and the nearest a shot
# of the data's range comes to rest from its striker once it lies on the pitch (40.8 m: 15-30 m/s,
# 3-24 degrees up; python_server/docs/ball-physics.md, "A new ball", and
# python_server/tools/ball_reach.py).
OUT_OF_PLAY_DISTANCE = 35.0
# m from the pelvis beyond which a ball anywhere, in the air too, is out of play: a pitch's length.
PITCH_LENGTH = 105.0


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


def out_of_play(position: np.ndarray, velocity: np.ndarray, root: np.ndarray) -> np.ndarray:
    """[...] bool: the ball at `position` moving at `velocity` ([..., 3]) is gone for the player
    whose pelvis is at `root` ([..., 3]): it lies at rest out of reach (`lies_still`, beyond the
    control radius, where the model cannot touch it), or it is on the pitch and comes to rest
    further than OUT_OF_PLAY_DISTANCE from the pelvis (physics.resting_point), or it is further
    than PITCH_LENGTH from it, in the air or not. A ball still rolling towards a resting point
    nearer than that is not given up."""
    position, velocity, root = (np.asarray(value, np.float64) for value in (position, velocity, root))
    reach = ball_in_reach(torch.from_numpy(position), torch.from_numpy(root)).numpy()
    ground = np.linalg.norm((resting_point(position, velocity) - root)[..., [0, 2]], axis=-1)
    away = np.linalg.norm((position - root)[..., [0, 2]], axis=-1)
    heading_away = on_the_ground(position, velocity) & (ground > OUT_OF_PLAY_DISTANCE)
    return (lies_still(position, velocity) & ~reach) | heading_away | (away > PITCH_LENGTH)


def _capped(velocity: np.ndarray) -> np.ndarray:
    speed = np.linalg.norm(velocity, axis=-1, keepdims=True)
    return velocity * np.minimum(1.0, MAX_RELEASE_SPEED / np.maximum(speed, 1e-9))


def foot_gap(joints: np.ndarray, ball: np.ndarray) -> np.ndarray:
    """[...] m from the nearest foot joint (FOOT_JOINTS) of joints [..., 24, 3] to the surface of
    the ball centred at ball [..., 3]; negative inside the ball."""
    feet = np.asarray(joints, np.float64)[..., FOOT_JOINTS, :]
    return np.linalg.norm(feet - np.asarray(ball, np.float64)[..., None, :], axis=-1).min(axis=-1) - BALL_RADIUS


def next_touched_ball(has_ball, weight, model_position, model_velocity, model_before, joints_before, joints,
                      position, velocity, aimed=None):
    """One frame of the "touches" rule. Arrays [..., 3] (float64), [...] and [..., 24, 3]:
    `has_ball` bool, the generation was given the ball (PlayedBalls.start_generation); `weight`
    the model's w_b, `model_position` its ball and `model_velocity` its ball velocity rows on this
    frame; `model_before` its ball on the frame before (the played ball on a generation's first
    frame); `joints_before` the pose shown on the frame before, `joints` this frame's; `position`,
    `velocity` the played ball on the frame before; `aimed` [..., 3]: the velocity a kick takes
    instead of the rows, NaN where none (`PlayedBalls` rolls the ball to the model's next touch)
    -> (position, velocity, control: w_b where the model may touch the ball, else 0, touched: a
    foot moved the ball on this frame).

    Where the model's ball was with the played ball (HANDOVER_DISTANCE), a foot was at the played
    ball and the model keeps its ball at that foot, the touch takes the ball where the model puts
    it (a ball kept at the feet is a run of small touches). Where a foot is at the played ball
    otherwise (on the frame before, or it reaches the ball now and goes on with it; the model's
    ball left the foot, was let go, or has wandered from the played one) the foot kicks it: the
    ball leaves with `aimed`, or else with the model's velocity rows (capped at
    MAX_RELEASE_SPEED), if that differs from the ball's own velocity by more than KICK_CHANGE. A
    ball never jumps to a foot that was not at it. The rows, not the positions: at a strike the
    model's rows reach a shot's 15-30 m/s while its positions still move at a few m/s."""
    position, velocity = np.asarray(position, np.float64), np.asarray(velocity, np.float64)
    placed = np.array(model_position, np.float64)
    placed[..., 1] = np.maximum(placed[..., 1], BALL_RADIUS)     # the model's ball may dip into the pitch
    carry = _capped((placed - position) * FPS)
    carried = position + carry / FPS
    in_play = np.asarray(has_ball) & (np.asarray(weight) > BALL_KNOWN)
    with_the_model = np.linalg.norm(np.asarray(model_before, np.float64) - position, axis=-1) <= HANDOVER_DISTANCE
    was_at_foot = foot_gap(joints_before, position) <= TOUCH_REACH
    keeps = in_play & with_the_model & was_at_foot & (foot_gap(joints, carried) <= TOUCH_REACH)
    rows = _capped(np.asarray(model_velocity, np.float64))
    if aimed is not None:
        rows = np.where(np.isfinite(aimed), aimed, rows)
    at_foot_now = foot_gap(joints, position) <= TOUCH_REACH
    # The physics is worked out only where its result is used (a flight's ten substeps a frame are
    # most of the played ball's cost): a kick where a foot is or was at the ball, a free ball
    # where the model does not keep it.
    if (in_play & ~keeps & (was_at_foot | at_foot_now)).any():
        kicked_position, kicked_velocity = advance_free_ball(position, rows)
        reaches = at_foot_now & (foot_gap(joints, kicked_position) <= TOUCH_REACH)
        kicks = in_play & ~keeps & (was_at_foot | reaches) & (np.linalg.norm(rows - velocity, axis=-1) > KICK_CHANGE)
    else:
        kicked_position = kicked_velocity = position
        kicks = np.zeros_like(keeps)
    if (keeps | kicks).all():
        free_position, free_velocity = position, velocity
    else:
        free_position, free_velocity = advance_free_ball(position, velocity)
    position = np.where(keeps[..., None], carried, np.where(kicks[..., None], kicked_position, free_position))
    velocity = np.where(keeps[..., None], carry, np.where(kicks[..., None], kicked_velocity, free_velocity))
    return position, velocity, np.where(in_play, weight, 0.0), keeps | kicks


def next_carried_ball(in_reach, weight, model_position, model_velocity, position, velocity, still, touched,
                      model_before):
    """One frame of the "carried" rule. Arrays [..., 3] (float64) and [...] (`in_reach` bool,
    `weight` the model's w_b; `still` bool: the ball lay still on the frame before, as the last
    call returned it; `touched` bool: a foot touches the ball as it lies on this frame,
    `foot_touches`; `model_before`: the model's ball on the frame before, or the ball as it lies on
    a generation's first frame) -> (position, velocity, control: w_b where the model has the ball,
    moved or held still, else 0, in_reach: False from the frame physics took over, still)."""
    in_reach = np.asarray(in_reach)
    position, velocity = np.asarray(position, np.float64), np.asarray(velocity, np.float64)
    placed = np.array(model_position, np.float64)
    placed[..., 1] = np.maximum(placed[..., 1], BALL_RADIUS)     # the model's ball may dip into the pitch
    wanted = in_reach & (np.asarray(weight) > BALL_KNOWN)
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
    ball, root = torch.as_tensor(position).to(features), features[..., Slices.ROOT_POS]
    reach = ball_control_weight(ball, root)[..., None]
    out[..., Slices.BALL_WEIGHT] = reach
    out[..., Slices.BALL_REL] = (ball - root) * reach
    out[..., Slices.BALL_VEL] = torch.as_tensor(velocity).to(features)
    return out


def ball_at_feet(last_frame: torch.Tensor) -> np.ndarray:
    """[B, 3] where a new ball lies at the feet of the frames [B, 160]: NEW_BALL_AHEAD ahead of the
    pelvis along its heading, on the pitch."""
    anchor = anchor_of(last_frame.detach().cpu().double()[:, None], 0)
    yaw = anchor.yaw.numpy()
    position = anchor.origin.numpy() + NEW_BALL_AHEAD * np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], -1)
    position[..., 1] = BALL_RADIUS
    return position


def with_still_ball(frames: torch.Tensor, position, skeleton: Skeleton | None = None) -> torch.Tensor:
    """Frames [..., T, 160] shown as the data shows a ball lying still at `position` ([..., 3],
    world) through all of them: w_b, the relative ball and its zero velocity from that ball, and
    the foot-ball contacts labelled as the dataset labels them (the frames' own foot-ground
    contacts and poses)."""
    ball = torch.as_tensor(np.asarray(position, np.float64)).to(frames)[..., None, :].expand(
        frames.shape[:-1] + (3,))
    out = with_ball(frames, ball, torch.zeros_like(ball))
    joints = decode_features(frames, skeleton or Skeleton.default()).joints
    ground = (frames[..., Slices.FOOT_GROUND] > 0.5).to(frames.dtype)
    out[..., Slices.FOOT_BALL] = foot_ball_contacts(joints, ball, ground)
    return out


def touch_plan(joints: np.ndarray, ball: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the model's ball [B, F, 3], NaN made 0; [B, F] bool: its ball is at one of its feet,
    TOUCH_REACH, with w_b above BALL_KNOWN) of a whole generation: joints [B, F, 24, 3], the model's
    ball [B, F, 3] (NaN where the features hold none) and w_b [B, F]."""
    ball = np.nan_to_num(np.asarray(ball, np.float64))
    return ball, (np.asarray(weight) > BALL_KNOWN) & (foot_gap(joints, ball) <= TOUCH_REACH)


def _next_touch_starts(touching: np.ndarray) -> np.ndarray:
    """[B, F + 1]: for each item and frame f, the first frame at or after f on which a touch of
    `touching` [B, F] begins (F where none does)."""
    items, frames = touching.shape
    begins = touching & ~np.pad(touching, ((0, 0), (1, 0)))[:, :-1]
    index = np.where(begins, np.arange(frames), frames)
    out = np.full((items, frames + 1), frames)
    out[:, :frames] = np.minimum.accumulate(index[:, ::-1], axis=1)[:, ::-1]
    return out


class PlayedBalls:
    """The played ball of each item of a batch (one for the server's controller), frame by frame."""

    def __init__(self, last_frame: torch.Tensor, position: torch.Tensor | None = None,
                 skeleton: Skeleton | None = None, rule: str = DEFAULT_BALL_RULE):
        """From the last frame shown [B, 160] and the ball's world centre there [B, 3]; without
        it, the centre the features hold, and a ball beyond the control radius is put
        UNKNOWN_DISTANCE ahead on the ground. `skeleton` (default: the default one) poses the
        frames played, for the touches; `rule`: one of BALL_RULES."""
        if rule not in BALL_RULES:
            raise ValueError(f"unknown ball rule {rule!r}; rules are {BALL_RULES}")
        self.rule = rule
        last_frame = last_frame.detach().cpu().double()
        if position is None:
            ball, known, _ = decode_ball(last_frame, BALL_KNOWN)
            far = last_frame[..., Slices.ROOT_POS].clone()
            far[..., 2] += UNKNOWN_DISTANCE
            far[..., 1] = BALL_RADIUS
            position = torch.where(known[..., None], ball, far)
        self.skeleton = skeleton or Skeleton.default()
        self.position = torch.as_tensor(position).detach().cpu().double().numpy().copy()
        self.velocity = last_frame[..., Slices.BALL_VEL].numpy().copy()
        self.has_ball = np.zeros(len(self.position), bool)
        self.still = lies_still(self.position, self.velocity)
        self.joints = decode_features(last_frame[:, None], self.skeleton).joints[:, 0].numpy()
        self.model_before = self.position.copy()
        self.plan, self.frame = None, 0

    def start_generation(self, last_frame: torch.Tensor, off: torch.Tensor | None = None,
                         plan: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        """A new generation from the frame [B, 160] last shown: the model moves the ball only
        where it is within reach now and the item's skill is not played off the ball (`off` [B]
        bool, `off_ball`). `plan`: the whole generation's `touch_plan`, for kicks that roll the
        ball to the model's next touch (None: kicks take the model's velocity rows)."""
        root = last_frame[..., Slices.ROOT_POS].detach().cpu().double()
        self.has_ball = ball_in_reach(torch.from_numpy(self.position), root).numpy()
        if off is not None:
            self.has_ball &= ~off.cpu().numpy()
        self.model_before = self.position.copy()
        self.plan, self.frame = plan, 0
        self._next_start = None if plan is None else _next_touch_starts(plan[1])

    def put(self, position: np.ndarray) -> None:
        """A new ball lying still at `position` [B, 3]; the model may touch it from its next
        generation (`start_generation`)."""
        self.position = np.array(position, np.float64).reshape(self.position.shape)
        self.velocity = np.zeros_like(self.position)
        self.still = np.ones(len(self.position), bool)
        self.has_ball = np.zeros(len(self.position), bool)
        self.model_before = self.position.copy()
        self.plan, self.frame = None, 0

    def _aimed(self) -> np.ndarray | None:
        """[B, 3] the velocity that rolls the ball from where it lies to the model's ball at the
        first frame of its next touch (NEXT_TOUCH_FRAMES or more ahead), NaN where there is none
        or the roll would be too fast or the model's ball there is in the air."""
        if self.plan is None:
            return None
        ball, touching = self.plan
        aimed = np.full(self.position.shape, np.nan)
        first = min(self.frame + NEXT_TOUCH_FRAMES, touching.shape[1])
        frames_of = self._next_start[:, first]
        items = np.flatnonzero(frames_of < touching.shape[1])
        if len(items) == 0:
            return aimed
        frames = frames_of[items]
        target = ball[items, frames]
        # the ball lies at `position` on the frame before this one: frames - frame + 1 frames to go
        velocity = roll_velocity(self.position[items], target, (frames - self.frame + 1) / FPS)
        fine = (target[:, 1] <= BALL_RADIUS + ROLLED_HEIGHT) & (np.linalg.norm(velocity, axis=-1) <= MAX_ROLL_SPEED)
        aimed[items[fine]] = velocity[fine]
        return aimed

    def step(self, joints: np.ndarray, model_ball: np.ndarray, weight: np.ndarray, model_velocity: np.ndarray):
        """One frame shown: its pose joints [B, 24, 3] and the model's ball on it [B, 3] (NaN
        where the features hold none), w_b [B] and ball velocity rows [B, 3] -> the ball's
        control [B] (w_b where the model moves or may touch the ball, else 0); the played ball is
        then `position`, `velocity`."""
        joints = np.asarray(joints, np.float64)
        model_ball = np.nan_to_num(np.asarray(model_ball, np.float64))
        if self.rule == "touches":
            self.position, self.velocity, control, _ = next_touched_ball(
                self.has_ball, weight, model_ball, model_velocity, self.model_before, self.joints, joints,
                self.position, self.velocity, self._aimed())
        else:
            touched = foot_touches(joints, self.position)
            self.position, self.velocity, control, self.has_ball, self.still = next_carried_ball(
                self.has_ball, weight, model_ball, model_velocity, self.position, self.velocity, self.still,
                touched, self.model_before)
        self.joints, self.model_before = joints, model_ball
        self.frame += 1
        return control

    def play(self, frames: torch.Tensor, with_positions: bool = False):
        """The generated frames [B, K, 160] about to be shown, in order, with the played ball's
        rows; with `with_positions`, also the ball's world centre on each [B, K, 3] (float64
        numpy; the features hold none beyond the control radius)."""
        decoded = decode_features(frames.detach().cpu().double(), self.skeleton, BALL_KNOWN)
        joints = decoded.joints.numpy()
        ball, weight = decoded.ball.numpy(), decoded.ball_weight.numpy()
        velocity = frames[..., Slices.BALL_VEL].detach().cpu().double().numpy()
        positions, velocities = [], []
        for k in range(frames.shape[1]):
            self.step(joints[:, k], ball[:, k], weight[:, k], velocity[:, k])
            positions.append(self.position)
            velocities.append(self.velocity)
        positions = np.stack(positions, axis=1)
        played = with_ball(frames, positions, np.stack(velocities, axis=1))
        return (played, positions) if with_positions else played

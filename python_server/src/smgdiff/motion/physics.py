"""Free-ball physics: flight under gravity and quadratic drag, bounces, rolling on grass.

One model of a loose ball serves both the dataset generator (a shot's flight after the strike)
and the server (a ball nobody controls flies on, rolls to rest and can be reached again).
"""
import numpy as np

from .clip import BALL_RADIUS, FPS

GRAVITY = 9.81
AIR_DRAG = 0.013         # quadratic drag 0.5 * rho * Cd * A / m for a size-5 ball, 1/m
BOUNCE_NORMAL = 0.55     # vertical speed kept at a bounce
BOUNCE_TANGENT = 0.8     # horizontal speed kept at a bounce
SETTLE_SPEED = 1.0       # below this vertical speed a bounce ends in rolling, m/s
ROLLING_DECELERATION = 0.75  # m/s^2 on grass (the dataset draws 0.5 - 1.0 per clip)
SUBSTEPS = 10


def advance_free_ball(position: np.ndarray, velocity: np.ndarray, deceleration: float = ROLLING_DECELERATION,
                      frames: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The ball's centre and velocity (float64 [..., 3] each: one ball or a batch) `frames` frames
    later."""
    dt = 1.0 / (FPS * SUBSTEPS)
    p, v = np.array(position, np.float64), np.array(velocity, np.float64)
    if on_the_ground(p, v).all():
        return _rolled(p, v, deceleration, frames * SUBSTEPS, dt)
    gravity = np.array([0.0, GRAVITY, 0.0])
    for _ in range(frames * SUBSTEPS):
        flying = ((p[..., 1] > BALL_RADIUS + 1e-6) | (v[..., 1] > 1e-6))[..., None]
        # in the air: gravity and drag, then a bounce or a landing where it reaches the ground
        v_air = v - dt * (AIR_DRAG * np.linalg.norm(v, axis=-1, keepdims=True) * v + gravity)
        p_air = p + dt * v_air
        landed = p_air[..., 1] < BALL_RADIUS
        bounces = landed & (-v_air[..., 1] > SETTLE_SPEED)
        p_air[..., 1] = np.where(landed, BALL_RADIUS, p_air[..., 1])
        v_air = np.where(bounces[..., None], v_air * np.array([BOUNCE_TANGENT, -BOUNCE_NORMAL, BOUNCE_TANGENT]), v_air)
        v_air[..., 1] = np.where(landed & ~bounces, 0.0, v_air[..., 1])
        # on the ground: rolling friction
        speed = np.hypot(v[..., 0], v[..., 2])[..., None]
        v_roll = v * np.where(speed > 0, np.maximum(speed - deceleration * dt, 0.0) / np.where(speed > 0, speed, 1.0), 1.0)
        v_roll[..., 1] = 0.0
        p_roll = p + dt * v_roll
        p_roll[..., 1] = BALL_RADIUS
        p, v = np.where(flying, p_air, p_roll), np.where(flying, v_air, v_roll)
    return p, v


def on_the_ground(position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """[...] bool: balls at `position` moving at `velocity` ([..., 3]) roll or lie on the pitch
    (neither above it nor rising), so no flight or bounce is ahead of them."""
    return ~((np.asarray(position)[..., 1] > BALL_RADIUS + 1e-6) | (np.asarray(velocity)[..., 1] > 1e-6))


def rolled_path(position: np.ndarray, velocity: np.ndarray, frames: int,
                deceleration: float = ROLLING_DECELERATION) -> np.ndarray:
    """[..., frames, 3]: where balls on the ground (`on_the_ground`) at `position` with
    `velocity` ([..., 3]) lie 1 .. `frames` frames later, all frames at once (what
    `advance_free_ball` gives frame by frame)."""
    steps = (np.arange(1, frames + 1) * SUBSTEPS)[:, None]
    p = np.asarray(position, np.float64)[..., None, :]
    v = np.asarray(velocity, np.float64)[..., None, :]
    return _rolled(p, v, deceleration, steps[..., 0], 1.0 / (FPS * SUBSTEPS))[0]


def resting_point(position: np.ndarray, velocity: np.ndarray,
                  deceleration: float = ROLLING_DECELERATION) -> np.ndarray:
    """[..., 3]: where balls on the ground (`on_the_ground`) at `position` with `velocity`
    ([..., 3]) come to rest, in closed form (the end of `rolled_path`); `deceleration` > 0."""
    return _rolled(np.asarray(position, np.float64), np.asarray(velocity, np.float64), deceleration, np.inf,
                   1.0 / (FPS * SUBSTEPS))[0]


def _rolled(p: np.ndarray, v: np.ndarray, deceleration: float, substeps, dt: float):
    """What `substeps` steps (a number, np.inf for all of them, or an array broadcast against the
    balls' [...]) of rolling do to balls that are all on the ground, in closed form (the same sums
    as the step loop, without the loop: the server plays one ball a frame, and the loop's small
    numpy calls cost about 1 ms a frame): the speed falls by deceleration * dt a step down to 0,
    and each step moves the ball by dt times its speed after the step."""
    speed = np.hypot(v[..., 0], v[..., 2])
    fall = deceleration * dt
    moving = np.minimum(np.floor(speed / fall), substeps) if fall > 0 else np.full_like(speed, substeps)
    distance = dt * (moving * speed - fall * moving * (moving + 1) / 2)
    after = np.maximum(speed - substeps * fall, 0.0)
    direction = v / np.where(speed > 0, speed, 1.0)[..., None]
    direction[..., 1] = 0.0
    p = p + distance[..., None] * direction
    p[..., 1] = BALL_RADIUS
    return p, after[..., None] * direction


def roll_velocity(start: np.ndarray, end: np.ndarray, seconds, deceleration: float = ROLLING_DECELERATION) -> np.ndarray:
    """The ground velocity [..., 3] that rolls a ball from `start` to `end` ([..., 3], their
    heights ignored) in `seconds` ([...] or a number), or to rest there sooner when it could not
    keep rolling that long."""
    offset = np.array(end, np.float64) - np.asarray(start, np.float64)
    offset[..., 1] = 0.0
    distance = np.linalg.norm(offset, axis=-1)
    seconds = np.asarray(seconds, np.float64)
    slowing = 0.5 * deceleration * seconds ** 2
    speed = np.where(distance >= slowing, (distance + slowing) / np.maximum(seconds, 1e-9),
                     np.sqrt(2 * deceleration * distance))
    return np.where((distance > 1e-6)[..., None], offset / np.maximum(distance, 1e-6)[..., None] * speed[..., None], 0.0)


def free_flight(start: np.ndarray, velocity: np.ndarray, frames: int, deceleration: float = ROLLING_DECELERATION):
    """Positions [frames, 3] of a free ball over the `frames` frames after `start`."""
    positions = np.empty((frames, 3))
    p, v = start, velocity
    for frame in range(frames):
        p, v = advance_free_ball(p, v, deceleration)
        positions[frame] = p
    return positions

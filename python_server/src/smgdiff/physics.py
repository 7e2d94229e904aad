"""Free-ball physics: flight under gravity and quadratic drag, bounces, rolling on grass.

One model of a loose ball serves both the dataset generator (a shot's flight after the strike)
and the server (a ball nobody controls flies on, rolls to rest and can be reached again).
"""
import numpy as np

from .motion.clip import BALL_RADIUS, FPS

GRAVITY = 9.81
AIR_DRAG = 0.013         # quadratic drag 0.5 * rho * Cd * A / m for a size-5 ball, 1/m
BOUNCE_NORMAL = 0.55     # vertical speed kept at a bounce
BOUNCE_TANGENT = 0.8     # horizontal speed kept at a bounce
SETTLE_SPEED = 1.0       # below this vertical speed a bounce ends in rolling, m/s
ROLLING_DECELERATION = 0.75  # m/s^2 on grass (the dataset draws 0.5 - 1.0 per clip)
SUBSTEPS = 10


def advance_free_ball(position: np.ndarray, velocity: np.ndarray, deceleration: float = ROLLING_DECELERATION,
                      frames: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The ball's centre and velocity (float64 [3] each) `frames` frames later."""
    dt = 1.0 / (FPS * SUBSTEPS)
    p, v = np.asarray(position, np.float64).copy(), np.asarray(velocity, np.float64).copy()
    for _ in range(frames * SUBSTEPS):
        if p[1] > BALL_RADIUS + 1e-6 or v[1] > 1e-6:
            v = v - dt * (AIR_DRAG * np.linalg.norm(v) * v + np.array([0.0, GRAVITY, 0.0]))
            p = p + dt * v
            if p[1] < BALL_RADIUS:
                p[1] = BALL_RADIUS
                if -v[1] > SETTLE_SPEED:
                    v = np.array([v[0] * BOUNCE_TANGENT, -v[1] * BOUNCE_NORMAL, v[2] * BOUNCE_TANGENT])
                else:
                    v[1] = 0.0
        else:
            speed = np.hypot(v[0], v[2])
            if speed > 0:
                v = v * max(speed - deceleration * dt, 0.0) / speed
            v[1] = 0.0
            p = p + dt * v
            p[1] = BALL_RADIUS
    return p, v


def free_flight(start: np.ndarray, velocity: np.ndarray, frames: int, deceleration: float = ROLLING_DECELERATION):
    """Positions [frames, 3] of a free ball over the `frames` frames after `start`."""
    positions = np.empty((frames, 3))
    p, v = start, velocity
    for frame in range(frames):
        p, v = advance_free_ball(p, v, deceleration)
        positions[frame] = p
    return positions

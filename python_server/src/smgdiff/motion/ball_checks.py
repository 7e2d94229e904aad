"""Physics checks on motion with a ball: what no part of the model optimises, read on the data too.

A loose ball obeys free-ball physics (smgdiff.motion.physics: gravity, drag, bounces, rolling) and only
a touch changes that; in this dataset only feet touch it. So a velocity change that physics does
not predict needs a foot at the ball (ghost touches, touch distance), a ball in the air with no
foot near stays on a ballistic path (free-flight deviation), and a shot is one sharp contact and a
straight flight (strike figures).

Every function takes joints [N, T, 24, 3] (world joint positions), ball [N, T, 3] (world ball
centre) and known [N, T] bool (frames whose ball position is known: generated motion holds the
ball only within 2 m of the player, elsewhere `ball` may be anything); metres, seconds, Y up,
ground y = 0, 30 fps. Only frames, and frame differences, whose ball positions are all known are
used. The checks return per-item figures, float64 [N], NaN where an item has nothing to measure,
so a caller can bootstrap over items.
"""
import math

import numpy as np
import torch

from .clip import BALL_RADIUS, FPS
from .physics import advance_free_ball
from ..skeleton import FOOT_JOINTS, JOINT_INDEX
from .contact import TOE_JOINTS

# A foot joint this far from the ball's surface (m) is at the ball: it counts every touch of the
# built-in data. Feet only, since nothing else touches the ball in the data, so a ball changing
# course beside a knee or a hand is a ghost touch too (the figures: python_server/docs/evaluation.md, "Physics checks nothing optimises").
NEAR_FOOT_DISTANCE = 0.06
# m/s: a velocity change beyond physics (unexplained_velocity_change) above this is a touch: well
# above what the data's untouched ball departs from the physics by, and above a generated ball's
# jitter; a ghost touch gentler than this goes unseen (same section).
TOUCH_THRESHOLD = 1.0
# m above the radius height: the ball is in the air. Generated balls roll with about a centimetre
# of noise in their height, so this is off the ground for certain; a bounce's last small hops are
# not checked.
AIRBORNE_MARGIN = 0.02
# m: a free flight further than this from its ballistic path counts as bent (over_2cm).
FLIGHT_DEVIATION_LIMIT = 0.02
# Gauss-Newton steps of the ballistic fit. The path is affine in its start but for drag (and
# landings and bounces): on a 1 s flight at 11 m/s one step leaves 1 mm, two 10 um, three 0.1 um.
FIT_STEPS = 3
# m/s: a one-frame rise of the ball's speed above this is a strike: between the data's shots and
# its other touches (same section).
STRIKE_SPEED_RISE = 8.0
# m/s: below this horizontal speed the ball has no direction of travel to bend.
MOVING_SPEED = 0.5
# m: the control radius (smgdiff.motion.features.ball_control_weight): a ball further from the
# pelvis is not being dribbled, so the dribble lead reads only frames within it.
LEAD_RADIUS = 2.0


def _known_positions(ball: torch.Tensor, known: torch.Tensor) -> np.ndarray:
    """float64 [N, T, 3] ball, NaN where unknown: every figure computed from an unknown frame is
    NaN and fails every comparison, so no check can use it."""
    positions = ball.detach().to("cpu", torch.float64).numpy().copy()
    positions[~known.cpu().numpy()] = np.nan
    return positions


def _velocities(positions: np.ndarray) -> np.ndarray:
    """[N, T, 3] m/s into each frame, v[t] = (b[t] - b[t-1]) * FPS; NaN on frame 0."""
    velocities = np.full_like(positions, np.nan)
    velocities[:, 1:] = (positions[:, 1:] - positions[:, :-1]) * FPS
    return velocities


def _foot_gaps(joints: torch.Tensor, positions: np.ndarray) -> np.ndarray:
    """[N, T, 4] distance (m) from each foot joint (FOOT_JOINTS order) to the ball's surface;
    negative inside the ball."""
    feet = joints[..., FOOT_JOINTS, :].detach().to("cpu", torch.float64).numpy()
    return np.linalg.norm(feet - positions[:, :, None], axis=-1) - BALL_RADIUS


def _nearest_gap(joints: torch.Tensor, positions: np.ndarray) -> np.ndarray:
    """[N, T] m from the nearest foot joint to the ball's surface."""
    return _foot_gaps(joints, positions).min(axis=-1)


def _lowest_within_a_frame(values: np.ndarray) -> np.ndarray:
    """[N, T]: the smallest of values[t-1], values[t], values[t+1], NaN ignored."""
    padded = np.pad(values, ((0, 0), (1, 1)), constant_values=np.nan)
    return np.fmin(np.fmin(padded[:, :-2], padded[:, 1:-1]), padded[:, 2:])


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each stretch of consecutive True in a 1-D bool array, stop exclusive."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def _per_item(values) -> torch.Tensor:
    return torch.as_tensor(np.asarray(values, np.float64))


def near_foot(joints: torch.Tensor, ball: torch.Tensor, distance: float = NEAR_FOOT_DISTANCE) -> torch.Tensor:
    """[N, T] bool: the nearest foot joint (ankles, toes) is within `distance` m of the ball's
    surface (centre distance minus BALL_RADIUS), so a foot can be touching it. False where the
    ball is NaN. See NEAR_FOOT_DISTANCE for the default and why only feet count."""
    positions = ball.detach().to("cpu", torch.float64).numpy()
    return torch.from_numpy(_nearest_gap(joints, positions) <= distance)


def _free_paths(starts: np.ndarray, velocities: np.ndarray, frames: int) -> np.ndarray:
    """[S, frames, 3] free-ball positions from starts [S, 3] at velocities [S, 3], frame 0 the
    start itself."""
    path = [starts]
    position, velocity = starts, velocities
    for _ in range(frames - 1):
        position, velocity = advance_free_ball(position, velocity)
        path.append(position)
    return np.stack(path, axis=1)


def _fit_ballistic(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(start [S, 3], velocity [S, 3]) of the free-ball paths nearest (least squares) to
    positions [S, F, 3], F >= 2 frames."""
    frames = positions.shape[1]
    start, velocity = positions[:, 0], (positions[:, 1] - positions[:, 0]) * FPS
    # d position[k] / d (start, velocity) without drag: (1, k / FPS) for every coordinate
    solve = np.linalg.pinv(np.stack([np.ones(frames), np.arange(frames) / FPS], axis=1))
    for _ in range(FIT_STEPS):
        step = np.einsum("pf,sfc->spc", solve, positions - _free_paths(start, velocity, frames))
        start, velocity = start + step[:, 0], velocity + step[:, 1]
    return start, velocity


def _miss_after_path_through(positions: np.ndarray, lag: int) -> np.ndarray:
    """[N, T - 1 - lag] m/s, for t = lag .. T-2: how far b[t+1] lies from where free-ball physics
    takes a ball that passed b[t-lag] and b[t-lag+1], times FPS."""
    passed = np.stack([positions[:, :-lag - 1], positions[:, 1:-lag]], axis=2)
    target = positions[:, lag + 1:]
    usable = np.isfinite(passed).all(axis=(2, 3)) & np.isfinite(target).all(axis=-1)
    miss = np.full(target.shape[:2], np.nan)
    predicted = _free_paths(*_fit_ballistic(passed[usable]), lag + 2)[:, -1]
    miss[usable] = np.linalg.norm(target[usable] - predicted, axis=-1) * FPS
    return miss


def unexplained_velocity_change(ball: torch.Tensor, known: torch.Tensor) -> torch.Tensor:
    """[N, T] m/s: the velocity change at frame t that free-ball physics does not explain.

    The free-ball path (smgdiff.motion.physics.advance_free_ball, mid-range rolling deceleration) that
    passes b[t-1] and b[t] is run on to frame t+1; the figure is |b[t+1] - that| * FPS. Fitting
    the path, not taking v = (b[t] - b[t-1]) * FPS as the velocity at t, matters: that mean
    velocity lags by half a frame of gravity (0.15 m/s), enough to turn a bounce into a landing.
    A bounce between t-1 and t leaves no free path through b[t-1] and b[t] that explains b[t+1];
    so where b[t-2] is known the figure is the smaller of that miss and the miss of the path
    through b[t-2] and b[t-1] (which sees the bounce coming). A touch at t makes both miss by
    its velocity change, so the smaller one still finds it. NaN where b[t-1], b[t] or b[t+1] is
    unknown, and on the first and last frames."""
    positions = _known_positions(ball, known)
    one_frame_miss = _miss_after_path_through(positions, lag=1)
    two_frame_miss = _miss_after_path_through(positions, lag=2)
    # the two-frame path skips b[t]: it only stands in where b[t-1], b[t] and b[t+1] are known
    with_two_frames = np.where(np.isnan(one_frame_miss[:, 1:]), np.nan, np.fmin(one_frame_miss[:, 1:], two_frame_miss))
    change = np.full(positions.shape[:2], np.nan)
    change[:, 1:-1] = one_frame_miss
    change[:, 2:-1] = with_two_frames
    return torch.from_numpy(change)


def _changes_and_gaps(joints, ball, known):
    """(unexplained velocity change [N, T], the nearest foot joint's gap to the ball's surface
    over t-1, t, t+1 [N, T], NaN where the change is) as numpy."""
    change = unexplained_velocity_change(ball, known).numpy()
    gaps = _nearest_gap(joints, _known_positions(ball, known))
    gap_near_frame = np.where(np.isnan(change), np.nan, _lowest_within_a_frame(gaps))
    return change, gap_near_frame


def ghost_touches(joints: torch.Tensor, ball: torch.Tensor, known: torch.Tensor,
                  threshold: float = TOUCH_THRESHOLD,
                  distance: float = NEAR_FOOT_DISTANCE) -> tuple[torch.Tensor, torch.Tensor]:
    """(ghost_frames [N], checked_frames [N]): touches with nothing touching.

    A ghost frame is a frame t whose unexplained velocity change (`unexplained_velocity_change`,
    m/s) exceeds `threshold` while no foot joint is within `distance` m of the ball's surface on
    t-1, t or t+1 (a foot and the ball a frame apart still make a touch: the velocity change shows
    on the frame the ball leaves from). Checked frames are those where a ghost could be seen: the
    change is measurable and no foot is near. The data reads 0 (a touch there is a foot there);
    ghost_frames is NaN where nothing is checked. See TOUCH_THRESHOLD for the default."""
    change, gap = _changes_and_gaps(joints, ball, known)
    checked = gap > distance
    ghosts = (checked & (change > threshold)).sum(axis=1).astype(np.float64)
    checked_frames = checked.sum(axis=1).astype(np.float64)
    return _per_item(np.where(checked_frames > 0, ghosts, np.nan)), _per_item(checked_frames)


def touch_distance(joints: torch.Tensor, ball: torch.Tensor, known: torch.Tensor,
                   threshold: float = TOUCH_THRESHOLD) -> torch.Tensor:
    """[N] m: how close a foot is where the ball is touched, measured from the ball, not from
    contact labels. At every frame whose unexplained velocity change exceeds `threshold` m/s,
    the distance from the nearest foot joint to the ball's surface (0 or less when touching),
    the nearest over t-1, t, t+1 as for ghost touches; the mean over those frames. A few cm on
    the data; NaN where nothing changes the ball."""
    change, gap = _changes_and_gaps(joints, ball, known)
    touched = change > threshold
    totals = np.where(touched, gap, 0.0).sum(axis=1)
    counts = touched.sum(axis=1)
    return _per_item(np.where(counts > 0, totals / np.maximum(counts, 1), np.nan))


def ball_on_foot_share(joints: torch.Tensor, ball: torch.Tensor, known: torch.Tensor,
                       distance: float = NEAR_FOOT_DISTANCE) -> torch.Tensor:
    """[N] share (0..1) of the known frames on which a foot is at the ball (`near_foot`): a ball
    glued to the foot reads near 1, a dribble's touches a small share. NaN with no known frame."""
    near = _nearest_gap(joints, _known_positions(ball, known)) <= distance
    counts = known.cpu().numpy().sum(axis=1)
    return _per_item(np.where(counts > 0, near.sum(axis=1) / np.maximum(counts, 1), np.nan))


def free_flight_deviation(joints: torch.Tensor, ball: torch.Tensor, known: torch.Tensor, fit_frames: int = 3,
                          distance: float = NEAR_FOOT_DISTANCE, margin: float = AIRBORNE_MARGIN,
                          limit: float = FLIGHT_DEVIATION_LIMIT) -> dict[str, torch.Tensor]:
    """How far a ball in free flight strays from physics, metres.

    A free flight is a stretch of at least fit_frames + 2 consecutive known frames with no foot
    joint within `distance` m of the ball's surface and the ball's centre more than `margin` m
    above the radius height. The ballistic path (gravity, drag and bounces, advance_free_ball) is
    fitted to the stretch's first `fit_frames` frames (start and velocity, least squares) and run
    over the whole stretch; its deviation is the largest distance of the ball from that path.
    Returns {"max_deviation": largest over the item's stretches (NaN with none), "stretches":
    their count, "over_2cm": how many deviate more than `limit`}, each [N]. The built-in data
    reads 0.03 mm at most (its flights are this physics); a kink of the velocity by dv at frame
    k >= fit_frames of a stretch of L frames deviates by about |dv| (L - 1 - k) / FPS."""
    positions = _known_positions(ball, known)
    free = (_nearest_gap(joints, positions) > distance) & (positions[..., 1] > BALL_RADIUS + margin)
    stretches = [(item, start, stop) for item, row in enumerate(free) for start, stop in _runs(row)
                 if stop - start >= fit_frames + 2]
    worst = np.full(len(free), np.nan)
    counts, bent = np.zeros(len(free)), np.zeros(len(free))
    if stretches:
        longest = max(stop - start for _, start, stop in stretches)
        flights = np.full((len(stretches), longest, 3), np.nan)
        for row, (item, start, stop) in enumerate(stretches):
            flights[row, :stop - start] = positions[item, start:stop]
        paths = _free_paths(*_fit_ballistic(flights[:, :fit_frames]), longest)
        deviations = np.nanmax(np.linalg.norm(flights - paths, axis=-1), axis=1)
        for (item, _, _), deviation in zip(stretches, deviations):
            worst[item] = np.fmax(worst[item], deviation)
            counts[item] += 1
            bent[item] += deviation > limit
    return {"max_deviation": _per_item(worst), "stretches": _per_item(counts), "over_2cm": _per_item(bent)}


def _horizontal_angle(first: np.ndarray, second: np.ndarray) -> float:
    """Degrees between the ground-plane parts of two velocities; NaN if either is slower than
    MOVING_SPEED."""
    a, b = first[[0, 2]], second[[0, 2]]
    if min(np.linalg.norm(a), np.linalg.norm(b)) < MOVING_SPEED:
        return math.nan
    return math.degrees(abs(math.atan2(a[0] * b[1] - a[1] * b[0], a @ b)))


def _run_through(mask: np.ndarray, frame: int) -> tuple[int, int]:
    """(start, stop) of the stretch of True in mask that holds `frame`; (frame, frame) if none."""
    for start, stop in _runs(mask):
        if start <= frame < stop:
            return start, stop
    return frame, frame


def strike_figures(joints: torch.Tensor, ball: torch.Tensor, known: torch.Tensor,
                   speed_rise: float = STRIKE_SPEED_RISE,
                   distance: float = NEAR_FOOT_DISTANCE) -> dict[str, torch.Tensor]:
    """A shot's strike, per item; NaN for items without one.

    The strike is the largest one-frame rise of the ball's speed, |v[t+1]| - |v[t]| with v[t] =
    (b[t] - b[t-1]) * FPS, where it exceeds `speed_rise` m/s; the strike frame is t, the last
    frame before the ball flies (the ball is at the foot). Returns, each [N]:
    - contact_frames: the consecutive frames with a foot at the ball (`near_foot`) around the
      strike frame (0 when no foot is at the ball then). 1 - 10 on the data: 1 in 43 of its 112
      strikes, more where the kicking foot reaches the ball early or the ball rolls into the
      strike along or through the feet;
    - release_speed: m/s, |v[t+1]|;
    - flight_bend: degrees between the horizontal velocity just after the strike, v[t+1], and
      that at the last frame of the free run that follows the contact (ball known, no foot at
      it). Free physics never turns a ball sideways (drag, bounces and rolling keep its
      direction), so this is 0 for a physical flight; NaN when the ball moves slower than
      MOVING_SPEED at either end;
    - support_foot_speed: m/s, the horizontal speed (central difference) at the strike frame of
      the toe joint of the other foot than the striking one (the foot with the joint nearest the
      ball): a planted support foot reads about 0."""
    positions = _known_positions(ball, known)
    velocities = _velocities(positions)
    speeds = np.linalg.norm(velocities, axis=-1)
    rises = np.full(speeds.shape, -np.inf)
    rises[:, :-1] = np.nan_to_num(speeds[:, 1:] - speeds[:, :-1], nan=-np.inf)
    gaps = _foot_gaps(joints, positions)
    near = gaps.min(axis=-1) <= distance
    free = np.isfinite(speeds) & ~near
    toes = joints[..., TOE_JOINTS, :].detach().to("cpu", torch.float64).numpy()
    figures = {name: np.full(len(positions), np.nan)
               for name in ("contact_frames", "release_speed", "flight_bend", "support_foot_speed")}
    for item, strike in enumerate(rises.argmax(axis=1)):
        if rises[item, strike] <= speed_rise:
            continue
        contact_start, contact_stop = _run_through(near[item], strike)
        free_start, free_stop = _run_through(free[item], max(contact_stop, strike + 1))
        support = 1 - int(gaps[item, strike].argmin()) % 2      # FOOT_JOINTS alternate left, right
        support_step = toes[item, strike + 1, support] - toes[item, strike - 1, support]
        figures["contact_frames"][item] = contact_stop - contact_start
        figures["release_speed"][item] = speeds[item, strike + 1]
        if free_stop > free_start:
            last_free = velocities[item, free_stop - 1]
            figures["flight_bend"][item] = _horizontal_angle(velocities[item, strike + 1], last_free)
        figures["support_foot_speed"][item] = np.linalg.norm(support_step[[0, 2]]) * FPS / 2
    return {name: _per_item(values) for name, values in figures.items()}


def _ahead_of_pelvis(joints: torch.Tensor, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """([N, T] m the ball lies ahead of the pelvis along the body's heading, [N, T] m between
    them on the ground). The heading is the ground direction square to the hip line (from the
    right hip to the left, turned a quarter to the front), as the pelvis faces."""
    joints = joints.detach().to("cpu", torch.float64).numpy()
    across = joints[..., JOINT_INDEX["l_hip"], :] - joints[..., JOINT_INDEX["r_hip"], :]
    forward = np.stack([-across[..., 2], np.zeros_like(across[..., 0]), across[..., 0]], axis=-1)
    forward /= np.maximum(np.linalg.norm(forward, axis=-1, keepdims=True), 1e-9)
    offset = positions - joints[..., JOINT_INDEX["pelvis"], :]
    offset[..., 1] = 0.0
    return (offset * forward).sum(axis=-1), np.linalg.norm(offset, axis=-1)


def dribble_lead(joints: torch.Tensor, ball: torch.Tensor, known: torch.Tensor,
                 radius: float = LEAD_RADIUS, distance: float = NEAR_FOOT_DISTANCE) -> dict[str, torch.Tensor]:
    """How far ahead of the body a dribble keeps its ball, per item, metres (call it on dribble
    items; NaN where an item has no frame to read):
    - lead: the mean, over the known frames with the ball within `radius` of the pelvis on the
      ground, of the ball's distance ahead of the pelvis along the body's heading. The figure for
      a ball pushed ahead: between touches the ball runs on ahead of the feet (0.61 m on the data's
      validation dribbles), and a ball that wanders close to the body, or falls behind it, reads less;
    - at_touch: the same mean over those frames with a foot at the ball (`near_foot`). That is
      where the foot meets the ball, so it reads the stride more than the push (0.51 m on the data).
    The heading is the pelvis's own (square to the hip line), not the direction of travel."""
    positions = _known_positions(ball, known)
    ahead, apart = _ahead_of_pelvis(joints, positions)
    read = np.isfinite(ahead) & (apart <= radius)
    touching = read & (_nearest_gap(joints, positions) <= distance)

    def mean(where):
        counts = where.sum(axis=1)
        return _per_item(np.where(counts > 0, np.where(where, ahead, 0.0).sum(axis=1) / np.maximum(counts, 1), np.nan))
    return {"lead": mean(read), "at_touch": mean(touching)}

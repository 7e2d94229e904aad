"""The physics checks on the ball (smgdiff.motion.ball_checks): each on constructed motion with a
known answer, and on the built-in dataset, which must read (near) zero."""
import math

import numpy as np
import pytest
import torch

from smgdiff.data.soccerx import read_tree
from smgdiff.data.synth.dataset import write_dataset
from smgdiff.motion.ball_checks import (NEAR_FOOT_DISTANCE, ball_on_foot_share, dribble_lead, free_flight_deviation,
                                      ghost_touches, near_foot, strike_figures, touch_distance,
                                      unexplained_velocity_change)
from smgdiff.motion.clip import BALL_RADIUS, FPS
from smgdiff.motion.physics import ROLLING_DECELERATION, advance_free_ball
from smgdiff.skeleton import JOINT_INDEX, NUM_JOINTS

FRAMES = 30
AWAY = torch.tensor([0.0, 0.0, -100.0], dtype=torch.float64)   # where the body stands: far from any ball
TOUCH_GAP = 0.02    # m from a foot joint put at the ball to its surface


def free_ball(start, velocity, frames: int, deceleration: float = ROLLING_DECELERATION):
    """(positions [frames, 3], velocities [frames, 3]) of a free ball, frame 0 the start."""
    positions, velocities = [np.array(start, np.float64)], [np.array(velocity, np.float64)]
    for _ in range(frames - 1):
        position, velocity = advance_free_ball(positions[-1], velocities[-1], deceleration)
        positions.append(position)
        velocities.append(velocity)
    return np.stack(positions), np.stack(velocities)


def turned(velocity: np.ndarray, degrees: float) -> np.ndarray:
    """The velocity turned about the vertical by `degrees`."""
    angle = math.radians(degrees)
    x, z = velocity[0], velocity[2]
    cos, sin = math.cos(angle), math.sin(angle)
    return np.array([x * cos + z * sin, velocity[1], -x * sin + z * cos])


def body_away(items: int, frames: int) -> torch.Tensor:
    """joints [items, frames, 24, 3], all of them far from any ball."""
    return AWAY.expand(items, frames, NUM_JOINTS, 3).clone()


def at_ball(ball: np.ndarray, direction=(0.0, 0.0, -1.0)) -> torch.Tensor:
    """A joint position TOUCH_GAP off the surface of the ball centred at `ball`, on `direction`'s side."""
    direction = np.asarray(direction) / np.linalg.norm(direction)
    return torch.from_numpy(ball + (BALL_RADIUS + TOUCH_GAP) * direction)


def batch(*tracks: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """(ball [N, T, 3], known [N, T] all True) of ball tracks [T, 3]."""
    ball = torch.from_numpy(np.stack(tracks))
    return ball, torch.ones(ball.shape[:2], dtype=torch.bool)


def test_a_free_flight_reads_no_ghost_touch_and_no_deviation():
    flight, _ = free_ball([0.0, 1.0, 0.0], [1.0, 5.0, 10.0], FRAMES)
    ball, known = batch(flight)
    joints = body_away(1, FRAMES)
    ghosts, checked = ghost_touches(joints, ball, known)
    assert ghosts.tolist() == [0.0] and checked.tolist() == [FRAMES - 2]
    figures = free_flight_deviation(joints, ball, known)
    assert figures["stretches"].tolist() == [1.0] and figures["over_2cm"].tolist() == [0.0]
    assert figures["max_deviation"].item() < 1e-6


def test_a_kink_mid_flight_is_one_ghost_touch_and_deviates_as_far_as_the_bent_path_strays():
    kink, degrees = 12, 20.0
    straight, velocities = free_ball([0.0, 1.0, 0.0], [1.0, 5.0, 10.0], FRAMES)
    bent_on, _ = free_ball(straight[kink], turned(velocities[kink], degrees), FRAMES - kink)
    bent = np.concatenate([straight[:kink], bent_on])
    ball, known = batch(bent)
    joints = body_away(1, FRAMES)
    change = unexplained_velocity_change(ball, known)[0]
    assert int(change.nan_to_num(0).argmax()) == kink
    # turning a velocity by an angle changes it by 2 |v_horizontal| sin(angle / 2)
    turn = 2 * np.linalg.norm(velocities[kink][[0, 2]]) * math.sin(math.radians(degrees) / 2)
    assert float(change[kink]) == pytest.approx(turn, rel=0.02)
    assert ghost_touches(joints, ball, known)[0].tolist() == [1.0]
    # the fit frames lie before the kink, so the fitted path is the straight one
    strayed = np.linalg.norm(bent - straight, axis=-1).max()
    assert strayed > 1.0
    figures = free_flight_deviation(joints, ball, known)
    assert figures["max_deviation"].item() == pytest.approx(strayed, rel=1e-4)
    assert figures["over_2cm"].tolist() == [1.0]


KICK = 10


@pytest.mark.parametrize("foot_frame, ghosts", [(None, 1), (KICK - 1, 0), (KICK, 0), (KICK + 1, 0), (KICK + 2, 1)])
def test_a_ball_sped_up_is_a_ghost_touch_unless_a_foot_is_at_it_within_a_frame(foot_frame, ghosts):
    rolling, _ = free_ball([0.0, BALL_RADIUS, 0.0], [0.0, 0.0, 2.0], KICK + 1)
    kicked, _ = free_ball(rolling[-1], [0.0, 0.0, 5.0], FRAMES - KICK)
    ball, known = batch(np.concatenate([rolling, kicked[1:]]))
    joints = body_away(1, FRAMES)
    if foot_frame is not None:
        joints[0, foot_frame, JOINT_INDEX["r_foot"]] = at_ball(ball[0, foot_frame].numpy())
    assert ghost_touches(joints, ball, known)[0].tolist() == [ghosts]
    distance = touch_distance(joints, ball, known).item()
    if ghosts:
        assert distance > NEAR_FOOT_DISTANCE
    else:
        assert distance == pytest.approx(TOUCH_GAP)


def test_a_frame_whose_ball_is_unknown_is_never_used_whatever_it_holds():
    flight, _ = free_ball([0.0, 1.0, 0.0], [1.0, 5.0, 10.0], FRAMES)
    ball, known = batch(flight)
    unknown = 15
    ball[0, unknown] = torch.tensor([0.0, 50.0, 0.0])
    known[0, unknown] = False
    joints = body_away(1, FRAMES)
    ghosts, checked = ghost_touches(joints, ball, known)
    # frames unknown - 1 .. unknown + 1 need it for b[t-1], b[t] or b[t+1]
    assert ghosts.tolist() == [0.0] and checked.tolist() == [FRAMES - 2 - 3]
    figures = free_flight_deviation(joints, ball, known)
    assert figures["stretches"].tolist() == [2.0] and figures["max_deviation"].item() < 1e-6


def rolling_ball(deceleration: float, frames: int = 3 * FPS) -> np.ndarray:
    """Rolling off at 1.8 m/s: at 1.0 m/s^2 it comes to rest within the 3 s."""
    return free_ball([0.0, BALL_RADIUS, 0.0], [1.0, 0.0, 1.5], frames, deceleration)[0]


def bouncing_ball(sideways_speed: float) -> np.ndarray:
    """Dropped from 1 m: it bounces, rolls and rests within the 3 s."""
    return free_ball([0.0, 1.0, 0.0], [sideways_speed, 0.0, 0.0], 3 * FPS)[0]


@pytest.mark.parametrize("track", [rolling_ball(0.5), rolling_ball(1.0), bouncing_ball(0.0), bouncing_ball(2.0)],
                         ids=["rolling at 0.5 m/s^2", "rolling at 1.0 m/s^2", "dropped", "dropped moving"])
def test_rolling_at_either_end_of_the_data_s_deceleration_and_bouncing_read_no_ghost_touch(track):
    ball, known = batch(track)
    ghosts, checked = ghost_touches(body_away(1, len(track)), ball, known)
    assert ghosts.tolist() == [0.0] and checked.tolist() == [len(track) - 2]
    # a deceleration 0.25 m/s^2 off the physics' mid-range one leaves 0.25 / FPS = 0.008 m/s a frame
    assert float(unexplained_velocity_change(ball, known).nan_to_num(0).max()) < 0.01


def test_ball_on_foot_share_counts_the_known_frames_with_a_foot_at_the_ball():
    frames, on_foot, unknown = 20, range(5, 12), range(4)
    resting = np.tile([0.0, BALL_RADIUS, 0.0], (frames, 1))
    ball, known = batch(resting, resting)
    known[:, unknown] = False
    known[1] = False
    joints = body_away(2, frames)
    for frame in on_foot:
        joints[:, frame, JOINT_INDEX["l_ankle"]] = at_ball(resting[frame], direction=(1.0, 0.0, 0.0))
    assert near_foot(joints, ball)[0].nonzero().flatten().tolist() == list(on_foot)
    share = ball_on_foot_share(joints, ball, known)
    assert share[0].item() == pytest.approx(len(on_foot) / (frames - len(unknown)))
    assert math.isnan(share[1].item())


STRIKE, SUPPORT_SPEED = 10, 0.9


def shot(bend_degrees: float) -> np.ndarray:
    """A ball at rest until STRIKE, then at 20 m/s, turned by `bend_degrees` 6 frames later."""
    resting = np.tile([0.0, BALL_RADIUS, 0.0], (STRIKE, 1))
    elevation = 0.2
    flight, velocities = free_ball(resting[-1], [0.0, 20 * math.sin(elevation), 20 * math.cos(elevation)], 7)
    after_turn, _ = free_ball(flight[-1], turned(velocities[-1], bend_degrees), FRAMES - STRIKE - 6)
    return np.concatenate([resting, flight[:-1], after_turn])


def test_strike_figures_of_a_constructed_strike_and_of_a_bent_one():
    ball, known = batch(shot(0.0), shot(12.0), rolling_ball(0.75, FRAMES))
    joints = body_away(3, FRAMES)
    for frame in (STRIKE - 1, STRIKE):         # the kicking foot at the ball for 2 frames
        joints[:, frame, JOINT_INDEX["r_foot"]] = at_ball(ball[0, frame].numpy())
    support = torch.tensor([-0.5, 0.025, 0.0], dtype=torch.float64)
    for frame in range(FRAMES):                # the support toe slides sideways
        joints[:, frame, JOINT_INDEX["l_foot"]] = support + torch.tensor([SUPPORT_SPEED * frame / FPS, 0.0, 0.0])
    figures = strike_figures(joints, ball, known)
    assert figures["contact_frames"][:2].tolist() == [2.0, 2.0]
    assert figures["release_speed"][:2].tolist() == pytest.approx([20.0, 20.0], abs=0.2)
    assert figures["flight_bend"][0].item() < 1e-4
    assert figures["flight_bend"][1].item() == pytest.approx(12.0, abs=1e-3)
    assert figures["support_foot_speed"][:2].tolist() == pytest.approx([SUPPORT_SPEED] * 2)
    assert all(math.isnan(values[2].item()) for values in figures.values())


def facing(yaw: float, frames: int) -> torch.Tensor:
    """(joints [1, frames, 24, 3], forward, left): a body at the origin facing `yaw` (atan2(x, z)),
    its hips 20 cm apart (the left one on its left), its feet far off any ball."""
    joints = body_away(1, frames)
    forward = torch.tensor([math.sin(yaw), 0.0, math.cos(yaw)], dtype=torch.float64)
    left = torch.tensor([math.cos(yaw), 0.0, -math.sin(yaw)], dtype=torch.float64)
    joints[..., JOINT_INDEX["pelvis"], :] = torch.tensor([0.0, 0.9, 0.0], dtype=torch.float64)
    joints[..., JOINT_INDEX["l_hip"], :] = joints[..., 0, :] + 0.1 * left
    joints[..., JOINT_INDEX["r_hip"], :] = joints[..., 0, :] - 0.1 * left
    return joints, forward, left


@pytest.mark.parametrize("yaw", [0.0, 2.0])
def test_the_dribble_lead_reads_the_ball_ahead_along_the_pelvis_heading_within_reach(yaw):
    frames = 6
    joints, forward, left = facing(yaw, frames)
    # ahead 0.6, 0.8 and 0.4 m (beside by 0.3 m on one frame: only the part along the heading
    # counts), behind by 0.5 m, 3 m ahead (beyond the control radius: not read), unknown
    ahead = [0.6 * forward, 0.8 * forward + 0.3 * left, 0.4 * forward, -0.5 * forward, 3.0 * forward, 0.6 * forward]
    ball = torch.stack([torch.tensor([0.0, BALL_RADIUS, 0.0], dtype=torch.float64) + offset for offset in ahead])[None]
    known = torch.tensor([[True, True, True, True, True, False]])
    joints[0, 2, JOINT_INDEX["r_foot"]] = at_ball(ball[0, 2].numpy())     # a foot at the ball on frame 2
    lead = dribble_lead(joints, ball, known)
    assert lead["lead"].item() == pytest.approx((0.6 + 0.8 + 0.4 - 0.5) / 4)
    assert lead["at_touch"].item() == pytest.approx(0.4)
    none = dribble_lead(joints, ball, torch.zeros_like(known))
    assert none["lead"].isnan().all() and none["at_touch"].isnan().all()


@pytest.fixture(scope="module")
def builtin(tmp_path_factory):
    """(joints, ball, known, skills) of a tiny built-in set, its clips padded to one length with
    unknown ball frames."""
    folder = tmp_path_factory.mktemp("ball_checks") / "set"
    write_dataset(folder, clips=12, players=3, seed=1, workers=1, progress=False)
    clips = read_tree(folder, progress=False).clips
    frames = max(clip.frames for clip in clips)
    joints = torch.zeros(len(clips), frames, NUM_JOINTS, 3, dtype=torch.float64)
    ball = torch.zeros(len(clips), frames, 3, dtype=torch.float64)
    known = torch.zeros(len(clips), frames, dtype=torch.bool)
    for item, clip in enumerate(clips):
        joints[item, :clip.frames] = clip.joint_positions().double()
        ball[item, :clip.frames] = clip.ball_position.double()
        known[item, :clip.frames] = True
    return joints, ball, known, [clip.skill for clip in clips]


def test_the_built_in_data_reads_no_ghost_touch_straight_flights_and_close_touches(builtin):
    joints, ball, known, skills = builtin
    ghosts, checked = ghost_touches(joints, ball, known)
    assert ghosts.nansum().item() == 0 and checked.sum().item() > 1000
    flights = free_flight_deviation(joints, ball, known)
    assert flights["stretches"].sum().item() >= 2       # the set has two shots
    assert flights["over_2cm"].sum().item() == 0 and flights["max_deviation"].nan_to_num(0).max().item() < 0.01
    distance = touch_distance(joints, ball, known)
    on_the_ball = torch.tensor([skill in ("dribble", "trick", "shoot") for skill in skills])
    assert not distance[on_the_ball].isnan().any()
    assert distance.nan_to_num(0).max().item() < 0.03     # the generator puts the foot 2.5 cm off the ball
    share = dict(zip(skills, ball_on_foot_share(joints, ball, known).tolist()))
    assert share["move"] == 0 and share["dribble"] > 0.05 and share["trick"] > 0.05


def test_the_built_in_shots_strike_hard_fly_straight_off_a_planted_foot(builtin):
    joints, ball, known, skills = builtin
    figures = strike_figures(joints, ball, known)
    shots = torch.tensor([skill == "shoot" for skill in skills])
    struck = ~figures["release_speed"].isnan()
    assert shots.any() and (struck[shots]).all()
    assert (figures["release_speed"][shots] > 15).all()
    assert (figures["flight_bend"][shots] < 0.01).all()
    assert (figures["support_foot_speed"][shots] < 0.01).all()
    assert (figures["contact_frames"][shots] >= 1).all()
    for skill in ("dribble", "stand", "move"):
        assert not struck[torch.tensor([s == skill for s in skills])].any(), skill


def test_the_built_in_dribbles_keep_the_ball_ahead_of_the_body(builtin):
    joints, ball, known, skills = builtin
    lead = dribble_lead(joints, ball, known)
    dribbles = [i for i, skill in enumerate(skills) if skill == "dribble"]
    assert dribbles
    for item in dribbles:     # 0.61 m on the built-in set's validation players, 0.51 m at a touch
        assert 0.3 < lead["lead"][item].item() < 0.9 and 0.3 < lead["at_touch"][item].item() < 0.8
    assert np.mean([lead["lead"][i].item() - lead["at_touch"][i].item() for i in dribbles]) > 0, \
        "between touches the ball runs on ahead of where the foot meets it"

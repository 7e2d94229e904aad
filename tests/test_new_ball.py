"""A new ball at the player's feet (issue 25, "The ball in the game loop"): `control.new_ball`,
the feel's automatic `ball_return`, what the model's past sees, and scripted sessions on real
sockets against the shipped model (shoot, new ball, dribble, shoot again)."""
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from smgdiff.control.controller import Control, Engine
from smgdiff.control.feel import ControlFeel
from smgdiff.errors import UserError
from smgdiff.motion.clip import BALL_RADIUS, FPS
from smgdiff.motion.features import decode_features
from smgdiff.motion.layout import Slices
from smgdiff.motion.physics import ROLLING_DECELERATION, advance_free_ball, on_the_ground, resting_point
from smgdiff.motion.played_ball import NEW_BALL_AHEAD, OUT_OF_PLAY_DISTANCE, PITCH_LENGTH, lies_still, out_of_play
from smgdiff.rotations import heading_of, rotation_6d_to_matrix
from smgdiff.server.protocol import encode
from smgdiff.skeleton import Skeleton

STAND = Control((0.0, 0.0), 0.0, "stand")
STRIKE = 12.0     # m/s: a shot's ball leaves faster than this (the data's strikes: 15-30 m/s)


@pytest.fixture(scope="module")
def engine(tiny_model_dir):
    torch.set_num_threads(1)
    return Engine.load(tiny_model_dir)


def feet_point(frame: torch.Tensor) -> np.ndarray:
    """Where a new ball must lie for the frame [160]: NEW_BALL_AHEAD along the pelvis's heading."""
    heading = float(heading_of(rotation_6d_to_matrix(frame[Slices.ROTATIONS][:6])))
    root = frame[Slices.ROOT_POS].double().numpy()
    return np.array([root[0] + NEW_BALL_AHEAD * math.sin(heading), BALL_RADIUS,
                     root[2] + NEW_BALL_AHEAD * math.cos(heading)])


# -- the controller (tiny random model) -----------------------------------------------------------

def test_a_new_ball_lies_still_at_the_feet_and_the_models_past_shows_it(engine):
    controller = engine.new_controller(seed=2)
    for _ in range(20):
        controller.step(Control((1.0, 0.0), 0.8, "move"))
    controller.ball_position = np.array([40.0, BALL_RADIUS, 3.0])     # the old ball, far off and rolling
    controller.ball_velocity = np.array([4.0, 0.0, 0.0])
    history = controller.history.clone()
    last = history[-1]
    controller.new_ball()
    expected = feet_point(last)
    assert np.allclose(controller.ball_position, expected) and not controller.ball_velocity.any()
    # every one of the ten past frames shows that ball lying still, as the data encodes one
    past = decode_features(controller.history, Skeleton.default())
    distance = np.linalg.norm((expected - past.root.double().numpy())[:, [0, 2]], axis=-1)
    assert np.allclose(past.ball_weight.numpy(), np.clip(1.0 - distance / 2.0, 0.0, 1.0), atol=1e-5)
    known = past.ball_known.numpy()
    assert known[-1] and np.allclose(past.ball.double().numpy()[known], expected, atol=1e-4)
    assert not controller.history[:, Slices.BALL_VEL].any()
    for rows in (Slices.ROOT_POS, Slices.ROTATIONS, Slices.FOOT_GROUND):
        assert torch.equal(controller.history[:, rows], history[:, rows]), "only the ball rows change"
    chunk = controller.step(STAND, 3)
    assert chunk.seams == [0] and chunk.new_balls == [0], "a new generation plays with it at once"
    assert controller.generation.trajectory["frame"] == chunk.start_frame


def test_without_a_new_ball_no_frame_reports_one_and_the_frames_are_unchanged(engine):
    plain = engine.new_controller(seed=4).step(Control((0.0, 1.0), 0.6, "dribble"), 20)
    again = engine.new_controller(seed=4).step(Control((0.0, 1.0), 0.6, "dribble"), 20)
    assert plain.new_balls == [] and np.array_equal(plain.joints, again.joints)


def resting_far(controller, velocity=(0.0, 0.0, 0.0)):
    controller.ball_position = np.array([0.0, BALL_RADIUS, 30.0])     # far ahead: out of reach
    controller.ball_velocity = np.array(velocity, np.float64)


def new_ball_frames(controller, frames: int) -> list[int]:
    found = []
    for _ in range(frames):
        chunk = controller.step(STAND)
        found += [chunk.start_frame + index for index in chunk.new_balls]
    return found


def test_the_automatic_return_waits_its_delay_after_the_ball_comes_to_rest_out_of_reach(engine):
    feel = ControlFeel(ball_return="auto", ball_return_delay=0.5)
    lying = engine.new_controller(seed=1, feel=feel)
    lying.step(STAND, 2)
    resting_far(lying)
    # the ball lies still out of reach from frame 2 on: after 15 frames of it, the 18th frame shows a new one
    assert new_ball_frames(lying, 30) == [2 + round(0.5 * FPS)]
    assert np.linalg.norm((lying.ball_position - lying.history[-1, Slices.ROOT_POS].numpy())[[0, 2]]) < 2.0

    # a ball out of reach rolling on to rest nearer than OUT_OF_PLAY_DISTANCE is not given up while
    # it rolls: physics alone says when it comes to rest; not a frame before that and the delay
    rolling = engine.new_controller(seed=1, feel=feel)
    rolling.step(STAND, 2)
    rolling.ball_position = np.array([0.0, BALL_RADIUS, 10.0])
    rolling.ball_velocity = np.array([0.0, 0.0, 3.0])      # comes to rest 6 m on, 16 m ahead
    position, velocity, rolled = rolling.ball_position.copy(), rolling.ball_velocity.copy(), 0
    while not lies_still(position, velocity):
        position, velocity = advance_free_ball(position, velocity)
        rolled += 1
    assert rolled > 30
    assert new_ball_frames(rolling, rolled + 20) == [2 + rolled - 1 + round(0.5 * FPS)]


def test_a_ball_rolling_on_to_rest_far_off_is_out_of_play_at_once_and_the_delay_counts_frames(engine):
    feel = ControlFeel(ball_return="auto", ball_return_delay=0.5)
    found = []
    for frames_per_control in (1, 7):   # the frames played, however they are asked for, count the delay
        rolling = engine.new_controller(seed=1, feel=feel)
        rolling.step(STAND, 2)
        rolling.ball_position = np.array([0.0, BALL_RADIUS, 40.0])
        rolling.ball_velocity = np.array([0.0, 0.0, 3.0])   # rolling on, to rest 46 m ahead: gone
        frames = []
        while rolling.frame < 40:
            chunk = rolling.step(STAND, frames_per_control)
            frames += [chunk.start_frame + index for index in chunk.new_balls]
        found.append(frames)
    assert found[0] == found[1] == [2 + round(0.5 * FPS)], "the delay starts on the first frame it is gone"


def test_a_dribble_touch_that_rolls_the_ball_3_m_ahead_brings_no_new_ball(engine):
    controller = engine.new_controller(seed=1, feel=ControlFeel(ball_return="auto", ball_return_delay=0.2))
    controller.step(STAND, 2)
    root = controller.history[-1, Slices.ROOT_POS].double().numpy()
    # the ball at the feet (NEW_BALL_AHEAD ahead), touched to come to rest 3 m ahead of the pelvis
    controller.ball_position = root * [1, 0, 1] + [0.0, BALL_RADIUS, NEW_BALL_AHEAD]
    speed = math.sqrt(2 * ROLLING_DECELERATION * (3.0 - NEW_BALL_AHEAD))
    controller.ball_velocity = np.array([0.0, 0.0, speed])
    rest = resting_point(controller.ball_position, controller.ball_velocity)
    assert np.linalg.norm((rest - root)[[0, 2]]) == pytest.approx(3.0, abs=0.01)
    position, velocity, rolled = controller.ball_position.copy(), controller.ball_velocity.copy(), 0
    while not lies_still(position, velocity):
        position, velocity = advance_free_ball(position, velocity)
        rolled += 1
    assert rolled > 30
    # not given up while it rolls (at rest 3 m off, out of reach, it would be: the test above)
    assert new_ball_frames(controller, rolled) == [], "a ball the player has just touched ahead is not gone"


def test_out_of_play_reads_where_the_ball_comes_to_rest():
    root = np.zeros(3)
    ahead = lambda metres, speed=0.0, height=BALL_RADIUS: (np.array([0.0, height, metres]),   # noqa: E731
                                                           np.array([0.0, 0.0, speed]))
    def gone(metres, speed=0.0, height=BALL_RADIUS):
        return bool(out_of_play(*ahead(metres, speed, height), root))
    # the furthest the data's dribbles head (29.5 m on the validation players): in play, while it rolls
    speed = math.sqrt(2 * ROLLING_DECELERATION * 29.0)
    position, velocity = ahead(0.5, speed)
    while not lies_still(position, velocity):
        assert not out_of_play(position, velocity, root)
        position, velocity = advance_free_ball(position, velocity)
    assert not gone(1.5) and gone(2.5), "a ball at rest: out of reach is out of play"
    assert gone(0.5, math.sqrt(2 * ROLLING_DECELERATION * (OUT_OF_PLAY_DISTANCE + 0.1)))
    assert not gone(0.5, math.sqrt(2 * ROLLING_DECELERATION * (OUT_OF_PLAY_DISTANCE - 0.6)))
    # a ball in the air is read once it lies on the pitch, unless it is a pitch's length off
    assert not gone(5.0, 20.0, height=1.0) and gone(PITCH_LENGTH + 1.0, 0.0, height=3.0)
    assert gone(1000.0, 0.0)


def test_the_resting_point_is_where_the_rolling_ball_stops():
    position, velocity = np.array([[1.0, BALL_RADIUS, 2.0], [0.0, BALL_RADIUS, 0.0]]), np.array(
        [[3.0, 0.0, -4.0], [0.0, 0.0, 0.0]])
    rest = resting_point(position, velocity)
    for _ in range(10 * FPS):
        position, velocity = advance_free_ball(position, velocity)
    assert not velocity.any() and np.allclose(rest, position, atol=1e-9)
    assert np.linalg.norm(rest[0] - [1.0, BALL_RADIUS, 2.0]) == pytest.approx(25.0 / (2 * ROLLING_DECELERATION), abs=0.01)


def test_no_automatic_return_when_off_or_with_the_ball_in_reach(engine):
    off = engine.new_controller(seed=1)          # the default: off
    assert off.feel.ball_return == "off"
    off.step(STAND, 2)
    resting_far(off)
    assert new_ball_frames(off, 40) == []
    near = engine.new_controller(seed=1, feel=ControlFeel(ball_return="auto", ball_return_delay=0.2))
    near.step(STAND, 2)
    for _ in range(30):   # the random model's player wanders: the ball is kept lying 1.5 m to its left
        root = near.history[-1, Slices.ROOT_POS].double().numpy()
        near.ball_position = np.array([root[0] + 1.5, BALL_RADIUS, root[2]])
        near.ball_velocity = np.zeros(3)
        assert near.step(STAND).new_balls == [], "a ball at rest within reach is the player's to fetch"


def test_the_feel_refuses_a_bad_ball_return():
    with pytest.raises(UserError, match="ball_return must be one of"):
        ControlFeel(ball_return="sometimes")
    with pytest.raises(UserError, match="ball_return_delay"):
        ControlFeel(ball_return_delay=-1.0)


def test_the_ball_reach_tool_finds_the_out_of_play_distance_between_dribbles_and_shots(tiny_data, tmp_path):
    """python_server/tools/ball_reach.py, which the distance is chosen by, on a tiny built-in set
    (its train players: a dribble and a shot-free stand) and the generator's shots."""
    tool = Path(__file__).resolve().parents[1] / "python_server" / "tools" / "ball_reach.py"
    done = subprocess.run([sys.executable, str(tool), "--data", str(tiny_data), "--split", "train"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    dribble = next(line for line in done.stdout.splitlines() if line.strip().startswith("dribble"))
    furthest = float(dribble.split("/")[2].split()[0])
    nearest_shot = float(re.search(r"at rest ([0-9.]+)-", done.stdout.splitlines()[-1])[1])
    assert 0.5 < furthest < OUT_OF_PLAY_DISTANCE < nearest_shot, done.stdout
    missing = subprocess.run([sys.executable, str(tool), "--data", str(tmp_path)], capture_output=True, text=True)
    assert missing.returncode == 2 and "manifest.json is missing" in missing.stderr


# -- real sockets, the shipped model ---------------------------------------------------------------

def diagonal(degrees):
    return (math.sin(math.radians(degrees)), math.cos(math.radians(degrees)))


# (frames, direction, intensity, skill): dribble, shoot, stand, dribble, shoot, stand. Seed 0 on the
# shipped model strikes the first shot (tests/recordings/shoot-new-ball-shoot.jsonl is the same script).
SCRIPT = [(60, (0.0, 1.0), 0.6, "dribble"), (45, (0.0, 1.0), 0.8, "shoot"), (30, diagonal(30), 0.0, "stand"),
          (60, diagonal(30), 0.6, "dribble"), (45, diagonal(30), 0.8, "shoot"), (30, diagonal(30), 0.0, "stand")]
SECOND_DRIBBLE = 3


def held(client, frames, direction, intensity, skill, new_ball=False):
    """The replies to holding an input for `frames` frames, in controls of at most 30 frames; the
    first asks for a new ball with `new_ball`."""
    replies = []
    while frames:
        replies.append(client.control(direction, intensity, skill, frames=min(frames, 30), new_ball=new_ball))
        frames, new_ball = frames - replies[-1].count, False
    return replies


def gathered(replies):
    """(ball [T, 3], root [T, 3], skills, the frames that show a new ball) of `replies`."""
    return (np.concatenate([reply.ball for reply in replies]), np.concatenate([reply.root for reply in replies]),
            [reply.skill for reply in replies for _ in range(reply.count)],
            [reply.start_frame + index for reply in replies for index in reply.new_balls or ()])


def play_script(client, new_ball_at: int | None = None):
    """Plays SCRIPT, a new ball with the first control of hold `new_ball_at` -> `gathered`."""
    return gathered([reply for hold, step in enumerate(SCRIPT)
                     for reply in held(client, *step, new_ball=hold == new_ball_at)])


def shots(ball, skills, new):
    """The fastest the ball leaves frame to frame during each shoot hold and the second after it,
    leaving out the frame a new ball appears on (a new ball, not a kick)."""
    speed = np.r_[0.0, np.linalg.norm(np.diff(ball, axis=0), axis=1) * FPS]
    speed[new] = 0.0
    shooting = np.array([skill == "shoot" for skill in skills])
    starts = [i for i in range(len(skills)) if shooting[i] and (i == 0 or not shooting[i - 1])]
    return [float(speed[start:start + 45 + FPS].max()) for start in starts]


# A seed whose first shot strikes: the shipped pair strikes from this script's dribble in 5 of
# seeds 0-11 (issue 25's "shots that strike" is not met yet); the test is about the new ball.
STRIKING_SEED = 11


def test_shoot_new_ball_dribble_shoot_again_strikes_twice(demo_server):
    with demo_server.session("tcp", seed=STRIKING_SEED) as client:
        before_ball, _, skills, before_new = play_script(client)
        client.bye()
    with demo_server.session("tcp", seed=STRIKING_SEED) as client:
        ball, root, skills, new = play_script(client, new_ball_at=SECOND_DRIBBLE)
        client.bye()
    first_new = sum(frames for frames, *_ in SCRIPT[:SECOND_DRIBBLE])
    assert before_new == [] and new == [first_new]
    before, after = shots(before_ball, skills, before_new), shots(ball, skills, new)
    # without a new ball the first shot strikes and the second finds no ball at the feet
    assert before[0] > STRIKE and before[1] < STRIKE, before
    assert after[0] == pytest.approx(before[0]) and after[1] > STRIKE, after
    # the new ball lies where the feet are, as far ahead of the pelvis as a dribbler's ball
    assert np.linalg.norm((ball[first_new] - root[first_new - 1])[[0, 2]]) == pytest.approx(NEW_BALL_AHEAD, abs=0.05)
    assert np.array_equal(ball[:first_new], before_ball[:first_new]), "the frames before the new ball are unchanged"


def frames_to_land(speed: float, elevation: float) -> int:
    """Frames from a strike at `speed` m/s, `elevation` rad up, until free-ball physics has the ball
    lying on the pitch (on the ground and not rising)."""
    position = np.array([0.0, BALL_RADIUS, 0.0])
    velocity = speed * np.array([0.0, math.sin(elevation), math.cos(elevation)])
    frames = 0
    while frames == 0 or not on_the_ground(position, velocity):
        position, velocity = advance_free_ball(position, velocity)
        frames += 1
    return frames


def test_the_automatic_return_comes_soon_after_a_shot_once_its_ball_lands_far_off(demo_server):
    delay = 0.5
    with demo_server.session("ws", seed=STRIKING_SEED, feel={"ball_return": "auto", "ball_return_delay": delay}) as client:
        replies = [reply for step in SCRIPT[:2] for reply in held(client, *step)]
        assert gathered(replies)[3] == [], "no new ball while the player dribbles and shoots"
        for _ in range(20):          # standing until the new ball is there
            replies += held(client, 30, (0.0, 0.0), 0.0, "stand")
            if replies[-1].new_balls:
                break
        client.bye()
    ball, root, skills, new = gathered(replies)
    assert len(new) == 1, "a new ball came back by itself"
    assert max(shots(ball, skills, new)) > STRIKE, "the shot struck"
    speed = np.r_[0.0, np.linalg.norm(np.diff(ball, axis=0), axis=1) * FPS]
    strike = int(np.argmax(np.diff(speed[:new[0]])))      # the frame before the ball flies off
    waited = round(delay * FPS)
    # within the delay and the time the slowest shot of the data's range (30 m/s, 0.42 rad up) takes
    # to come down to the pitch, where the rule before waited for the ball to stop (over 10 s)
    assert new[0] - strike <= waited + frames_to_land(30.0, 0.42), (strike, new)
    # the delay began on the frame the shot's ball came down to the pitch for good, far off and
    # still rolling fast (its resting point far beyond OUT_OF_PLAY_DISTANCE), and counted frames
    on_pitch = ball[:, 1] <= BALL_RADIUS + 1e-4
    landed = int(np.flatnonzero(~on_pitch[:new[0]]).max()) + 1
    assert landed > strike and new[0] == landed + waited, (strike, landed, new)
    assert (np.linalg.norm((ball - root)[landed:new[0], [0, 2]], axis=1) > 2.0).all()
    assert (speed[landed + 1:new[0]] > 0.5).all(), "not at rest: the rule before would still wait"
    assert np.linalg.norm((ball[new[0]] - root[new[0] - 1])[[0, 2]]) == pytest.approx(NEW_BALL_AHEAD, abs=0.05)


@pytest.mark.parametrize("value", [1, "yes", None, [True]])
def test_a_bad_new_ball_value_is_a_clear_bad_message_and_the_session_goes_on(demo_server, value):
    with demo_server.session("tcp", seed=3) as client:
        client.transport.send(encode({"type": "control", "seq": 7, "time": 0.0, "direction": [0.0, 1.0],
                                      "intensity": 0.5, "skill": "dribble", "frames": 1, "new_ball": value}))
        reply = client.receive()
        assert (reply.TYPE, reply.code, reply.seq, reply.fatal) == \
            ("error", "bad_message", 7, False)
        assert reply.message.startswith("control.new_ball must be a bool, got "), reply.message
        reply = client.control((0.0, 1.0), 0.5, "dribble")
        assert reply.start_frame == 0 and not reply.new_balls, "refused, with no ball and no frame played"
        client.bye()

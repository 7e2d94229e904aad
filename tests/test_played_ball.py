"""The ball as played (smgdiff.motion.played_ball): the rule the server's controller and the
offline rollouts share."""
import numpy as np
import pytest
import torch

from smgdiff.eval.harness import segment_conditions
from smgdiff.motion.clip import BALL_RADIUS
from smgdiff.motion.features import decode_ball, decode_features, encode_clip
from smgdiff.motion.layout import Slices
from smgdiff.motion.features import ContactParams
from smgdiff.motion.played_ball import (BALL_RULES, HANDOVER_DISTANCE, KICK_CHANGE, MAX_RELEASE_SPEED, REST_SPEED,
                                       TOUCH_REACH,
                                       PlayedBalls, foot_gap, foot_touches, next_carried_ball, next_touched_ball,
                                       with_ball)
from smgdiff.skeleton import JOINT_INDEX
from smgdiff.motion.physics import advance_free_ball, free_flight


def pose_with_foot_at(balls, gap=0.02):
    """[B, 24, 3] joints far from everything but a right foot joint `gap` m behind the surface
    (towards -z) of each ball [B, 3]; None for a ball gives no foot near it."""
    joints = np.full((len(balls), 24, 3), 50.0)
    for item, ball in enumerate(balls):
        if ball is not None:
            joints[item, JOINT_INDEX["r_foot"]] = np.asarray(ball) - [0.0, 0.0, BALL_RADIUS + gap]
    return joints


def test_touches_the_model_moves_the_ball_only_where_a_foot_is_at_it():
    """A ball lying on the pitch; the model moves its ball 5 cm with velocity rows of 1.5 m/s.
    Where a foot keeps the ball (at it on the frame before and where the touch puts it) and the
    model's ball was with the played one, the ball goes to the model's ball (1). Where a foot is
    at the ball but the model's ball has wandered (2), or a foot reaches the ball only on this
    frame and goes on with it (4), the foot kicks it with the rows, unless they differ from the
    ball's own velocity by less than KICK_CHANGE (5). With no foot (0), or in a generation not
    given the ball (3), it lies still."""
    lying = np.array([[0.0, BALL_RADIUS, 1.0]] * 6)
    moved = lying + [0.0, 0.0, 0.05]
    rows = np.array([[0.0, 0.0, 1.5]] * 5 + [[0.0, 0.0, KICK_CHANGE - 0.1]])
    before = pose_with_foot_at([None, lying[1], lying[2], lying[3], None, lying[5]])
    now = pose_with_foot_at([None, moved[1], None, None, moved[4], None])
    wandered = lying + [0.0, 0.0, HANDOVER_DISTANCE + 0.1]
    model_before = np.where([[0], [0], [1], [0], [0], [1]], wandered, lying)
    has_ball = np.array([True, True, True, False, True, True])
    position, velocity, control, touched = next_touched_ball(has_ball, np.full(6, 0.6), moved, rows, model_before,
                                                             before, now, lying, np.zeros((6, 3)))
    assert touched.tolist() == [False, True, True, False, True, False]
    assert np.allclose(position[1], moved[1]) and np.allclose(velocity[1], [0.0, 0.0, 1.5])
    kicked, kicked_velocity = advance_free_ball(lying[[2, 4]], rows[[2, 4]])
    assert np.allclose(position[[2, 4]], kicked) and np.allclose(velocity[[2, 4]], kicked_velocity)
    assert np.allclose(position[[0, 3, 5]], lying[[0, 3, 5]]) and np.allclose(velocity[[0, 3, 5]], 0.0)
    assert control.tolist() == [0.6, 0.6, 0.6, 0.0, 0.6, 0.6]     # the model may touch it where it was given it


def test_touches_a_strike_leaves_with_the_models_velocity_rows_from_the_foot():
    """The model's ball leaves the foot (its positions lag: 3 m/s) while its velocity rows say
    25 m/s: the ball leaves the foot with the rows' velocity (capped at MAX_RELEASE_SPEED), from
    where it lay, and flies on by physics."""
    lying = np.array([[0.0, BALL_RADIUS, 1.0]] * 2)
    away = lying + [0.0, 0.0, 0.1]                         # out of the foot's reach on this frame
    rows = np.array([[0.0, 2.0, 25.0], [0.0, 0.0, 90.0]])
    foot = pose_with_foot_at(lying)
    assert (foot_gap(foot, away) > TOUCH_REACH).all()
    position, velocity, _, touched = next_touched_ball(np.ones(2, bool), np.full(2, 0.5), away, rows, lying, foot,
                                                       foot, lying, np.zeros((2, 3)))
    assert touched.all()
    flown, flown_velocity = advance_free_ball(lying[0], rows[0])
    assert np.allclose(position[0], flown) and np.allclose(velocity[0], flown_velocity)
    assert np.linalg.norm(velocity[1]) == pytest.approx(MAX_RELEASE_SPEED, rel=0.01)


def test_touches_a_kick_rolls_the_ball_to_the_models_next_touch():
    """The model's ball leaves a foot at frame 0 and its next touch begins at frame 12, 1.2 m
    ahead, while its rows say 1 m/s (its positions wander from the played ball): the kick rolls
    the played ball so that it lies at the model's ball on that frame, by physics alone from the
    kick on. Without a plan, or with the next touch closer than NEXT_TOUCH_FRAMES, the kick
    takes the rows."""
    start = torch.zeros(1, 160)
    lying = np.array([[0.0, BALL_RADIUS, 1.0]])
    frames = 20
    model = np.repeat(lying[:, None], frames, axis=1) + np.linspace(0, 0.4, frames)[None, :, None] * [1.0, 0.0, 0.0]
    model[:, 12:] = lying[:, None] + [0.0, 0.0, 1.2]
    touching = np.zeros((1, frames), bool)
    touching[:, 12:14] = True
    rows = np.array([[0.0, 0.0, 1.0]])
    results = {}
    for name, plan in (("aimed", (model, touching)), ("rows", None), ("too close", (model, np.roll(touching, -10, axis=1)))):
        balls = PlayedBalls(start, torch.from_numpy(lying))
        balls.start_generation(start, plan=plan)
        balls.has_ball[:] = True
        balls.joints = pose_with_foot_at(lying)            # the foot at the ball on the frame before
        path = []
        for frame in range(13):
            joints = pose_with_foot_at([None]) if frame else pose_with_foot_at([model[0, 0] + [0.0, 0.0, 0.3]])
            balls.step(joints, model[:, frame], np.array([0.6]), rows)
            path.append(balls.position[0].copy())
        results[name] = np.array(path)
    assert np.allclose(results["aimed"][12], model[0, 12], atol=0.01)
    assert np.allclose(results["aimed"][1:], free_flight(results["aimed"][0], (results["aimed"][1] - results["aimed"][0]) * 30, 12), atol=0.02)
    expected = free_flight(lying[0], rows[0], 13)
    for name in ("rows", "too close"):
        assert np.allclose(results[name], expected, atol=1e-9)


def test_touches_a_ball_in_flight_is_never_changed_by_the_model():
    """A shot in flight, 20 frames; the model's ball rows place it 3 cm off the played ball with
    other velocities and a high w_b, and no foot is near: the ball follows free-ball physics
    exactly. A foot 60 cm to the side of the model's ball on the last frames: still nothing."""
    start = torch.zeros(1, 160)
    balls = PlayedBalls(start, torch.tensor([[0.0, 1.0, 2.0]]))
    balls.velocity = np.array([[0.5, 3.0, 18.0]])
    balls.start_generation(start)
    balls.has_ball[:] = True
    expected = free_flight(balls.position[0], balls.velocity[0], 20)
    for frame in range(20):
        model = balls.position + [0.0, 0.03, 0.0]
        joints = pose_with_foot_at([None]) if frame < 15 else pose_with_foot_at(model + [0.6, 0.0, 0.0])
        balls.step(joints, model, np.array([0.9]), np.array([[4.0, -2.0, 1.0]]))
        assert np.allclose(balls.position[0], expected[frame], atol=1e-9)


def test_touches_a_generation_that_moves_the_ball_with_no_foot_near_is_corrected(tiny_clips):
    """A dribble clip's own frames with the model's ball sent off at 6 m/s sideways from frame 20
    with no foot near it: the evaluation reads ghost touches on those rows, none on the played
    ball, which rolls on as physics has it."""
    from smgdiff.motion.ball_checks import ghost_touches
    clip = next(c for c in tiny_clips.values() if c.skill == "dribble")
    x = encode_clip(clip)[None, :60]
    decoded = decode_features(x[0], clip.skeleton)
    ghost = decoded.ball.clone()
    ghost[20:] += torch.arange(40)[:, None] * torch.tensor([0.2, 0.0, 0.0])
    ghost_rows = x.clone()
    ghost_rows[0] = with_ball(x[0], ghost, torch.zeros(60, 3))
    before = ghost_touches(decoded.joints[None, 10:].double(), ghost[None, 10:].double(), torch.ones(1, 50, dtype=torch.bool))[0]
    assert float(before[0]) > 0
    balls = PlayedBalls(x[:, 9], clip.ball_position[9][None].float(), clip.skeleton)
    played, last = [], ghost_rows[:, 9]
    for first in range(10, 60, 15):
        balls.start_generation(last)
        shown, positions = balls.play(ghost_rows[:, first:first + 15], with_positions=True)
        played.append(torch.from_numpy(positions))
        last = shown[:, -1]
    path = torch.cat([clip.ball_position[9][None, None].double(), torch.cat(played, dim=1)], dim=1)
    after = ghost_touches(decoded.joints[None, 9:].double(), path, torch.ones(1, 51, dtype=torch.bool))[0]
    assert float(after[0]) == 0
    assert float((path[0, -1] - ghost[-1]).norm()) > 1.0


def test_carried_the_model_moves_the_ball_while_it_has_it_and_physics_from_the_frame_it_lets_go():
    position, velocity = np.array([[0.0, BALL_RADIUS, 0.5]] * 2), np.array([[0.0, 0.0, 3.0]] * 2)
    model_position, model_velocity = np.array([[0.1, 0.05, 0.6]] * 2), np.array([[0.0, 0.0, 2.0]] * 2)
    in_reach = np.array([True, False])            # the second generation began without the ball
    rolling = np.zeros(2, bool)
    p, v, control, still, _ = next_carried_ball(in_reach, np.array([0.7, 0.7]), model_position, model_velocity,
                                                position, velocity, rolling, rolling, position)
    assert np.allclose(p[0], [0.1, BALL_RADIUS, 0.6]) and np.allclose(v[0], [0.0, 0.0, 2.0])   # never below the pitch
    free_p, free_v = advance_free_ball(position[1], velocity[1])
    assert np.allclose(p[1], free_p) and np.allclose(v[1], free_v)
    assert control.tolist() == [0.7, 0.0] and still.tolist() == [True, False]
    # once the model's w_b falls to 0 physics takes over, and keeps the ball for the generation
    p, v, control, still, _ = next_carried_ball(still, np.array([0.0, 0.9]), model_position, model_velocity, p, v,
                                                rolling, rolling, p)
    assert still.tolist() == [False, False] and control.tolist() == [0.0, 0.0]
    _, _, _, later, _ = next_carried_ball(still, np.array([0.9, 0.9]), model_position, model_velocity, p, v,
                                          rolling, rolling, p)
    assert not later.any()


def test_carried_a_released_ball_leaves_with_the_models_velocity_on_the_frame_it_lets_go():
    """A strike the model put just after the frames shown of one generation: the next one begins
    with w_b 0 and the kick in its velocity rows. The ball leaves with that velocity (capped at
    MAX_RELEASE_SPEED), not with the dribble's; a ball physics already had keeps its own."""
    position = np.array([[0.0, BALL_RADIUS, 0.5]] * 3)
    velocity = np.array([[0.0, 0.0, 3.0]] * 3)                       # the dribble's ball
    kick = np.array([[0.0, 2.0, 18.0], [0.0, 0.0, 90.0], [0.0, 2.0, 18.0]])
    in_reach = np.array([True, True, False])
    rolling = np.zeros(3, bool)
    p, v, control, still, _ = next_carried_ball(in_reach, np.zeros(3), position, kick, position, velocity, rolling,
                                                rolling, position)
    assert control.tolist() == [0.0, 0.0, 0.0] and not still.any()
    flown, flown_v = advance_free_ball(position[0], kick[0])
    assert np.allclose(p[0], flown) and np.allclose(v[0], flown_v)
    capped = kick[1] * MAX_RELEASE_SPEED / 90.0
    assert np.allclose(p[1], advance_free_ball(position[1], capped)[0])
    rolled, _ = advance_free_ball(position[2], velocity[2])
    assert np.allclose(p[2], rolled)                                  # not the model's: it never had it
    # on later frames the ball flies on under physics alone
    p2, _, _, _, _ = next_carried_ball(still, np.zeros(3), position, np.zeros((3, 3)), p, v, rolling, rolling, p)
    assert np.allclose(p2[0], advance_free_ball(p[0], v[0])[0])


def test_carried_a_still_ball_stays_where_it_lies_until_a_foot_touches_it():
    """The model creeps a ball lying 1 m ahead towards a player who stands: untouched, it stays
    (velocity 0, still the model's to move, and under its control); a touch hands it to the model where the
    model's ball was near it the frame before, even when that touch shoots it away; a model
    whose ball crept further waits; a rolling ball is the model's as before."""
    lying = np.array([[0.0, BALL_RADIUS, 1.0]] * 5)
    rest = np.zeros((5, 3))
    crept = np.array([[0.0, BALL_RADIUS, 0.97]] * 5)                  # 3 cm nearer the player
    creep = np.array([[0.0, 0.0, -0.3]] * 5)
    shot = np.array([[0.0, 0.4, 1.8], [0.0, BALL_RADIUS, 0.98], [0.0, BALL_RADIUS, 0.97], [0.0, BALL_RADIUS, 0.97],
                     [0.0, BALL_RADIUS, 0.97]])
    before = np.array([lying[0], lying[0], lying[0], lying[0] - [0.0, 0.0, HANDOVER_DISTANCE + 0.05], lying[0]])
    still = np.array([True, True, False, True, True])
    touched = np.array([True, True, False, True, False])
    velocity = np.where(still[:, None], rest, [[0.0, 0.0, -2 * REST_SPEED]])
    p, v, control, in_reach, now_still = next_carried_ball(np.ones(5, bool), np.full(5, 0.5),
                                                           np.where([[1], [0], [0], [0], [0]], shot, crept),
                                                           creep, lying, velocity, still, touched, before)
    assert np.allclose(p[0], shot[0]) and control[0] == 0.5 and not now_still[0]      # a still ball shot away
    assert np.allclose(p[1], crept[1]) and not now_still[1]      # touched: the model's, 3 cm in a frame (0.9 m/s)
    assert np.allclose(p[2], crept[2]) and control[2] == 0.5                           # rolling: the model's
    for held in (3, 4):                                                                 # too far / untouched: stays
        assert np.allclose(p[held], lying[held]) and np.allclose(v[held], 0.0) and control[held] == 0.5
        assert in_reach[held] and now_still[held]
    assert in_reach.all()


def test_a_foot_touches_the_ball_by_the_datasets_labelling_rule():
    params = ContactParams()
    joints = np.zeros((4, 24, 3))
    ankle, foot = JOINT_INDEX["l_ankle"], JOINT_INDEX["l_foot"]
    joints[..., :] = [5.0, 1.0, 5.0]                                   # every other joint far away
    joints[:, ankle] = [0.0, 0.08, 0.0]
    joints[:, foot] = [0.0, 0.025, 0.12]
    joints[2:, ankle, 1] += 0.2                                       # a lifted foot
    joints[2:, foot, 1] += 0.2
    gap = np.array([params.ball_distance - 0.02, params.ball_distance + 0.05,
                    params.lifted_ball_distance - 0.02, params.lifted_ball_distance + 0.02])
    ball = joints[:, foot] + np.stack([gap, np.zeros(4), np.zeros(4)], axis=-1)
    assert foot_touches(joints, ball).tolist() == [True, False, True, False]


@pytest.mark.parametrize("rule", BALL_RULES)
def test_a_crept_ball_is_played_where_the_data_left_it(tiny_clips, rule):
    """A stand clip's own frames with the model's ball rows made to creep 1 cm a frame towards
    the player, as the demo model does: played, the ball stays where the data has it."""
    clip = next(c for c in tiny_clips.values() if c.skill == "stand")
    x = encode_clip(clip)[None, :60]
    decoded = decode_features(x[0], clip.skeleton)
    assert bool(decoded.ball_known.all())
    crept = x.clone()
    toward = decoded.root - decoded.ball
    toward[:, 1] = 0
    ball = decoded.ball + 0.01 * torch.arange(60)[:, None] * toward / toward.norm(dim=-1, keepdim=True)
    crept[0] = with_ball(x[0], ball, torch.zeros(60, 3))
    balls = PlayedBalls(x[:, 9], clip.ball_position[9][None].float(), clip.skeleton, rule)
    balls.start_generation(x[:, 9])
    played = decode_ball(balls.play(crept[:, 10:]))[0][0]
    assert float((ball[-1] - ball[10]).norm()) > 0.4
    assert float((played - clip.ball_position[10:60]).norm(dim=-1).max()) < 0.02


def test_ball_rows_are_made_from_the_ball_and_decode_back_to_it():
    frame = torch.zeros(2, 160)
    frame[:, Slices.ROOT_POS] = torch.tensor([[1.0, 0.9, 2.0], [0.0, 0.9, 0.0]])
    ball = torch.tensor([[1.5, BALL_RADIUS, 2.0], [5.0, BALL_RADIUS, 0.0]], dtype=torch.float64)
    rows = with_ball(frame, ball, torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 4.0]]))
    decoded, known, weight = decode_ball(rows)
    assert torch.allclose(weight, torch.tensor([0.75, 0.0])) and known.tolist() == [True, False]
    assert torch.allclose(decoded[0], ball[0].float())                       # within reach: recoverable
    assert torch.equal(rows[1, Slices.BALL_REL], torch.zeros(3))              # beyond it: no position
    assert torch.allclose(rows[:, Slices.BALL_VEL], torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 4.0]]))


@pytest.mark.parametrize("rule", BALL_RULES)
def test_the_data_played_as_the_server_plays_it_keeps_its_ball(tiny_clips, rule):
    """Every clip's true frames, played 15 at a time from the true start ball: the ball rows stay
    the data's (its loose balls fly and roll by the same physics). Without the start ball, one
    beyond the control radius is put out of everyone's reach. Under "touches" a rolling ball
    rolls at the mid-range deceleration while each clip drew its own (0.5 - 1.0 m/s^2), so it
    drifts from the data's between touches and can miss the data's next one (the rule's own
    checks then hold: no ghost touch); "carried" takes the data's rows while it has the ball."""
    from smgdiff.motion.ball_checks import ghost_touches
    conditions = segment_conditions(list(tiny_clips.values()), frames=100)
    x = conditions.features
    far = decode_ball(x[:, 9])[1].logical_not()
    assert far.any() and not far.all()
    rows = slice(Slices.BALL_REL.start, Slices.BALL_WEIGHT.stop)
    for start_ball in (conditions.ball, None):
        balls = PlayedBalls(x[:, 9], start_ball, conditions.skeleton, rule)
        played = [x[:, :10]]
        path = [balls.position[:, None].copy()]
        for first in range(10, x.shape[1], 15):
            balls.start_generation(played[-1][:, -1])
            shown, positions = balls.play(x[:, first:first + 15], with_positions=True)
            played.append(shown.to(x))
            path.append(positions)
        played = torch.cat(played, dim=1)
        error = (played - x)[..., rows].abs()
        checked = slice(None) if start_ball is not None else ~far
        assert float(error[checked].mean()) < 0.01
        if rule == "carried":
            assert float(error[checked].quantile(0.99)) < 0.05
        else:
            joints = decode_features(x[:, 9:], conditions.skeleton).joints.double()
            path = torch.from_numpy(np.concatenate(path, axis=1))
            ghosts, checked_frames = ghost_touches(joints, path, torch.ones(path.shape[:2], dtype=torch.bool))
            assert float(checked_frames.sum()) > 500 and float(ghosts.nansum()) == 0
        if start_ball is None:
            assert torch.equal(played[far, 10:, Slices.BALL_WEIGHT], torch.zeros_like(played[far, 10:, Slices.BALL_WEIGHT]))


def test_a_rollout_shows_the_played_ball_and_on_request_the_models_own_rows(tiny_clips, tiny_model_dir):
    """A tiny random model's ball rows disagree with themselves (its w_b is not the reach of the
    ball it places); the played rollout's rows are a real ball's, the other keeps the model's."""
    from smgdiff.models.pipeline import Pipeline
    from smgdiff.models.rollout import rollout
    from smgdiff.motion.features import ball_control_weight
    from smgdiff.motion.trajectory import trajectory_from_features
    torch.set_num_threads(1)
    clip = tiny_clips["synth_000001_trick"]
    features = encode_clip(clip)[None]
    pipeline = Pipeline.load(tiny_model_dir)

    def run(played):
        return rollout(pipeline, features[:, :10], trajectory_from_features(features), torch.tensor([1]), 40,
                       generator=torch.Generator().manual_seed(0), played_ball=played,
                       ball_start=clip.ball_position[9][None].float())[0, 10:]
    for played, consistent in ((True, True), (False, False)):
        frames = run(played)
        ball, known, weight = decode_ball(frames)
        reach = ball_control_weight(ball[known], frames[known][:, Slices.ROOT_POS])
        agrees = torch.allclose(reach, weight[known], atol=1e-4) and bool((ball[known][:, 1] >= BALL_RADIUS - 1e-4).all())
        assert agrees == consistent


def test_a_rollout_of_a_skill_off_the_ball_leaves_the_ball_to_physics(tiny_clips, tiny_model_dir):
    """A trick clip's start, generated as a move: whatever the model does with the ball rows,
    the ball is the free ball from where it was, as in the server's controller."""
    from smgdiff.models.pipeline import Pipeline
    from smgdiff.models.rollout import rollout
    from smgdiff.motion.played_ball import off_ball, without_ball
    from smgdiff.motion.trajectory import trajectory_from_features
    from smgdiff.skills import SKILL_INDEX
    assert off_ball(torch.tensor([SKILL_INDEX["move"], SKILL_INDEX["dribble"]])).tolist() == [True, False]
    clip = tiny_clips["synth_000001_trick"]
    features = encode_clip(clip)[None]
    assert bool(decode_ball(features[:, 9])[1].all())                # the ball is in reach at the start
    frames = rollout(Pipeline.load(tiny_model_dir), features[:, :10], trajectory_from_features(features),
                     torch.tensor([SKILL_INDEX["move"]]), 40, generator=torch.Generator().manual_seed(0),
                     ball_start=clip.ball_position[9][None].float())[0, 10:]
    position, velocity = clip.ball_position[9].double().numpy(), features[0, 9, Slices.BALL_VEL].double().numpy()
    expected = []
    for _ in range(30):
        position, velocity = advance_free_ball(position, velocity)
        expected.append(position)
    ball, known, _ = decode_ball(frames)
    assert bool(known.any())
    assert np.allclose(ball[known].double().numpy(), np.array(expected)[known.numpy()], atol=1e-3)
    hidden = without_ball(features[:, :10].expand(2, -1, -1), torch.tensor([True, False]))
    assert torch.equal(hidden[0, :, Slices.BALL_WEIGHT], torch.zeros(10, 1)) and torch.equal(hidden[1], features[0, :10])
    assert torch.equal(hidden[0, :, Slices.BALL_VEL], features[0, :10, Slices.BALL_VEL])


def test_the_next_touch_start_is_the_first_frame_at_or_after_each_frame_where_a_touch_begins():
    """PlayedBalls._aimed reads the next touch from this table, made once per generation."""
    from smgdiff.motion.played_ball import _next_touch_starts
    touching = np.array([[0, 1, 1, 0, 0, 1, 0],     # touches begin at 1 and 5
                         [1, 1, 0, 0, 0, 0, 0],     # at 0 only
                         [0, 0, 0, 0, 0, 0, 0]], bool)
    np.testing.assert_array_equal(_next_touch_starts(touching), [[1, 1, 5, 5, 5, 5, 7, 7],
                                                                 [0, 7, 7, 7, 7, 7, 7, 7],
                                                                 [7, 7, 7, 7, 7, 7, 7, 7]])

"""The ball as played (smgdiff.motion.played_ball): the rule the server's controller and the
offline rollouts share."""
import numpy as np
import torch

from smgdiff.eval.harness import segment_conditions
from smgdiff.motion.clip import BALL_RADIUS
from smgdiff.motion.features import decode_ball, decode_features, encode_clip
from smgdiff.motion.layout import Slices
from smgdiff.motion.features import ContactParams
from smgdiff.motion.played_ball import (HANDOVER_DISTANCE, MAX_RELEASE_SPEED, REST_SPEED, PlayedBalls, foot_touches,
                                       next_ball, with_ball)
from smgdiff.skeleton import JOINT_INDEX
from smgdiff.motion.physics import advance_free_ball


def test_the_model_moves_the_ball_while_it_has_it_and_physics_from_the_frame_it_lets_go():
    position, velocity = np.array([[0.0, BALL_RADIUS, 0.5]] * 2), np.array([[0.0, 0.0, 3.0]] * 2)
    model_position, model_velocity = np.array([[0.1, 0.05, 0.6]] * 2), np.array([[0.0, 0.0, 2.0]] * 2)
    in_reach = np.array([True, False])            # the second generation began without the ball
    p, v, control, still, _ = next_ball(in_reach, np.array([0.7, 0.7]), model_position, model_velocity, position, velocity)
    assert np.allclose(p[0], [0.1, BALL_RADIUS, 0.6]) and np.allclose(v[0], [0.0, 0.0, 2.0])   # never below the pitch
    free_p, free_v = advance_free_ball(position[1], velocity[1])
    assert np.allclose(p[1], free_p) and np.allclose(v[1], free_v)
    assert control.tolist() == [0.7, 0.0] and still.tolist() == [True, False]
    # once the model's w_b falls to 0 physics takes over, and keeps the ball for the generation
    p, v, control, still, _ = next_ball(still, np.array([0.0, 0.9]), model_position, model_velocity, p, v)
    assert still.tolist() == [False, False] and control.tolist() == [0.0, 0.0]
    _, _, _, later, _ = next_ball(still, np.array([0.9, 0.9]), model_position, model_velocity, p, v)
    assert not later.any()


def test_a_released_ball_leaves_with_the_models_velocity_on_the_frame_it_lets_go():
    """A strike the model put just after the frames shown of one generation: the next one begins
    with w_b 0 and the kick in its velocity rows. The ball leaves with that velocity (capped at
    MAX_RELEASE_SPEED), not with the dribble's; a ball physics already had keeps its own."""
    position = np.array([[0.0, BALL_RADIUS, 0.5]] * 3)
    velocity = np.array([[0.0, 0.0, 3.0]] * 3)                       # the dribble's ball
    kick = np.array([[0.0, 2.0, 18.0], [0.0, 0.0, 90.0], [0.0, 2.0, 18.0]])
    in_reach = np.array([True, True, False])
    p, v, control, still, _ = next_ball(in_reach, np.zeros(3), position, kick, position, velocity)
    assert control.tolist() == [0.0, 0.0, 0.0] and not still.any()
    flown, flown_v = advance_free_ball(position[0], kick[0])
    assert np.allclose(p[0], flown) and np.allclose(v[0], flown_v)
    capped = kick[1] * MAX_RELEASE_SPEED / 90.0
    assert np.allclose(p[1], advance_free_ball(position[1], capped)[0])
    rolled, _ = advance_free_ball(position[2], velocity[2])
    assert np.allclose(p[2], rolled)                                  # not the model's: it never had it
    # on later frames the ball flies on under physics alone
    p2, _, _, _, _ = next_ball(still, np.zeros(3), position, np.zeros((3, 3)), p, v)
    assert np.allclose(p2[0], advance_free_ball(p[0], v[0])[0])


def test_a_still_ball_stays_where_it_lies_until_a_foot_touches_it():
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
    p, v, control, in_reach, now_still = next_ball(np.ones(5, bool), np.full(5, 0.5), np.where([[1], [0], [0], [0], [0]], shot, crept),
                                                   creep, lying, velocity, still, touched, before)
    assert np.allclose(p[0], shot[0]) and control[0] == 0.5 and not now_still[0]      # a still ball shot away
    assert np.allclose(p[1], crept[1]) and not now_still[1]      # touched: the model's, 3 cm in a frame (0.9 m/s)
    assert np.allclose(p[2], crept[2]) and control[2] == 0.5                           # rolling: the model's
    for held in (3, 4):                                                                 # too far / untouched: stays
        assert np.allclose(p[held], lying[held]) and np.allclose(v[held], 0.0) and control[held] == 0.5
        assert in_reach[held] and now_still[held]
    assert in_reach.all()
    # without the still-ball state the rule is the one before it: the model places every ball
    p_old, *_ = next_ball(np.ones(5, bool), np.full(5, 0.5), crept, creep, lying, velocity)
    assert np.allclose(p_old, crept)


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


def test_a_crept_ball_is_played_where_the_data_left_it(tiny_clips):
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
    balls = PlayedBalls(x[:, 9], clip.ball_position[9][None].float(), clip.skeleton)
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


def test_the_data_played_as_the_server_plays_it_keeps_its_ball(tiny_clips):
    """Every clip's true frames, played 15 at a time from the true start ball: the ball rows stay
    the data's (its loose balls fly and roll by the same physics). Without the start ball, one
    beyond the control radius is put out of everyone's reach."""
    conditions = segment_conditions(list(tiny_clips.values()), frames=100)
    x = conditions.features
    far = decode_ball(x[:, 9])[1].logical_not()
    assert far.any() and not far.all()
    rows = slice(Slices.BALL_REL.start, Slices.BALL_WEIGHT.stop)
    for start_ball in (conditions.ball, None):
        balls = PlayedBalls(x[:, 9], start_ball)
        played = [x[:, :10]]
        for first in range(10, x.shape[1], 15):
            balls.start_generation(played[-1][:, -1])
            played.append(balls.play(x[:, first:first + 15]).to(x))
        played = torch.cat(played, dim=1)
        error = (played - x)[..., rows].abs()
        checked = slice(None) if start_ball is not None else ~far
        assert float(error[checked].mean()) < 0.01
        assert float(error[checked].quantile(0.99)) < 0.05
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

"""The per-player controller and the engine that batches it, on tiny random models; free-ball
physics."""
import numpy as np
import pytest
import torch

from smgdiff.control.controller import Control, Engine
from smgdiff.control.feel import ControlFeel
from smgdiff.control.start import standing_start
from smgdiff.data.synth.standing import standing_start as generated_standing_start
from smgdiff.errors import UserError
from smgdiff.models.pipeline import SkillGuidance
from smgdiff.motion.cleanup import LEGS, PLANTED_TOE_HEIGHT
from smgdiff.motion.clip import BALL_RADIUS, FPS
from smgdiff.motion.features import ball_control_weight, decode_features
from smgdiff.motion.layout import Slices
from smgdiff.motion.physics import GRAVITY, ROLLING_DECELERATION, advance_free_ball, free_flight
from smgdiff.skeleton import Skeleton

FORWARD = Control((0.0, 1.0), 0.8, "dribble")


@pytest.fixture(scope="module")
def engine(tiny_model_dir):
    torch.set_num_threads(1)
    return Engine.load(tiny_model_dir)


def play(controller, controls, frames=1):
    return [controller.step(control, frames) for control in controls]


def stacked(chunks, name):
    return np.concatenate([getattr(chunk, name) for chunk in chunks])


def seam_frames(chunks):
    return [chunk.start_frame + seam for chunk in chunks for seam in chunk.seams]


def test_start_pose_stands_at_the_origin_facing_forward_with_the_ball_at_the_feet():
    start = standing_start()
    assert start.shape == (10, 160)
    last = decode_features(start[-1:], Skeleton.default())
    assert torch.allclose(last.root[0, [0, 2]], torch.zeros(2), atol=1e-5)
    assert float(start[-1, Slices.BALL_WEIGHT]) > 0.5
    assert float(last.joints[0, :, 1].min()) > -0.02


def test_the_shipped_start_pose_is_the_one_the_generator_makes():
    """The server loads the pose from a file instead of running the generator; it must be the
    generator's (after a generator change: python -m smgdiff.data.synth.standing OUT.npy)."""
    assert torch.equal(standing_start(), generated_standing_start())


def test_a_step_returns_the_frames_asked_for_numbered_on(engine):
    controller = engine.new_controller(seed=3)
    first, second = controller.step(FORWARD, 4), controller.step(FORWARD, 2)
    assert (first.start_frame, first.count, second.start_frame, second.count) == (0, 4, 4, 2)
    assert first.root.shape == (4, 3) and first.rotations.shape == (4, 24, 4) and first.joints.shape == (4, 24, 3)
    assert first.ball.shape == (4, 3) and first.ball_control.shape == (4,) and first.contacts.shape == (4, 6)
    assert np.allclose(np.linalg.norm(first.rotations, axis=-1), 1.0, atol=1e-4)
    assert np.allclose(first.joints[:, 0], first.root, atol=1e-5)
    assert first.trajectory["frame"] == 0 and first.trajectory["blended"].shape == (45, 4)
    assert first.seams == [0] and first.batch == 1 and first.model_ms > 0
    assert second.seams == [] and second.model_ms == 0
    empty = controller.step(FORWARD, 0)
    assert (empty.start_frame, empty.count, empty.seams) == (6, 0, [])


def test_it_regenerates_every_apply_frames(engine):
    controller = engine.new_controller(seed=0, feel=ControlFeel(apply_frames=5))
    assert seam_frames(play(controller, [FORWARD] * 12)) == [0, 5, 10]


def test_frames_asked_in_one_call_equal_frames_asked_one_by_one(engine):
    one_by_one = play(engine.new_controller(seed=5), [FORWARD] * 20)
    at_once = engine.new_controller(seed=5).step(FORWARD, 20)
    assert seam_frames(one_by_one) == seam_frames([at_once]) == [0, 15]
    assert np.array_equal(stacked(one_by_one, "joints"), at_once.joints)
    assert np.array_equal(stacked(one_by_one, "ball"), at_once.ball)


def test_the_same_seed_gives_the_same_frames_and_another_seed_others(engine):
    runs = [stacked(play(engine.new_controller(seed=seed), [FORWARD] * 18), "joints") for seed in (7, 7, 8)]
    assert np.array_equal(runs[0], runs[1])
    assert not np.allclose(runs[0], runs[2])


def test_reset_starts_over(engine):
    controller = engine.new_controller(seed=2)
    first = stacked(play(controller, [FORWARD] * 17), "joints")
    controller.reset()
    assert controller.frame == 0
    assert np.array_equal(stacked(play(controller, [FORWARD] * 17), "joints"), first)


def test_players_batched_together_get_the_frames_they_get_alone(engine):
    controls = [FORWARD, Control((1.0, 0.0), 0.3, "move"), Control((0.0, 0.0), 0.0, "stand")]
    alone = [engine.new_controller(seed=i).step(control, 20) for i, control in enumerate(controls)]
    together = engine.step_many([(engine.new_controller(seed=i), control, 20) for i, control in enumerate(controls)])
    for single, batched in zip(alone, together):
        assert batched.batch == 3
        # Batching changes the last float32 bits; the foot lock's IK near a straight knee (acos
        # close to 1) can grow that to a few tenths of a millimetre.
        assert np.allclose(single.joints, batched.joints, atol=1e-3)


def test_skill_guidance_on_shots_changes_the_shooter_only_in_a_shared_batch(tiny_model_dir):
    """An engine that guides shots: in a batch with a dribbler, the shot differs from the
    unguided engine's and the dribble is what the unguided engine gives."""
    guided = Engine.load(tiny_model_dir, skill_guidance=SkillGuidance(3.0, ("shoot",), 0.25))
    plain = Engine.load(tiny_model_dir, skill_guidance=SkillGuidance(1.0))
    controls = [Control((0.0, 1.0), 0.8, "shoot"), FORWARD]
    together = guided.step_many([(guided.new_controller(seed=i), control, 20) for i, control in enumerate(controls)])
    unguided = [plain.new_controller(seed=i).step(control, 20) for i, control in enumerate(controls)]
    assert together[0].batch == 2
    assert not np.allclose(together[0].joints, unguided[0].joints, atol=1e-3)
    assert np.allclose(together[1].joints, unguided[1].joints, atol=1e-3)


@pytest.mark.parametrize("change", [
    Control((0.0, -1.0), 0.8, "dribble"),      # a turn of 180 degrees
    Control((0.0, 1.0), 0.8, "shoot"),         # a new skill
    Control((0.0, 1.0), 0.1, "dribble"),       # intensity falls by 0.7
    Control((0.0, 0.0), 0.0, "dribble"),       # let go
])
def test_a_sharp_input_change_regenerates_at_once(engine, change):
    controller = engine.new_controller(seed=0)
    chunks = play(controller, [FORWARD] * 4 + [change])
    assert seam_frames(chunks) == [0, 4]


def test_small_input_changes_wait_for_the_next_generation(engine):
    controller = engine.new_controller(seed=0)
    chunks = play(controller, [FORWARD] * 4 + [Control((0.2, 1.0), 0.9, "dribble")] * 3)
    assert seam_frames(chunks) == [0]


def test_a_skill_switch_can_wait_for_the_next_generation(engine):
    controller = engine.new_controller(seed=0, feel=ControlFeel(skill_switch="next"))
    chunks = play(controller, [FORWARD] * 4 + [Control((0.0, 1.0), 0.8, "shoot")] * 12)
    assert seam_frames(chunks) == [0, 15]
    assert [chunk.skill for chunk in chunks[:15]] == ["dribble"] * 15
    assert chunks[15].skill == "shoot"


def wished_speeds(chunk):
    wished = chunk.trajectory["wished"]
    return np.linalg.norm(np.diff(wished[:, :2], axis=0), axis=1) * FPS


def ball_at_the_feet(controller):
    root = controller.history[-1, Slices.ROOT_POS].double().numpy()
    controller.ball_position = np.array([root[0], BALL_RADIUS, root[2] + 0.3])
    controller.ball_velocity = np.zeros(3)


def test_a_shots_wished_run_brakes_into_the_strike_from_the_frame_the_shot_began(engine):
    """The model strikes where the path it is given slows (the data's shots do), so a shot's
    wish brakes over shot_brake seconds from the frame the shot began; a dribble's holds its
    speed. (A snappy feel, so the wish leaves the tiny model's random body speed within frames.)"""
    feel = ControlFeel(shot_brake=1.0, shot_strike_speed=0.35, acceleration=20.0, deceleration=30.0)
    controller = engine.new_controller(seed=0, feel=feel)
    shoot, dribble = Control((0.0, 1.0), 0.8, "shoot"), Control((0.0, 1.0), 0.8, "dribble")
    press = feel.speed("shoot", 0.8)

    def follows_the_brake(chunk, began):
        seconds = (chunk.trajectory["frame"] - began + np.arange(1, 45)) / FPS
        return np.allclose(wished_speeds(chunk)[12:], press * feel.shot_speed_share(seconds)[12:], atol=0.1)

    chunks = play(controller, [dribble] * 20)
    assert np.allclose(wished_speeds(chunks[15])[12:], feel.speed("dribble", 0.8), atol=0.05)
    ball_at_the_feet(controller)
    first = controller.step(shoot, 1)
    assert first.seams == [0] and first.trajectory["frame"] == 20 and follows_the_brake(first, 20)
    assert wished_speeds(first)[-1] < 0.3 * press             # 1.5 s on: braked past the strike
    later = play(controller, [shoot] * 15)[-1]
    assert later.trajectory["frame"] == 35 and follows_the_brake(later, 20)   # timed from the shot's start
    play(controller, [dribble] * 3)
    ball_at_the_feet(controller)
    again = controller.step(shoot, 1)                          # a new shot brakes from its own start
    assert controller.shot_brake_from == again.start_frame and follows_the_brake(again, again.start_frame)


def test_a_run_up_shot_holds_its_speed_until_the_ball_is_in_reach(engine):
    feel = ControlFeel(acceleration=20.0, deceleration=30.0)
    controller = engine.new_controller(seed=0, feel=feel)
    shoot = Control((0.0, 1.0), 0.8, "shoot")
    controller.ball_position = np.array([0.0, BALL_RADIUS, 30.0])     # far ahead, lying still
    run_up = controller.step(shoot, 15)
    assert controller.shot_brake_from is None
    assert np.allclose(wished_speeds(run_up)[12:], feel.speed("shoot", 0.8), atol=0.05)
    ball_at_the_feet(controller)                                      # the ball comes into reach
    reached = controller.step(shoot, 1)
    assert reached.seams == [0] and controller.shot_brake_from == 15
    assert wished_speeds(reached)[-1] < 0.3 * feel.speed("shoot", 0.8)


def test_a_loose_ball_moves_by_physics_and_the_past_carries_it(engine):
    controller = engine.new_controller(seed=0)
    controller.ball_position = np.array([6.0, BALL_RADIUS, 0.0])   # out of reach, rolling away
    controller.ball_velocity = np.array([3.0, 0.0, 0.0])
    chunk = controller.step(FORWARD, 10)
    expected = free_flight(np.array([6.0, BALL_RADIUS, 0.0]), np.array([3.0, 0.0, 0.0]), 10)
    assert np.all(chunk.ball_control == 0)
    assert np.allclose(chunk.ball, expected, atol=1e-5)
    past = controller.history
    reach = ball_control_weight(torch.from_numpy(expected[-1]).float()[None], past[-1:, Slices.ROOT_POS])
    assert torch.allclose(past[-1, Slices.BALL_WEIGHT], reach)


def foot_at_the_ball(generation, ball, frames):
    """Put the generation's right foot joint just behind `ball` on `frames`, and every foot joint
    far from it elsewhere (the tiny model's poses are random)."""
    from smgdiff.skeleton import FOOT_JOINTS, JOINT_INDEX
    generation.joints[:, list(FOOT_JOINTS)] = np.asarray(ball, np.float32) + np.float32(5.0)
    generation.joints[frames, JOINT_INDEX["r_foot"]] = np.asarray(ball) - [0.0, 0.0, BALL_RADIUS + 0.02]


def test_a_foot_keeps_the_ball_then_strikes_it_and_physics_flies_it(engine):
    """The model keeps the ball at a foot for three frames, then its ball leaves the foot with
    14 m/s in its velocity rows: the played ball stays with the model while the foot is at it,
    leaves the foot with the rows' velocity, and flies by physics; the model's past carries it."""
    controller = engine.new_controller(seed=0)
    controller.step(FORWARD, 1)
    generation = controller.generation
    controller.balls.has_ball[:] = True
    ball = controller.ball_position.copy()
    generation.ball[:] = ball
    generation.ball_weight[:] = 0.6
    generation.ball[4:] += [0.0, 0.0, 0.3]                   # the model's ball leaves the foot ...
    generation.ball_velocity[4] = (1.0, 3.0, 14.0)           # ... with a kick in its rows
    foot_at_the_ball(generation, ball, slice(0, 4))
    chunk = controller.step(FORWARD, 6)
    assert np.allclose(chunk.ball[:3], ball, atol=1e-5) and np.all(chunk.ball_control > 0)
    position, velocity = ball, generation.ball_velocity[4].astype(np.float64)
    for index in range(3, 6):
        position, velocity = advance_free_ball(position, velocity)
        assert np.allclose(chunk.ball[index], position, atol=1e-5)
    assert float(np.linalg.norm(chunk.ball[5] - chunk.ball[2])) > 1.2     # 3 frames at about 14 m/s
    past = decode_features(controller.history[-1:], engine.skeleton).ball[0].numpy()
    assert np.allclose(past, chunk.ball[5], atol=1e-4)


def test_a_ball_the_model_moves_with_no_foot_at_it_stays_where_it_lies(engine):
    """The model sends its ball off at 6 m/s with no foot near: the played ball lies where it was,
    and the past the next generation sees has it there."""
    controller = engine.new_controller(seed=0)
    controller.step(FORWARD, 1)
    generation = controller.generation
    controller.balls.has_ball[:] = True
    ball = controller.ball_position.copy()
    generation.ball[:] = ball + np.arange(45)[:, None] * [0.2, 0.0, 0.0]
    generation.ball_weight[:] = 0.6
    generation.ball_velocity[:] = (6.0, 0.0, 0.0)
    foot_at_the_ball(generation, ball, slice(0, 0))
    chunk = controller.step(FORWARD, 5)
    assert np.allclose(chunk.ball, ball, atol=1e-6) and np.all(chunk.ball_control > 0)
    past = decode_features(controller.history[-5:], engine.skeleton).ball.numpy()
    known = np.isfinite(past).all(axis=-1)              # the tiny model's root may leave the ball's reach
    assert known.sum() >= 3 and np.allclose(past[known], ball, atol=1e-4)


def test_live_feel_changes_are_checked(engine):
    controller = engine.new_controller()
    assert controller.configure({"apply_frames": 8}).apply_frames == 8
    with pytest.raises(UserError, match="apply_frames must be 4-30"):
        controller.configure({"apply_frames": 100})
    with pytest.raises(UserError, match="unknown ControlFeel fields"):
        controller.configure({"speed": 3})
    assert controller.feel.apply_frames == 8


def test_unknown_skills_are_refused(engine):
    with pytest.raises(ValueError, match="unknown skill"):
        engine.new_controller().step(Control((0.0, 1.0), 1.0, "fly"))


def test_a_rolling_ball_slows_at_the_grass_deceleration():
    position, velocity = advance_free_ball(np.array([0.0, BALL_RADIUS, 0.0]), np.array([3.0, 0.0, 0.0]), frames=FPS)
    assert velocity[0] == pytest.approx(3.0 - ROLLING_DECELERATION, abs=1e-6)
    assert position[0] == pytest.approx(3.0 - ROLLING_DECELERATION / 2, abs=0.01)
    assert position[1] == BALL_RADIUS


def test_a_lofted_ball_rises_as_gravity_allows_bounces_lower_and_stays_above_the_ground():
    heights = free_flight(np.array([0.0, BALL_RADIUS, 0.0]), np.array([0.0, 8.0, 5.0]), 4 * FPS)[:, 1]
    peak = heights.max() - BALL_RADIUS
    assert 0.9 * 8.0 ** 2 / (2 * GRAVITY) < peak < 8.0 ** 2 / (2 * GRAVITY)   # drag takes a little
    assert heights.min() >= BALL_RADIUS - 1e-9
    rising = np.diff(heights) > 0
    bounce = int(np.argmax(~rising[:-1] & rising[1:])) + 1          # the first frame it rises again
    second_peak = heights[bounce:].max() - BALL_RADIUS
    assert 0.05 * peak < second_peak < 0.55 ** 2 * peak * 1.05      # the bounce keeps 0.55 of the speed
    assert heights[-1] == BALL_RADIUS                                 # and it ends up rolling


def test_the_ball_the_model_moves_never_sinks_into_the_pitch(engine):
    controller = engine.new_controller(seed=0)
    controller.step(FORWARD, 1)
    controller.balls.has_ball[:] = True
    ball = controller.ball_position.copy()
    controller.generation.ball[:] = ball
    controller.generation.ball_weight[:] = 0.6
    controller.generation.ball[:, 1] = -0.3
    foot_at_the_ball(controller.generation, ball, slice(None))
    chunk = controller.step(FORWARD, 5)
    assert np.all(chunk.ball_control > 0) and np.allclose(chunk.ball[:, 1], BALL_RADIUS)


def test_cleanup_runs_in_the_controller_and_its_foot_lock_carries_across_generations(engine):
    """The played frames go through the motion cleanup: no toe under the planted height, and a
    toe pinned when a generation begins stays where it was. With cleanup=None the frames are the
    model's own."""
    controller = engine.new_controller(seed=4)
    chunks = play(controller, [FORWARD] * 60)
    toes = stacked(chunks, "joints")[:, [leg[3] for leg in LEGS]]
    assert toes[..., 1].min() > PLANTED_TOE_HEIGHT - 2e-3
    raw = stacked(play(Engine(engine.pipeline, cleanup=None).new_controller(seed=4), [FORWARD] * 60), "joints")
    assert not np.allclose(raw[:, [leg[3] for leg in LEGS]], toes, atol=1e-3)
    pinned = np.abs(toes[..., 1] - PLANTED_TOE_HEIGHT) < 1e-4
    both = pinned[1:] & pinned[:-1]
    steps = np.linalg.norm(np.diff(toes, axis=0)[..., [0, 2]], axis=-1)
    seams = set(seam_frames(chunks))
    across = [(frame, side) for frame, side in zip(*np.nonzero(both)) if frame + 1 in seams]
    assert across, "no toe was pinned across a seam; pick another seed"
    assert max(steps[frame, side] for frame, side in across) < 0.003


def test_an_off_the_ball_move_leaves_the_ball_to_physics(engine):
    """A move (OFF_BALL_SKILLS) asked for with the ball at the feet: the model is shown its past
    without the ball, the generation does not move it and the ball lies where it was; the dribble
    that follows takes it again."""
    from smgdiff.skills import OFF_BALL_SKILLS
    assert OFF_BALL_SKILLS == ("move",)
    controller = engine.new_controller(seed=2)
    assert controller.ball_in_reach()
    start = controller.ball_position.copy()
    shown = []
    real = engine.pipeline.future_motion

    def spy(skill, past, trajectory, generator=None):
        shown.append(past.clone())
        return real(skill, past, trajectory, generator)
    engine.pipeline.future_motion = spy
    try:
        chunk = controller.step(Control((0.0, 1.0), 1.0, "move"), 10)
        assert not controller.balls.has_ball.any()
        assert np.all(chunk.ball_control == 0)
        assert np.allclose(chunk.ball, start, atol=1e-6)            # at rest, untouched by the model
        past = shown[-1]
        for rows in (Slices.BALL_REL, Slices.BALL_WEIGHT, Slices.FOOT_BALL):
            assert torch.equal(past[..., rows], torch.zeros_like(past[..., rows]))
        controller.reset()
        controller.step(FORWARD, 1)
        assert controller.balls.has_ball.all()
        assert float(shown[-1][0, -1, Slices.BALL_WEIGHT]) > 0      # a dribble sees the ball
    finally:
        engine.pipeline.future_motion = real

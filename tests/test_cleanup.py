"""Motion cleanup: two-bone IK, foot lock, seam inertialization and root on the trajectory, on
real generated-dataset motion made to slide, jump and sink."""
import dataclasses

import numpy as np
import pytest
import torch

from smgdiff.data.synth.generate import build_clip
from smgdiff.data.synth.players import sample_players
from smgdiff.motion.contact import foot_slide
from smgdiff.motion.cleanup import (LEGS, PLANTED_TOE_HEIGHT, CleanupConfig, FootLockState, MotionCleanup,
                                    inertialize_seam, two_bone_ik)
from smgdiff.motion.features import decode_features, encode_clip
from smgdiff.motion.layout import Slices
from smgdiff.motion.trajectory import trajectory_from_features
from smgdiff.rotations import axis_angle_to_matrix, matrix_to_6d, rotation_6d_to_matrix
from smgdiff.skeleton import JOINT_INDEX, NUM_JOINTS, Skeleton
from smgdiff.skills import SKILLS

LEFT_HIP, LEFT_TOE = JOINT_INDEX["l_hip"], JOINT_INDEX["l_foot"]
LEFT_LEG = set(LEGS[0][:3])
ONLY_LOCK = CleanupConfig(follow_trajectory=False, seam_halflife=0, pose_sigma=0, ball_sigma=0)


@pytest.fixture(scope="module")
def dribble():
    """[1, F, 160] world features of a generated dribble, and its body."""
    player = sample_players(1, np.random.default_rng(3))[0]
    clip, _ = build_clip("cleanup", "dribble", player, np.random.default_rng(11))
    return encode_clip(clip)[None], clip.skeleton


def joints_of(features, skeleton):
    return decode_features(features, skeleton).joints


def planted_span(features, skeleton, length=12):
    """First frames where the left toe is labelled planted for `length` frames in a row."""
    labels = features[0, :, Slices.FOOT_GROUND][:, 2] > 0.5
    for start in range(10, features.shape[1] - length):
        if bool(labels[start:start + length].all()):
            return start
    raise AssertionError("no planted span in the clip")


def swing_left_hip(features, frames, degrees_per_frame=3.0):
    """The same motion with the left leg turning about the hip a little more each frame: the toe
    slides along the ground."""
    out = features.clone()
    rotations = rotation_6d_to_matrix(out[..., Slices.ROTATIONS].unflatten(-1, (NUM_JOINTS, 6)))
    angle = torch.deg2rad(torch.arange(frames, dtype=out.dtype) * degrees_per_frame)
    turn = axis_angle_to_matrix(torch.stack([torch.zeros_like(angle), angle, torch.zeros_like(angle)], dim=-1))
    rotations[0, :, LEFT_HIP] = rotations[0, :, LEFT_HIP] @ turn
    out[..., Slices.ROTATIONS] = matrix_to_6d(rotations).flatten(-2)
    return out


def test_two_bone_ik_reaches_targets_and_keeps_bone_lengths(dribble):
    features, skeleton = dribble
    rotations = rotation_6d_to_matrix(features[0, :, Slices.ROTATIONS].unflatten(-1, (NUM_JOINTS, 6)))
    joints, world = skeleton.forward_kinematics(rotations, features[0, :, Slices.ROOT_POS])
    hip, knee, ankle = LEGS[0][:3]
    generator = torch.Generator().manual_seed(0)
    target = (joints[:, hip] + 0.85 * (joints[:, ankle] - joints[:, hip])
              + 0.05 * torch.randn(joints.shape[0], 3, generator=generator))
    hip_rotation, knee_rotation = two_bone_ik(joints[:, hip], joints[:, knee], joints[:, ankle], target,
                                              world[:, hip], world[:, knee], world[:, hip][..., :, 0])
    offsets = skeleton.offsets
    new_knee = joints[:, hip] + (hip_rotation @ offsets[knee][:, None])[..., 0]
    new_ankle = new_knee + (knee_rotation @ offsets[ankle][:, None])[..., 0]
    reachable = (target - joints[:, hip]).norm(dim=-1) < 0.999 * skeleton.bone_lengths()[[knee, ankle]].sum()
    assert reachable.float().mean() > 0.95
    assert float((new_ankle - target)[reachable].norm(dim=-1).max()) < 1e-3
    # Rotations stay rotations.
    eye = torch.eye(3).expand_as(hip_rotation)
    assert torch.allclose(hip_rotation @ hip_rotation.transpose(-1, -2), eye, atol=1e-4)
    assert torch.allclose(knee_rotation @ knee_rotation.transpose(-1, -2), eye, atol=1e-4)


def test_two_bone_ik_straightens_towards_a_target_out_of_reach(dribble):
    features, skeleton = dribble
    rotations = rotation_6d_to_matrix(features[0, :5, Slices.ROTATIONS].unflatten(-1, (NUM_JOINTS, 6)))
    joints, world = skeleton.forward_kinematics(rotations, features[0, :5, Slices.ROOT_POS])
    hip, knee, ankle = LEGS[0][:3]
    target = joints[:, hip] + torch.tensor([0.0, -3.0, 0.5])
    hip_rotation, knee_rotation = two_bone_ik(joints[:, hip], joints[:, knee], joints[:, ankle], target,
                                              world[:, hip], world[:, knee], world[:, hip][..., :, 0])
    new_knee = joints[:, hip] + (hip_rotation @ skeleton.offsets[knee][:, None])[..., 0]
    new_ankle = new_knee + (knee_rotation @ skeleton.offsets[ankle][:, None])[..., 0]
    direction = torch.nn.functional.normalize(target - joints[:, hip], dim=-1)
    reached = torch.nn.functional.normalize(new_ankle - joints[:, hip], dim=-1)
    assert float((direction - reached).norm(dim=-1).max()) < 1e-3
    leg = skeleton.bone_lengths()[[knee, ankle]].sum()
    assert float((new_ankle - joints[:, hip]).norm(dim=-1).min()) > 0.99 * float(leg)


def test_foot_lock_pins_a_sliding_planted_toe_and_touches_nothing_else(dribble):
    features, skeleton = dribble
    start = planted_span(features, skeleton)
    window = features[:, start:start + 12]
    sliding = swing_left_hip(window, 12)
    raw_toe = joints_of(sliding, skeleton)[0, :, LEFT_TOE]
    assert float((raw_toe[-1] - raw_toe[0])[[0, 2]].norm()) > 0.05   # the constructed slide is real
    result = MotionCleanup(ONLY_LOCK, skeleton)(sliding, sliding[:, :2])
    cleaned = joints_of(result.features, skeleton)[0]
    toe = cleaned[:, LEFT_TOE]
    assert float((toe - toe[0]).norm(dim=-1).max()) < 0.003
    assert abs(float(toe[0, 1]) - PLANTED_TOE_HEIGHT) < 1e-3
    assert all(bool(state.locked[0, 0]) for state in result.states[1:])
    untouched = [j for j in range(NUM_JOINTS) if j not in LEFT_LEG | {LEFT_TOE, JOINT_INDEX["l_ankle"]}]
    before = joints_of(sliding, skeleton)[0]
    assert torch.allclose(cleaned[:, untouched], before[:, untouched], atol=1e-5)
    # The ankle keeps its world orientation: the foot does not tilt.
    ankle = JOINT_INDEX["l_ankle"]
    foot_before = before[:, LEFT_TOE] - before[:, ankle]
    foot_after = cleaned[:, LEFT_TOE] - cleaned[:, ankle]
    assert torch.allclose(foot_before, foot_after, atol=1e-4)


def test_foot_lock_carries_across_generations(dribble):
    features, skeleton = dribble
    start = planted_span(features, skeleton)
    sliding = swing_left_hip(features[:, start:start + 12], 12)
    cleanup = MotionCleanup(ONLY_LOCK, skeleton)
    first = cleanup(sliding[:, :6], sliding[:, :2])
    second = cleanup(sliding[:, 6:], first.features[:, 4:6], state=first.state_after(6))
    toe = joints_of(torch.cat([first.features, second.features], dim=1), skeleton)[0, :, LEFT_TOE]
    assert float((toe - toe[0]).norm(dim=-1).max()) < 0.003
    # Without the state the second generation would start a new lock where the toe has slid to.
    fresh = cleanup(sliding[:, 6:], first.features[:, 4:6])
    moved = joints_of(fresh.features, skeleton)[0, 0, LEFT_TOE] - toe[0]
    assert float(moved[[0, 2]].norm()) > 0.01


def test_foot_lock_steps_instead_of_sliding_and_keeps_toes_out_of_the_pitch(dribble):
    features, skeleton = dribble
    window = features[:, 10:130].clone()
    # Sink the body 4 cm and let the left hip drift: toes would go under the pitch and slide.
    window[..., Slices.ROOT_POS.start + 1] -= 0.04
    window = swing_left_hip(window, window.shape[1], degrees_per_frame=0.8)
    raw = joints_of(window, skeleton)
    result = MotionCleanup(ONLY_LOCK, skeleton)(window, window[:, :2])
    cleaned = joints_of(result.features, skeleton)
    toes = cleaned[..., [LEFT_TOE, JOINT_INDEX["r_foot"]], :]
    assert float(raw[..., [LEFT_TOE, JOINT_INDEX["r_foot"]], 1].min()) < PLANTED_TOE_HEIGHT - 0.02
    assert float(toes[..., 1].min()) > PLANTED_TOE_HEIGHT - 2e-3
    assert foot_slide(cleaned) < 0.5 * foot_slide(raw)


def test_nothing_to_mend_leaves_the_motion_alone(dribble):
    features, skeleton = dribble
    window = features[:, 20:40].clone()
    window[..., Slices.FOOT_GROUND] = 0.0                  # nothing planted
    window[..., Slices.ROOT_POS.start + 1] += 0.3          # every toe well above the pitch
    result = MotionCleanup(ONLY_LOCK, skeleton)(window, window[:, :2])
    assert torch.equal(result.features, window)
    assert not result.state_after(20).locked.any()


def test_seam_continues_the_previous_motion_and_eases_into_the_new(dribble):
    features, _ = dribble
    continuation = features[:, 32:34]
    # A generation that continues the one it replaces is left alone.
    assert torch.allclose(inertialize_seam(continuation, features[:, 32:77], halflife=3.0),
                          features[:, 32:77], atol=1e-5)
    future = features[:, 32:77].clone()
    future[..., Slices.ROOT_POS] += torch.tensor([0.2, 0.05, -0.1])           # a jump at the seam
    eased = inertialize_seam(continuation, future, halflife=3.0)
    root = eased[0, :, Slices.ROOT_POS]
    assert torch.allclose(root[0], continuation[0, 0, Slices.ROOT_POS], atol=1e-5)
    jump = (future[0, :, Slices.ROOT_POS] - root).norm(dim=-1)
    assert float(jump[0]) > 0.2 and float(jump[30]) < 0.01 * float(jump[0])
    step = (root[1:] - root[:-1]).norm(dim=-1)
    assert float(step.max()) < 0.12     # no frame jumps the way the raw seam does (0.23 m)
    assert torch.equal(inertialize_seam(continuation, future, halflife=0.0), future)
    # Ball and contacts are the model's.
    rest = slice(Slices.BALL_REL.start, None)
    assert torch.equal(eased[..., rest], future[..., rest])


def test_root_follows_the_trajectory(dribble):
    features, skeleton = dribble
    window = features[:, 40:85]
    trajectory = trajectory_from_features(window).clone()
    trajectory[..., 0] += 0.1
    config = CleanupConfig(follow_trajectory=True, seam_halflife=0, pose_sigma=0, foot_lock=False, ball_sigma=0)
    result = MotionCleanup(config, skeleton)(window, window[:, :2], trajectory)
    assert torch.allclose(trajectory_from_features(result.features)[..., :2], trajectory[..., :2], atol=1e-6)
    assert torch.equal(result.features[..., Slices.ROTATIONS], window[..., Slices.ROTATIONS])


def test_lock_state_stacks_and_splits():
    states = [FootLockState.free(1) for _ in range(3)]
    states[1].locked[0, 1] = True
    states[1].anchor[0, 1] = (1.0, 0.025, 2.0)
    stacked = FootLockState.stack(states)
    assert stacked.locked.shape == (3, 2)
    again = stacked.item(1)
    assert again.locked.tolist() == [[False, True]] and again.anchor[0, 1].tolist() == [1.0, 0.025, 2.0]
    assert again.offset.shape == (1, 2, 3) and again.weight.shape == (1, 2)


@pytest.mark.parametrize("change, message", [
    ({"seam_halflife": -1.0}, "seam_halflife"),
    ({"pose_sigma": -1.0}, "pose_sigma"),
    ({"contact_on": 0.2, "contact_off": 0.5}, "contact_off"),
    ({"release_frames": 0}, "release_frames"),
    ({"ground_height": 0.2}, "ground_height"),
])
def test_bad_cleanup_settings_are_refused(change, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(CleanupConfig(), **change)


def test_per_item_bodies(dribble):
    features, skeleton = dribble
    start = planted_span(features, skeleton)
    sliding = swing_left_hip(features[:, start:start + 12], 12)
    pair = torch.cat([sliding, sliding])
    bodies = Skeleton(torch.stack([skeleton.offsets, skeleton.offsets * 1.1]))
    result = MotionCleanup(ONLY_LOCK, bodies)(pair, pair[:, :2])
    toes = decode_features(result.features, bodies).joints[:, :, LEFT_TOE]
    assert float((toes - toes[:, :1]).norm(dim=-1).max()) < 0.003


def test_ball_smoothing_calms_a_jittering_ball_and_gives_a_far_one_to_physics(dribble):
    features, skeleton = dribble
    window = features[:, 40:85].clone()
    weight = window[..., Slices.BALL_WEIGHT]
    assert float(weight.min()) > 0.3          # the ball is at the feet all along
    generator = torch.Generator().manual_seed(1)
    noisy = window.clone()
    noisy[..., Slices.BALL_REL] += 0.05 * torch.randn(1, 45, 3, generator=generator) * weight
    noisy[0, 30:, Slices.BALL_WEIGHT] = 0.05   # the model all but lets the ball go at frame 30
    config = CleanupConfig(follow_trajectory=False, seam_halflife=0, pose_sigma=0, foot_lock=False)
    cleaned = MotionCleanup(config, skeleton)(noisy, features[:, 30:40]).features

    def ball_of(x):
        return decode_features(x, skeleton).ball[0]

    def acceleration(ball):
        return float((ball[2:] - 2 * ball[1:-1] + ball[:-2]).norm(dim=-1).nanmean())
    true, raw, smooth = ball_of(window)[:28], ball_of(noisy)[:28], ball_of(cleaned)[:28]
    assert acceleration(smooth) < 0.25 * acceleration(raw)
    assert float((smooth - true).norm(dim=-1).mean()) < float((raw - true).norm(dim=-1).mean())
    # Below ball_min_weight the model's ball is not trusted: w_b 0, physics moves it (from where
    # the smoothing no longer reaches back to the frames before 30).
    assert torch.all(cleaned[0, 34:, Slices.BALL_WEIGHT] == 0)
    assert torch.all(cleaned[0, 34:, Slices.BALL_REL] == 0)
    # The ball rows are the model's, smoothed: where the ball was steady they barely move.
    steady = window.clone()
    steady_cleaned = MotionCleanup(config, skeleton)(steady, features[:, 30:40]).features
    assert torch.allclose(ball_of(steady_cleaned)[:28], true, atol=0.02)


def test_ball_smoothing_keeps_a_shot_a_one_frame_jump_and_calms_the_rest():
    player = sample_players(1, np.random.default_rng(5))[0]
    clip, _ = build_clip("shot", "shoot", player, np.random.default_rng(7))
    features = encode_clip(clip)[None]
    speed = features[0, :, Slices.BALL_VEL].norm(dim=-1)
    strike = int(speed.diff().argmax()) + 1
    assert float(speed.diff().max()) > 15          # the dataset's shot: 0 to about 20 m/s in a frame
    window = features[:, strike - 20:strike + 25].clone()
    noisy = window.clone()
    noisy[..., Slices.BALL_VEL] += 0.4 * torch.randn(1, 45, 3, generator=torch.Generator().manual_seed(2))
    previous = features[:, strike - 30:strike - 20]
    plain_config = CleanupConfig(follow_trajectory=False, seam_halflife=0, pose_sigma=0, foot_lock=False,
                                 ball_edge_speed=0.0)
    edge_config = dataclasses.replace(plain_config, ball_edge_speed=3.0)
    plain = MotionCleanup(plain_config, clip.skeleton)(noisy, previous).features
    edged = MotionCleanup(edge_config, clip.skeleton)(noisy, previous).features

    def jump(x):
        return float(x[0, :, Slices.BALL_VEL].norm(dim=-1).diff().max())

    def jitter(x):  # frame-to-frame velocity change while the ball is at rest before the strike
        return float(x[0, :19, Slices.BALL_VEL].diff(dim=0).norm(dim=-1).mean())
    assert jump(edged) > 0.8 * jump(window) and jump(plain) < 0.5 * jump(window)
    assert jitter(edged) < 0.5 * jitter(noisy) and jitter(plain) < 0.5 * jitter(noisy)
    # The ball leaves reach within frames of the strike either way, sooner with the edge kept.
    released = [int((x[0, 20:, Slices.BALL_WEIGHT][:, 0] == 0).nonzero()[0]) for x in (edged, plain)]
    assert released[0] <= released[1] <= 6
    with pytest.raises(ValueError, match="ball_edge_speed"):
        CleanupConfig(ball_edge_speed=-1.0)


def test_pose_smoothing_takes_out_shake_and_keeps_the_motion(dribble):
    features, skeleton = dribble
    window = features[:, 40:85]
    generator = torch.Generator().manual_seed(4)
    shaken = window.clone()
    shaken[..., Slices.ROTATIONS] += 0.03 * torch.randn(shaken[..., Slices.ROTATIONS].shape, generator=generator)
    config = CleanupConfig(seam_halflife=0, foot_lock=False, ball_sigma=0)
    smoothed = MotionCleanup(config, skeleton)(shaken, features[:, 30:40]).features

    def acceleration(x):
        joints = joints_of(x, skeleton)[0]
        return float((joints[2:] - 2 * joints[1:-1] + joints[:-2]).norm(dim=-1).mean())
    assert acceleration(smoothed) < 0.5 * acceleration(shaken)
    truth, cleaned = joints_of(window, skeleton), joints_of(smoothed, skeleton)
    assert float((cleaned - truth).norm(dim=-1).mean()) < float((joints_of(shaken, skeleton) - truth).norm(dim=-1).mean())
    # Rotations stay rotations.
    rotations = rotation_6d_to_matrix(smoothed[..., Slices.ROTATIONS].unflatten(-1, (NUM_JOINTS, 6)))
    assert torch.allclose(rotations @ rotations.transpose(-1, -2), torch.eye(3).expand_as(rotations), atol=1e-4)


def test_each_skill_gets_its_own_pose_smoothing(dribble):
    """By default tricks (like moves and celebrations) get 0.75 frames and the other skills
    pose_sigma; a skill listed with its own sigma is smoothed with that, and items of a batch do
    not mix."""
    features, skeleton = dribble
    window = features[:, 40:85]
    previous = features[:, 30:40]
    generator = torch.Generator().manual_seed(4)
    noisy = window.expand(3, -1, -1).clone()
    noisy[..., Slices.ROTATIONS] += 0.05 * torch.randn(3, 45, NUM_JOINTS * 6, generator=generator)
    previous = previous.expand(3, -1, -1)
    pose_only = CleanupConfig(seam_halflife=0, ball_sigma=0, foot_lock=False)
    skill = torch.tensor([SKILLS.index("dribble"), SKILLS.index("trick"), SKILLS.index("shoot")])

    def uniform(sigma):
        config = dataclasses.replace(pose_only, pose_sigma=sigma, skill_pose_sigma=())
        return MotionCleanup(config, skeleton)(noisy, previous).features

    cleaned = MotionCleanup(pose_only, skeleton)(noisy, previous, skill=skill).features
    assert torch.allclose(cleaned[[0, 2]], uniform(1.0)[[0, 2]])        # the others: pose_sigma
    assert torch.allclose(cleaned[1], uniform(0.75)[1])                 # the trick: its own
    assert torch.equal(MotionCleanup(pose_only, skeleton)(noisy, previous).features, uniform(1.0))  # no skills
    pose = slice(Slices.ROOT_POS.start, Slices.ROTATIONS.stop)
    sharp = dataclasses.replace(pose_only, skill_pose_sigma=(("trick", 0.0), ("shoot", 3.0)))
    again = MotionCleanup(sharp, skeleton)(noisy, previous, skill=skill).features
    assert torch.equal(again[1, :, pose], noisy[1, :, pose])           # sigma 0: untouched
    assert torch.allclose(again[0], uniform(1.0)[0])
    rough = lambda x: float((x[1:] - x[:-1]).abs().mean())              # noqa: E731
    assert rough(again[2, :, Slices.ROTATIONS]) < rough(uniform(1.0)[2, :, Slices.ROTATIONS])


@pytest.mark.parametrize("pairs", [(("kick", 0.0),), (("trick", -1.0),), (("trick",),)])
def test_bad_skill_pose_sigma_is_refused(pairs):
    with pytest.raises(ValueError, match="skill_pose_sigma takes"):
        CleanupConfig(skill_pose_sigma=pairs)


@pytest.fixture(scope="module")
def stand():
    player = sample_players(1, np.random.default_rng(5))[0]
    clip, _ = build_clip("cleanup", "stand", player, np.random.default_rng(2))
    return encode_clip(clip)[None], clip.skeleton


def test_a_floating_stance_is_grounded_for_the_skills_chosen_and_no_other(stand):
    """A stand's frames lifted 7 cm, as the denoiser floats a short player: grounded, the lower
    toe is back at the planted height wherever both toes are labelled planted; a dribble's
    generation, a generation without skills and a body already on (or in) the pitch are left
    alone."""
    features, skeleton = stand
    window = features[:, 20:65]
    both = (window[0, :, Slices.FOOT_GROUND][:, 2:] > CleanupConfig().contact_on).all(dim=-1)
    assert int(both.sum()) > 30
    lifted = window.clone()
    lifted[..., Slices.ROOT_POS.start + 1] += 0.07
    only_ground = CleanupConfig(seam_halflife=0, pose_sigma=0, ball_sigma=0, foot_lock=False)
    cleanup = MotionCleanup(only_ground, skeleton)
    stand_skill, dribble_skill = torch.tensor([SKILLS.index("stand")]), torch.tensor([SKILLS.index("dribble")])

    def lowest_toe(x):
        return joints_of(x, skeleton)[0][:, [LEFT_TOE, JOINT_INDEX["r_foot"]], 1].amin(dim=-1)
    assert float(lowest_toe(lifted)[both].min()) > PLANTED_TOE_HEIGHT + 0.06
    grounded = cleanup(lifted, lifted[:, :2], skill=stand_skill).features
    assert float((lowest_toe(grounded)[both] - PLANTED_TOE_HEIGHT).abs().max()) < 0.005
    others = [i for i in range(features.shape[-1]) if i != Slices.ROOT_POS.start + 1]
    assert torch.equal(grounded[..., others], lifted[..., others])        # only the root's height moves
    assert torch.equal(cleanup(lifted, lifted[:, :2], skill=dribble_skill).features, lifted)
    assert torch.equal(cleanup(lifted, lifted[:, :2]).features, lifted)
    on_pitch = cleanup(window, window[:, :2], skill=stand_skill).features
    assert float((on_pitch - window).abs().max()) < 1e-3
    sunk = window.clone()
    sunk[..., Slices.ROOT_POS.start + 1] -= 0.03
    assert torch.equal(cleanup(sunk, sunk[:, :2], skill=stand_skill).features, sunk)    # never raised
    off = dataclasses.replace(only_ground, ground_skills=())
    assert torch.equal(MotionCleanup(off, skeleton)(lifted, lifted[:, :2], skill=stand_skill).features, lifted)


def test_bad_ground_skills_are_refused():
    with pytest.raises(ValueError, match="ground_skills takes skills of"):
        CleanupConfig(ground_skills=("kick",))
    with pytest.raises(ValueError, match="ground_sigma must be > 0"):
        CleanupConfig(ground_sigma=0.0)

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from smgdiff.motion.canonical import to_canonical, to_world
from smgdiff.motion.clip import Clip
from smgdiff.motion.features import decode_features, encode, encode_clip
from smgdiff.motion.layout import Slices
from smgdiff.motion.trajectory import trajectory_from_features
from smgdiff.rotations import axis_angle_to_matrix, matrix_to_axis_angle, yaw_matrix
from smgdiff.skeleton import JOINT_INDEX, NUM_JOINTS

FRAMES = 8
# Rest-pose pelvis height that puts the foot joints 2 cm above the ground (ankles 7.5 cm).
STANDING_HEIGHT = 0.97
LEFT_HIP = JOINT_INDEX["l_hip"]


def make_clip(root: torch.Tensor, poses: torch.Tensor | None = None, ball: torch.Tensor | None = None) -> Clip:
    frames = root.shape[0]
    poses = torch.zeros(frames, NUM_JOINTS, 3) if poses is None else poses
    ball = torch.tensor([5.0, 0.11, 5.0]).expand(frames, 3) if ball is None else ball
    return Clip("constructed", "dribble", root, poses, ball, torch.zeros(frames, 3))


def standing_root(frames: int = FRAMES) -> torch.Tensor:
    return torch.tensor([0.0, STANDING_HEIGHT, 0.0]).expand(frames, 3).clone()


def left_leg_raised(frames: int = FRAMES) -> torch.Tensor:
    """Poses with the left hip flexed 0.8 rad forward: the left foot rises about 27 cm."""
    poses = torch.zeros(frames, NUM_JOINTS, 3)
    poses[:, LEFT_HIP] = torch.tensor([-0.8, 0.0, 0.0])
    return poses


def contacts(clip: Clip) -> tuple[torch.Tensor, torch.Tensor]:
    features = encode_clip(clip)
    return features[..., Slices.FOOT_GROUND], features[..., Slices.FOOT_BALL]


def test_feet_held_still_on_the_ground_are_in_contact():
    ground, _ = contacts(make_clip(standing_root()))
    assert (ground == 1).all()


def test_feet_moving_2cm_per_frame_are_not_in_contact():
    root = standing_root()
    root[:, 2] = 0.02 * torch.arange(FRAMES)
    ground, _ = contacts(make_clip(root))
    assert (ground == 0).all()


def test_a_lifted_foot_is_not_on_the_ground():
    clip = make_clip(standing_root(), left_leg_raised())
    assert clip.joint_positions()[:, JOINT_INDEX["l_foot"], 1].min() > 0.2
    ground, _ = contacts(clip)
    assert (ground[:, [0, 2]] == 0).all()  # l_ankle, l_foot
    assert (ground[:, [1, 3]] == 1).all()  # r_ankle, r_foot


@pytest.mark.parametrize("distance, weight", [(0.0, 1.0), (1.0, 0.5), (2.0, 0.0), (3.0, 0.0)])
def test_ball_control_weight_falls_linearly_to_zero_at_2m(distance, weight):
    # Along a diagonal and 0.5 m up: only the ground distance counts.
    offset = torch.tensor([distance / math.sqrt(2), 0.5, distance / math.sqrt(2)])
    clip = make_clip(standing_root(), ball=(standing_root() + offset))
    weights = encode_clip(clip)[:, Slices.BALL_WEIGHT]
    torch.testing.assert_close(weights, torch.full_like(weights, weight))


def ball_near(clip: Clip, joint: str, offset) -> torch.Tensor:
    return clip.joint_positions()[:, JOINT_INDEX[joint]] + torch.tensor(offset)


def test_ball_next_to_a_foot_touches_that_foot_only():
    clip = make_clip(standing_root())
    for side, joint in enumerate(("l_foot", "r_foot")):
        outward = 0.08 if side == 0 else -0.08  # the left foot is at +x
        clip.ball_position = ball_near(clip, joint, (outward, 0.09, 0.0))
        _, ball = contacts(clip)
        assert (ball[:, side] == 1).all() and (ball[:, 1 - side] == 0).all()


def test_a_lifted_foot_touches_the_ball_from_further_away():
    ahead = (0.0, 0.0, 0.25)  # beyond the 0.15 m touch distance, within the 0.30 m lifted one
    lifted = make_clip(standing_root(), left_leg_raised())
    lifted.ball_position = ball_near(lifted, "l_foot", ahead)
    _, ball = contacts(lifted)
    assert (ball[:, 0] == 1).all() and (ball[:, 1] == 0).all()

    grounded = make_clip(standing_root())
    grounded.ball_position = ball_near(grounded, "l_foot", ahead)
    _, ball = contacts(grounded)
    assert (ball == 0).all()


def random_clip(frames: int = 20, seed: int = 0, ball_spread: float = 1.0) -> Clip:
    generator = torch.Generator().manual_seed(seed)
    root = torch.randn(frames, 3, generator=generator) * 0.3 + torch.tensor([0.0, 0.9, 0.0])
    poses = torch.randn(frames, NUM_JOINTS, 3, generator=generator) * 0.5
    ball = root + torch.randn(frames, 3, generator=generator) * ball_spread
    return make_clip(root, poses, ball)


def test_decode_recovers_root_rotations_joints_and_the_controlled_ball():
    clip = random_clip(ball_spread=2.0)
    decoded = decode_features(encode_clip(clip), clip.skeleton)
    torch.testing.assert_close(decoded.root, clip.root_translation)
    torch.testing.assert_close(decoded.rotations, clip.local_rotation_matrices(), atol=1e-5, rtol=0)
    torch.testing.assert_close(decoded.joints, clip.joint_positions(), atol=1e-5, rtol=0)
    known = decoded.ball_known
    assert known.any() and not known.all()
    torch.testing.assert_close(decoded.ball[known], clip.ball_position[known], atol=1e-5, rtol=0)
    assert decoded.ball[~known].isnan().all()


def test_encode_of_decode_is_the_identity():
    clip = random_clip(ball_spread=0.5)  # the ball stays in control, so decoding keeps it
    features = encode_clip(clip)
    decoded = decode_features(features, clip.skeleton)
    assert decoded.ball_known.all()
    torch.testing.assert_close(encode(decoded.root, decoded.rotations, decoded.ball, clip.skeleton), features,
                               atol=1e-5, rtol=0)


def turned_clip(clip: Clip, yaw: float, shift) -> Clip:
    """The same motion turned by `yaw` about +Y and moved by `shift` on the ground."""
    turn = yaw_matrix(torch.tensor(yaw))
    shift = torch.tensor([shift[0], 0.0, shift[1]])
    poses = clip.poses.clone()
    poses[:, 0] = matrix_to_axis_angle(turn @ axis_angle_to_matrix(clip.poses[:, 0]))
    return make_clip(clip.root_translation @ turn.T + shift, poses, clip.ball_position @ turn.T + shift)


@settings(max_examples=25, deadline=None)
@given(st.floats(-math.pi, math.pi), st.tuples(st.floats(-50, 50), st.floats(-50, 50)), st.integers(0, 19))
def test_canonical_features_ignore_where_and_which_way_the_motion_happened(yaw, shift, anchor):
    clip = random_clip()
    canonical, _ = to_canonical(encode_clip(clip), anchor)
    turned, _ = to_canonical(encode_clip(turned_clip(clip, yaw, shift)), anchor)
    # float32 positions 50 m out round at ~4e-6 m; ball velocities difference them at 30 fps, so
    # they carry ~1e-4 m/s of rounding (and the random ball jumps at tens of m/s).
    torch.testing.assert_close(turned, canonical, atol=5e-4, rtol=1e-4)


def test_canonical_puts_the_anchor_at_the_origin_facing_plus_z():
    features = torch.stack([encode_clip(random_clip(seed=seed)) for seed in range(3)])  # [3, 20, 160]
    canonical, anchor = to_canonical(features, 9)
    trajectory = trajectory_from_features(canonical[:, 9])
    torch.testing.assert_close(trajectory, torch.tensor([0.0, 0.0, 0.0, 1.0]).expand(3, 4), atol=1e-6, rtol=0)
    torch.testing.assert_close(canonical[..., 1], features[..., 1])  # height is kept
    world = to_world(canonical, anchor)
    torch.testing.assert_close(world, features, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(to_canonical(world, 9)[0], canonical, atol=1e-5, rtol=1e-5)


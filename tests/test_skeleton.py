import pytest
import torch

from smgdiff.rotations import axis_angle_to_matrix
from smgdiff.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, PARENTS, REST_OFFSETS, Skeleton

SMPL_PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21]


def random_rotations(*shape, seed: int = 0) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    return axis_angle_to_matrix(torch.randn(*shape, NUM_JOINTS, 3, generator=generator))


def bone_lengths_of(positions: torch.Tensor) -> torch.Tensor:
    """[..., 23] distance of each non-root joint from its parent."""
    return (positions[..., 1:, :] - positions[..., list(PARENTS[1:]), :]).norm(dim=-1)


def test_tree():
    assert NUM_JOINTS == len(JOINT_NAMES) == len(PARENTS) == 24
    assert list(PARENTS) == SMPL_PARENTS
    assert all(parent < joint for joint, parent in enumerate(PARENTS))


def test_rest_pose_proportions():
    skeleton = Skeleton.default()
    assert skeleton.leg_length() == pytest.approx(0.95, abs=0.01)
    positions, _ = skeleton.forward_kinematics(torch.eye(3).expand(NUM_JOINTS, 3, 3), torch.zeros(3))
    for side in ("l", "r"):
        assert -positions[JOINT_INDEX[f"{side}_foot"], 1] == pytest.approx(0.95, abs=0.01)


def mirrored(name: str) -> str:
    sides = {"l_": "r_", "r_": "l_"}
    return sides[name[:2]] + name[2:] if name[:2] in sides else name


def test_left_and_right_mirror():
    for joint, name in enumerate(JOINT_NAMES):
        twin = JOINT_INDEX[mirrored(name)]
        torch.testing.assert_close(REST_OFFSETS[twin], REST_OFFSETS[joint] * torch.tensor([-1.0, 1.0, 1.0]))
        if joint > 0:
            assert PARENTS[twin] == JOINT_INDEX[mirrored(JOINT_NAMES[PARENTS[joint]])]


def test_identity_pose_sums_offsets_along_the_chain():
    skeleton = Skeleton.default()
    root = torch.tensor([0.3, 1.0, -2.0])
    positions, rotations = skeleton.forward_kinematics(torch.eye(3).expand(NUM_JOINTS, 3, 3), root)
    for joint in range(NUM_JOINTS):
        expected, node = root.clone(), joint
        while node > 0:
            expected += REST_OFFSETS[node]
            node = PARENTS[node]
        torch.testing.assert_close(positions[joint], expected)
    torch.testing.assert_close(rotations, torch.eye(3).expand(NUM_JOINTS, 3, 3))


def test_fk_keeps_bone_lengths_under_random_poses():
    skeleton = Skeleton.default()
    rotations = random_rotations(4, 7)
    positions, global_rotations = skeleton.forward_kinematics(rotations, torch.randn(4, 7, 3))
    assert positions.shape == (4, 7, NUM_JOINTS, 3) and global_rotations.shape == (4, 7, NUM_JOINTS, 3, 3)
    torch.testing.assert_close(bone_lengths_of(positions),
                               skeleton.bone_lengths()[1:].expand(4, 7, NUM_JOINTS - 1))


def test_batched_fk_equals_per_item_fk():
    skeleton = Skeleton.default()
    rotations, roots = random_rotations(3, 5, seed=1), torch.randn(3, 5, 3)
    batched, _ = skeleton.forward_kinematics(rotations, roots)
    for b in range(3):
        for t in range(5):
            single, _ = skeleton.forward_kinematics(rotations[b, t], roots[b, t])
            torch.testing.assert_close(batched[b, t], single)


@pytest.mark.parametrize("scale", [1.1, torch.linspace(0.8, 1.2, NUM_JOINTS)], ids=["scalar", "per_joint"])
def test_scaling_scales_bone_lengths(scale):
    skeleton = Skeleton.default().scaled(scale)
    positions, _ = skeleton.forward_kinematics(random_rotations(2, 6, seed=2), torch.zeros(2, 6, 3))
    expected = REST_OFFSETS.norm(dim=-1) * torch.as_tensor(scale)
    torch.testing.assert_close(bone_lengths_of(positions), expected[1:].expand(2, 6, NUM_JOINTS - 1))


@pytest.mark.parametrize("scale", [torch.tensor([0.9, 1.0, 1.15]), torch.rand(3, NUM_JOINTS) + 0.5],
                         ids=["per_batch", "per_batch_and_joint"])
def test_per_batch_scaling_gives_each_item_its_own_skeleton(scale):
    skeleton = Skeleton.default().scaled(scale)
    assert skeleton.offsets.shape == (3, NUM_JOINTS, 3)
    rotations, roots = random_rotations(3, 4, seed=3), torch.randn(3, 4, 3)
    positions, _ = skeleton.forward_kinematics(rotations, roots)
    for b in range(3):
        single, _ = Skeleton.default().scaled(scale[b]).forward_kinematics(rotations[b], roots[b])
        torch.testing.assert_close(positions[b], single)
    lengths = REST_OFFSETS.norm(dim=-1) * (scale if scale.dim() == 2 else scale[:, None])
    torch.testing.assert_close(bone_lengths_of(positions), lengths[:, None, 1:].expand(3, 4, NUM_JOINTS - 1))

"""The SMPL 24-joint tree, the project's own rest pose, bone scaling and forward kinematics.

No SMPL model file is used: the rest offsets below were written for this project with adult
human proportions (pelvis to foot joint 0.95 m, shoulder width 0.37 m, arm 0.60 m). Frame: Y up,
forward +Z, the character's left is +X (as in SMPL and Soccer-X).
"""
from dataclasses import dataclass

import torch

JOINT_NAMES = (
    "pelvis", "l_hip", "r_hip", "spine1", "l_knee", "r_knee", "spine2", "l_ankle", "r_ankle",
    "spine3", "l_foot", "r_foot", "neck", "l_collar", "r_collar", "head", "l_shoulder",
    "r_shoulder", "l_elbow", "r_elbow", "l_wrist", "r_wrist", "l_hand", "r_hand",
)
PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)
NUM_JOINTS = len(JOINT_NAMES)
JOINT_INDEX = {name: i for i, name in enumerate(JOINT_NAMES)}

# Joints whose contact with the ground is labelled (order of the 4 foot-ground contact features).
FOOT_JOINTS = (JOINT_INDEX["l_ankle"], JOINT_INDEX["r_ankle"], JOINT_INDEX["l_foot"], JOINT_INDEX["r_foot"])
LEFT_FOOT_JOINTS = (JOINT_INDEX["l_ankle"], JOINT_INDEX["l_foot"])
RIGHT_FOOT_JOINTS = (JOINT_INDEX["r_ankle"], JOINT_INDEX["r_foot"])
# The pelvis and both legs down to the foot joints: all that places the feet (contact guidance,
# the foot lock), as a `Skeleton.forward_kinematics(joints=...)` chain.
LEG_CHAIN = tuple(JOINT_INDEX[name] for name in ("pelvis", "l_hip", "r_hip", "l_knee", "r_knee", "l_ankle", "r_ankle",
                                                 "l_foot", "r_foot"))

# Offset of each joint from its parent in the rest pose (T-pose, arms along +/-X), metres.
# The left side is written once and mirrored, so the body is symmetric by construction.
_LEFT_OFFSETS = {
    "l_hip": (0.085, -0.085, 0.0),
    "l_knee": (0.015, -0.390, 0.005),
    "l_ankle": (-0.005, -0.420, -0.035),
    "l_foot": (0.015, -0.055, 0.125),
    "l_collar": (0.075, 0.115, -0.010),
    "l_shoulder": (0.110, 0.040, -0.010),
    "l_elbow": (0.265, -0.010, -0.015),
    "l_wrist": (0.250, 0.005, 0.000),
    "l_hand": (0.085, -0.010, -0.005),
}
_CENTRE_OFFSETS = {
    "pelvis": (0.0, 0.0, 0.0),
    "spine1": (0.0, 0.105, -0.015),
    "spine2": (0.0, 0.130, 0.010),
    "spine3": (0.0, 0.055, 0.000),
    "neck": (0.0, 0.215, -0.030),
    "head": (0.0, 0.090, 0.050),
}


def _rest_offsets() -> torch.Tensor:
    table = dict(_CENTRE_OFFSETS)
    for name, (x, y, z) in _LEFT_OFFSETS.items():
        table[name] = (x, y, z)
        table["r_" + name[2:]] = (-x, y, z)
    return torch.tensor([table[name] for name in JOINT_NAMES], dtype=torch.float32)


REST_OFFSETS = _rest_offsets()


@dataclass(frozen=True)
class Skeleton:
    """Bone offsets [24, 3] (or [B, 24, 3] for one skeleton per batch item)."""

    offsets: torch.Tensor = REST_OFFSETS

    @staticmethod
    def default() -> "Skeleton":
        return Skeleton(REST_OFFSETS.clone())

    def scaled(self, scale) -> "Skeleton":
        """Scale bones by a number, a [24] per-joint tensor, or a [B] / [B, 24] batch of them."""
        scale = torch.as_tensor(scale, dtype=self.offsets.dtype)
        if scale.dim() == 0:
            return Skeleton(self.offsets * scale)
        if scale.shape[-1] != NUM_JOINTS:  # [B]: one uniform scale per batch item
            scale = scale[..., None].expand(scale.shape + (NUM_JOINTS,))
        return Skeleton(self.offsets * scale[..., None])

    def bone_lengths(self) -> torch.Tensor:
        return self.offsets.norm(dim=-1)

    def leg_length(self) -> float:
        """Pelvis to foot joint, vertical, in the rest pose (for gait scaling)."""
        o = self.offsets
        chain = [JOINT_INDEX[n] for n in ("l_hip", "l_knee", "l_ankle", "l_foot")]
        return float(-o[..., chain, 1].sum(-1).mean())

    def forward_kinematics(self, local_rotations: torch.Tensor, root_translation: torch.Tensor,
                           joints: tuple | None = None):
        """Global joint positions and rotations.

        local_rotations: [..., 24, 3, 3] (joint 0 is the global orientation).
        root_translation: [..., 3], the pelvis position.
        Returns positions [..., 24, 3] and global rotations [..., 24, 3, 3].
        Skeleton offsets broadcast against the leading dims: [24, 3] for all, or [B, 24, 3]
        against [B, T, ...] inputs.
        `joints`: only these joints, a chain like LEG_CHAIN (the pelvis first, every joint after
        its parent); local_rotations and the results then hold them alone, in that order. Each
        joint is computed as the whole tree computes it, so its values are the same.
        """
        chain = range(NUM_JOINTS) if joints is None else _checked_chain(joints)
        lead = local_rotations.shape[:-3]
        offsets = self.offsets.to(local_rotations)
        if joints is not None:
            offsets = offsets[..., list(chain), :]
        if offsets.dim() == 3 and len(lead) > 1:  # [B, 24, 3] against [B, T, ...]
            offsets = offsets.reshape(offsets.shape[:1] + (1,) * (len(lead) - 1) + offsets.shape[1:])
        offsets = offsets.expand(lead + (len(chain), 3)).unbind(-2)
        # unbind, not one index per joint: the backward of 24 indexings writes 24 zero tensors of
        # the whole input's size, a fifth of a motion training step's time.
        local = local_rotations.unbind(-3)
        at = {joint: i for i, joint in enumerate(chain)}
        rotations = [local[0]]
        positions = [root_translation]
        for i in range(1, len(chain)):
            parent = at[PARENTS[chain[i]]]
            parent_rotation = rotations[parent]
            positions.append(positions[parent] + (parent_rotation @ offsets[i][..., None])[..., 0])
            rotations.append(parent_rotation @ local[i])
        return torch.stack(positions, dim=-2), torch.stack(rotations, dim=-3)


def _checked_chain(joints: tuple) -> tuple:
    joints = tuple(joints)
    if not joints or joints[0] != 0 or any(PARENTS[joint] not in joints[:i] for i, joint in enumerate(joints) if i):
        raise ValueError(f"joints {joints} are not a chain from the pelvis (each joint after its parent)")
    return joints

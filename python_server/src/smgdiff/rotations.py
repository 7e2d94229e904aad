"""Rotation conversions: axis-angle, quaternion (w, x, y, z), matrix and 6D.

Every function is batched over leading dimensions, differentiable, and finite at zero angle and
at 180 degrees. 6D is the first two rows of the rotation matrix, decoded by Gram-Schmidt.
Yaw helpers follow the project frame: Y up, forward +Z, heading = atan2(forward_x, forward_z).
"""
import torch

# Below this angle (radians) the Taylor series replaces sin(x)/x style ratios.
_SMALL_ANGLE = 1e-4


def _safe_norm(v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Norm of the last dim, and a mask of near-zero norms; gradient is finite at zero."""
    squared = (v * v).sum(-1)
    small = squared < _SMALL_ANGLE**2
    norm = torch.sqrt(torch.where(small, torch.ones_like(squared), squared))
    return torch.where(small, torch.zeros_like(norm), norm), small


def axis_angle_to_quaternion(axis_angle: torch.Tensor) -> torch.Tensor:
    angle, small = _safe_norm(axis_angle)
    half = 0.5 * angle
    # sin(angle/2)/angle, with its series near zero so the gradient stays finite.
    safe_angle = torch.where(small, torch.ones_like(angle), angle)
    ratio = torch.where(small, 0.5 - angle * angle / 48.0, torch.sin(half) / safe_angle)
    return torch.cat([torch.cos(half)[..., None], axis_angle * ratio[..., None]], dim=-1)


def quaternion_to_axis_angle(quaternion: torch.Tensor) -> torch.Tensor:
    q = standardize_quaternion(quaternion)
    xyz = q[..., 1:]
    sin_half, small = _safe_norm(xyz)
    angle = 2.0 * torch.atan2(sin_half, q[..., 0])
    safe_sin = torch.where(small, torch.ones_like(sin_half), sin_half)
    # angle / sin(angle/2) -> 2 / w as the angle goes to zero (w > 0 after standardising).
    ratio = torch.where(small, 2.0 / q[..., 0].clamp_min(1e-6), angle / safe_sin)
    return xyz * ratio[..., None]


def standardize_quaternion(quaternion: torch.Tensor) -> torch.Tensor:
    """Unit quaternion with w >= 0 (q and -q are the same rotation)."""
    q = quaternion / quaternion.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    return torch.where(q[..., :1] < 0, -q, q)


def quaternion_to_matrix(quaternion: torch.Tensor) -> torch.Tensor:
    q = quaternion / quaternion.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    w, x, y, z = q.unbind(-1)
    rows = [
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ]
    return torch.stack(rows, dim=-1).reshape(q.shape[:-1] + (3, 3))


def matrix_to_quaternion(matrix: torch.Tensor) -> torch.Tensor:
    """Shepperd's method: build the quaternion from its largest component, so it is exact at
    180 degrees where w is zero."""
    m = matrix
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    # 4 * (w^2, x^2, y^2, z^2)
    four_sq = torch.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22,
                           1 - m00 + m11 - m22, 1 - m00 - m11 + m22], dim=-1)
    biggest = four_sq.argmax(dim=-1, keepdim=True)
    two_abs = torch.sqrt(four_sq.clamp_min(1e-12))  # 2 * |component|
    d21, d02, d10 = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    s21, s02, s10 = m[..., 2, 1] + m[..., 1, 2], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 0] + m[..., 0, 1]
    # Each row is 4 * component * q, built from the matrix entries that are products with it.
    candidates = torch.stack([
        torch.stack([four_sq[..., 0], d21, d02, d10], -1),
        torch.stack([d21, four_sq[..., 1], s10, s02], -1),
        torch.stack([d02, s10, four_sq[..., 2], s21], -1),
        torch.stack([d10, s02, s21, four_sq[..., 3]], -1),
    ], dim=-2) / (2.0 * two_abs[..., None])
    index = biggest[..., None].expand(biggest.shape[:-1] + (1, 4))
    return standardize_quaternion(candidates.gather(-2, index).squeeze(-2))


def axis_angle_to_matrix(axis_angle: torch.Tensor) -> torch.Tensor:
    return quaternion_to_matrix(axis_angle_to_quaternion(axis_angle))


def rotation_about(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """[..., 3, 3] rotations by `angle` [...] radians about the unit `axis` [..., 3]: Rodrigues'
    formula, a third of the operations of axis_angle_to_matrix's way through a quaternion (the
    motion cleanup's IK makes four of them a generation)."""
    cos, sin = torch.cos(angle)[..., None, None], torch.sin(angle)[..., None, None]
    x, y, z = axis.unbind(-1)
    zero = torch.zeros_like(x)
    cross = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).unflatten(-1, (3, 3))
    identity = torch.eye(3, dtype=axis.dtype, device=axis.device)
    return cos * identity + sin * cross + (1 - cos) * (axis[..., :, None] * axis[..., None, :])


def matrix_to_axis_angle(matrix: torch.Tensor) -> torch.Tensor:
    return quaternion_to_axis_angle(matrix_to_quaternion(matrix))


def matrix_to_6d(matrix: torch.Tensor) -> torch.Tensor:
    """The first two rows of the matrix, flattened to 6 numbers."""
    return matrix[..., :2, :].reshape(matrix.shape[:-2] + (6,))


def rotation_6d_to_matrix(six_d: torch.Tensor) -> torch.Tensor:
    """Gram-Schmidt on the two stored rows; the third row is their cross product."""
    a, b = six_d[..., :3], six_d[..., 3:]
    row0 = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    b = b - (row0 * b).sum(-1, keepdim=True) * row0
    row1 = b / b.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    row2 = torch.cross(row0, row1, dim=-1)
    return torch.stack([row0, row1, row2], dim=-2)


def quaternion_multiply(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], dim=-1)


def yaw_matrix(yaw: torch.Tensor) -> torch.Tensor:
    """Rotation about +Y by `yaw` radians; it turns +Z towards +X for positive yaw."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    zero, one = torch.zeros_like(yaw), torch.ones_like(yaw)
    return torch.stack([c, zero, s, zero, one, zero, -s, zero, c], dim=-1).reshape(yaw.shape + (3, 3))


def heading_of(matrix: torch.Tensor) -> torch.Tensor:
    """Yaw of the rotated +Z axis on the ground plane, in radians (-pi, pi]."""
    forward = matrix[..., :, 2]
    return torch.atan2(forward[..., 0], forward[..., 2])


def wrap_angle(angle: torch.Tensor) -> torch.Tensor:
    """Wrap radians into [-pi, pi)."""
    return torch.remainder(angle + torch.pi, 2 * torch.pi) - torch.pi

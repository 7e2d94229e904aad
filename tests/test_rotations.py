import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from smgdiff.rotations import (axis_angle_to_matrix, axis_angle_to_quaternion, heading_of, matrix_to_6d,
                               matrix_to_axis_angle, matrix_to_quaternion, quaternion_multiply,
                               quaternion_to_axis_angle, quaternion_to_matrix, rotation_6d_to_matrix,
                               standardize_quaternion, wrap_angle, yaw_matrix)

# Float64 so the round trips can be checked tightly; float32 behaviour is the same code.
DTYPE = torch.float64

AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0),
        "diagonal": (1 / math.sqrt(3), 1 / math.sqrt(3), 1 / math.sqrt(3))}



def tensor(values) -> torch.Tensor:
    return torch.tensor(values, dtype=DTYPE)


vectors = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(tensor)
angles = st.floats(-10.0, 10.0)


def random_axis_angle(count: int, generator: torch.Generator, max_angle: float = math.pi - 1e-3):
    """Random axes with angles uniform in [0, max_angle), so axis-angle is unique."""
    axis = torch.randn(count, 3, generator=generator, dtype=DTYPE)
    axis = axis / axis.norm(dim=-1, keepdim=True)
    return axis * torch.rand(count, 1, generator=generator, dtype=DTYPE) * max_angle


def assert_rotation(matrix: torch.Tensor, atol: float = 1e-6):
    identity = torch.eye(3, dtype=matrix.dtype).expand_as(matrix)
    torch.testing.assert_close(matrix @ matrix.transpose(-1, -2), identity, atol=atol, rtol=0)
    determinant = torch.linalg.det(matrix)
    torch.testing.assert_close(determinant, torch.ones_like(determinant), atol=atol, rtol=0)


def test_round_trips_on_random_rotations():
    axis_angle = random_axis_angle(1000, torch.Generator().manual_seed(0))
    quaternion = axis_angle_to_quaternion(axis_angle)
    matrix = quaternion_to_matrix(quaternion)
    assert_rotation(matrix)
    torch.testing.assert_close(quaternion_to_axis_angle(quaternion), axis_angle)
    torch.testing.assert_close(matrix_to_quaternion(matrix), standardize_quaternion(quaternion))
    torch.testing.assert_close(matrix_to_axis_angle(matrix), axis_angle)
    torch.testing.assert_close(rotation_6d_to_matrix(matrix_to_6d(matrix)), matrix)


@settings(max_examples=200, deadline=None)
@given(vectors)
def test_matrix_round_trip_any_axis_angle(axis_angle):
    """Any vector (angles past pi too) gives a rotation that survives every conversion."""
    matrix = axis_angle_to_matrix(axis_angle * 4)
    assert_rotation(matrix)
    torch.testing.assert_close(axis_angle_to_matrix(matrix_to_axis_angle(matrix)), matrix)
    torch.testing.assert_close(quaternion_to_matrix(matrix_to_quaternion(matrix)), matrix)
    torch.testing.assert_close(rotation_6d_to_matrix(matrix_to_6d(matrix)), matrix)


@settings(max_examples=200, deadline=None)
@given(vectors, vectors)
def test_6d_of_any_input_decodes_to_a_rotation(a, b):
    if torch.linalg.cross(a, b).norm() < 1e-3:  # (near) parallel rows carry no second axis
        return
    matrix = rotation_6d_to_matrix(torch.cat([a, b]))
    assert_rotation(matrix)
    # Gram-Schmidt keeps the first row's direction.
    torch.testing.assert_close(matrix[0], a / a.norm())


def test_6d_decoding_of_non_orthogonal_batch():
    six_d = torch.randn(4, 5, 6, generator=torch.Generator().manual_seed(1), dtype=DTYPE) * 3
    assert_rotation(rotation_6d_to_matrix(six_d))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("angle", [0.0, math.pi])
@pytest.mark.parametrize("axis", AXES.values(), ids=AXES.keys())
def test_no_nan_values_or_gradients_at_zero_and_180_degrees(axis, angle, dtype):
    axis_angle = (torch.tensor(axis, dtype=dtype) * angle).requires_grad_()
    matrix = axis_angle_to_matrix(axis_angle)
    recovered = matrix_to_axis_angle(matrix)
    torch.testing.assert_close(axis_angle_to_matrix(recovered), matrix, atol=1e-5, rtol=0)
    (matrix.sum() + recovered.sum() + rotation_6d_to_matrix(matrix_to_6d(matrix)).sum()).backward()
    assert torch.isfinite(recovered).all() and torch.isfinite(axis_angle.grad).all()

    matrix = axis_angle_to_matrix(torch.tensor(axis, dtype=dtype) * angle).requires_grad_()
    quaternion = matrix_to_quaternion(matrix)
    (quaternion.sum() + quaternion_to_axis_angle(quaternion).sum()).backward()
    assert torch.isfinite(quaternion).all() and torch.isfinite(matrix.grad).all()


@pytest.mark.parametrize("axis", AXES.values(), ids=AXES.keys())
def test_180_degrees_recovers_the_axis_up_to_sign(axis):
    recovered = matrix_to_axis_angle(axis_angle_to_matrix(tensor(axis) * math.pi))
    assert torch.isclose(recovered.norm(), tensor(math.pi))
    assert torch.isclose(recovered.dot(tensor(axis)).abs(), tensor(math.pi))


def test_quaternion_multiply_matches_matrix_product():
    generator = torch.Generator().manual_seed(2)
    a = axis_angle_to_quaternion(random_axis_angle(500, generator))
    b = axis_angle_to_quaternion(random_axis_angle(500, generator))
    torch.testing.assert_close(quaternion_to_matrix(quaternion_multiply(a, b)),
                               quaternion_to_matrix(a) @ quaternion_to_matrix(b))


def test_yaw_turns_forward_towards_plus_x():
    forward = yaw_matrix(tensor(math.pi / 2)) @ tensor([0.0, 0.0, 1.0])
    torch.testing.assert_close(forward, tensor([1.0, 0.0, 0.0]))


@settings(max_examples=200, deadline=None)
@given(angles)
def test_heading_of_yaw_matrix_is_the_yaw(yaw):
    yaw = tensor(yaw)
    torch.testing.assert_close(torch.cos(heading_of(yaw_matrix(yaw)) - yaw), tensor(1.0))
    torch.testing.assert_close(yaw_matrix(yaw), axis_angle_to_matrix(tensor([0.0, 1.0, 0.0]) * yaw))


@settings(max_examples=200, deadline=None)
@given(angles, vectors)
def test_yaw_adds_to_the_heading_of_any_pose(yaw, axis_angle):
    matrix = axis_angle_to_matrix(axis_angle)
    if matrix[[0, 2], 2].norm() < 1e-3:  # forward points straight up or down: no heading
        return
    yaw = tensor(yaw)
    turned = heading_of(yaw_matrix(yaw) @ matrix)
    assert wrap_angle(turned - heading_of(matrix) - yaw).abs() < 1e-6


@settings(max_examples=300, deadline=None)
@given(st.floats(-100.0, 100.0))
def test_wrap_angle(angle):
    wrapped = wrap_angle(tensor(angle))
    assert -math.pi <= wrapped < math.pi
    turns = (angle - wrapped) / (2 * math.pi)
    assert abs(turns - round(float(turns))) < 1e-9


def test_wrap_angle_of_pi_is_minus_pi():
    assert wrap_angle(tensor(math.pi)) == -math.pi

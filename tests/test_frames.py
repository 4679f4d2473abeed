"""deepgait_warp.frames: the one definition of rotations, yaw and world<->base."""

import math

import torch

from deepgait_warp import frames


def _rpy(n=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    rpy = (torch.rand(n, 3, generator=g, dtype=torch.float64) * 2 - 1) * torch.tensor([0.8, 0.8, math.pi])
    return rpy


def test_rpy_matrix_round_trip_and_orthonormal():
    rpy = _rpy()
    rot = frames.rpy_to_matrix(rpy)
    assert torch.allclose(rot @ rot.transpose(1, 2), torch.eye(3, dtype=rot.dtype).expand(64, 3, 3), atol=1e-12)
    assert torch.allclose(torch.linalg.det(rot), torch.ones(64, dtype=rot.dtype), atol=1e-12)
    assert torch.allclose(frames.matrix_to_rpy(rot), rpy, atol=1e-12)
    assert torch.allclose(frames.yaw_of_matrix(rot), rpy[:, 2], atol=1e-12)


def test_quaternions_agree_with_matrices():
    rpy = _rpy(seed=1)
    rot = frames.rpy_to_matrix(rpy)
    assert torch.allclose(frames.quat_to_matrix(frames.rpy_to_quat(rpy)), rot, atol=1e-12)
    # An unnormalised quaternion is the same rotation.
    assert torch.allclose(frames.quat_to_matrix(3.0 * frames.rpy_to_quat(rpy)), rot, atol=1e-12)
    yaw = rpy[:, 2]
    yaw_only = torch.stack([torch.zeros_like(yaw), torch.zeros_like(yaw), yaw], -1)
    assert torch.allclose(frames.yaw_to_quat(yaw), frames.rpy_to_quat(yaw_only), atol=1e-12)


def test_world_base_are_inverse_with_rotation_first():
    rot = frames.rpy_to_matrix(_rpy(seed=2))
    v = torch.randn(64, 3, dtype=torch.float64)
    vk = torch.randn(64, 5, 3, dtype=torch.float64)
    assert torch.allclose(frames.world_to_base(rot, v), torch.einsum("nji,nj->ni", rot, v), atol=1e-12)
    assert torch.allclose(frames.base_to_world(rot, frames.world_to_base(rot, v)), v, atol=1e-12)
    assert torch.allclose(frames.base_to_world(rot, frames.world_to_base(rot, vk)), vk, atol=1e-12)
    # The K-vector form agrees with the single-vector form row by row.
    assert torch.allclose(frames.world_to_base(rot, vk)[:, 3], frames.world_to_base(rot, vk[:, 3]), atol=1e-12)


def test_heading_helpers_match_the_yaw_matrix():
    yaw = _rpy(seed=3)[:, 2]
    rz = frames.rpy_to_matrix(torch.stack([torch.zeros_like(yaw), torch.zeros_like(yaw), yaw], -1))
    xy = torch.randn(64, 4, 2, dtype=torch.float64)
    turned = frames.rotate_xy_by_yaw(xy, yaw)
    assert torch.allclose(turned, torch.einsum("nij,nkj->nki", rz[:, :2, :2], xy), atol=1e-12)
    assert torch.allclose(frames.rotate_xy_by_yaw(turned, -yaw), xy, atol=1e-12)
    assert torch.allclose(frames.heading_axes(yaw), rz.transpose(1, 2), atol=1e-12)


def test_wrap_angle_range_and_identity():
    a = torch.linspace(-20.0, 20.0, 1001, dtype=torch.float64)
    w = frames.wrap_angle(a)
    assert bool((w >= -math.pi).all()) and bool((w < math.pi).all())
    assert torch.allclose(torch.sin(w), torch.sin(a), atol=1e-12) and torch.allclose(torch.cos(w), torch.cos(a), atol=1e-12)

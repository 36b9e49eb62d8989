"""The forward-kinematics kernel against explicitly computed FK points, and its PSD-ness."""

from __future__ import annotations

import math

import pytest
import torch

from ccgp_torch.gp.fk_kernel import ControlPoints, ForwardKinematicsKernel, load_serial_chain

LINKS = (1.0, 0.8, 0.6)  # planar_arm_3.urdf
# pytorch_kinematics parses a URDF in float32, so 0.8 m arrives as 0.800000012: 1e-6 tolerances.


def planar_points(q: torch.Tensor) -> torch.Tensor:
    """Closed-form FK of the planar arm: base, link1, link2, link3 origins and the tip."""
    angles = torch.cumsum(q, -1)
    joints = [torch.zeros(*q.shape[:-1], 2, dtype=q.dtype)] * 2  # base and link1 share (0, 0)
    for i, length in enumerate(LINKS):
        step = length * torch.stack([torch.cos(angles[..., i]), torch.sin(angles[..., i])], -1)
        joints.append(joints[-1] + step)
    xy = torch.stack(joints, -2)  # (..., 5, 2)
    return torch.cat([xy, torch.zeros_like(xy[..., :1])], -1).flatten(-2)


@pytest.fixture(scope="module")
def planar():
    return ControlPoints(load_serial_chain("planar_arm_3.urdf", "tip"))


def _q(n: int, joints: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(n, joints, generator=g, dtype=torch.float64) * 2 - 1) * math.pi


def test_control_points_are_the_closed_form_fk(planar):
    q = _q(50, 3, 0)
    torch.testing.assert_close(planar(q), planar_points(q), rtol=0, atol=1e-6)
    # Batched shapes, and a full turn of a joint changes nothing.
    q3 = q.reshape(5, 10, 3)
    assert planar(q3).shape == (5, 10, 15)
    turned = q + torch.tensor([0.0, 0.0, 2 * math.pi], dtype=torch.float64)
    torch.testing.assert_close(planar(turned), planar(q), rtol=0, atol=1e-6)


@pytest.mark.parametrize("base", ["rbf", "rq"])
def test_kernel_is_the_base_kernel_on_explicit_fk_points(planar, base):
    kernel = ForwardKinematicsKernel(planar, base=base).double()
    kernel.base_kernel.lengthscale = 0.7
    a, b = _q(20, 3, 1), _q(30, 3, 2)
    with torch.no_grad():
        got = kernel(a, b).to_dense()
    sq = torch.cdist(planar_points(a), planar_points(b)).square() / 0.7**2
    expected = torch.exp(-0.5 * sq) if base == "rbf" else (1 + sq / (2 * 2.0)) ** -2.0
    torch.testing.assert_close(got, expected, rtol=0, atol=1e-6)
    with torch.no_grad():
        diag = kernel(a, a, diag=True)
    torch.testing.assert_close(diag, torch.ones(20, dtype=torch.float64), rtol=0, atol=1e-6)


def test_extra_points_on_a_link_follow_it():
    chain = load_serial_chain("planar_arm_3.urdf", "tip")
    middle = torch.tensor([[0.3, 0.0, 0.0]])  # halfway along link3
    points = ControlPoints(chain, {"link3": middle})
    q = _q(10, 3, 3)
    explicit = planar_points(q).reshape(10, 5, 3)
    got = points(q).reshape(10, 6, 3)  # link3's origin, then its extra point, then the tip
    torch.testing.assert_close(got[:, 4], (explicit[:, 3] + explicit[:, 4]) / 2, atol=1e-6, rtol=0)


def test_seven_dof_kernel_matrix_is_positive_semidefinite():
    arm = ControlPoints(load_serial_chain("arm_7dof.urdf", "flange"))
    kernel = ForwardKinematicsKernel(arm, base="rq").double()
    q = _q(150, 7, 4)
    with torch.no_grad():
        k = kernel(q, q).to_dense()
    torch.testing.assert_close(k, k.T, rtol=0, atol=1e-6)
    assert float(torch.linalg.eigvalsh(k).min()) > -1e-9
    # Trained in GPyTorch like any kernel: a gradient reaches the lengthscale.
    kernel.base_kernel.raw_lengthscale.grad = None
    kernel(q[:20], q[:20]).to_dense().sum().backward()
    assert kernel.base_kernel.raw_lengthscale.grad is not None

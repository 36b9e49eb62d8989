"""The forward-kinematics kernel (Das & Yip): a base kernel on the robot's control points.

    k(q, q') = k_base(P(q), P(q')),   P(q) = the stacked world positions of control points

Control points are each link frame's origin (the joint origins and the tip) plus, optionally,
points fixed on a link (e.g. on its collision geometry), computed batched with
pytorch_kinematics. Configurations that put the arm in the same place are then close, whatever
their joint angles; DiffCo and Fastron use a rational-quadratic base kernel on such points.
A kernel of a feature map is positive semi-definite whenever the base kernel is.
"""

from __future__ import annotations

from pathlib import Path

import gpytorch
import torch


def load_serial_chain(urdf: str | Path, end_link: str, dtype: torch.dtype = torch.float64):
    """A pytorch_kinematics serial chain from a URDF file (a path, or a name shipped in
    ccgp_torch/robots/urdf, e.g. 'planar_arm_3.urdf')."""
    import pytorch_kinematics as pk

    from ccgp_torch.robots.arm import read_urdf

    return pk.build_serial_chain_from_urdf(read_urdf(urdf), end_link).to(dtype=dtype)


class ControlPoints(torch.nn.Module):
    """q (..., J) -> (..., 3 P): world positions of every link frame's origin and of extra
    points given in link frames (`extra`: link name -> (k, 3) local points)."""

    def __init__(self, chain, extra: dict[str, torch.Tensor] | None = None) -> None:
        super().__init__()
        self.chain = chain
        self.extra = {
            name: torch.as_tensor(p, dtype=torch.float64) for name, p in (extra or {}).items()
        }

    def forward(self, q: torch.Tensor) -> torch.Tensor:
        batch = q.shape[:-1]
        frames = self.chain.forward_kinematics(q.reshape(-1, q.shape[-1]), end_only=False)
        points = []
        for name, transform in frames.items():
            matrix = transform.get_matrix()  # (N, 4, 4)
            points.append(matrix[:, None, :3, 3])
            if name in self.extra:
                local = self.extra[name].to(matrix)
                points.append(local @ matrix[:, :3, :3].transpose(1, 2) + matrix[:, None, :3, 3])
        return torch.cat(points, 1).reshape(*batch, -1)


class ForwardKinematicsKernel(gpytorch.kernels.Kernel):
    """A base kernel (RBF or rational quadratic, isotropic) applied to ControlPoints(q).

    Args:
        control_points: the map q -> stacked positions.
        base: "rbf" or "rq" (rational quadratic; `alpha` fixed at 2 as in DiffCo, p = 2).
    """

    has_lengthscale = False

    def __init__(self, control_points: ControlPoints, base: str = "rbf", **kwargs) -> None:
        super().__init__(**kwargs)
        self.control_points = control_points
        if base == "rbf":
            self.base_kernel = gpytorch.kernels.RBFKernel()
        elif base == "rq":
            self.base_kernel = gpytorch.kernels.RQKernel()
            self.base_kernel.alpha = 2.0
            self.base_kernel.raw_alpha.requires_grad_(False)
        else:
            raise ValueError(f"base kernel must be 'rbf' or 'rq', got {base!r}")

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False, **params):
        p1 = self.control_points(x1)
        p2 = p1 if x2 is x1 else self.control_points(x2)
        return self.base_kernel.forward(p1, p2, diag=diag, **params)

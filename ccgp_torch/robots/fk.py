"""Forward kinematics of a pytorch_kinematics chain, compiled for small CPU batches.

pytorch_kinematics computes FK with a dozen torch ops a call, whose dispatch (~0.4 ms a call
for the Panda) is most of an arm's collision check and GP prediction in the planner's edge
checks, which ask for 2-20 configurations at a time. `CompiledChain` reads the chain's own
precomputed tables (pytorch_kinematics 0.10: each frame's static offset, driving joint, joint
type, axis and parent) once and evaluates the same product in a numba loop.
tests/test_arm.py checks it equals `chain.forward_kinematics` on random configurations.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import torch

FIXED, REVOLUTE, PRISMATIC = 0, 1, 2  # pytorch_kinematics' joint_type_indices


class CompiledChain:
    """(N, J) joint values of a SerialChain's own joints -> (N, F, 4, 4) world transforms of
    all its frames, in the chain's frame order (`names`)."""

    def __init__(self, chain) -> None:
        frames = int(chain._num_frames)
        self.names = [chain.idx_to_frame[i] for i in range(frames)]
        self.state_dim = len(chain.get_joint_parameter_names())
        # Where each of the serial joints lands in the chain's full joint vector (the others
        # stay 0, as SerialChain.forward_kinematics leaves them).
        probe = torch.arange(1, self.state_dim + 1, dtype=chain.dtype)[None]
        _, full = chain.convert_serial_inputs_to_chain_inputs(probe, end_only=False)
        full = torch.as_tensor(full).reshape(-1).round().long().numpy()
        serial_of_full = full - 1  # -1: a joint held at 0
        joint = chain._joint_indices_clamped.cpu().numpy()
        types = chain.joint_type_indices.cpu().numpy()
        self.joint = np.where(types == FIXED, -1, serial_of_full[joint]).astype(np.int64)
        self.types = types.astype(np.int64)
        self.axes = np.ascontiguousarray(chain.axes.cpu().numpy()[joint], dtype=np.float64)
        self.offsets = np.ascontiguousarray(chain._static_offsets.cpu().numpy(), dtype=np.float64)
        self.parents = chain._direct_parent_idx.cpu().numpy().astype(np.int64)
        self.order = np.concatenate([level.cpu().numpy() for level in chain._bfs_levels])

    def __call__(self, q: np.ndarray) -> np.ndarray:
        q = np.ascontiguousarray(q, dtype=np.float64).reshape(-1, self.state_dim)
        return _forward_kinematics(
            q, self.joint, self.types, self.axes, self.offsets, self.parents, self.order
        )


@numba.njit(cache=True)
def _forward_kinematics(q, joint, types, axes, offsets, parents, order):
    """world[f] = world[parent f] @ offset[f] @ motion(q[joint f] about axis[f]). Indices,
    not views, in the loops: each view costs an atomic reference count, and there are a
    dozen a frame."""
    n, frames = q.shape[0], len(joint)
    out = np.empty((n, frames, 4, 4))
    motion = np.empty((4, 4))
    local = np.empty((4, 4))
    for i in range(n):
        for f in order:
            value = q[i, joint[f]] if joint[f] >= 0 else 0.0
            _joint_motion(types[f], value, axes[f, 0], axes[f, 1], axes[f, 2], motion)
            for r in range(4):  # local <- offset[f] @ motion (numba's @ calls BLAS: slower)
                for c in range(4):
                    local[r, c] = (
                        offsets[f, r, 0] * motion[0, c] + offsets[f, r, 1] * motion[1, c]
                        + offsets[f, r, 2] * motion[2, c] + offsets[f, r, 3] * motion[3, c]
                    )  # fmt: skip
            parent = parents[f]
            for r in range(4):  # out[i, f] <- out[i, parent] @ local
                for c in range(4):
                    if parent < 0:
                        out[i, f, r, c] = local[r, c]
                    else:
                        out[i, f, r, c] = (
                            out[i, parent, r, 0] * local[0, c] + out[i, parent, r, 1] * local[1, c]
                            + out[i, parent, r, 2] * local[2, c]
                            + out[i, parent, r, 3] * local[3, c]
                        )  # fmt: skip
    return out


@numba.njit(cache=True)
def _joint_motion(kind, value, x, y, z, out):
    """out <- a joint's (4, 4) motion: Rodrigues' rotation by `value` about the axis (x, y, z)
    for a revolute joint, a translation by `value` along it for a prismatic one, else the
    identity (written in place: an allocation per frame was a fifth of the FK's time)."""
    out[:] = 0.0
    out[0, 0] = out[1, 1] = out[2, 2] = out[3, 3] = 1.0
    if kind == REVOLUTE:
        c, s = math.cos(value), math.sin(value)
        t = 1.0 - c
        out[0, 0], out[0, 1], out[0, 2] = t * x * x + c, t * x * y - s * z, t * x * z + s * y
        out[1, 0], out[1, 1], out[1, 2] = t * x * y + s * z, t * y * y + c, t * y * z - s * x
        out[2, 0], out[2, 1], out[2, 2] = t * x * z - s * y, t * y * z + s * x, t * z * z + c
    elif kind == PRISMATIC:
        out[0, 3], out[1, 3], out[2, 3] = x * value, y * value, z * value

r"""What the compiled walk (compiled_walk.py) reads of an arm, and the local rate of an arm's
clearance that lets it certify longer stretches near obstacles.

The walk evaluates an arm's fk features and its geometric prior mean from one FK of its
compiled chain (robots/fk.py) a point, the clearance of an arm made of spheres by
arm_collision.sphere_clearance against a Scene's primitives. `arm_arrays` lays out what those
read, zero-size arrays of the same types where a model has none (one compiled walk for all).

Local rate. CertifiedValidator bounds the clearance's rate along a straight motion
q(t) = a + t step by gamma = sum_j R_j |step_j|, R_j the farthest any geometry beyond joint j
can be from it, the same for every configuration and every part of the arm. Near a
configuration the arm is nearer the axes than that, and the parts near an obstacle are often
not the fastest. For a sphere centre c (revolute joints),
dc/dt = sum_j step_j w_j x (c - o_j), so |dc/dt| <= sum_j |step_j| rho_j(c, q(t)), rho_j the
distance of c from joint j's axis. Joints before j and j itself move c and the axis rigidly
together; each joint k > j moves c about its own axis, so c's position in joint j's frame
is Lipschitz in q_k with constant R_k (the chain's summed link offsets from joint k's origin
plus the centre's offset in its link: `centre_reach`) and
rho_j(c, q(t)) <= rho_j(c, q(t_i)) + sum_{k > j} R_k |step_k| |t - t_i|. So c moves at most
A_c + B |t - t_i| fast, with
    A_c = sum_j |step_j| rho_j(c, q(t_i))          (per point and centre)
    B = sum_j |step_j| sum_{k > j} R_k |step_k|   (`curvature`, per edge).
A term of the clearance changes no faster than its sphere: a sphere against an obstacle is
the obstacle's signed distance at the centre (1-Lipschitz) minus the radius; two spheres are
their centres' distance minus the radii, which the joints moving both together leave
unchanged (their velocities differ by w x (c_a - c_b), orthogonal to c_a - c_b), so only the
joints that move one of them count, each as above. So does their minimum: with
A = max_c A_c (`local_rate`), |d_geom(t) - d_geom(t_i)| <= A tau + B tau^2 / 2 for
|t - t_i| <= tau. (Splitting the terms by value, so that only the spheres near the clearance
count, took 10-15 % fewer points on MotionBenchMaker edges at more cost a point.)
(tests/test_compiled_arm.py checks the bound against dense clearances along motions.)
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ccgp_torch.robots.arm import ArmRobot
from ccgp_torch.worlds import Scene

_INT, _NO_INT, _PAIRS = np.zeros(0, np.int64), np.zeros(1, np.int64), np.zeros((0, 2), np.int64)
_F1, _F2, _F3 = np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3, 3))
_NO_CHAIN = (_INT, _INT, _F2, np.zeros((0, 4, 4)), _INT, _INT)
_NO_SPHERES = (_F2, _F1, _INT, _NO_INT, _INT, _F2, _F1, _PAIRS, _PAIRS, _NO_INT)
_NO_SCENE = (_F2, _F2, _F3, _F2, _F1, _F2, _F1, _F1, _F3)
_NO_RATES = (_INT, _INT, _INT, _F2, _F1)


def made_of_spheres(robot: ArmRobot, world) -> bool:
    """Whether sphere_clearance is the arm's clearance in `world` (spheres in a Scene)."""
    spheres = robot._shape_layout[2]
    return isinstance(world, Scene) and bool(len(spheres)) and bool(spheres.all())


def arm_arrays(features: ArmRobot | None, spheres: ArmRobot | None, scene: Scene | None) -> tuple:
    """(chain, spheres, scene, rates) for the walk: the chain's FK tables (the fk map's arm or
    the sphere arm, which must share their chain), and with a sphere arm and its scene the
    spheres' layout, the scene's obstacle arrays and what `local_rate` and `curvature` read
    (module docstring)."""
    chain: tuple[np.ndarray, ...] = _NO_CHAIN
    layout: tuple[np.ndarray, ...] = _NO_SPHERES
    obstacles: tuple[np.ndarray, ...] = _NO_SCENE
    rates: tuple[np.ndarray, ...] = _NO_RATES
    arm = spheres or features
    if arm is not None:
        c = arm.compiled_chain
        chain = (c.joint, c.types, c.axes, c.offsets, c.parents, c.order)
    if spheres is not None and scene is not None:
        layout, obstacles = spheres._sphere_layout, scene.distance_arrays
        carrier, locals_, _ = spheres._shape_layout
        _, _, moved = spheres.chain_reach()
        joints = spheres.compiled_chain.joint[moved]  # the state coordinate each one turns
        rates = (np.array(moved), joints, carrier, locals_[:, :3, 3], centre_reach(spheres))
    return tuple(tuple(_typed(a) for a in group) for group in (chain, layout, obstacles, rates))


def centre_reach(arm: ArmRobot) -> np.ndarray:
    """(J,) R_k: no sphere centre beyond joint k is farther than R_k from its origin (the
    chain's summed offsets to the centre's link plus its offset there; geometry_reach without
    the radii)."""
    names, along, moved = arm.chain_reach()
    carrier, locals_, _ = arm._shape_layout
    reach = np.zeros(len(moved))
    for frame, local in zip(carrier, locals_, strict=True):
        for k, m in enumerate(moved):
            if frame >= m:
                own = along[frame] - along[m] + float(np.linalg.norm(local[:3, 3]))
                reach[k] = max(reach[k], own)
    return reach


def _typed(array: np.ndarray) -> np.ndarray:
    """Contiguous int64 or float64, the types the walk is compiled for."""
    kind = np.int64 if np.issubdtype(array.dtype, np.integer) else np.float64
    return np.ascontiguousarray(array, dtype=kind)


@numba.njit(cache=True)
def origins(frames, inv_ls):
    """(m, F, 4, 4) link frames -> (m, 3F) their origins times 1 / lengthscale (the fk map)."""
    m, count = frames.shape[0], frames.shape[1]
    out = np.empty((m, 3 * count))
    for i in range(m):
        for f in range(count):
            for r in range(3):
                out[i, 3 * f + r] = frames[i, f, r, 3] * inv_ls[3 * f + r]
    return out


@numba.njit(cache=True)
def local_rate(frames, step, axes, moved, joints, carrier, offsets):
    """(m, F, 4, 4) frames at points of a straight motion `step` (J,) -> (m,) A = max_c A_c
    of the module docstring, A_c = sum_j |step_j| rho_j(c) over the joints j that centre c
    lies beyond (carrier frame index >= moved[j]; joint j turns state coordinate
    joints[j]); `axes`: each frame's joint axis in its own frame, which the joint's rotation
    leaves in place."""
    m, count, joints_count = frames.shape[0], len(carrier), len(moved)
    out = np.zeros(m)
    axis, origin = np.empty((joints_count, 3)), np.empty((joints_count, 3))
    for i in range(m):
        for j in range(joints_count):  # each joint's axis and origin in the world, once
            f = moved[j]
            for r in range(3):
                axis[j, r] = (
                    frames[i, f, r, 0] * axes[f, 0] + frames[i, f, r, 1] * axes[f, 1]
                    + frames[i, f, r, 2] * axes[f, 2]
                )  # fmt: skip
                origin[j, r] = frames[i, f, r, 3]
        for s in range(count):  # indices, not views (each view costs a reference count)
            f, p0, p1, p2 = carrier[s], offsets[s, 0], offsets[s, 1], offsets[s, 2]
            c0 = frames[i, f, 0, 0] * p0 + frames[i, f, 0, 1] * p1 + frames[i, f, 0, 2] * p2
            c1 = frames[i, f, 1, 0] * p0 + frames[i, f, 1, 1] * p1 + frames[i, f, 1, 2] * p2
            c2 = frames[i, f, 2, 0] * p0 + frames[i, f, 2, 1] * p1 + frames[i, f, 2, 2] * p2
            c0, c1, c2 = c0 + frames[i, f, 0, 3], c1 + frames[i, f, 1, 3], c2 + frames[i, f, 2, 3]
            rate = 0.0
            for j in range(joints_count):
                if carrier[s] < moved[j]:
                    break  # joints in chain order: the later ones do not move this centre
                d0, d1, d2 = c0 - origin[j, 0], c1 - origin[j, 1], c2 - origin[j, 2]
                along = d0 * axis[j, 0] + d1 * axis[j, 1] + d2 * axis[j, 2]
                off = d0 * d0 + d1 * d1 + d2 * d2 - along * along
                rate += abs(step[joints[j]]) * math.sqrt(max(off, 0.0))
            out[i] = max(out[i], rate)
    return out


@numba.njit(cache=True)
def curvature(step, joints, reach):
    """B of the module docstring: sum_j |step_j| sum_{k > j} R_k |step_k| (joint k turns
    state coordinate joints[k], in the chain's order)."""
    total, before = 0.0, 0.0
    for k in range(len(joints)):
        turn = abs(step[joints[k]])
        total += before * reach[k] * turn
        before += turn
    return total

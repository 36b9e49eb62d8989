r"""What the compiled walk (compiled_walk.py) reads of an arm, the local rate of an arm's
clearance that lets it certify longer stretches near obstacles, and the screen by which the
compiled executions skip most of an arm's collision checks.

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

Screen. The compiled executions (compiled_executions.py) check an arm's configuration only
when a bound says it may collide (`unsure`): along the straight motion from a configuration w
to q, the clearance changes by at most A + B / 2 (the local rate above at tau = 1, with
A <= sum_j |q_j - w_j| max_c rho_j(c, w), each sphere centre's distance from joint j's axis
at w: `axis_reach`), so clearance(q) >= clearance(w) - that. With w on a dense reference
near the step's target (SPLIT points a waypoint segment, their clearances and axis reaches
computed once a call: `dense_reference`), most configurations of a path that keeps a few
centimetres clear need no FK. (The global rate, sum_j R_j |dq_j| with R_j the farthest any
centre beyond joint j can be from it in any configuration, is about twice as large for the
Panda's first joints: R 1.11 m, axis reach 0.67 and 0.57 m median along the Panda
tutorial's path.)
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ccgp_torch.robots.arm import ArmRobot
from ccgp_torch.robots.arm_collision import sphere_clearance, sphere_collides
from ccgp_torch.robots.fk import _forward_kinematics
from ccgp_torch.worlds import Scene

SPLIT = 8  # points of the dense reference an arm's waypoint segment (the screen)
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
def axis_reach(frames, axes, moved, joints, carrier, offsets, dim):
    """(m, F, 4, 4) frames -> (m, dim) for each state coordinate joints[j]: the farthest any
    sphere centre beyond joint j lies from its axis, max_c rho_j(c). For any straight motion
    `step` from that configuration, A <= sum_j |step_j| axis_reach_j (each A_c of the module
    docstring is a sum of such terms), which needs no FK of the step: what the compiled
    executions screen a step's configurations with (compiled_executions.py)."""
    m, count, joints_count = frames.shape[0], len(carrier), len(moved)
    out = np.zeros((m, dim))
    for i in range(m):
        for j in range(joints_count):
            f = moved[j]
            a0 = frames[i, f, 0, 0] * axes[f, 0] + frames[i, f, 0, 1] * axes[f, 1]
            a1 = frames[i, f, 1, 0] * axes[f, 0] + frames[i, f, 1, 1] * axes[f, 1]
            a2 = frames[i, f, 2, 0] * axes[f, 0] + frames[i, f, 2, 1] * axes[f, 1]
            a0 += frames[i, f, 0, 2] * axes[f, 2]
            a1 += frames[i, f, 1, 2] * axes[f, 2]
            a2 += frames[i, f, 2, 2] * axes[f, 2]
            for s in range(count):
                g = carrier[s]
                if g < f:
                    continue  # a centre before joint j: the joint does not move it
                p0, p1, p2 = offsets[s, 0], offsets[s, 1], offsets[s, 2]
                d0 = frames[i, g, 0, 0] * p0 + frames[i, g, 0, 1] * p1 + frames[i, g, 0, 2] * p2
                d1 = frames[i, g, 1, 0] * p0 + frames[i, g, 1, 1] * p1 + frames[i, g, 1, 2] * p2
                d2 = frames[i, g, 2, 0] * p0 + frames[i, g, 2, 1] * p1 + frames[i, g, 2, 2] * p2
                d0 += frames[i, g, 0, 3] - frames[i, f, 0, 3]
                d1 += frames[i, g, 1, 3] - frames[i, f, 1, 3]
                d2 += frames[i, g, 2, 3] - frames[i, f, 2, 3]
                along = d0 * a0 + d1 * a1 + d2 * a2
                off = math.sqrt(max(d0 * d0 + d1 * d1 + d2 * d2 - along * along, 0.0))
                out[i, joints[j]] = max(out[i, joints[j]], off)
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


@numba.njit(cache=True)
def arm_collides(states, arm):
    """Whether any of the (m, J) configurations of the sphere arm collides, its clearance
    below zero (arm_collision.sphere_collides; `arm`: arm_arrays' chain, spheres, scene and
    rates)."""
    return sphere_collides(_forward_kinematics(states, *arm[0]), *arm[1], *arm[2])


@numba.njit(cache=True)
def dense_reference(waypoints, arm):
    """((P, J), (P,), (P, J)) SPLIT points a waypoint segment of the reference path, the
    arm's clearance and its axis reach at each: what `unsure` bounds the clearance from."""
    points = np.empty(((len(waypoints) - 1) * SPLIT + 1, waypoints.shape[1]))
    for k in range(len(waypoints) - 1):
        for i in range(SPLIT):
            for j in range(waypoints.shape[1]):
                step = waypoints[k + 1, j] - waypoints[k, j]
                points[k * SPLIT + i, j] = waypoints[k, j] + (i / SPLIT) * step
    for j in range(waypoints.shape[1]):
        points[-1, j] = waypoints[-1, j]
    frames = _forward_kinematics(points, *arm[0])
    clearances = sphere_clearance(frames, *arm[1], *arm[2])
    moved, joints, carrier, offsets = arm[3][:4]
    reach = axis_reach(frames, arm[0][2], moved, joints, carrier, offsets, waypoints.shape[1])
    return points, clearances, reach


@numba.njit(cache=True, inline="always")
def sample_count(a, b, check_spacing):
    """How many configurations ArmRobot.swept_clearance checks on the motion a -> b."""
    step = 0.0
    for j in range(len(a)):
        step = max(step, abs(b[j] - a[j]))
    return max(2, int(math.ceil(step / check_spacing)) + 1)


@numba.njit(cache=True, inline="always")
def unsure(a, b, begin, count, target, dense, clearances, reach, joints, centre_reach, hint, out):
    """The configurations begin..count-1 of the `count` of the sampled check of the arm's
    motion a -> b that the dense reference cannot clear, written to out[:n]; n. A
    configuration q is clear if some point w of the reference near the step's target has
    clearance(w) > A + B / 2 for the motion w -> q (module docstring; `reach`: the dense
    points' axis reaches). The scan of w starts where the last configuration's w was plus
    the last advance (hint[0], hint[1]: consecutive configurations move along the reference
    at a steady pace) and goes outward from there, so that most configurations take one
    test; it covers every w near the target, so the verdict does not depend on the order."""
    low = max(0, (target - 2) * SPLIT)
    high = min(len(dense), (target + 1) * SPLIT + 1)
    kept = 0
    for i in range(begin, count):
        t = i / (count - 1)
        for j in range(len(a)):
            out[kept, j] = a[j] + t * (b[j] - a[j])
        guess = min(max(hint[0] + hint[1], low), high - 1)
        clear = False
        for n in range(2 * (high - low)):
            w = guess + (n + 1) // 2 if n % 2 else guess - n // 2
            if w < low or w >= high:
                continue
            linear, bend, before = 0.0, 0.0, 0.0
            for k in range(len(joints)):  # A's bound and B (curvature), in chain order
                j = joints[k]
                turn = abs(out[kept, j] - dense[w, j])
                linear += reach[w, j] * turn
                bend += before * centre_reach[k] * turn
                before += turn
            if clearances[w] > linear + 0.5 * bend:
                clear, hint[1], hint[0] = True, w - hint[0], w
                break
        if not clear:
            kept += 1
    return kept

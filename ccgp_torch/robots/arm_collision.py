"""The arm's collision geometry: FCL's signed-distance request, bounding radii of the URDF's
primitives, and the compiled clearance of an arm made of spheres (the MotionBenchMaker Panda)
against a Scene's primitives and itself. ArmRobot (robots/arm.py) holds the kinematics and
lays its geometry out for these."""

from __future__ import annotations

import math

import fcl
import numba
import numpy as np

from ccgp_torch.worlds.scene import distances_into, least_distance


def distance_request() -> fcl.DistanceRequest:
    """Signed distance by FCL's own GJK/EPA (GST_INDEP: ~3x closer to the truth on cylinders
    than libccd, 1e-4 m against 4e-4 m in tests/test_arm.py, at the same cost)."""
    return fcl.DistanceRequest(
        enable_signed_distance=True, gjk_solver_type=fcl.GJKSolverType.GST_INDEP
    )


def bounding_radius(shape) -> float:
    """Radius of a sphere about the shape's centre that encloses it."""
    if isinstance(shape, fcl.Box):
        return float(np.linalg.norm(shape.side)) / 2
    if isinstance(shape, fcl.Cylinder):
        return float(np.hypot(shape.radius, shape.lz / 2))
    return float(shape.radius)


@numba.njit(cache=True)
def sphere_clearance(
    transforms, offsets, radii, members, start, links, ball_offsets, ball_radii, pairs,
    group_pairs, pair_start, box_centers, box_half, box_rotations, sphere_centers,
    sphere_radii, cylinder_centers, cylinder_radii, cylinder_half_lengths, cylinder_rotations,
):  # fmt: skip
    """(N, F, 4, 4) frames -> (N,) `ArmRobot.clearance` of an arm made of spheres
    (ArmRobot._sphere_layout): the least of each sphere's signed distance to each obstacle
    (its centre's minus its radius) and each self pair's centre distance minus both radii.

    Exact, and pruned by each link's bounding ball: a (link, obstacle) or (link, link) bound
    (the ball centre's distance minus the ball radii; the distance is 1-Lipschitz, and a
    ball holds all its link's spheres) is at most every sphere term it covers, so after the
    least bound's terms only the bounds below the least term found are visited, and of a
    link pair's sphere pairs only those whose spheres both come near the other link's ball
    (`_near_other_ball`). (Visiting them in sorted order, which stops sooner, spent more on
    the sort than it saved: 1.7x the time.) Compiled: per edge the planner asks for 2-100
    configurations of 59 spheres, 690 self pairs and a few obstacles, where numpy's per-call
    overhead dominated."""
    n, count = transforms.shape[0], len(offsets)
    groups, obstacles = len(links), len(box_centers) + len(sphere_centers) + len(cylinder_centers)
    out = np.empty(n)
    centres = np.empty((count, 3))
    near = np.empty(count, dtype=np.bool_)
    balls = np.empty((groups, 3))
    bounds = np.empty(groups * obstacles + len(group_pairs))
    ball_bounds = bounds[: groups * obstacles].reshape(groups, obstacles)
    if not len(bounds):  # no obstacle and no self pair: nothing to collide with
        out[:] = np.inf
        return out
    for i in range(n):
        _link_bounds(
            transforms, i, links, ball_offsets, ball_radii, box_centers, box_half,
            box_rotations, sphere_centers, sphere_radii, cylinder_centers, cylinder_radii,
            cylinder_half_lengths, cylinder_rotations, balls, ball_bounds,
        )  # fmt: skip
        for g in range(groups):
            for m in range(start[g], start[g + 1]):
                _place(transforms, i, links[g], offsets, members[m], centres, members[m])
        for p in range(len(group_pairs)):
            a, b = group_pairs[p, 0], group_pairs[p, 1]
            gap = _norm(balls, a, b) - ball_radii[a] - ball_radii[b]
            bounds[groups * obstacles + p] = gap
        least = np.argmin(bounds)
        best = np.inf
        for visit in range(len(bounds) + 1):
            index = least if visit == 0 else visit - 1
            if (visit and index == least) or bounds[index] >= best:
                continue
            if index < groups * obstacles:
                g, o = index // obstacles, index % obstacles
                nearest = least_distance(
                    centres, members, start[g], start[g + 1], radii, o, box_centers, box_half,
                    box_rotations, sphere_centers, sphere_radii, cylinder_centers,
                    cylinder_radii, cylinder_half_lengths, cylinder_rotations,
                )  # fmt: skip
                best = min(best, nearest)
            else:
                p = index - groups * obstacles
                if not _near_other_ball(
                    centres, group_pairs, p, members, start, radii, balls, ball_radii, best, near
                ):
                    continue
                for q in range(pair_start[p], pair_start[p + 1]):
                    a, b = pairs[q, 0], pairs[q, 1]
                    if near[a] and near[b]:
                        best = min(best, _norm(centres, a, b) - radii[a] - radii[b])
        out[i] = best
    return out


@numba.njit(cache=True)
def sphere_collides(
    transforms, offsets, radii, members, start, links, ball_offsets, ball_radii, pairs,
    group_pairs, pair_start, box_centers, box_half, box_rotations, sphere_centers,
    sphere_radii, cylinder_centers, cylinder_radii, cylinder_half_lengths, cylinder_rotations,
):  # fmt: skip
    """Whether any of the (N, F, 4, 4) configurations collides, sphere_clearance < 0 (its
    arguments), decided with fewer terms: a bound at least zero covers terms at least zero,
    so only the bounds below zero are visited, a link's sphere centres are placed only when
    one is, and the first negative term ends the search. (What an execution's check needs:
    with most configurations a few millimetres clear, the least term costs more than this.)"""
    groups, obstacles = len(links), len(box_centers) + len(sphere_centers) + len(cylinder_centers)
    centres, near = np.empty((len(offsets), 3)), np.empty(len(offsets), dtype=np.bool_)
    balls, ball_bounds = np.empty((groups, 3)), np.empty((groups, obstacles))
    placed = np.zeros(groups, dtype=np.bool_)
    for i in range(transforms.shape[0]):
        _link_bounds(
            transforms, i, links, ball_offsets, ball_radii, box_centers, box_half,
            box_rotations, sphere_centers, sphere_radii, cylinder_centers, cylinder_radii,
            cylinder_half_lengths, cylinder_rotations, balls, ball_bounds,
        )  # fmt: skip
        placed[:] = False
        for g in range(groups):
            for o in range(obstacles):
                if ball_bounds[g, o] >= 0.0:
                    continue
                _place_group(transforms, i, g, links, members, start, offsets, centres, placed)
                least = least_distance(
                    centres, members, start[g], start[g + 1], radii, o, box_centers, box_half,
                    box_rotations, sphere_centers, sphere_radii, cylinder_centers,
                    cylinder_radii, cylinder_half_lengths, cylinder_rotations,
                )  # fmt: skip
                if least < 0.0:
                    return True
        for p in range(len(group_pairs)):
            a, b = group_pairs[p, 0], group_pairs[p, 1]
            if _norm(balls, a, b) - ball_radii[a] - ball_radii[b] >= 0.0:
                continue
            _place_group(transforms, i, a, links, members, start, offsets, centres, placed)
            _place_group(transforms, i, b, links, members, start, offsets, centres, placed)
            if not _near_other_ball(
                centres, group_pairs, p, members, start, radii, balls, ball_radii, 0.0, near
            ):
                continue
            for q in range(pair_start[p], pair_start[p + 1]):
                u, v = pairs[q, 0], pairs[q, 1]
                if near[u] and near[v] and _norm(centres, u, v) - radii[u] - radii[v] < 0.0:
                    return True
    return False


@numba.njit(cache=True, inline="always")
def _link_bounds(
    frames, i, links, ball_offsets, ball_radii, box_centers, box_half, box_rotations,
    sphere_centers, sphere_radii, cylinder_centers, cylinder_radii, cylinder_half_lengths,
    cylinder_rotations, balls, out,
):  # fmt: skip
    """balls <- each link's bounding ball centre in configuration i; out[g, o] <- the bound
    of link g against obstacle o (the ball centre's signed distance minus its radius)."""
    for g in range(len(links)):
        _place(frames, i, links[g], ball_offsets, g, balls, g)
    distances_into(
        balls, box_centers, box_half, box_rotations, sphere_centers, sphere_radii,
        cylinder_centers, cylinder_radii, cylinder_half_lengths, cylinder_rotations, out,
    )  # fmt: skip
    for g in range(len(links)):
        for o in range(out.shape[1]):
            out[g, o] -= ball_radii[g]


@numba.njit(cache=True, inline="always")
def _near_other_ball(
    centres, group_pairs, p, members, start, radii, balls, ball_radii, below, near
):  # fmt: skip
    """near[k] <- whether sphere k of group pair p's links may come within `below` of the
    other link's spheres: its own bound against the other link's ball (centre distance minus
    both radii) is below it. Each such bound is at most every pair term of the sphere (the
    ball holds the other link's spheres), so a pair of a sphere not near is at least `below`.
    Returns whether both links have a sphere near: else no pair of theirs comes within
    `below`. (The Panda's forearm ball overlaps the hand's and a wrist link's in most
    configurations: each check went through 322 sphere pairs, near bookshelf shelves none of
    them near. With this, sphere_collides took 0.75x and sphere_clearance 0.88x the time on
    2000 configurations near bookshelf_small paths, the same answers.)"""
    both = True
    for side in range(2):
        g, other = group_pairs[p, side], group_pairs[p, 1 - side]
        some = False
        for m in range(start[g], start[g + 1]):
            k = members[m]
            gap = (
                (centres[k, 0] - balls[other, 0]) ** 2
                + (centres[k, 1] - balls[other, 1]) ** 2
                + (centres[k, 2] - balls[other, 2]) ** 2
            )
            near[k] = math.sqrt(gap) - radii[k] - ball_radii[other] < below
            some = some or near[k]
        both = both and some
    return both


@numba.njit(cache=True)
def _place_group(frames, i, g, links, members, start, offsets, centres, placed):
    """Place link group g's sphere centres of configuration i, once (placed[g])."""
    if not placed[g]:
        for m in range(start[g], start[g + 1]):
            _place(frames, i, links[g], offsets, members[m], centres, members[m])
        placed[g] = True


@numba.njit(cache=True)
def _place(frames, i, frame, offsets, k, out, row):
    """out[row] <- the world position of offsets[k] in frame `frame` of configuration i.
    Indices, not views, throughout the clearance: each view costs an atomic reference count
    (a tenth of the walk's time went to them)."""
    for r in range(3):
        out[row, r] = (
            frames[i, frame, r, 0] * offsets[k, 0] + frames[i, frame, r, 1] * offsets[k, 1]
            + frames[i, frame, r, 2] * offsets[k, 2] + frames[i, frame, r, 3]
        )  # fmt: skip


@numba.njit(cache=True)
def _norm(points, a, b):
    """The distance between points[a] and points[b]."""
    return math.sqrt(
        (points[a, 0] - points[b, 0]) ** 2
        + (points[a, 1] - points[b, 1]) ** 2
        + (points[a, 2] - points[b, 2]) ** 2
    )

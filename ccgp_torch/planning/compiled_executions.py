"""The compiled executions behind the Monte Carlo path risk (monte_carlo.py): twins of
LinearRobot.track (the linear robot, and an arm's joints, which track with it) and of
DubinsRobot.track (its EKF and path-frame LQR) written for one execution at a time, so that
each stops at its first collision, and the collision checks execute_path makes, for the disc
in a world of boxes and circles (World.segment_distance's sign) and for an arm made of
spheres in a Scene (ArmRobot.swept_clearance: configurations at most check_spacing apart on
each step's straight motion, arm_collision.sphere_clearance).

An arm's configuration is checked only when a bound says it may collide (compiled_arm's
screen).

Per step the tracker, the screen and the checks it cannot spare are an estimate's time
(benchmarks/risk_cost.py), so the loops avoid what costs there: gains without off-diagonal
terms skip them, on long paths the nearest-waypoint search keeps its block bounds from step to
step, the screen's scan starts where the last configuration was cleared plus its advance
(1.1 tests a configuration on the Panda tutorial's path, 3.2 from where it was cleared), the
search and the screen are inlined (numba passes no array reference counts to an inlined
call; with the scan, 1.2-1.4x faster on MotionBenchMaker paths), a step's first
configuration (the last one's end) is not checked again, and the rest are checked for a
collision, not for their clearance (2.0-2.2x faster on MotionBenchMaker paths, the same
executions).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ccgp_torch.planning.compiled_arm import arm_collides, dense_reference, sample_count, unsure

BLOCK = 8  # waypoints per ball of the tracker's nearest-waypoint search
LAZY_BLOCKS = 8  # blocks from which the search keeps its bounds from step to step
LAZY_SLACK = 1e-9  # how far below its lazy bound a block's distance may be (rounding)


@numba.njit(cache=True)
def _box_gap(ax, ay, bx, by, cx, cy, hx, hy):
    """The distance between the segment a-b and the box of centre c, half sizes h (-1 when they
    meet, so that a disc of radius 0 collides there too): Liang-Barsky clipping tests the
    crossing; disjoint, the closest pair has an end of the segment or a corner of the box."""
    dx, dy = bx - ax, by - ay
    low, high = 0.0, 1.0
    for start, step, lo, hi in ((ax, dx, cx - hx, cx + hx), (ay, dy, cy - hy, cy + hy)):
        if step == 0.0:
            if start < lo or start > hi:
                low, high = 1.0, 0.0
        else:
            s0, s1 = (lo - start) / step, (hi - start) / step
            low, high = max(low, min(s0, s1)), min(high, max(s0, s1))
    if low <= high:
        return -1.0
    gap = np.inf
    for px, py in ((ax, ay), (bx, by)):
        qx, qy = max(abs(px - cx) - hx, 0.0), max(abs(py - cy) - hy, 0.0)
        gap = min(gap, math.hypot(qx, qy))
    length2 = dx * dx + dy * dy
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            kx, ky = cx + sx * hx, cy + sy * hy
            s = 0.0 if length2 == 0.0 else ((kx - ax) * dx + (ky - ay) * dy) / length2
            s = min(max(s, 0.0), 1.0)
            gap = min(gap, math.hypot(ax + s * dx - kx, ay + s * dy - ky))
    return gap


@numba.njit(cache=True)
def _segment_collides(ax, ay, bx, by, boxes, half, circles, radii, radius):
    """Whether the robot disc collides anywhere on the segment a-b: World.segment_distance < 0
    (a box's signed distance is below the radius only where the segment comes nearer than it,
    or enters it)."""
    # The segment's bounding box grown by the radius: an obstacle outside it is too far.
    low_x, high_x = min(ax, bx) - radius, max(ax, bx) + radius
    low_y, high_y = min(ay, by) - radius, max(ay, by) + radius
    for j in range(len(boxes)):
        cx, cy, hx, hy = boxes[j, 0], boxes[j, 1], half[j, 0], half[j, 1]
        if cx + hx < low_x or cx - hx > high_x or cy + hy < low_y or cy - hy > high_y:
            continue
        if _box_gap(ax, ay, bx, by, cx, cy, hx, hy) < radius:
            return True
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    for j in range(len(circles)):
        cx, cy, r = circles[j, 0], circles[j, 1], radii[j]
        if cx + r < low_x or cx - r > high_x or cy + r < low_y or cy - r > high_y:
            continue
        s = 0.0 if length2 == 0.0 else ((cx - ax) * dx + (cy - ay) * dy) / length2
        s = min(max(s, 0.0), 1.0)
        if math.hypot(ax + s * dx - cx, ay + s * dy - cy) < r + radius:
            return True
    return False


@numba.njit(cache=True)
def _blocks(waypoints):
    """(B, D) centres and (B,) radii of balls around each BLOCK consecutive waypoints (their
    mean; the farthest of them), for `_nearest` to skip the blocks too far to hold it."""
    count = (len(waypoints) + BLOCK - 1) // BLOCK
    centres, spans = np.zeros((count, waypoints.shape[1])), np.zeros(count)
    for b in range(count):
        block = waypoints[b * BLOCK : (b + 1) * BLOCK]
        for d in range(waypoints.shape[1]):
            centres[b, d] = block[:, d].mean()
        for k in range(len(block)):
            spans[b] = max(spans[b], np.sqrt(np.sum((block[k] - centres[b]) ** 2)))
    return centres, spans


@numba.njit(cache=True, inline="always")
def _nearest(waypoints, centres, spans, x, target, keys, travel):
    """The first index k >= target of the waypoint nearest to x (LinearRobot.track's argmin),
    scanning only the blocks whose ball comes nearer than the best so far.

    Lazily: a block's distance bound r_b = |c_b - x| - span_b, once computed, is kept as
    keys[b] = r_b + travel (travel: how far x has moved in all, since keys were reset), so
    that keys[b] - travel is still a lower bound at a later x (the triangle inequality) and
    far blocks cost a comparison a step, not a distance. A block whose bound cannot rule it
    out gets its exact r_b, and the same test as without the keys decides: the same index,
    exactly (the bound is lowered by LAZY_SLACK against rounding). Empty keys: no bounds kept
    (a path of a few blocks, where keeping them cost more than it saved)."""
    nearest, best, lazy = target, np.inf, len(keys) > 0
    for b in range(target // BLOCK, len(centres)):
        if lazy:
            bound = keys[b] - travel - LAZY_SLACK
            if bound > 0.0 and bound * bound > best * (1.0 + 1e-9):
                continue
        reach = 0.0
        for d in range(len(x)):
            reach += (centres[b, d] - x[d]) ** 2
        reach = math.sqrt(reach) - spans[b]
        if lazy:
            keys[b] = reach + travel
        if reach > 0.0 and reach * reach > best * (1.0 + 1e-9):
            continue  # every waypoint of the block is farther than the best
        for k in range(max(target, b * BLOCK), min((b + 1) * BLOCK, len(waypoints))):
            gap = 0.0
            for d in range(len(x)):
                gap += (waypoints[k, d] - x[d]) ** 2
            if gap < best:
                nearest, best = k, gap
    return nearest


@numba.njit(cache=True)
def _is_diagonal(matrices):
    """Whether every off-diagonal entry of the (..., D, D) `matrices` is exactly zero: then
    `_control` and `_correct` skip them, the same sums exactly (x + 0.0 * y == x) at a
    seventh of the products for an arm's joints."""
    flat = matrices.reshape(-1, matrices.shape[-2], matrices.shape[-1])
    for m in range(flat.shape[0]):
        for d in range(flat.shape[1]):
            for e in range(flat.shape[2]):
                if d != e and flat[m, d, e] != 0.0:
                    return False
    return True


@numba.njit(cache=True, inline="always")
def _control(lqr, diagonal, x_hat, waypoints, target, limit, u):
    """u <- the LQR control toward waypoints[target] from the estimate, clipped to +-limit."""
    for d in range(len(u)):
        if diagonal:
            u[d] = 0.0 - lqr[d, d] * (x_hat[d] - waypoints[target, d])
        else:
            u[d] = 0.0
            for e in range(len(u)):
                u[d] -= lqr[d, e] * (x_hat[e] - waypoints[target, e])
        u[d] = min(max(u[d], -limit), limit)


@numba.njit(cache=True, inline="always")
def _correct(kalman, settled, diagonal, innovation, x_hat):
    """x_hat <- x_hat + K innovation, K the Kalman gain of step `settled`."""
    for d in range(len(x_hat)):
        if diagonal:
            x_hat[d] += kalman[settled, d, d] * innovation[d]
        else:
            for e in range(len(x_hat)):
                x_hat[d] += kalman[settled, d, e] * innovation[e]


@numba.njit(cache=True, inline="always")
def _distance(x, points, k):
    """|x - points[k]|."""
    gap = 0.0
    for d in range(len(x)):
        gap += (x[d] - points[k, d]) ** 2
    return math.sqrt(gap)


@numba.njit(cache=True, inline="always")
def _moved(x, last):
    """|x - last|, and last <- x: how far the nearest-waypoint search's point went."""
    gap = 0.0
    for d in range(len(x)):
        gap += (x[d] - last[d]) ** 2
        last[d] = x[d]
    return math.sqrt(gap)


@numba.njit(cache=True)
def tracked_trials(
    waypoints, lqr, kalman, noise, max_steps, trials, rng, planar, arm, check_spacing
):
    """(trials,) the first colliding step of each execution (-1: none) and whether it reached
    the goal: LinearRobot.track's tracker and stopping rule, one execution at a time, each
    step's motion (from the previous true state; the first from waypoint 0) checked until the
    first collision: in the plane (its first two coordinates against `planar`: boxes, half
    sizes, circles, radii, the disc's radius) when `arm` has no spheres, else as an arm's
    (`arm`: compiled_arm.arm_arrays' chain, spheres, scene and rates).

    Args:
        noise: (5,) the motion, observation and initial standard deviations, the control
            limit and the goal tolerance.
        rng: a numpy Generator (its normals in numba are numpy's ziggurat, 7x faster than
            np.random's).
    """
    motion_std, observation_std, initial_std = noise[0], noise[1], noise[2]
    control_limit, goal_tolerance = noise[3], noise[4]
    boxes, half, circles, radii, radius = planar
    last, dim = len(waypoints) - 1, waypoints.shape[1]
    is_arm = len(arm[3][4]) > 0
    no_reference = (waypoints, np.zeros(0), np.zeros((0, dim)))
    dense, clearances, reach = dense_reference(waypoints, arm) if is_arm else no_reference
    previous = np.empty(dim)
    centres, spans = _blocks(waypoints)
    keys = np.empty(len(centres) if len(centres) > LAZY_BLOCKS else 0)
    searched = np.empty(dim)
    first = np.full(trials, -1)
    reached = np.zeros(trials, dtype=np.bool_)
    x, x_hat = np.empty(dim), np.empty(dim)
    u, z, innovation = np.empty(dim), np.empty(dim), np.empty(dim)
    diagonal = _is_diagonal(lqr) and _is_diagonal(kalman)
    hint, samples = np.zeros(2, np.int64), np.empty((64, dim))
    joints, centre_reach = arm[3][1], arm[3][4]
    for trial in range(trials):
        for d in range(dim):
            x[d] = waypoints[0, d] + initial_std * rng.standard_normal()
            x_hat[d] = previous[d] = waypoints[0, d]
        target = hint[0] = hint[1] = 0
        keys[:], travel, searched[:] = -np.inf, 0.0, x_hat  # no block ruled out yet
        for step in range(max_steps):
            # Target: the waypoint after the nearest one at or ahead of the current target.
            if len(keys):
                travel += _moved(x_hat, searched)
            nearest = _nearest(waypoints, centres, spans, x_hat, target, keys, travel)
            target = max(target, min(nearest + 1, last))
            _control(lqr, diagonal, x_hat, waypoints, target, control_limit, u)
            for d in range(dim):
                x[d] += u[d] + motion_std * rng.standard_normal()
            for d in range(dim):
                z[d] = x[d] + observation_std * rng.standard_normal()
            settled = min(step, len(kalman) - 1)  # (an index: a view costs a refcount)
            for d in range(dim):
                x_hat[d] += u[d]  # the prior
                innovation[d] = z[d] - x_hat[d]
            _correct(kalman, settled, diagonal, innovation, x_hat)
            if is_arm:
                count = sample_count(previous, x, check_spacing)
                if count > len(samples):
                    samples = np.empty((2 * count, dim))
                begin = 1 if step else 0  # where the last step ended: checked (to a rounding)
                doubtful = unsure(
                    previous, x, begin, count, target, dense, clearances, reach, joints,
                    centre_reach, hint, samples,
                )  # fmt: skip
                collided = doubtful > 0 and arm_collides(samples[:doubtful], arm)
            else:
                collided = _segment_collides(
                    previous[0], previous[1], x[0], x[1], boxes, half, circles, radii, radius
                )
            if collided:
                first[trial] = step
                break
            for d in range(dim):
                previous[d] = x[d]
            if target == last and _distance(x_hat, waypoints, last) < goal_tolerance:
                reached[trial] = True
                break
    return first, reached


@numba.njit(cache=True)
def _wrap(a):
    """An angle to [-pi, pi) (dubins.wrap_angle)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True)
def _motion(x, v, w, gamma, dt, out):
    """out <- DubinsRobot.motion of the pose x under controls (v, w) and final rotation."""
    half = w * dt / 2.0
    chord = v * dt * (math.sin(half) / half if half != 0.0 else 1.0)
    out[0] = x[0] + chord * math.cos(x[2] + half)
    out[1] = x[1] + chord * math.sin(x[2] + half)
    out[2] = _wrap(x[2] + 2.0 * half + gamma * dt)


@numba.njit(cache=True)
def _invert(m, out):
    """out <- the inverse of the (3, 3) matrix m (its adjugate over its determinant)."""
    out[0, 0] = m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]
    out[0, 1] = m[0, 2] * m[2, 1] - m[0, 1] * m[2, 2]
    out[0, 2] = m[0, 1] * m[1, 2] - m[0, 2] * m[1, 1]
    out[1, 0] = m[1, 2] * m[2, 0] - m[1, 0] * m[2, 2]
    out[1, 1] = m[0, 0] * m[2, 2] - m[0, 2] * m[2, 0]
    out[1, 2] = m[0, 2] * m[1, 0] - m[0, 0] * m[1, 2]
    out[2, 0] = m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]
    out[2, 1] = m[0, 1] * m[2, 0] - m[0, 0] * m[2, 1]
    out[2, 2] = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    det = m[0, 0] * out[0, 0] + m[0, 1] * out[1, 0] + m[0, 2] * out[2, 0]
    for r in range(3):
        for k in range(3):
            out[r, k] /= det


@numba.njit(cache=True)
def _ekf_step(mean, cov, v, w, z, dt, control_var, observation_var, work):
    """mean, cov <- DubinsRobot.ekf_step (predict with the commanded controls, update with z),
    in place; `work`: (7, 3, 3) scratch (no allocation a step: it is the car's inner loop)."""
    g, jac, prior, s, gain, scratch = work[0], work[1], work[2], work[3], work[4], work[5]
    u = w * dt / 2.0
    sinc = math.sin(u) / u if u != 0.0 else 1.0
    dsinc = -u / 3.0 if abs(u) < 1e-4 else (u * math.cos(u) - math.sin(u)) / (u * u)
    c, sn, length, half = math.cos(mean[2] + u), math.sin(mean[2] + u), v * dt, dt / 2.0
    g[:] = 0.0
    g[0, 0] = g[1, 1] = g[2, 2] = 1.0
    g[0, 2], g[1, 2] = -length * sn * sinc, length * c * sinc
    jac[:] = 0.0
    jac[0, 0], jac[1, 0] = dt * c * sinc, dt * sn * sinc
    jac[0, 1] = length * (-sn * half * sinc + c * dsinc * half)
    jac[1, 1] = length * (c * half * sinc + sn * dsinc * half)
    jac[2, 1] = jac[2, 2] = dt
    for r in range(3):  # prior = g cov g' + jac M jac'
        for k in range(3):
            scratch[r, k] = g[r, 0] * cov[0, k] + g[r, 1] * cov[1, k] + g[r, 2] * cov[2, k]
    for r in range(3):
        for k in range(3):
            prior[r, k] = (
                scratch[r, 0] * g[k, 0] + scratch[r, 1] * g[k, 1] + scratch[r, 2] * g[k, 2]
            )
            for m in range(3):
                prior[r, k] += jac[r, m] * control_var[m] * jac[k, m]
            s[r, k] = prior[r, k] + (observation_var[r] if r == k else 0.0)
    _invert(s, scratch)  # scratch <- s^-1
    for r in range(3):
        for k in range(3):
            gain[r, k] = prior[r, 0] * scratch[0, k] + prior[r, 1] * scratch[1, k]
            gain[r, k] += prior[r, 2] * scratch[2, k]
    vector = work[6]  # the prediction in row 0, the innovation in row 1
    _motion(mean, v, w, 0.0, dt, vector[0])
    for r in range(3):
        vector[1, r] = z[r] - vector[0, r]
    vector[1, 2] = _wrap(vector[1, 2])
    for r in range(3):
        mean[r] = vector[0, r]
        for k in range(3):
            mean[r] += gain[r, k] * vector[1, k]
    mean[2] = _wrap(mean[2])
    for r in range(3):  # cov = (I - gain) prior
        for k in range(3):
            cov[r, k] = prior[r, k] - (
                gain[r, 0] * prior[0, k] + gain[r, 1] * prior[1, k] + gain[r, 2] * prior[2, k]
            )


@numba.njit(cache=True)
def dubins_trials(references, turn, gain, car, control_var, observation_var, trials, rng, planar):
    """(trials,) the first colliding step of each execution (-1: none) and whether it reached
    the goal: DubinsRobot.track's EKF and path-frame LQR tracker and stopping rule, one
    execution at a time, each step's segment in the plane checked against `planar` (boxes,
    half sizes, circles, radii, the disc's radius) until the first collision.

    Args:
        references: (W, 3) the dense reference poses; turn: (W,) their reference turn rates.
        gain: (2,) the LQR gain on the lateral and heading errors.
        car: (6,) speed, dt, the largest turn rate, the goal tolerance, the step limit and
            the search window.
        control_var, observation_var: (3,) the noises' variances.
    """
    boxes, half, circles, radii, radius = planar
    speed, dt, max_turn, goal_tolerance = car[0], car[1], car[2], car[3]
    steps, window, last = int(car[4]), int(car[5]), len(references) - 1
    control_std, observation_std = np.sqrt(control_var), np.sqrt(observation_var)
    first = np.full(trials, -1)
    reached = np.zeros(trials, dtype=np.bool_)
    x, mean, moved = np.empty(3), np.empty(3), np.empty(3)
    z, cov, work = np.empty(3), np.empty((3, 3)), np.empty((7, 3, 3))
    for trial in range(trials):
        for d in range(3):
            x[d] = mean[d] = references[0, d]
        cov[:] = 0.0
        target = 0
        for step in range(steps):
            nearest, best = target, np.inf
            for k in range(target, min(target + window, last + 1)):
                gap = (references[k, 0] - mean[0]) ** 2 + (references[k, 1] - mean[1]) ** 2
                if gap < best:
                    nearest, best = k, gap
            target = nearest
            dx, dy = mean[0] - references[target, 0], mean[1] - references[target, 1]
            heading = references[target, 2]
            lateral = -math.sin(heading) * dx + math.cos(heading) * dy
            w = turn[target] - gain[0] * lateral - gain[1] * _wrap(mean[2] - heading)
            w = min(max(w, -max_turn), max_turn)
            noise_v = control_std[0] * rng.standard_normal()
            noise_w = control_std[1] * rng.standard_normal()
            noise_gamma = control_std[2] * rng.standard_normal()
            _motion(x, speed + noise_v, w + noise_w, noise_gamma, dt, moved)
            for d in range(3):
                z[d] = moved[d] + observation_std[d] * rng.standard_normal()
            _ekf_step(mean, cov, speed, w, z, dt, control_var, observation_var, work)
            if _segment_collides(
                x[0], x[1], moved[0], moved[1], boxes, half, circles, radii, radius
            ):
                first[trial] = step
                break
            for d in range(3):
                x[d] = moved[d]
            if (
                target == last
                and math.hypot(mean[0] - references[last, 0], mean[1] - references[last, 1])
                < goal_tolerance
            ):
                reached[trial] = True
                break
    return first, reached

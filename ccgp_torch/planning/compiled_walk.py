"""The certified validator's walk, compiled with numba: straight edges and Dubins curves.

CertifiedValidator._decide_batch is the reference: the same points, the same bounds, the same
decisions (tests/test_compiled_walk.py checks that they agree and that both are sound against
brute force). The reference spends most of its time in numpy's per-call overhead: an edge
takes two or three rounds of some 40 small array operations, about 1 us apiece, around a GP
prediction of a handful of points. Compiled, an edge costs what its arithmetic costs.

With a geometric prior mean the walk goes further than the reference, soundly: a point's h may
be bounded from d_geom and the GP part of its neighbours, without the GP (compiled_h.bounded_h,
where that loses little: on the planar disc's models it seldom does, and the walk evaluates
what the reference does). On an arm of spheres, where every point pays its geometry, more: the
clearance's local rate (compiled_arm.py) where it is below the global one; an edge's far end
bounded from its near end; the GP parts of the states it checked remembered for the edges that
start there and for the next state checks (compiled_known.py); and a round's points in
coarse-to-fine chunks, so that an edge in collision stops early. There the walk decides every
edge the reference decides clearly the same way, with fewer points (tests/test_compiled_arm.py).

It covers exact GPs (through the subsets variance bound above 512 pairs) and SGPR, whose
variance has one factor, V_lat = s^2 - ||k(x, C) W||^2 (VarianceBounds.factor), with
- the identity or SE(2) feature map and a constant prior mean or the planar disc's geometric
  one in a world of boxes and circles, or the disc's clearance features with that geometric
  mean (a scene model, planning in the world it was moved to), or
- an arm's fk feature map (its link-frame origins, from robots/fk.py's compiled chain) and a
  constant prior mean or the geometric one of an arm made of spheres in a Scene (the
  MotionBenchMaker Panda: arm_collision.sphere_clearance), one FK a point for both;
with one noise variance or a geometric noise (gp/noise.py: its sigma moves h by at most
sqrt(2) c L_sigma times d_geom's move, so d_geom's rates are times the reference's
geometric_gain, and no point is bounded from its neighbours' GP parts: compiled_h.bounded_h).
Other models (an SVGP, arms of boxes and cylinders, meshes) walk in numpy. `h` evaluates h
at states (the validator's state checks) by the same code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from ccgp_torch.gp.features import (
    ClearanceFeatures,
    FeatureMap,
    ForwardKinematicsFeatures,
    SE2Features,
)
from ccgp_torch.gp.predictor import GPPredictor
from ccgp_torch.gp.variance_bounds import VARIANCE_BOUND_DIRECTIONS
from ccgp_torch.planning.compiled_arm import arm_arrays, curvature, made_of_spheres
from ccgp_torch.planning.compiled_h import (
    CLEARANCES,
    DIRECTIONS,
    DISC,
    FK,
    IDENTITY,
    NO_BOUND,
    NO_PRIOR,
    SE2,
    SPHERES,
    SUBSETS,
    bounded_h,
    h_near,
    h_states,
    inputs,
)
from ccgp_torch.planning.compiled_known import KnownStates, known_part, remember
from ccgp_torch.robots.arm import ArmRobot
from ccgp_torch.robots.dubins_path import DubinsSegments, dubins_poses
from ccgp_torch.robots.planar import PlanarRobot
from ccgp_torch.worlds import Scene
from ccgp_torch.worlds.world import NO_DISC_GEOMETRY, World

STRAIGHT_EDGE, DUBINS_CURVE = 0, 1
FEATURES = {
    FeatureMap: IDENTITY,
    SE2Features: SE2,
    ForwardKinematicsFeatures: FK,
    ClearanceFeatures: CLEARANCES,
}


def supports(predictor: GPPredictor) -> bool:
    """Whether the compiled walk covers this model (module docstring)."""
    prior, features, geometric = _prior_kind(predictor), predictor.feature_map, predictor.geometric
    # clearances only of the geometric mean's own world (its obstacle arrays serve both)
    own_world = not isinstance(features, ClearanceFeatures) or (
        prior == DISC and geometric is not None and features.world is geometric.world
    )
    return (
        prior is not None
        and type(features) in FEATURES
        and predictor.kind in ("exact", "sgpr")  # one variance factor (an SVGP's has two)
        and own_world
    )


def _prior_kind(predictor: GPPredictor) -> int | None:
    """NO_PRIOR, DISC or SPHERES (module docstring), None for a prior mean the walk does not
    compute: the disc's in a world with polygon bodies, an arm's of other shapes, or an arm's
    whose chain is not the fk feature map's (one FK serves both)."""
    geometric, features = predictor.geometric, predictor.feature_map
    if geometric is None:
        return NO_PRIOR
    robot, world = geometric.robot, geometric.world
    if isinstance(robot, PlanarRobot):
        planar = (
            isinstance(world, World)
            and not world.num_bodies
            and type(features) is not ForwardKinematicsFeatures
        )
        return DISC if planar else None
    same_chain = not isinstance(features, ForwardKinematicsFeatures) or (
        features.kinematics == robot.kinematics
    )
    return SPHERES if same_chain and made_of_spheres(robot, world) else None


@dataclass(frozen=True)
class WalkParameters:
    """What the walk needs of its CertifiedValidator, frozen at construction.

    Attributes:
        c: c(delta) of the constraint.
        lipschitz: h's Lipschitz constant in the kernel metric (the certificate's).
        tol: the slack below which a gap is accepted.
        shrink: the factor every certified radius is shrunk by against round-off.
        max_fill: cap on the points put into one gap per round.
        max_evaluations: cap on the g-evaluations of one edge (past it: undecided, rejected).
        newton_steps: on the geometric mean's radius equation.
        bounded: use the predictor's variance bound (else the exact variance everywhere).
        geometric_gain: the factor on d_geom's rate (CertifiedValidator.geometric_gain: 1
            without a geometric noise).
    """

    c: float
    lipschitz: float
    tol: float
    shrink: float
    max_fill: int
    max_evaluations: int
    newton_steps: int
    bounded: bool
    geometric_gain: float = 1.0


class CompiledWalk:
    """The walk for one model and one set of WalkParameters: `edges` for straight edges,
    `curve` for a Dubins curve, `h` at states; what they spend adds up in `counts`
    (take_counts)."""

    def __init__(self, predictor: GPPredictor, walk: WalkParameters) -> None:
        inv_ls, centres, centres_sq, alpha, chol_inv_t, _ = predictor.numpy_state()
        inv_ls = np.broadcast_to(inv_ls, centres.shape[1:])  # one lengthscale or one a feature
        empty = np.zeros((1, 1))
        anchors, anchors_sq, subsets = empty, np.zeros(1), np.zeros((1, 1), dtype=np.int64)
        factors = np.zeros((1, 1, 1))
        if walk.bounded and predictor.bounds.kind == "subsets":
            bound, head, tail = SUBSETS, empty, chol_inv_t
            anchors, anchors_sq, subsets, factors = predictor.bounds.subsets()
            anchors = anchors.T
        elif walk.bounded:  # the factor's first directions (predict_bounded_numpy)
            factor, width = predictor.bounds.factor(), VARIANCE_BOUND_DIRECTIONS
            assert factor is not None  # supports() admits exact GPs and SGPR only
            bound, head, tail = DIRECTIONS, factor[:, :width], factor[:, width:]
        else:  # V_lat = s^2 - ||k F||^2, exact GP and SGPR alike
            bound, head, tail = NO_BOUND, chol_inv_t, empty
        geometric = predictor.geometric
        world = None if geometric is None else geometric.world
        self.disc = world.disc_geometry() if isinstance(world, World) else NO_DISC_GEOMETRY
        features = predictor.feature_map
        fk_arm = features.arm if isinstance(features, ForwardKinematicsFeatures) else None
        robot = geometric.robot if geometric is not None else None
        arm = robot if isinstance(robot, ArmRobot) else None
        prior_kind = _prior_kind(predictor)
        scene = world if prior_kind == SPHERES and isinstance(world, Scene) else None
        self.arm = arm_arrays(fk_arm, arm, scene)
        arrays = (inv_ls, centres.T, centres_sq, alpha, head, tail, anchors, anchors_sq)
        noise_model = predictor.noise_model if predictor.include_noise else None  # geometric
        knots, log_variance = noise_model.numpy_knots() if noise_model else (np.zeros(0),) * 2
        self.model = tuple(np.ascontiguousarray(x, dtype=np.float64) for x in arrays) + (
            np.ascontiguousarray(subsets, dtype=np.int64),
            np.ascontiguousarray(factors, dtype=np.float64),
            np.ascontiguousarray(knots, dtype=np.float64),
            np.ascontiguousarray(log_variance, dtype=np.float64),
        )
        noise = predictor.noise if predictor.include_noise else 0.0
        self.scalars = np.array(
            [
                predictor.mean,
                predictor.outputscale,
                noise,
                math.sqrt(2.0) * walk.c,
                walk.lipschitz,
                walk.tol,
                walk.shrink,
                float(noise_model.floor) if noise_model is not None else 0.0,
                walk.geometric_gain,
            ]
        )
        self.options = np.array(
            [
                bound,
                FEATURES[type(predictor.feature_map)],
                prior_kind,
                walk.max_fill,
                walk.max_evaluations,
                walk.newton_steps,
            ],
            dtype=np.int64,
        )
        scales = predictor.feature_map.state_scales(inv_ls)  # r <= ||dx * scales||_p
        self.state_scales = np.ascontiguousarray(scales, dtype=np.float64)
        self.state_norm = predictor.feature_map.state_norm
        # gamma = sum_j reach_j |step_j| (an arm's clearance_rate; the disc's: its step's length)
        self.rate_reach = np.ascontiguousarray(
            arm.geometry_reach if arm is not None else np.zeros(0), dtype=np.float64
        )
        dim = len(self.state_scales)
        self.known = KnownStates(dim, enabled=prior_kind == SPHERES)
        self.counts = np.zeros(4, dtype=np.int64)  # take_counts' numbers, summed until taken
        # Compile now (or load numba's cache: ~0.2 s), not inside a planner's time budget: the
        # first compilation after an install takes seconds.
        self.edges(np.zeros((0, dim)), np.zeros((0, dim)))  # no edges: spends nothing
        self.h(np.zeros((0, dim)))  # the state checks' own function, likewise
        if self.options[1] == SE2:  # the car's curves call the walk itself (`curve`)
            self._curves(np.zeros((0, 10)), np.zeros(0), np.zeros(0))

    def edges(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(E,) whether each straight edge a -> b (both (E, D)) is valid; everything per edge
        (its scaled length and geometric rate, the GP parts remembered at its ends) compiled:
        the array work around a call had cost as much as a short edge's walk."""
        valid = np.empty(len(a), dtype=np.bool_)
        a, b = np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64)
        _edges(a, b, self.state_scales, self.state_norm, self.rate_reach, self.known.memory,
               self.model, self.disc, self.arm, self.scalars, self.options, valid,
               self.counts)  # fmt: skip
        return valid

    def curve(self, segments: DubinsSegments, rho: float, gamma: float) -> bool:
        """Whether the Dubins curve is valid; rho its scaled length, gamma the geometric
        mean's Lipschitz bound along it (CertifiedValidator)."""
        params = np.concatenate(
            [segments.start, [segments.radius], segments.turns, segments.lengths]
        )[None]
        return bool(self._curves(params, np.array([rho]), np.array([gamma]))[0])

    def _curves(self, params: np.ndarray, rho: np.ndarray, gamma: np.ndarray) -> np.ndarray:
        """(C,) whether each Dubins curve of `params` (C, 10: start, radius, turns, lengths)
        is valid."""
        valid, ends = np.empty(len(params), dtype=np.bool_), np.full((len(params), 2), np.nan)
        _walk(DUBINS_CURVE, params.astype(np.float64), rho, gamma, self.model, self.disc,
              self.arm, self.scalars, self.options, ends, valid, self.counts)  # fmt: skip
        return valid

    def h(self, states: np.ndarray) -> np.ndarray:
        """(m, D) states -> (m,) h with its sign (CertifiedValidator.h), compiled."""
        states = np.ascontiguousarray(states, dtype=np.float64)
        return _h(states, self.state_scales, self.state_norm, self.known.memory, self.options,
                  self.disc, self.arm, self.model, self.scalars, self.counts)  # fmt: skip

    def take_counts(self) -> tuple[int, int, int, int]:
        """What the walk spent since the last call: g-evaluations, exact variances the bound
        left, edges left undecided, and variances clamped at VARIANCE_FLOOR."""
        evaluations, exact_variances, undecided, clamped = self.counts.tolist()
        self.counts[:] = 0
        return evaluations, exact_variances, undecided, clamped


@numba.njit(cache=True, error_model="numpy")
def _edges(a, b, scales, norm, reach, memory, model, disc, arm, scalars, options, valid, counts):
    """Decide the straight edges a[e] -> b[e] into valid[e] (CompiledWalk.edges): each one's
    scaled length rho = ||step * scales||_norm (LipschitzCertificate.scaled_length) and
    geometric rate gamma (GeometricMean.rate: sum_j reach_j |step_j| for an arm, the
    position's step length for the disc); on an arm of spheres the GP parts known at the
    starts (compiled_known.py), and those the ends got remembered."""
    count, dim = a.shape
    params, rho, gamma = np.empty((count, 3 * dim)), np.zeros(count), np.zeros(count)
    ends = np.full((count, 2), np.nan)
    spheres = options[2] == SPHERES
    for e in range(count):
        for d in range(dim):
            step = b[e, d] - a[e, d]
            params[e, d], params[e, dim + d], params[e, 2 * dim + d] = a[e, d], step, b[e, d]
            rho[e] += abs(step) * scales[d] if norm == 1 else (step * scales[d]) ** 2
            if spheres:
                gamma[e] += reach[d] * abs(step)
        rho[e] = rho[e] if norm == 1 else math.sqrt(rho[e])
        if options[2] == DISC:
            gamma[e] = math.hypot(params[e, dim], params[e, dim + 1])
        gamma[e] *= scalars[8]  # a geometric noise's gain on d_geom's rate
        if spheres:
            ends[e, 0] = known_part(memory, a[e])
    _walk(STRAIGHT_EDGE, params, rho, gamma, model, disc, arm, scalars, options, ends, valid,
          counts)  # fmt: skip
    if spheres:  # the starts, then the ends
        for e in range(count):
            remember(memory, a[e], ends[e, 0])
        for e in range(count):
            remember(memory, b[e], ends[e, 1])


@numba.njit(cache=True, error_model="numpy")
def _h(states, scales, norm, memory, options, disc, arm, model, scalars, counts):
    """h at (m, D) states (CompiledWalk.h): on an arm of spheres bounded from the states
    remembered last where that pays (compiled_h.h_near), and their GP parts remembered."""
    if options[2] != SPHERES:
        return h_states(states, options, disc, arm, model, scalars, counts)
    h, prior = h_near(states, memory[2], memory[3], scales, norm, options, disc, arm, model,
                      scalars, counts)  # fmt: skip
    for i in range(len(states)):
        remember(memory, states[i], h[i] - prior[i] if h[i] >= 0 else np.nan)
    return h


@numba.njit(cache=True)
def _states(curve, params, t):
    """(m,) t in [0, 1] -> (m, D) states along a straight edge (params: a, b - a, b; b itself
    at t = 1) or a Dubins curve (params: start pose, radius, turns, lengths)."""
    if curve == DUBINS_CURVE:
        return dubins_poses(params[:3], params[3], params[4:7], params[7:10], t)
    dim = len(params) // 3
    out = np.empty((len(t), dim))
    for i in range(len(t)):
        for j in range(dim):
            out[i, j] = params[2 * dim + j] if t[i] == 1.0 else params[j] + t[i] * params[dim + j]
    return out


@numba.njit(cache=True, error_model="numpy")
def _reach(h, rate, rho, gamma, bend, scalars, newton_steps):
    """Half-width in t certified by each point (CertifiedValidator._reach): the largest tau
    with L d_k(rho tau) + gamma tau <= h + tol, d_k(r) = s sqrt(2 (1 - exp(-r^2 / 2))); in
    closed form without a geometric mean (gamma = 0), else Newton's method from below. Where
    a point has an arm's local rate A = rate[i] > 0 (compiled_arm.py, B = bend), also the
    tau with (A + L s rho) tau + B tau^2 / 2 <= h + tol (d_k(r) <= s r), in closed form; the
    larger of the two (each certifies its interval). A and B are d_geom's rates: times a
    geometric noise's gain (scalars[8]), as gamma is."""
    s2, lipschitz, tol, shrink, gain = scalars[1], scalars[4], scalars[5], scalars[6], scalars[8]
    out = np.empty(len(h))
    s = math.sqrt(s2)
    for i in range(len(h)):
        budget = h[i] + tol
        u = (budget / lipschitz) ** 2 / (2.0 * s2)
        if budget <= 0:
            out[i] = 0.0
            continue
        if gamma > 0:
            tau = 0.0
            for _ in range(newton_steps):
                r = rho * tau
                k = s * math.sqrt(2.0 * -math.expm1(-0.5 * r * r))
                slope = s2 * r * math.exp(-0.5 * r * r) / k if k > 0 else s
                excess = lipschitz * k + gamma * tau - budget
                tau -= excess / (lipschitz * slope * rho + gamma)
            if rate[i] > 0:  # the root of B tau^2 / 2 + a tau = budget, stably
                a, b = gain * rate[i] + lipschitz * s * rho, gain * bend
                tau = max(tau, 2.0 * budget / (a + math.sqrt(a * a + 2.0 * b * budget)))
            out[i] = shrink * tau
        elif u >= 1.0:
            out[i] = np.inf
        else:
            out[i] = shrink * math.sqrt(-2.0 * math.log1p(-u)) / rho
    return out


@numba.njit(cache=True, error_model="numpy")
def _walk(curve, params, rho, gamma, model, disc, arm, scalars, options, ends, valid, counts):
    """Decide curve e (params[e], scaled length rho[e], geometric rate gamma[e]) into
    valid[e]; counts += (evaluations, exact variances, undecided curves, clamped variances).
    ends[e]: the GP parts at t = 0 and 1, in where known (NaN: not), out where the GP gave
    them (with h >= 0). `model`, `disc`, `arm`, `scalars`, `options`: CompiledWalk's."""
    max_fill, max_evaluations, newton_steps = options[3], options[4], options[5]
    for e in range(len(params)):
        bend = 0.0
        if options[2] == SPHERES and curve == STRAIGHT_EDGE:
            dim = len(params[e]) // 3
            bend = curvature(params[e, dim : 2 * dim], arm[3][1], arm[3][4])
        t = np.array([0.0, 1.0])
        h, rate, known_t, known_r = _h_ends(curve, params[e], rho[e], options, disc, arm, model,
                                            scalars, ends[e], counts)  # fmt: skip
        ok = h.min() >= 0
        spent = 2
        while ok:
            reach = _reach(h, rate, rho[e], gamma[e], bend, scalars, newton_steps)
            left, right = t[:-1] + reach[:-1], t[1:] - reach[1:]
            gaps = np.zeros(len(t) - 1, dtype=np.int64)
            for i in range(len(gaps)):
                if left[i] < right[i]:
                    fill = 2.0 * min(reach[i], reach[i + 1])
                    gaps[i] = min(max(math.ceil((right[i] - left[i]) / fill), 1), max_fill)
            need = gaps.sum()
            if need == 0:
                break
            if spent + need > max_evaluations:
                counts[2] += 1
                ok = False
                break
            spent += need
            # Point j of k in a gap [l, l + w] sits at l + (j + 1/2) w / k; merged in order.
            merged_t = np.empty(len(t) + need)
            is_new = np.zeros(len(t) + need, dtype=np.bool_)
            at = 0
            for i in range(len(t)):
                merged_t[at] = t[i]
                at += 1
                if i < len(gaps):
                    for j in range(gaps[i]):
                        merged_t[at] = left[i] + (j + 0.5) * (right[i] - left[i]) / gaps[i]
                        is_new[at] = True
                        at += 1
            new_t = merged_t[is_new]
            new_h, new_rate = np.empty(need), np.empty(need)
            # An arm's points cost their geometry each, so they go coarse to fine in growing
            # chunks and a rejection stops the round; a planar model's GP batch pays whole.
            order = _coarse_to_fine(need) if options[2] == SPHERES else np.arange(need)
            done, chunk = 0, 2 if options[2] == SPHERES else need
            while done < need and ok:
                rows = order[done : done + chunk]
                got_h, got_rate, known_t, known_r = _h_new(curve, params[e], new_t[rows], rho[e],
                                                           known_t, known_r, options, disc, arm,
                                                           model, scalars, counts)  # fmt: skip
                new_h[rows], new_rate[rows] = got_h, got_rate
                ok = got_h.min() >= 0
                done, chunk = done + chunk, 2 * chunk
            if not ok:
                break
            merged_h, merged_rate = np.empty(len(merged_t)), np.empty(len(merged_t))
            merged_h[~is_new], merged_rate[~is_new] = h, rate
            merged_h[is_new], merged_rate[is_new] = new_h, new_rate
            t, h, rate = merged_t, merged_h, merged_rate
        valid[e] = ok


@numba.njit(cache=True, error_model="numpy")
def _h_ends(curve, params, rho, options, disc, arm, model, scalars, ends, counts):
    """h at both ends of a curve (_h_new): the start's GP part from `ends[0]` where known (not
    NaN), an arm's far end bounded from its near end's; `ends` <- the GP parts the ends got
    (NaN where h < 0). Returns h, the rates and the known points, as _h_new."""
    t = np.array([0.0, 1.0])
    known_t, known_r = np.zeros(0), np.zeros(0)
    if ends[0] == ends[0]:  # not NaN
        known_t, known_r = np.zeros(1), ends[:1].copy()
    if options[2] == SPHERES:
        h, rate = np.full(2, -np.inf), np.zeros(2)
        for i in range(2):
            got_h, got_rate, known_t, known_r = _h_new(curve, params, t[i : i + 1], rho, known_t,
                                                       known_r, options, disc, arm, model,
                                                       scalars, counts)  # fmt: skip
            h[i], rate[i] = got_h[0], got_rate[0]
            if got_h[0] < 0:
                break
    else:
        h, rate, known_t, known_r = _h_new(curve, params, t, rho, known_t, known_r, options,
                                            disc, arm, model, scalars, counts)  # fmt: skip
    for j in range(len(known_t)):
        if known_t[j] == 0.0 or known_t[j] == 1.0:
            end = int(known_t[j])
            ends[end] = known_r[j] if h[end] >= 0 else np.nan
    return h, rate, known_t, known_r


@numba.njit(cache=True)
def _coarse_to_fine(count):
    """0 .. count - 1 in bit-reversed order (0, 4, 2, 6, 1, ... of 8): each prefix spreads
    over the range, so the first points of a round sample all of its gaps."""
    bits = 0
    while (1 << bits) < count:
        bits += 1
    keys = np.empty(count, dtype=np.int64)
    for i in range(count):
        reversed_i, x = 0, i
        for _ in range(bits):
            reversed_i = (reversed_i << 1) | (x & 1)
            x >>= 1
        keys[i] = reversed_i
    return np.argsort(keys)


@numba.njit(cache=True, error_model="numpy")
def _h_new(curve, params, t, rho, known_t, known_r, options, disc, arm, model, scalars, counts):
    """h at fractions t of one curve for the walk, their arm's local rates (0 where there is
    none: compiled_arm.py), and the points whose GP part is known (with this call's).

    A point is bounded from the known points t_j (compiled_h.bounded_h), rho |t - t_j| apart in
    the kernel metric's scaled distance (the edge's scaled length rho bounds it), and gets the
    GP where that bound does not pay. Returns h (lower bounds where >= 0, h's sign where < 0),
    the rates and the known points."""
    states = _states(curve, params, t)
    dim = len(params) // 3
    step = params[dim : 2 * dim] if curve == STRAIGHT_EDGE else np.zeros(0)
    xs, prior, rate = inputs(states, options, disc, arm, model[0], step)
    apart = np.empty((len(t), len(known_t)))
    for i in range(len(t)):
        for j in range(len(known_t)):
            apart[i, j] = rho * abs(t[i] - known_t[j])
    h, rows = bounded_h(xs, prior, apart, known_r, options, model, scalars, counts)
    known_t = np.concatenate((known_t, t[rows]))
    known_r = np.concatenate((known_r, h[rows] - prior[rows]))
    return h, rate, known_t, known_r

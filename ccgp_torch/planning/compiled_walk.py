"""The certified validator's walk, compiled with numba: straight edges and Dubins curves.

CertifiedValidator._decide_batch is the reference: the same points, the same bounds, the same
decisions (tests/test_compiled_walk.py checks that they agree and that both are sound against
brute force). The reference spends most of its time in numpy's per-call overhead: an edge
takes two or three rounds of some 40 small array operations, about 1 us apiece, around a GP
prediction of a handful of points. Compiled, an edge costs what its arithmetic costs.

It covers the models the CPU predicts in numpy with the identity or SE(2) feature map and a
constant prior mean or the planar disc's geometric one in a world of boxes and circles: exact
GPs (through the subsets variance bound above 512 pairs) and SGPR, whose variance has one
factor, V_lat = s^2 - ||k(x, C) W||^2 (VarianceBounds.factor). Other models (an SVGP,
the arms, meshes) walk in numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from ccgp_torch.gp.features import FeatureMap, SE2Features
from ccgp_torch.gp.predictor import VARIANCE_FLOOR, GPPredictor
from ccgp_torch.gp.variance_bounds import VARIANCE_BOUND_DIRECTIONS
from ccgp_torch.robots.dubins_path import DubinsSegments, dubins_poses
from ccgp_torch.robots.planar import PlanarRobot
from ccgp_torch.worlds.world import World, disc_distance

NO_BOUND, DIRECTIONS, SUBSETS = 0, 1, 2
STRAIGHT_EDGE, DUBINS_CURVE = 0, 1
FEATURES = {FeatureMap: 0, SE2Features: 1}  # identity, (x, y, cos theta, sin theta)
_NO_WORLD = (np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), 0.0)


def supports(predictor: GPPredictor) -> bool:
    """Whether the compiled walk covers this model (module docstring)."""
    geometric = predictor.geometric
    planar_disc = geometric is not None and isinstance(geometric.robot, PlanarRobot)
    return (
        (geometric is None or planar_disc and _disc_world(geometric.world))
        and type(predictor.feature_map) in FEATURES
        and predictor.kind in ("exact", "sgpr")  # one variance factor (an SVGP's has two)
    )


def _disc_world(world) -> bool:
    """Whether `disc_distance` is the world's signed distance (boxes and circles only)."""
    return isinstance(world, World) and not world.num_bodies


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
    """

    c: float
    lipschitz: float
    tol: float
    shrink: float
    max_fill: int
    max_evaluations: int
    newton_steps: int
    bounded: bool


@dataclass
class WalkCounts:
    """What one call of the walk spent: g-evaluations, exact variances the bound left, edges
    left undecided, and variances clamped at VARIANCE_FLOOR."""

    evaluations: int = 0
    exact_variances: int = 0
    undecided: int = 0
    clamped_variances: int = 0


class CompiledWalk:
    """The walk for one model and one set of WalkParameters: `edges` for straight edges,
    `curve` for a Dubins curve; each returns its decisions with the WalkCounts it spent."""

    def __init__(self, predictor: GPPredictor, walk: WalkParameters) -> None:
        inv_ls, centres, centres_sq, alpha, chol_inv_t, _ = predictor.numpy_state()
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
        self.disc = world.disc_geometry() if isinstance(world, World) else _NO_WORLD
        arrays = (inv_ls, centres.T, centres_sq, alpha, head, tail, anchors, anchors_sq)
        self.model = tuple(np.ascontiguousarray(x, dtype=np.float64) for x in arrays) + (
            np.ascontiguousarray(subsets, dtype=np.int64),
            np.ascontiguousarray(factors, dtype=np.float64),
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
            ]
        )
        self.options = np.array(
            [
                bound,
                FEATURES[type(predictor.feature_map)],
                geometric is not None,
                walk.max_fill,
                walk.max_evaluations,
                walk.newton_steps,
            ],
            dtype=np.int64,
        )
        # Compile now (or load numba's cache: ~0.2 s), not inside a planner's time budget: the
        # first compilation after an install takes seconds.
        self._walk(STRAIGHT_EDGE, np.zeros((0, 2)), [], [])

    def edges(
        self, a: np.ndarray, step: np.ndarray, rho: np.ndarray, gamma: np.ndarray
    ) -> tuple[np.ndarray, WalkCounts]:
        """(E,) whether each straight edge a + t step (both (E, D)) is valid; rho and gamma
        (E,) its scaled length and geometric rate (CertifiedValidator._decide_edges)."""
        params = np.ascontiguousarray(np.concatenate([a, step], axis=1), dtype=np.float64)
        return self._walk(STRAIGHT_EDGE, params, rho, gamma)

    def curve(self, segments: DubinsSegments, rho: float, gamma: float) -> tuple[bool, WalkCounts]:
        """Whether the Dubins curve is valid; rho its scaled length, gamma the geometric
        mean's Lipschitz bound along it (CertifiedValidator)."""
        params = np.concatenate(
            [segments.start, [segments.radius], segments.turns, segments.lengths]
        )
        valid, counts = self._walk(DUBINS_CURVE, params[None].astype(np.float64), [rho], [gamma])
        return bool(valid[0]), counts

    def _walk(self, curve: int, params: np.ndarray, rho, gamma) -> tuple[np.ndarray, WalkCounts]:
        valid = np.empty(len(params), dtype=np.bool_)
        counts = np.zeros(4, dtype=np.int64)
        rho, gamma = np.asarray(rho, dtype=np.float64), np.asarray(gamma, dtype=np.float64)
        _walk(curve, params, rho, gamma, self.model, self.disc, self.scalars, self.options,
              valid, counts)  # fmt: skip
        return valid, WalkCounts(*(int(n) for n in counts))


@numba.njit(cache=True)
def _states(curve, params, t):
    """(m,) t in [0, 1] -> (m, D) states along a straight edge (params: a, b - a) or a Dubins
    curve (params: start pose, radius, turns, lengths)."""
    if curve == DUBINS_CURVE:
        return dubins_poses(params[:3], params[3], params[4:7], params[7:10], t)
    dim = len(params) // 2
    out = np.empty((len(t), dim))
    for i in range(len(t)):
        for j in range(dim):
            out[i, j] = params[j] + t[i] * params[dim + j]
    return out


@numba.njit(cache=True)
def _scaled_features(states, feature_map, inv_ls):
    """(m, D) states -> (m, F) features times 1 / lengthscale (gp/features.py's maps)."""
    if feature_map == 1:  # SE(2): (x, y, cos theta, sin theta)
        out = np.empty((len(states), 4))
        for i in range(len(states)):
            out[i, 0], out[i, 1] = states[i, 0], states[i, 1]
            out[i, 2], out[i, 3] = math.cos(states[i, 2]), math.sin(states[i, 2])
    else:
        out = states.copy()
    for i in range(len(out)):
        for j in range(out.shape[1]):
            out[i, j] *= inv_ls[j]
    return out


@numba.njit(cache=True)
def _sum_squares(v):
    total = 0.0
    for x in v:
        total += x * x
    return total


@numba.njit(cache=True, error_model="numpy")
def _h(xs, prior, model, scalars, bound, counts):
    """(m, F) scaled features, (m,) prior means -> (m,) h, as CertifiedValidator.h computes
    it: with a variance bound, a lower bound of h where it is >= 0 and h's sign where < 0.
    `model`: CompiledWalk.model without the lengthscales."""
    centres_t, centres_sq, alpha, head, tail, anchors_t, anchors_sq, subsets, factors = model
    mean0, s2, noise, scale = scalars[0], scalars[1], scalars[2], scalars[3]
    m, n = len(xs), len(centres_sq)
    k = np.zeros((m, n))
    bits = np.empty(n, dtype=np.int64)
    for i in range(m):
        row = k[i]
        for f in range(xs.shape[1]):
            for j in range(n):
                row[j] += (xs[i, f] - centres_t[f, j]) ** 2
        _scaled_exp(row, -0.5, s2, bits)
    mean = mean0 + prior + np.dot(k, alpha)
    h = np.empty(m)
    counts[0] += m
    if bound == SUBSETS:
        var = _subsets_variance(xs, k, anchors_t, anchors_sq, subsets, factors, s2 + noise)
    else:
        v = np.dot(k, head)
        var = np.empty(m)
        for i in range(m):
            var[i] = s2 + noise - _sum_squares(v[i])
    for i in range(m):
        if var[i] < VARIANCE_FLOOR:
            counts[3] += 1
            var[i] = VARIANCE_FLOOR
        h[i] = mean[i] - scale * math.sqrt(var[i])
    # V >= the noise: where even that leaves h >= 0 the sign needs the exact variance, computed
    # for all such points at once (one pass over the factor, which is n x n for an exact GP).
    if bound == NO_BOUND:
        return h
    unsure = np.nonzero((h < 0) & (mean - scale * math.sqrt(noise) >= 0))[0]
    if len(unsure):
        counts[1] += len(unsure)
        rest = np.dot(k[unsure], tail)  # subsets: the full factor; else the left-out directions
        for j in range(len(unsure)):
            i = unsure[j]
            exact = s2 + noise - _sum_squares(rest[j])
            if bound == DIRECTIONS:
                exact -= _sum_squares(v[i])
            if exact < VARIANCE_FLOOR:
                counts[3] += 1
                exact = VARIANCE_FLOOR
            h[i] = mean[i] - scale * math.sqrt(exact)
    return h


# exp(x) = 2^k exp(r), x = k ln 2 + r with |r| <= ln(2) / 2: Taylor's series to degree 13
# (remainder below 5e-18) and 2^k from its bits. Written out because numba calls libm's
# scalar exp per element (PyPI's llvmlite has no vector math library), which made the
# kernel row the walk's largest cost; this form vectorises and is within 1 ulp of np.exp
# (tests/test_compiled_walk.py).
_LOG2E, _LN2_HI, _LN2_LO = 1.4426950408889634, 6.93147180369123816490e-01, 1.9082149292705877e-10
_TAYLOR = tuple(1.0 / math.factorial(i) for i in range(14))


@numba.njit(cache=True, fastmath={"contract"})
def _scaled_exp(x, a, b, bits):
    """x <- b exp(a x) in place where a x <= 0 (below -708 it gives b exp(-708)); `bits`:
    (len(x),) int64 scratch."""
    for j in range(len(x)):
        xj = max(a * x[j], -708.0)
        k = math.floor(xj * _LOG2E + 0.5)
        r = (xj - k * _LN2_HI) - k * _LN2_LO
        p = _TAYLOR[13]
        for c in range(12, -1, -1):
            p = p * r + _TAYLOR[c]
        x[j] = p
        bits[j] = (np.int64(k) + 1023) << 52
    scale = bits.view(np.float64)
    for j in range(len(x)):
        x[j] *= b * scale[j]


@numba.njit(cache=True)
def _subsets_variance(xs, k, anchors_t, anchors_sq, subsets, factors, prior):
    """The variance given only the subset of pairs of each point's nearest anchor
    (VarianceBounds.predict_numpy): one product per anchor for its points."""
    nearest = np.argmin(anchors_sq - 2.0 * np.dot(xs, anchors_t), axis=1)
    order = np.argsort(nearest)
    var = np.empty(len(xs))
    start = 0
    while start < len(order):
        anchor, stop = nearest[order[start]], start
        while stop < len(order) and nearest[order[stop]] == anchor:
            stop += 1
        rows, subset = order[start:stop], subsets[anchor]
        ks = np.empty((len(rows), len(subset)))
        for r in range(len(rows)):
            for c in range(len(subset)):
                ks[r, c] = k[rows[r], subset[c]]
        v = np.dot(ks, factors[anchor])
        for r in range(len(rows)):
            var[rows[r]] = prior - _sum_squares(v[r])
        start = stop
    return var


@numba.njit(cache=True, error_model="numpy")
def _reach(h, rho, gamma, scalars, newton_steps):
    """Half-width in t certified by each point (CertifiedValidator._reach): the largest tau
    with L d_k(rho tau) + gamma tau <= h + tol, d_k(r) = s sqrt(2 (1 - exp(-r^2 / 2))); in
    closed form without a geometric mean (gamma = 0), else Newton's method from below."""
    s2, lipschitz, tol, shrink = scalars[1], scalars[4], scalars[5], scalars[6]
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
            out[i] = shrink * tau
        elif u >= 1.0:
            out[i] = np.inf
        else:
            out[i] = shrink * math.sqrt(-2.0 * math.log1p(-u)) / rho
    return out


@numba.njit(cache=True, error_model="numpy")
def _walk(curve, params, rho, gamma, model, world, scalars, options, valid, counts):
    """Decide curve e (params[e], scaled length rho[e], geometric rate gamma[e]) into
    valid[e]; counts += (evaluations, exact variances, undecided curves, clamped variances).
    `model`, `world`, `scalars`, `options`: CompiledWalk's."""
    bound, feature_map, geometric = options[0], options[1], options[2]
    max_fill, max_evaluations, newton_steps = options[3], options[4], options[5]
    for e in range(len(params)):
        t = np.array([0.0, 1.0])
        h = _h_along(curve, params[e], t, feature_map, geometric, world, model, scalars, bound,
                     counts)  # fmt: skip
        ok = h.min() >= 0
        spent = 2
        while ok:
            reach = _reach(h, rho[e], gamma[e], scalars, newton_steps)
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
            new_h = _h_along(curve, params[e], merged_t[is_new], feature_map, geometric, world,
                             model, scalars, bound, counts)  # fmt: skip
            if new_h.min() < 0:
                ok = False
                break
            merged_h = np.empty(len(merged_t))
            merged_h[~is_new] = h
            merged_h[is_new] = new_h
            t, h = merged_t, merged_h
        valid[e] = ok


@numba.njit(cache=True)
def _h_along(curve, params, t, features, geometric, world, model, scalars, bound, counts):
    """h at fractions t of one curve: its states, their features, the geometric prior mean."""
    states = _states(curve, params, t)
    prior = disc_distance(states[:, :2], *world) if geometric else np.zeros(len(t))
    xs = _scaled_features(states, features, model[0])
    return _h(xs, prior, model[1:], scalars, bound, counts)

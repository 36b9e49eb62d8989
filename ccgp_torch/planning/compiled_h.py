"""h at states, compiled: what the certified validator's compiled walk (compiled_walk.py)
evaluates at each point. The features the GP sees (identity, SE(2), the disc's clearances,
an arm's fk map from one FK that also serves its geometric prior mean), the prior mean (the
planar disc's closed forms, an arm of spheres' compiled clearance), the GP's mean from its
kernel row and its variance through the model's variance bound, with one noise variance or a
geometric noise's at each point's d_geom (CertifiedValidator.h is the reference)."""

from __future__ import annotations

import math

import numba
import numpy as np

from ccgp_torch.gp.features import FAR
from ccgp_torch.gp.predictor import VARIANCE_FLOOR
from ccgp_torch.planning.compiled_arm import local_rate, origins
from ccgp_torch.robots.arm_collision import sphere_clearance
from ccgp_torch.robots.fk import _forward_kinematics
from ccgp_torch.worlds.world import disc_distance, disc_nearest_two

NO_BOUND, DIRECTIONS, SUBSETS = 0, 1, 2  # variance: exact, the factor's first directions, subsets
IDENTITY, SE2, FK, CLEARANCES = 0, 1, 2, 3  # feature maps: x, (x, y, cos, sin), link origins,
# the disc's two nearest obstacles' signed distances
NO_PRIOR, DISC, SPHERES = 0, 1, 2  # geometric prior means: none, planar disc, arm of spheres
GP_LOSS_SHARE = 0.1  # largest share of a point's h bound its GP part's Lipschitz loss may take


@numba.njit(cache=True)
def h_states(states, options, disc, arm, model, scalars, counts):
    """h at (m, D) states (gp_h of their inputs)."""
    xs, prior, _ = inputs(states, options, disc, arm, model[0], np.zeros(0))
    return gp_h(xs, prior, model[1:], scalars, options[0], counts)


@numba.njit(cache=True)
def inputs(states, options, disc, arm, inv_ls, step):
    """(m, D) states -> (m, F) scaled features, (m,) geometric prior means (one FK for both on
    an arm) and (m,) an arm's local rates along a straight motion `step` (compiled_arm.py;
    zeros without an arm of spheres or with an empty step)."""
    features, prior_kind = options[1], options[2]
    frames = np.zeros((0, 0, 4, 4))
    rate = np.zeros(len(states))
    if features == FK or prior_kind == SPHERES:
        frames = _forward_kinematics(states, *arm[0])
    if prior_kind == DISC:
        prior = disc_distance(states[:, :2], *disc)
    elif prior_kind == SPHERES:
        prior = sphere_clearance(frames, *arm[1], *arm[2])
        if len(step):
            rate = local_rate(frames, step, arm[0][2], *arm[3][:4])
    else:
        prior = np.zeros(len(states))
    if features == FK:
        xs = origins(frames, inv_ls)
    elif features == CLEARANCES:  # ClearanceFeatures: capped at FAR, of the prior's world
        xs = np.minimum(disc_nearest_two(states[:, :2], *disc), FAR) * inv_ls
    else:
        xs = _scaled_features(states, features, inv_ls)
    return xs, prior, rate


@numba.njit(cache=True, error_model="numpy")
def bounded_h(xs, prior, apart, known_r, options, model, scalars, counts):
    """h at points with features xs and prior means `prior` (m,), each `apart` (m, K) (scaled
    distance r) from K points whose GP parts known_r are known; returns h and the rows the GP
    computed.

    With a geometric prior mean, h = d_geom + r with r = E[r] - sqrt(2) c sqrt(V), and r alone
    obeys |r(x) - r(x')| <= L d_k(r(x, x')) (CertifiedValidator's argument without the d_geom
    term). So a point whose d_geom is computed gets the lower bound
    d_geom + max_j (r_j - L d_k(apart_ij)) from the known r_j (each itself a lower bound of r
    there: h - d_geom where h >= 0), and the GP only where that bound is negative (a rejection
    needs h's own sign) or gives away more than GP_LOSS_SHARE of itself (a smaller radius
    would cost more points than the GP). Not with a geometric noise (model[10] not empty),
    whose sigma makes r depend on d_geom too."""
    h = np.empty(len(prior))
    exact = np.ones(len(prior), dtype=np.bool_)
    if options[2] != NO_PRIOR and not len(model[10]):
        lipschitz, s = scalars[4], math.sqrt(scalars[1])
        for i in range(len(prior)):
            best, given = -np.inf, 0.0
            for j in range(len(known_r)):
                r = apart[i, j]
                loss = lipschitz * s * math.sqrt(2.0 * -math.expm1(-0.5 * r * r))
                if known_r[j] - loss > best:
                    best, given = known_r[j] - loss, loss
            bound = prior[i] + best
            if bound >= 0 and given <= GP_LOSS_SHARE * bound:
                h[i], exact[i] = bound, False
    rows = np.nonzero(exact)[0]
    counts[0] += len(prior) - len(rows)
    if len(rows):
        h[rows] = gp_h(xs[rows], prior[rows], model[1:], scalars, options[0], counts)
    return h, rows


@numba.njit(cache=True, error_model="numpy")
def h_near(states, near, near_r, scales, norm, options, disc, arm, model, scalars, counts):
    """h at (m, D) states bounded from the (K, D) states `near` whose GP parts near_r are
    known (NaN: none), r = ||(x - x_j) * scales||_norm apart (bounded_h), and their
    geometric prior means."""
    xs, prior, _ = inputs(states, options, disc, arm, model[0], np.zeros(0))
    known = np.nonzero(near_r == near_r)[0]
    apart = np.empty((len(states), len(known)))
    for i in range(len(states)):
        for k in range(len(known)):
            total = 0.0
            for d in range(states.shape[1]):
                gap = abs(states[i, d] - near[known[k], d]) * scales[d]
                total = total + gap if norm == 1 else total + gap * gap
            apart[i, k] = total if norm == 1 else math.sqrt(total)
    h, _ = bounded_h(xs, prior, apart, near_r[known], options, model, scalars, counts)
    return h, prior


@numba.njit(cache=True)
def _scaled_features(states, feature_map, inv_ls):
    """(m, D) states -> (m, F) features times 1 / lengthscale (gp/features.py's maps)."""
    if feature_map == SE2:  # (x, y, cos theta, sin theta)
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
def gp_h(xs, prior, model, scalars, bound, counts):
    """(m, F) scaled features, (m,) prior means -> (m,) h, as CertifiedValidator.h computes
    it: with a variance bound, a lower bound of h where it is >= 0 and h's sign where < 0.
    `model`: CompiledWalk.model without the lengthscales. The noise variance: scalars[2], or
    with a geometric noise (knots and log variances in the model) its value at each point's
    d_geom `prior`; scalars[2] is then the smallest it takes, V's lower bound (as the
    reference's)."""
    centres_t, centres_sq, alpha, head, tail, anchors_t, anchors_sq, subsets, factors = model[:9]
    mean0, s2, noise, scale = scalars[0], scalars[1], scalars[2], scalars[3]
    m, n = len(xs), len(centres_sq)
    noises = _noise_at(prior, model[9], model[10], scalars[7], noise)
    k = np.zeros((m, n))
    bits = np.empty(n, dtype=np.int64)
    for i in range(m):
        _square_distances(xs[i], centres_t, k[i])
        scaled_exp(k[i], -0.5, s2, bits)
    mean = mean0 + prior + np.dot(k, alpha)
    h = np.empty(m)
    counts[0] += m
    if bound == SUBSETS:
        var = _subsets_variance(xs, k, anchors_t, anchors_sq, subsets, factors, s2, noises)
    else:
        v = np.dot(k, head)
        var = np.empty(m)
        for i in range(m):
            var[i] = s2 + noises[i] - _sum_squares(v[i])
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
            exact = s2 + noises[i] - _sum_squares(rest[j])
            if bound == DIRECTIONS:
                exact -= _sum_squares(v[i])
            if exact < VARIANCE_FLOOR:
                counts[3] += 1
                exact = VARIANCE_FLOOR
            h[i] = mean[i] - scale * math.sqrt(exact)
    return h


@numba.njit(cache=True)
def _noise_at(prior, knots, log_variance, floor, noise):
    """(m,) the noise variance at points of d_geom `prior`: GeometricNoise's
    floor + exp(f(d_geom)), f interpolating `log_variance` between `knots` (clamped at the
    ends), or the one `noise` where there are no knots."""
    out = np.full(len(prior), noise)
    if not len(knots):
        return out
    last = len(knots) - 1
    for i in range(len(prior)):
        g = min(max(prior[i], knots[0]), knots[last])
        k = 0
        while k < last - 1 and g > knots[k + 1]:
            k += 1
        w = (g - knots[k]) / (knots[k + 1] - knots[k])
        out[i] = floor + math.exp((1.0 - w) * log_variance[k] + w * log_variance[k + 1])
    return out


@numba.njit(cache=True, fastmath={"contract"})
def _square_distances(x, centres_t, out):
    """out (n,) <- ||x - c_j||^2 for the (F, n) centres, four features a pass (one pass a
    feature spent its time loading and storing `out`)."""
    f, count = 0, len(x)
    while f + 4 <= count:
        a0, a1, a2, a3 = x[f], x[f + 1], x[f + 2], x[f + 3]
        c0, c1, c2, c3 = centres_t[f], centres_t[f + 1], centres_t[f + 2], centres_t[f + 3]
        for j in range(len(out)):
            out[j] += (a0 - c0[j]) ** 2 + (a1 - c1[j]) ** 2 + (a2 - c2[j]) ** 2 + (a3 - c3[j]) ** 2
        f += 4
    while f < count:
        a, c = x[f], centres_t[f]
        for j in range(len(out)):
            out[j] += (a - c[j]) ** 2
        f += 1


# exp(x) = 2^k exp(r), x = k ln 2 + r with |r| <= ln(2) / 2: Taylor's series to degree 13
# (remainder below 5e-18) and 2^k from its bits. Written out because numba calls libm's
# scalar exp per element (PyPI's llvmlite has no vector math library), which made the
# kernel row the walk's largest cost; this form vectorises and is within 1 ulp of np.exp
# (tests/test_compiled_walk.py).
_LOG2E, _LN2_HI, _LN2_LO = 1.4426950408889634, 6.93147180369123816490e-01, 1.9082149292705877e-10
_TAYLOR = tuple(1.0 / math.factorial(i) for i in range(14))


@numba.njit(cache=True, fastmath={"contract"})
def scaled_exp(x, a, b, bits):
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
def _subsets_variance(xs, k, anchors_t, anchors_sq, subsets, factors, s2, noises):
    """The variance given only the subset of pairs of each point's nearest anchor
    (VarianceBounds.predict_numpy): one product per anchor for its points; `noises` (m,)
    their noise variances."""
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
            var[rows[r]] = s2 + noises[rows[r]] - _sum_squares(v[r])
        start = stop
    return var

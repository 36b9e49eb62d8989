"""The certified validator's walk, compiled with numba: straight edges and Dubins curves.

CertifiedValidator._decide_batch is the reference: the same points, the same bounds, the same
decisions (tests/test_compiled_walk.py checks that they agree and that both are sound against
brute force). The reference spends most of its time in numpy's per-call overhead: an edge
takes two or three rounds of some 40 small array operations, about 1 us apiece, around a GP
prediction of a handful of points. Compiled, an edge costs what its arithmetic costs.

It covers the models the CPU predicts in numpy with a constant prior mean and the identity or
SE(2) feature map: exact GPs (through the subsets variance bound above 512 pairs) and SGPR,
whose variance has one factor, V_lat = s^2 - ||k(x, C) W||^2 (GPPredictor.variance_factor).
Other models (an SVGP, a geometric prior mean, the arms' FK features) walk in numpy.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING

import numba
import numpy as np

from ccgp_torch.gp import predictor as gp_predictor
from ccgp_torch.gp.features import FeatureMap, SE2Features
from ccgp_torch.gp.predictor import VARIANCE_FLOOR, GPPredictor
from ccgp_torch.robots.dubins_path import DubinsSegments, dubins_poses

if TYPE_CHECKING:
    from ccgp_torch.validators import CertifiedValidator

SHRINK = 1.0 - 1e-9  # radii are shrunk against round-off, as in CertifiedValidator._reach
NO_BOUND, DIRECTIONS, SUBSETS = 0, 1, 2
STRAIGHT_EDGE, DUBINS_CURVE = 0, 1
FEATURES = {FeatureMap: 0, SE2Features: 1}  # identity, (x, y, cos theta, sin theta)


def supports(predictor: GPPredictor) -> bool:
    """Whether the compiled walk covers this model (module docstring)."""
    return (
        predictor.geometric is None
        and type(predictor.feature_map) in FEATURES
        and (predictor.variance_bound == "subsets" or predictor.variance_factor() is not None)
    )


class CompiledWalk:
    """The walk for one CertifiedValidator: `edges(a, b)` for straight edges, `curve` for a
    Dubins curve; both count into the validator's stats."""

    def __init__(self, validator: CertifiedValidator) -> None:
        predictor = validator.predictor
        inv_ls, centres, centres_sq, alpha, chol_inv_t, _ = predictor._numpy_state()
        empty = np.zeros((1, 1))
        anchors, anchors_sq, subsets = empty, np.zeros(1), np.zeros((1, 1), dtype=np.int64)
        factors = np.zeros((1, 1, 1))
        if validator.bounded and predictor.variance_bound == "subsets":
            bound, head, tail = SUBSETS, empty, chol_inv_t
            anchors, anchors_sq, subsets, factors = predictor._variance_subsets()
            anchors = anchors.T
        else:
            factor = predictor.variance_factor()
            width = gp_predictor.VARIANCE_BOUND_DIRECTIONS if validator.bounded else len(factor.T)
            bound = DIRECTIONS if validator.bounded else NO_BOUND
            head, tail = factor[:, :width], factor[:, width:]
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
                math.sqrt(2.0) * validator.c,
                validator.lipschitz,
                validator.tol,
            ]
        )
        self.options = np.array(
            [
                bound,
                FEATURES[type(predictor.feature_map)],
                validator.max_fill,
                validator.max_evaluations,
            ],
            dtype=np.int64,
        )
        self.validator = validator

    def edges(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(E, D), (E, D) -> (E,) whether each straight edge is valid."""
        params = np.ascontiguousarray(np.concatenate([a, b - a], axis=1), dtype=np.float64)
        rho = np.linalg.norm((b - a) * self.validator.certificate.inv_lengthscale, axis=-1)
        return self._walk(STRAIGHT_EDGE, params, rho)

    def curve(self, segments: DubinsSegments, rho: float) -> bool:
        """Whether the Dubins curve is valid; rho its scaled length (CertifiedValidator)."""
        params = np.concatenate(
            [segments.start, [segments.radius], segments.turns, segments.lengths]
        )
        return bool(self._walk(DUBINS_CURVE, params[None].astype(np.float64), np.array([rho]))[0])

    def _walk(self, curve: int, params: np.ndarray, rho: np.ndarray) -> np.ndarray:
        v = self.validator
        valid = np.empty(len(params), dtype=np.bool_)
        counts = np.zeros(4, dtype=np.int64)
        _walk(curve, params, rho, *self.model, self.scalars, self.options, valid, counts)
        v.stats.evaluations += int(counts[0])
        v.stats.exact_variances += int(counts[1])
        v.stats.undecided += int(counts[2])
        if counts[3]:
            v.predictor.negative_variances += int(counts[3])
            warnings.warn("GP variance below 1e-12 clamped (round-off)", stacklevel=4)
        return valid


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
def _h(
    xs,
    centres_t,
    centres_sq,
    alpha,
    head,
    tail,
    anchors_t,
    anchors_sq,
    subsets,
    factors,
    scalars,
    bound,
    counts,
):
    """(m, F) scaled features -> (m,) h, as CertifiedValidator.h computes it: with a variance
    bound, a lower bound of h where it is >= 0 and h's sign where it is < 0."""
    mean0, s2, noise, scale = scalars[0], scalars[1], scalars[2], scalars[3]
    cross = np.dot(xs, centres_t)
    m, n = cross.shape
    k = np.empty((m, n))
    for i in range(m):
        norm = _sum_squares(xs[i])
        for j in range(n):
            k[i, j] = s2 * math.exp(-0.5 * max(norm + centres_sq[j] - 2.0 * cross[i, j], 0.0))
    mean = mean0 + np.dot(k, alpha)
    h = np.empty(m)
    counts[0] += m
    if bound == SUBSETS:
        nearest = np.argmin(anchors_sq - 2.0 * np.dot(xs, anchors_t), axis=1)
    else:
        v = np.dot(k, head)
    for i in range(m):
        if bound == SUBSETS:  # the posterior given the nearest anchor's subset of pairs
            subset = subsets[nearest[i]]
            ks = np.empty(len(subset))
            for j in range(len(subset)):
                ks[j] = k[i, subset[j]]
            var = s2 + noise - _sum_squares(np.dot(ks, factors[nearest[i]]))
        else:
            var = s2 + noise - _sum_squares(v[i])
        if var < VARIANCE_FLOOR:
            counts[3] += 1
            var = VARIANCE_FLOOR
        h[i] = mean[i] - scale * math.sqrt(var)
        # V >= the noise: where even that leaves h >= 0 the sign needs the exact variance.
        if bound != NO_BOUND and h[i] < 0 and mean[i] - scale * math.sqrt(noise) >= 0:
            counts[1] += 1
            var = s2 + noise - _sum_squares(np.dot(k[i], tail))  # subsets: the full factor
            if bound == DIRECTIONS:  # tail: the directions the bound left out
                var -= _sum_squares(v[i])
            if var < VARIANCE_FLOOR:
                counts[3] += 1
                var = VARIANCE_FLOOR
            h[i] = mean[i] - scale * math.sqrt(var)
    return h


@numba.njit(cache=True, error_model="numpy")
def _reach(h, rho, s2, lipschitz, tol):
    """Half-width in t certified by each point (CertifiedValidator._reach, no geometric mean):
    the largest scaled r with s sqrt(2 (1 - exp(-r^2 / 2))) <= (h + tol) / L, over rho."""
    out = np.empty(len(h))
    for i in range(len(h)):
        budget = h[i] + tol
        u = (budget / lipschitz) ** 2 / (2.0 * s2)
        if budget <= 0:
            out[i] = 0.0
        elif u >= 1.0:
            out[i] = np.inf
        else:
            out[i] = SHRINK * math.sqrt(-2.0 * math.log1p(-u)) / rho
    return out


@numba.njit(cache=True, error_model="numpy")
def _walk(
    curve,
    params,
    rho,
    inv_ls,
    centres_t,
    centres_sq,
    alpha,
    head,
    tail,
    anchors_t,
    anchors_sq,
    subsets,
    factors,
    scalars,
    options,
    valid,
    counts,
):
    """Decide curve e (params[e], scaled length rho[e]) into valid[e]; counts += (evaluations,
    exact variances, undecided curves, clamped variances)."""
    s2, lipschitz, tol = scalars[1], scalars[4], scalars[5]
    bound, feature_map, max_fill, max_evaluations = options[0], options[1], options[2], options[3]
    model = (centres_t, centres_sq, alpha, head, tail, anchors_t, anchors_sq, subsets, factors)
    for e in range(len(params)):
        t = np.array([0.0, 1.0])
        xs = _scaled_features(_states(curve, params[e], t), feature_map, inv_ls)
        h = _h(xs, *model, scalars, bound, counts)
        ok = h.min() >= 0
        spent = 2
        while ok:
            reach = _reach(h, rho[e], s2, lipschitz, tol)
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
            xs = _scaled_features(_states(curve, params[e], new_t), feature_map, inv_ls)
            new_h = _h(xs, *model, scalars, bound, counts)
            if new_h.min() < 0:
                ok = False
                break
            merged_h = np.empty(len(merged_t))
            merged_h[~is_new] = h
            merged_h[is_new] = new_h
            t, h = merged_t, merged_h
        valid[e] = ok

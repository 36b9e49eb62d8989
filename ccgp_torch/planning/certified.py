"""The certified validator: accepts an edge only with a proof that g >= c on all of it
(the proof is in CertifiedValidator's docstring; the compiled walk is compiled_walk.py)."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable

import numpy as np

from ccgp_torch.config import (
    CertifiedValidatorConfig,
    default,
)
from ccgp_torch.gp.predictor import GPPredictor
from ccgp_torch.planning import compiled_walk
from ccgp_torch.planning.validators import EdgeValidator, Interpolation
from ccgp_torch.robots.dubins_path import DubinsSegments


class CertifiedValidator(EdgeValidator):
    r"""Accepts an edge only with a proof that g >= c on all of it; decides every edge.

    Work with h(x) = E[d(x)] - sqrt(2) c sqrt(V[d(x)]): for V > 0, h >= 0 <=> g >= c.

    Lipschitz bound. Let H be the RKHS of the kernel k and d_k(x, x') = ||k(x,.) - k(x',.)||_H.
    (1) The mean is m + sum_i alpha_i k(x_i, .) = m + f with f in H, ||f||_H^2 = alpha^T K alpha,
        so by the reproducing property and Cauchy-Schwarz
        |E[d(x)] - E[d(x')]| = |<f, k(x,.) - k(x',.)>_H| <= ||f||_H d_k(x, x').
    (2) The latent posterior covariance k_p = k - k_X^T (K + s_n^2 I)^{-1} k_X is a kernel with
        k - k_p positive semi-definite, so its metric d_p <= d_k; and sqrt V_lat(x) = ||phi_p(x)||
        for a feature map of k_p, so |sqrt V_lat(x) - sqrt V_lat(x')| <= d_p(x, x') <= d_k(x, x').
        The predictive sqrt(V_lat + s_n^2) is a 1-Lipschitz function of sqrt V_lat: same bound.
        Sparse models (centres = inducing points): SGPR's V_lat = <phi(x), T phi(x)> with
        0 <= T <= I, so the same holds; an SVGP's T can exceed I by its variational
        covariance, and the bound is L_V d_k with L_V = sqrt(max(1, lambda_max(S_w))).
    Hence |h(x) - h(x')| <= L d_k(x, x') with L = ||f||_H + sqrt(2) c L_V, one constant per
    checkpoint. Along an edge x(t), t in [0, 1], with scaled length rho >= ||(x(t) - x(t')) / l||
    / |t - t'| (exact for a straight edge; length / l_min for a constant-speed curve, and
    length sqrt(1 / l_xy^2 + (turn_rate / l_theta)^2) for a planar curve whose heading turns at
    most turn_rate per metre, as a Dubins curve does), a point t_i with
    h(t_i) = h_i certifies h >= -tol on |t - t_i| <= r(h_i) / rho, where r is the largest scaled
    distance with d_k(r) <= (h_i + tol) / L; for RBF d_k(r) = s sqrt(2 (1 - exp(-r^2/2))) exactly
    (tighter than the linear bound s r, and saturating: an h_i >= L s sqrt(2) certifies the
    whole edge).

    Geometric prior mean. With E[d] = d_geom + E[r] (gp/geometric.py), the GP's part is bounded
    as above and d_geom by its own Lipschitz bound along the edge: |d_geom(x(t)) - d_geom(x(t'))|
    <= gamma |t - t'|, gamma = the robot's clearance_rate of the step (the planar disc's distance
    is 1-Lipschitz in its position, so gamma = the position's step length, or a Dubins curve's
    planar length: position moves at most the arc length; an arm: sum_j R_j |dq_j|). d_geom may
    have kinks (corners, equidistant obstacles); a Lipschitz bound does not care. So
    |h(t) - h(t_i)| <= F(|t - t_i|) := L d_k(rho |t - t_i|) + gamma |t - t_i|, and t_i certifies
    the tau with F(tau) <= h_i + tol. F is concave (d_k is, for r >= 0) and increasing, so
    Newton's method on F(tau) = h_i + tol from tau = 0 stays below the root at every step (the
    tangent of a concave function lies above it): each iterate is a sound radius, a few
    iterations are close to the best one. A geometric noise (gp/noise.py) moves sigma by at
    most L_sigma times d_geom's move, so h's by sqrt(2) c L_sigma gamma |t - t'| more: gamma is
    multiplied by 1 + sqrt(2) c L_sigma (LipschitzCertificate.noise_lipschitz).

    Variance bound. Every radius above needs only a lower bound h_i <= h(t_i) at its point (the
    Lipschitz bound is of the true h), and a rejection needs h(t_i) < 0. So for a model with a
    variance bound (VarianceBounds.predict_numpy; c > 0) h_i is first computed with an
    upper bound of V (an exact GP's posterior given a subset of its pairs, O(|S|^2) a point
    instead of O(n^2); or the first directions of the variance's factor, O(r m) instead of
    O(m^2)). Where that gives h_i < 0, a lower bound of V (the noise, for the predictive
    variance) shows h < 0 when E[d] is small, and only the points in between get the exact
    variance, which then rejects the edge or replaces h_i. The decisions are as sound as with
    the exact variance everywhere; stats.exact_variances counts the points that needed it.

    Search. Evaluate h at both ends; then, in rounds, fill every uncovered gap with evenly
    spaced points, as many as would cover it if h there were no lower than at the gap's ends
    (so a gap is usually closed in one round; each round is one batched GP call, whose cost at
    large n is reading the n x n factor once). Points go only where the bound cannot yet decide,
    as in Piyavskii-Shubert. An edge is rejected as soon as a point with h < 0 (g < c) is found,
    accepted when the certified intervals cover [0, 1], and rejected as undecided (counted in
    stats.undecided, never accepted) when it would exceed max_evaluations. Straight edges and
    Dubins curves walk compiled (compiled_walk.py: the same points and decisions, 2-7x less
    time; on an arm of spheres fewer points, by a local rate of its clearance) where it covers
    the model; `compiled=False` keeps the numpy walk, the reference it is tested against, and
    `variance_bound=False` computes the exact variance everywhere.
    """

    name = "certified"

    # Cap on the points put into one gap per round; a deeper dip takes another round.
    max_fill = 64
    newton_steps = 4  # on the geometric mean's radius equation (each iterate is sound)
    shrink = 1.0 - 1e-9  # every radius is shrunk by this against round-off

    def __init__(
        self,
        predictor: GPPredictor,
        delta: float,
        tol: float = default(CertifiedValidatorConfig, "tol"),
        max_evaluations: int = default(CertifiedValidatorConfig, "max_evaluations"),
        compiled: bool = True,
        variance_bound: bool = True,
    ) -> None:
        super().__init__(predictor, delta)
        self.certificate = predictor.certificate()
        cert = self.certificate
        self.lipschitz = cert.mean_rkhs_norm + math.sqrt(2.0) * abs(self.c) * cert.std_lipschitz
        # d_geom's rate moves the mean, and a geometric noise's sigma with it (docstring)
        self.geometric_gain = 1.0 + math.sqrt(2.0) * abs(self.c) * cert.noise_lipschitz
        self.tol = tol
        self.max_evaluations = max_evaluations
        cpu = self.device.type == "cpu"
        self.bounded = variance_bound and cpu and (predictor.bounds.kind is not None) and self.c > 0
        self.walk: compiled_walk.CompiledWalk | None = None  # where it covers the model
        if compiled and (self.use_numpy or self.bounded) and compiled_walk.supports(predictor):
            parameters = compiled_walk.WalkParameters(
                self.c,
                self.lipschitz,
                tol,
                self.shrink,
                self.max_fill,
                max_evaluations,
                self.newton_steps,
                self.bounded,
                self.geometric_gain,
            )
            self.walk = compiled_walk.CompiledWalk(predictor, parameters)

    def h(self, x: np.ndarray) -> np.ndarray:
        """(m, D) -> (m,) h = E[d] - sqrt(2) c sqrt(V[d]); with the variance bound (class
        docstring) a lower bound of it where that is >= 0, and an upper bound where that is
        < 0: the sign is always h's own. Compiled where self.walk covers the model."""
        if self.walk is not None:
            h = self.walk.h(x)
            self._tally()
            return h
        scale = math.sqrt(2.0) * self.c
        if not self.bounded:
            mean, var = self._predict(x)
            return mean - scale * np.sqrt(var)
        self.stats.evaluations += len(x)
        mean, var, exact_variance = self.predictor.bounds.predict_numpy(x)
        h = mean - scale * np.sqrt(var)
        low = h < 0
        if low.any():  # V >= the noise (predictive) or 0 (latent): h at that V bounds h above
            floor = self.predictor.noise if self.predictor.include_noise else 0.0
            h[low] = mean[low] - scale * math.sqrt(floor)
            unsure = low & (h >= 0)
            if unsure.any():
                self.stats.exact_variances += int(unsure.sum())
                h[unsure] = mean[unsure] - scale * np.sqrt(exact_variance(unsure))
        return h

    def _state_ok(self, x: np.ndarray) -> bool:
        return bool(self.h(x[None])[0] >= 0)  # g >= c, through the variance bound

    def _decide(
        self, interpolate: Interpolation, length: float, turn_rate: float | None = None
    ) -> bool:
        scales = self.certificate.inv_lengthscale
        if turn_rate is None:
            speed = self.certificate.speed
        else:  # r^2 <= (s_xy |d xy|)^2 + (s_theta |d theta|)^2 per unit of arc length
            speed = math.hypot(float(scales[:2].max()), float(scales[2]) * turn_rate)
        geometric = self.certificate.geometric
        rate = length * geometric.lipschitz * self.geometric_gain if geometric else 0.0
        if self.walk is not None and isinstance(interpolate, DubinsSegments):
            valid = self.walk.curve(interpolate, length * speed, rate)
            self._tally()
            return valid
        rho, gamma = np.array([length * speed]), np.array([rate])
        return bool(self._decide_batch(lambda ids, t: interpolate(t), rho, gamma)[0])

    def _decide_edges(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """All straight edges refined together (compiled where self.walk covers the model)."""
        if self.walk is not None:
            valid = self.walk.edges(a, b)
            self._tally()
            return valid
        step = b - a
        rho = self.certificate.scaled_length(step)  # exact, ARD
        geometric = self.certificate.geometric
        gamma = geometric.rate(step) * self.geometric_gain if geometric else np.zeros(len(step))
        return self._decide_batch(lambda ids, t: a[ids] + t[:, None] * step[ids], rho, gamma)

    def _tally(self) -> None:
        """Add what the compiled walk spent to the counters (its own and the predictor's)."""
        assert self.walk is not None
        evaluations, exact_variances, undecided, clamped = self.walk.take_counts()
        self.stats.evaluations += evaluations
        self.stats.exact_variances += exact_variances
        self.stats.undecided += undecided
        if clamped:
            self.predictor.negative_variances += clamped
            warnings.warn("GP variance below 1e-12 clamped (round-off)", stacklevel=3)

    def _reach(self, h: np.ndarray, rho: np.ndarray, gamma: np.ndarray) -> np.ndarray:
        """Half-width in t of the interval each point certifies (shrunk against round-off):
        the closed form without a geometric term, Newton from below with one (docstring)."""
        cert, budget = self.certificate, h + self.tol
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = cert.scaled_radius(budget / self.lipschitz) / rho
        newton = (gamma > 0) & (budget > 0)
        if newton.any():
            tau[newton] = self._newton_reach(budget[newton], rho[newton], gamma[newton])
        tau[budget <= 0] = 0.0
        return self.shrink * tau

    def _newton_reach(self, budget: np.ndarray, rho: np.ndarray, gamma: np.ndarray) -> np.ndarray:
        """The largest tau with L d_k(rho tau) + gamma tau <= budget, from below (gamma > 0)."""
        cert, tau = self.certificate, np.zeros_like(budget)
        for _ in range(self.newton_steps):
            r = rho * tau
            k = cert.kernel_distance(r)
            # d/dr of d_k(r) = s sqrt(2 (1 - exp(-r^2 / 2))); its limit at r = 0 is s.
            with np.errstate(divide="ignore", invalid="ignore"):
                slope = cert.outputscale * r * np.exp(-0.5 * r * r) / k
            slope = np.where(k > 0, slope, math.sqrt(cert.outputscale))
            excess = self.lipschitz * k + gamma * tau - budget
            tau = tau - excess / (self.lipschitz * slope * rho + gamma)
        return tau

    def _decide_batch(
        self,
        points: Callable[[np.ndarray, np.ndarray], np.ndarray],
        rho: np.ndarray,
        gamma: np.ndarray,
    ) -> np.ndarray:
        """Decide E edges; points(edge_ids (m,), t (m,)) -> (m, D); rho (E,) scaled lengths;
        gamma (E,) the geometric mean's rates (0 without one)."""
        num = len(rho)
        ids = np.repeat(np.arange(num), 2)
        t = np.tile([0.0, 1.0], num)
        h = self.h(points(ids, t))
        rejected = np.zeros(num, dtype=bool)
        rejected[ids[h < 0]] = True
        spent = np.full(num, 2)
        while True:
            keep = ~rejected[ids]
            ids, t, h = ids[keep], t[keep], h[keep]
            order = np.lexsort((t, ids))  # by edge, then by t
            ids, t, h = ids[order], t[order], h[order]
            reach = self._reach(h, rho[ids], gamma[ids])
            left, right = t[:-1] + reach[:-1], t[1:] - reach[1:]
            gap = (ids[1:] == ids[:-1]) & (left < right)
            if not gap.any():
                return ~rejected
            # Enough points to close each gap if h in it stayed at its ends' minimum.
            width = (right - left)[gap]
            fill = np.minimum(reach[:-1], reach[1:])[gap]
            count = np.clip(np.ceil(width / (2.0 * fill)), 1, self.max_fill).astype(np.int64)
            gap_ids = ids[:-1][gap]
            need = np.bincount(gap_ids, weights=count, minlength=num).astype(np.int64)
            over = (need > 0) & (spent + need > self.max_evaluations)
            self.stats.undecided += int(over.sum())
            rejected |= over
            ok = ~over[gap_ids]
            gap_ids, width, count, start = gap_ids[ok], width[ok], count[ok], left[gap][ok]
            if not len(gap_ids):
                continue
            spent += np.bincount(gap_ids, weights=count, minlength=num).astype(np.int64)
            new_ids = np.repeat(gap_ids, count)
            # Point j of k in a gap [l, l + w] sits at l + (j + 1/2) w / k.
            first = np.repeat(np.cumsum(count) - count, count)
            j = np.arange(len(new_ids)) - first
            k = np.repeat(count, count)
            new_t = np.repeat(start, count) + (j + 0.5) * np.repeat(width, count) / k
            new_h = self.h(points(new_ids, new_t))
            rejected[new_ids[new_h < 0]] = True
            ids = np.concatenate([ids, new_ids])
            t = np.concatenate([t, new_t])
            h = np.concatenate([h, new_h])

"""The compiled walk on an arm made of spheres (the MotionBenchMaker Panda, fk features, the
geometric prior mean): its local rate bound against dense clearances, its verdicts against
brute force and against the numpy walk."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ccgp_torch.config import ArmRobotConfig, SceneConfig, validate_config
from ccgp_torch.gp import GPPredictor
from ccgp_torch.gp.features import ForwardKinematicsFeatures
from ccgp_torch.gp.geometric import GeometricMean
from ccgp_torch.gp.noise import GeometricNoise
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.planning.compiled_arm import (
    arm_arrays,
    arm_collides,
    axis_reach,
    curvature,
    local_rate,
)
from ccgp_torch.robots import make_robot
from ccgp_torch.robots.arm import ArmRobot
from ccgp_torch.worlds.scene import Scene
from tests.helpers import assert_certified_sound, brute_min_g


@pytest.fixture(scope="module")
def panda() -> ArmRobot:
    files = {"urdf": "panda/panda_spherized.urdf", "srdf": "panda/panda.srdf"}  # shipped
    return make_robot(ArmRobotConfig(**files, group="panda_arm", self_collision=True))


@pytest.fixture(scope="module")
def scene() -> Scene:
    """A shelf board, a post and a ball in front of the arm."""
    obstacles = [
        {"type": "box", "center": [0.55, 0.0, 0.45], "size": [0.3, 0.8, 0.04]},
        {"type": "box", "center": [-0.4, -0.4, 0.5], "size": [0.1, 0.1, 1.0]},
        {"type": "sphere", "center": [0.4, 0.35, 0.7], "radius": 0.1},
    ]
    config = validate_config(SceneConfig, {"kind": "scene", "obstacles": obstacles}, "t", None)
    return Scene.from_config(config)


def motions(arm: ArmRobot, count: int, length: float, seed: int):
    """Straight motions a -> b within the joint limits, up to `length` rad long."""
    rng = np.random.default_rng(seed)
    low, high = arm.state_bounds(None).T
    a = rng.uniform(low, high, (count, arm.state_dim))
    step = rng.normal(size=a.shape)
    step *= rng.uniform(0.05, length, (count, 1)) / np.linalg.norm(step, axis=1, keepdims=True)
    return a, np.clip(a + step, low, high)


def test_the_local_rate_bounds_the_clearance_along_motions(panda, scene):
    """d(t) >= d(t_i) - A tau - B tau^2 / 2 for tau = |t - t_i| (compiled_arm.py), against
    the clearance at 401 points of each motion; A never above the global rate, often well
    below it, and the bound not loose by more than a few times where the clearance changes
    fastest."""
    chain, _, _, rates = arm_arrays(None, panda, scene)
    a, b = motions(panda, 120, 1.5, seed=0)
    t = np.linspace(0.0, 1.0, 401)
    worst, ratio = 0.0, []
    for start, end in zip(a, b, strict=True):
        step = end - start
        q = start + t[:, None] * step
        d = panda.clearance(scene, torch.as_tensor(q)).numpy()
        rate = local_rate(panda.transforms(q), step, chain[2], *rates[:4])
        bend = curvature(step, rates[1], rates[4])
        gamma = float(panda.clearance_rate(step))
        assert np.all(rate <= gamma + 1e-12)
        ratio.append(np.median(rate) / gamma)
        for i in range(0, len(t), 20):
            tau = np.abs(t - t[i])
            allowed = rate[i] * tau + 0.5 * bend * tau**2
            assert np.all(d >= d[i] - allowed - 1e-12)
            moved = tau > 0
            worst = max(worst, float(np.max((d[i] - d[moved]) / allowed[moved])))
    assert np.median(ratio) < 0.8  # the local rate pays
    assert worst > 0.25  # the bound is not vacuous


def test_the_collision_check_is_the_clearance_below_zero(panda, scene):
    """arm_collides (only the bounds below zero, the first negative term) against the arm's
    clearance, on configurations of which about half collide, one by one and in fours."""
    arrays, q = arm_arrays(None, panda, scene), motions(panda, 2000, 0.1, seed=5)[0]
    collides = panda.clearance(scene, torch.as_tensor(q)).numpy() < 0
    assert 0.2 < collides.mean() < 0.8
    ones = [arm_collides(q[i : i + 1], arrays) for i in range(len(q))]
    fours = [arm_collides(q[i : i + 4], arrays) for i in range(0, len(q), 4)]
    np.testing.assert_array_equal(ones, collides)
    np.testing.assert_array_equal(fours, collides.reshape(-1, 4).any(1))


def test_the_axis_reach_is_each_joints_fastest_centre(panda, scene):
    """axis_reach_j = max_c rho_j(c), and rho_j(c) is how fast centre c moves when joint j
    turns at unit rate: central differences of the FK, which know nothing of the axes."""
    chain, _, _, rates = arm_arrays(None, panda, scene)
    carrier, locals_, _ = panda._shape_layout
    q = motions(panda, 25, 0.1, seed=3)[0]

    def centres(q: np.ndarray) -> np.ndarray:
        frames = panda.transforms(q)[:, carrier]  # (m, S, 4, 4)
        return np.einsum("msij,sj->msi", frames, locals_[:, :, 3])[..., :3]

    h, expected = 1e-6, np.empty_like(q)
    for j in range(q.shape[1]):
        turn = np.eye(q.shape[1])[j] * h
        speed = np.linalg.norm(centres(q + turn) - centres(q - turn), axis=-1) / (2 * h)
        expected[:, j] = speed.max(1)
    got = axis_reach(panda.transforms(q), chain[2], *rates[:4], q.shape[1])
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-9)


def test_the_axis_reach_bounds_the_clearance_near_a_configuration(panda, scene):
    """d(q) >= d(w) - (sum_j |q_j - w_j| axis_reach_j(w) + B / 2) (compiled_executions'
    screen) for q up to 0.15 rad from w, the bound attained to a fair share somewhere."""
    chain, _, _, rates = arm_arrays(None, panda, scene)
    w, q = motions(panda, 400, 0.15, seed=4)
    reach = axis_reach(panda.transforms(w), chain[2], *rates[:4], w.shape[1])
    bend = np.array([curvature(g, rates[1], rates[4]) for g in q - w])
    allowed = (np.abs(q - w) * reach).sum(1) + 0.5 * bend
    d_w, d_q = (panda.clearance(scene, torch.as_tensor(x)).numpy() for x in (w, q))
    assert np.all(d_q >= d_w - allowed - 1e-12)
    assert np.max((d_w - d_q) / allowed) > 0.3  # not vacuous
    assert np.median(allowed / (np.abs(q - w) @ panda.geometry_reach)) < 0.8  # it pays


@pytest.fixture(
    scope="module", params=[(0.6, False), (20.0, False), (20.0, True)],
    ids=["short", "long", "long, geometric noise"],
)  # fmt: skip
def predictor(panda, scene, request) -> GPPredictor:
    """An exact GP of a smooth residual on the Panda's fk features, with the geometric mean
    of the spherized arm in the scene; the long lengthscale (as the MotionBenchMaker models
    fit) lets the walk bound most points' GP part from their neighbours'. With a geometric
    noise (gp/noise.py) that falls from 1 cm at contact to 1 mm at 5 cm."""
    features = ForwardKinematicsFeatures(panda.kinematics)
    rng = np.random.default_rng(1)
    low, high = panda.state_bounds(None).T
    x = torch.as_tensor(rng.uniform(low, high, (300, panda.state_dim)))
    y = 0.01 * torch.sin(x.sum(-1)) - 0.005
    lengthscale, geometric_noise = request.param
    geometric = GeometricMean(features.arm, scene)
    noise: float | torch.Tensor = 1e-5
    if geometric_noise:
        noise_model = GeometricNoise((0.0, 0.01, 0.05), 1e-8)
        noise_model.log_variance.data = torch.tensor([1e-4, 1e-5, 1e-6]).double().log()
        noise = noise_model(geometric(x)).detach()
    model = GPPredictor.exact(features(x), y, torch.tensor([lengthscale]), 1e-4, noise, 0.0)
    if geometric_noise:
        model.noise_model, model.noise = noise_model, noise_model.smallest
    model.feature_map = features
    model.geometric = geometric
    return model


@pytest.fixture(scope="module")
def edges(predictor):
    """150 motions up to 0.6 rad and g's minimum over 1001 points of each (brute force)."""
    a, b = motions(predictor.geometric.robot, 150, 0.6, seed=2)
    return a, b, brute_min_g(predictor, a, b, count=1001)


@pytest.mark.parametrize("delta", [0.05, pytest.param(0.3, marks=pytest.mark.slow)])
def test_the_compiled_arm_walk_is_sound_and_decides_as_the_numpy_walk(predictor, edges, delta):
    """No false accept against brute force, every clearly valid edge accepted; away from the
    threshold the same verdicts as the numpy walk (global rate, GP at every point), with
    fewer g-evaluations; state checks with h's sign and a lower bound of the numpy h (its
    value with a geometric noise)."""
    a, b, truth = edges
    compiled = CertifiedValidator(predictor, delta=delta)
    reference = CertifiedValidator(predictor, delta=delta, compiled=False)
    assert compiled.walk is not None and reference.walk is None
    verdict = assert_certified_sound(compiled, a, b, count=1001, truth=truth)
    numpy_verdict = assert_certified_sound(reference, a, b, count=1001, truth=truth)
    clear = (truth < compiled.c - 1e-6) | (truth >= compiled.c + 1e-3)
    np.testing.assert_array_equal(verdict[clear], numpy_verdict[clear])
    assert 0 < verdict.sum() < len(verdict)
    assert compiled.stats.evaluations < 0.85 * reference.stats.evaluations
    # State checks, each beside the state checked before it (as a planner samples near its tree)
    states = a[:40] + 1e-3
    h = np.array(
        [(compiled.h(a[i : i + 1]), compiled.h(states[i : i + 1]))[1][0] for i in range(40)]
    )
    h_numpy = reference.h(states)
    np.testing.assert_array_equal(h >= 0, h_numpy >= 0)
    assert np.all(h[h >= 0] <= h_numpy[h >= 0] + 1e-12)
    if predictor.noise_model is None:
        assert np.any(h[h >= 0] < h_numpy[h >= 0] - 1e-12)  # bounded from the state before
    else:  # a geometric noise: every point's own GP (compiled_h.bounded_h)
        np.testing.assert_allclose(h[h >= 0], h_numpy[h >= 0], rtol=1e-9)

"""The arm: its signed distance against closed forms and brute force, its tracker, the fk
feature map against GPyTorch's ForwardKinematicsKernel, its certificate, and the pipeline."""

from __future__ import annotations

import json
import math
import re

import fcl
import gpytorch
import numpy as np
import pytest
import torch

from ccgp_torch.config import ArmRobotConfig, SceneConfig, robot_differences, validate_config
from ccgp_torch.errors import ConfigError, PlanningError
from ccgp_torch.gp.features import ForwardKinematicsFeatures
from ccgp_torch.gp.fk_kernel import ControlPoints, ForwardKinematicsKernel
from ccgp_torch.gp.predictor import GPPredictor
from ccgp_torch.robots import ArmRobot, make_robot
from ccgp_torch.robots.arm import Kinematics, read_urdf
from ccgp_torch.robots.arm_collision import distance_request
from ccgp_torch.worlds import Scene
from tests.helpers import REPO, rrd_entities

PLANAR = ArmRobotConfig()
SEVEN = ArmRobotConfig(urdf="arm_7dof.urdf")
PANDA = ArmRobotConfig(
    urdf="panda/panda_spherized.urdf", srdf="panda/panda.srdf", group="panda_arm"
)


def scene(boxes=(), spheres=()) -> Scene:
    obstacles = [{"type": "box", "center": c, "size": s} for c, s in boxes]
    obstacles += [{"type": "sphere", "center": c, "radius": r} for c, r in spheres]
    config = validate_config(SceneConfig, {"kind": "scene", "obstacles": obstacles}, "t", None)
    return Scene.from_config(config)


def random_configs(robot: ArmRobot, n: int, seed: int) -> torch.Tensor:
    bounds = torch.as_tensor(robot.state_bounds(None))
    u = torch.rand(
        n, robot.state_dim, generator=torch.Generator().manual_seed(seed), dtype=bounds.dtype
    )
    return bounds[:, 0] + u * (bounds[:, 1] - bounds[:, 0])


def primitive_sdf(robot: ArmRobot, q: torch.Tensor, point: np.ndarray) -> np.ndarray:
    """(N,) the signed distance from `point` to the nearest of the arm's primitives, in closed
    form: a cylinder (local axis z) from the radial and axial excess, a sphere from its centre."""
    frames = robot.frames(q)
    best = np.full(len(q), np.inf)
    for link, shape, local in robot.shapes:
        pose = frames[link].numpy() @ local  # (N, 4, 4)
        p = np.einsum("nji,nj->ni", pose[:, :3, :3], point - pose[:, :3, 3])  # in the shape frame
        if isinstance(shape, fcl.Sphere):
            d = np.linalg.norm(p, axis=1) - shape.radius
        else:
            radial = np.linalg.norm(p[:, :2], axis=1) - shape.radius
            axial = np.abs(p[:, 2]) - shape.lz / 2
            outside = np.hypot(np.maximum(radial, 0), np.maximum(axial, 0))
            d = np.where((radial > 0) | (axial > 0), outside, np.maximum(radial, axial))
        best = np.minimum(best, d)
    return best


@pytest.mark.parametrize(
    "config,low,high",
    [(PLANAR, [-1.5, -1.5, -0.1], [1.5, 1.5, 0.1]), (SEVEN, [-0.8, -0.8, 0.2], [0.8, 0.8, 1.4])],
    ids=["planar", "7dof"],
)
def test_sphere_distance_matches_closed_form(config, low, high):
    """Sphere obstacle vs the arm: exact both outside and inside (for a sphere the penetration
    depth is its radius minus the centre's signed distance)."""
    robot = make_robot(config)
    rng = np.random.default_rng(0)
    signs = []
    for center in rng.uniform(low, high, (4, 3)):
        world = scene(spheres=[(center.tolist(), 0.2)])
        q = random_configs(robot, 300, int(rng.integers(1 << 30)))
        got = robot.clearance(world, q).numpy()
        want = primitive_sdf(robot, q, center) - 0.2
        np.testing.assert_allclose(got, want, atol=3e-4)  # FCL's GJK tolerance
        signs += [want < 0]
    assert 0.02 < np.concatenate(signs).mean() < 0.98  # both signs are tested


def surface_points(shape) -> np.ndarray:
    """(K, 3) points on a cylinder's side and caps (local axis z) or on a sphere, ~5 mm apart."""
    if isinstance(shape, fcl.Sphere):
        k = np.arange(2000) + 0.5  # a Fibonacci sphere
        z, phi = 1 - 2 * k / 2000, np.pi * (1 + 5**0.5) * k
        ring = np.sqrt(1 - z**2)
        return shape.radius * np.stack([ring * np.cos(phi), ring * np.sin(phi), z], -1)
    r, h = shape.radius, shape.lz
    u, v = np.meshgrid(np.linspace(-h / 2, h / 2, 200), np.linspace(0, 2 * np.pi, 48))
    side = np.stack([r * np.cos(v), r * np.sin(v), u], -1).reshape(-1, 3)
    rho, v = np.meshgrid(np.linspace(0, r, 10), np.linspace(0, 2 * np.pi, 48))
    disc = np.stack([rho * np.cos(v), rho * np.sin(v)], -1).reshape(-1, 2)
    caps = [np.column_stack([disc, np.full(len(disc), z)]) for z in (-h / 2, h / 2)]
    return np.concatenate([side, *caps])


def test_box_distance_matches_brute_force():
    """Box obstacle: separated distances equal the minimum of the box's signed distance over
    points sampled on every primitive's surface (an upper bound within the ~5 mm sampling); the
    sign agrees wherever the brute force is clear of it."""
    robot = make_robot(PLANAR)
    world = scene(boxes=[([1.2, 0.6, 0.0], [0.4, 0.5, 0.3])])
    q = random_configs(robot, 60, 1)
    got = robot.clearance(world, q).numpy()
    frames = robot.frames(q)
    center, half = world.box_centers[0], world.box_sizes[0] / 2
    brute = np.full(len(q), np.inf)
    for link, shape, local in robot.shapes:
        pose = frames[link].numpy() @ local
        pts = np.einsum("nij,kj->nki", pose[:, :3, :3], surface_points(shape))
        excess = np.abs(pts + pose[:, None, :3, 3] - center) - half
        sdf = np.linalg.norm(np.maximum(excess, 0), axis=-1) + np.minimum(excess.max(-1), 0)
        brute = np.minimum(brute, sdf.min(1))
    clear = brute > 0.01
    assert clear.sum() > 10 and (~clear).sum() > 3
    assert np.all(got[clear] <= brute[clear] + 1e-4)  # fcl's GJK tolerance
    assert np.all(got[clear] >= brute[clear] - 5e-3)  # the sampling's
    assert np.all(got[brute < -0.01] < 0)


@pytest.mark.parametrize("config", [SEVEN, PANDA], ids=["seven", "panda"])
def test_pruned_search_equals_all_pairs(config):
    """The pruned search (and, for the Panda's spheres, the compiled pass) returns the minimum
    over every (primitive, obstacle) pair."""
    robot = make_robot(config)
    rng = np.random.default_rng(2)
    world = scene(
        boxes=[(c.tolist(), [0.3, 0.2, 0.4]) for c in rng.uniform(-0.8, 0.8, (4, 3))],
        spheres=[(c.tolist(), 0.15) for c in rng.uniform(-0.8, 0.8, (4, 3))],
    )
    q = random_configs(robot, 80, 3)
    got = robot.clearance(world, q).numpy()
    frames = robot.frames(q)
    request = distance_request()
    obstacles = world.collision_objects()
    fcl_errors = []  # |fcl - closed form| of the sphere pairs
    for n in range(len(q)):
        want = np.inf
        for link, shape, local in robot.shapes:
            pose = frames[link][n].numpy() @ local
            link_obj = fcl.CollisionObject(shape, fcl.Transform(pose[:3, :3], pose[:3, 3]))
            for o, obstacle in enumerate(obstacles):
                d = fcl.distance(link_obj, obstacle, request, fcl.DistanceResult())
                if isinstance(shape, fcl.Sphere):  # the closed form, which fcl approximates
                    exact = world.signed_distance(pose[:3, 3])[o] - shape.radius
                    fcl_errors.append(abs(d - exact))
                    d = exact
                want = min(want, d)
        assert got[n] == pytest.approx(want, abs=1e-12)
    # GJK is ~1e-4 off at 0.6 m; a few of the Panda's 38,000 pairs it misses by centimetres
    # (e.g. two spheres 0.16 m apart: 0.20 m).
    assert len(fcl_errors) and np.quantile(fcl_errors, 0.99) < 5e-4


@pytest.mark.parametrize("config", [PLANAR, SEVEN, PANDA], ids=["planar", "seven", "panda"])
def test_compiled_fk_equals_pytorch_kinematics(config):
    """ArmRobot.frames (the compiled chain of robots/fk.py) equals pytorch_kinematics' own FK
    of the chain, frame by frame, over and beyond the joint limits."""
    robot = make_robot(config)
    q = 3 * random_configs(robot, 20, 0)
    want = robot.chain.forward_kinematics(q, end_only=False)
    got = robot.frames(q)
    assert list(got) == list(want)
    for name, transform in want.items():
        torch.testing.assert_close(got[name], transform.get_matrix(), rtol=0, atol=1e-12)
    features = ForwardKinematicsFeatures(robot.kinematics)  # an empty batch keeps its width
    assert features(np.zeros((0, robot.state_dim))).shape == (0, 3 * len(want))


def test_arm_tracks_a_joint_space_path():
    """With almost no noise the tracker follows the joint-space line and stops at its goal."""
    robot = make_robot(
        PLANAR.model_copy(update={"motion_noise": 1e-10, "observation_noise": 1e-10})
    )
    path = torch.as_tensor(robot.reference_path(np.array([[0.0, 0, 0], [1.0, -0.5, 0.5]]), 0.1))
    rollout = robot.track(path[None], torch.tensor([len(path)]), torch.Generator().manual_seed(0))
    assert bool(rollout.reached[0])
    end = rollout.true_states[rollout.active[:, 0].sum() - 1, 0]
    assert torch.allclose(end, torch.tensor([1.0, -0.5, 0.5], dtype=end.dtype), atol=0.05)
    assert (
        float((rollout.true_states[1:, 0] - rollout.true_states[:-1, 0]).abs().max()) <= 0.1 + 1e-9
    )


def test_fk_features_equal_gpytorch_fk_kernel():
    """The frozen predictor on fk features equals GPyTorch's exact GP with the
    ForwardKinematicsKernel on joint angles (same hyperparameters)."""
    text = read_urdf("arm_7dof.urdf")
    features = ForwardKinematicsFeatures(Kinematics(urdf=text, end_link="flange"))
    robot = ArmRobot(text)
    x = random_configs(robot, 60, 4)
    y = torch.sin(x).sum(-1)
    lengthscale, outputscale, noise, mean = 0.7, 1.3, 0.01, 0.2
    predictor = GPPredictor.exact(
        features(x), y, torch.tensor([lengthscale]), outputscale, noise, mean
    )
    predictor.feature_map = features

    class FKGP(gpytorch.models.ExactGP):
        def __init__(self):
            likelihood = gpytorch.likelihoods.GaussianLikelihood()
            super().__init__(x, y, likelihood)
            self.mean_module = gpytorch.means.ConstantMean()
            fk = ForwardKinematicsKernel(ControlPoints(robot.chain))
            self.covar_module = gpytorch.kernels.ScaleKernel(fk)

        def forward(self, z):
            return gpytorch.distributions.MultivariateNormal(
                self.mean_module(z), self.covar_module(z)
            )

    model = FKGP().double()
    model.mean_module.constant.data.fill_(mean)
    model.covar_module.outputscale = outputscale
    model.covar_module.base_kernel.base_kernel.lengthscale = lengthscale
    model.likelihood.noise = noise
    model.eval()
    test = random_configs(robot, 40, 5)
    with torch.no_grad(), gpytorch.settings.fast_computations(False, False, False):
        posterior = model.likelihood(model(test))
    got_mean, got_var = predictor.predict(test)
    torch.testing.assert_close(got_mean, posterior.mean, atol=1e-8, rtol=0)
    torch.testing.assert_close(got_var, posterior.variance, atol=1e-6, rtol=0)
    np.testing.assert_allclose(predictor.predict_numpy(test.numpy())[0], got_mean.numpy())


@pytest.mark.parametrize("urdf,end", [("planar_arm_3.urdf", "tip"), ("arm_7dof.urdf", "flange")])
def test_fk_certificate_bounds_the_feature_distance(urdf, end):
    """||P(q) - P(q')|| / l <= ||(q - q') * state_scales||_1 (brute force over random pairs, small
    and large steps), and the bound is not loose by more than the joints' count."""
    features = ForwardKinematicsFeatures(Kinematics(urdf=read_urdf(urdf), end_link=end))
    rng = torch.Generator().manual_seed(6)
    dim = features.arm.state_dim
    a = (torch.rand(4000, dim, generator=rng, dtype=torch.float64) * 2 - 1) * math.pi
    for step in (1e-3, 0.1, 2.0):
        b = a + (torch.rand(a.shape, generator=rng, dtype=a.dtype) - 0.5) * step
        assert features.state_norm == 1
        scales = torch.as_tensor(features.state_scales(np.array([1 / 0.4])))
        lhs = (features(b) - features(a)).norm(dim=-1) / 0.4
        bound = ((b - a) * scales).norm(p=1, dim=-1)
        assert torch.all(lhs <= bound + 1e-9)
        assert torch.median(lhs / bound) > 1 / dim


@pytest.mark.parametrize("config", [PLANAR, SEVEN], ids=["planar", "7dof"])
def test_clearance_rate_bounds_the_fcl_distance_along_motions(config):
    """|d(q + t step) - d(q + t' step)| <= clearance_rate(step) |t - t'| (the geometric prior
    mean's Lipschitz bound), against fcl distances along random motions of every size."""
    robot = make_robot(config)
    world = scene(boxes=[((0.6, 0.3, 0.3), (0.3, 0.3, 0.6))], spheres=[((-0.4, 0.5, 0.6), 0.2)])
    a = random_configs(robot, 40, seed=2)
    step = (torch.rand(a.shape, generator=torch.Generator().manual_seed(3)) - 0.5).double()
    t = torch.linspace(0, 1, 41, dtype=torch.float64)
    for scale in (0.05, 1.0):
        q = a[:, None] + t[:, None] * scale * step[:, None]  # (40, 41, J)
        d = robot.clearance(world, q).numpy()
        assert np.isfinite(d).all() and (d < 0).any() and (d > 0).any()
        slope = np.abs(np.diff(d, axis=1)).max(1) / float(t[1])
        rate = robot.clearance_rate(scale * step.numpy())
        assert np.all(slope <= rate + 1e-4)  # fcl's GJK is accurate to ~1e-4 m
        assert np.all(rate <= robot.clearance_lipschitz * np.linalg.norm(scale * step, axis=1))


def test_user_urdfs_load_and_bad_ones_are_config_errors(tmp_path):
    user = tmp_path / "my_arm.urdf"  # as vendors write them: with an XML declaration
    body = read_urdf("planar_arm_3.urdf").replace("planar_arm_3", "my_arm")
    user.write_text('<?xml version="1.0" encoding="utf-8"?>\n' + body)
    mine, shipped = make_robot(ArmRobotConfig(urdf=str(user))), make_robot(PLANAR)
    q = random_configs(shipped, 20, 7)
    world = scene(spheres=[([1.0, 0.5, 0.0], 0.3)])
    assert torch.equal(mine.clearance(world, q), shipped.clearance(world, q))
    with pytest.raises(ConfigError, match="robot.urdf"):
        make_robot(ArmRobotConfig(urdf="no_such_arm.urdf"))
    # a mesh beside a link's primitives is ignored (a spherized URDF keeps its meshes) ...
    mesh = (
        '<collision><geometry><mesh filename="package://my_arm/link.stl"/></geometry></collision>'
    )
    beside = tmp_path / "beside.urdf"
    beside.write_text(body.replace("</link>", mesh + "</link>", 1))
    q_world = (world, q)
    assert torch.equal(
        make_robot(ArmRobotConfig(urdf=str(beside))).clearance(*q_world),
        shipped.clearance(*q_world),
    )
    # ... but a link whose collision geometry is meshes only is refused, by name
    only = tmp_path / "mesh_arm.urdf"
    only.write_text(
        re.sub(
            r'<link name="link2">.*?</link>', f'<link name="link2">{mesh}</link>', body, flags=re.S
        )
    )
    with pytest.raises(ConfigError, match="'link2' has only mesh collision geometry"):
        make_robot(ArmRobotConfig(urdf=str(only)))
    with pytest.raises(ConfigError, match="no serial chain"):
        make_robot(ArmRobotConfig(end_link="no_such_link"))


def test_random_scene_keeps_clear_of_the_base():
    config = validate_config(
        SceneConfig,
        {
            "kind": "scene",
            "random": {
                "boxes": 5,
                "spheres": 5,
                "center_low": [-1, -1, -1],
                "center_high": [1, 1, 1],
                "min_base_clearance": 0.4,
            },
        },
        "t",
        None,
    )
    world = Scene.from_config(config)
    assert world.num_obstacles == 10
    assert np.all(world.lower_bounds(np.zeros(3), np.zeros(())) >= 0.4 - 1e-12)
    with pytest.raises(ConfigError, match="center_high"):
        validate_config(
            SceneConfig,
            {"kind": "scene", "random": {"center_low": [0, 0, 0], "center_high": [1, 0, 1]}},
            "t",
            None,
        )


@pytest.mark.slow
def test_arm_pipeline_collect_train_plan(tmp_path):
    """collect -> train (fk kernel) -> plan in joint space, through the CLI's stages."""
    from ccgp_torch.config import CollectConfig, PlanConfig, TrainConfig, load_config
    from ccgp_torch.stages import run_collect, run_plan, run_train

    configs = REPO / "configs"
    collect = load_config(CollectConfig, configs / "collect/arm3.yaml", ["samples=400"])
    run_collect(collect, tmp_path / "data")
    train = load_config(TrainConfig, configs / "train/arm3_fk.yaml", ["iterations=30"])
    summary = run_train(train, tmp_path / "data", tmp_path / "model")
    meta = json.loads((tmp_path / "model/meta.json").read_text())
    assert meta["kernel"] == "fk" and meta["feature_map"] == "fk" and meta["label"] == "swept"
    assert meta["kinematics"]["end_link"] == "tip" and summary.metrics.holdout_rmse < 0.2
    plan = load_config(PlanConfig, configs / "plan/arm3.yaml", ["trials=5", "time=30"])
    result = run_plan(plan, tmp_path / "model", tmp_path / "plan")
    outcome = result.outcome
    assert outcome.result.solved and outcome.min_g >= outcome.threshold_c
    assert len(outcome.trials.success) == 5
    assert (tmp_path / "plan/plan.png").stat().st_size > 0
    entities = rrd_entities(tmp_path / "plan/plan.rrd")
    assert {"/world/obstacles/boxes", "/world/obstacles/spheres", "/plan/arm"} <= entities
    assert {"/plan/tip_path", "/plan/tree", "/plan/goal", "/eval/trials/0"} <= entities
    short = load_config(PlanConfig, configs / "plan/arm3.yaml", ["start=[0.0, 0.3]"])
    with pytest.raises(ConfigError, match="field 'start'"):
        run_plan(short, tmp_path / "model", tmp_path / "plan2")
    past_limit = load_config(PlanConfig, configs / "plan/arm3.yaml", ["goal=[0.0, 0.3, 2.9]"])
    with pytest.raises(PlanningError, match="field 'goal'.*outside"):
        run_plan(past_limit, tmp_path / "model", tmp_path / "plan3")  # joint 3's limit: 2.8


def test_robot_and_world_kinds_must_match(tmp_path):
    """An arm in a 2D world, or a planar robot in a 3D scene, is a ConfigError naming 'world'."""
    from ccgp_torch.config import CollectConfig, load_config
    from ccgp_torch.stages import run_collect

    configs = REPO / "configs"
    arm_in_plane = load_config(
        CollectConfig, configs / "collect/arm3.yaml", [f"world={configs / 'worlds/demo.yaml'}"]
    )
    with pytest.raises(ConfigError, match="field 'world': the arm robot needs a 3D scene"):
        run_collect(arm_in_plane, tmp_path / "a")
    point_in_scene = load_config(
        CollectConfig,
        configs / "collect/linear.yaml",
        [f"world={configs / 'worlds/arm3_shelf.yaml'}"],
    )
    with pytest.raises(ConfigError, match="the linear robot needs a 2D world"):
        run_collect(point_in_scene, tmp_path / "b")


@pytest.mark.slow
def test_arm_collection_is_bit_identical_across_runs_and_workers(tmp_path):
    """One seed, one dataset: in process twice and on two workers (python-fcl's sphere-sphere
    distance is not repeatable, so those pairs are computed in closed form)."""
    from ccgp_torch.config import CollectConfig, load_config
    from ccgp_torch.stages import run_collect

    digests = []
    for name, workers in (("a", 1), ("b", 1), ("c", 2)):
        config = load_config(
            CollectConfig,
            REPO / "configs/collect/arm3.yaml",
            ["samples=1200", "shard_size=400", f"workers={workers}"],
        )
        run_collect(config, tmp_path / name)
        digests.append([p.read_bytes() for p in sorted((tmp_path / name).glob("shard-*"))])
    assert len(digests[0]) == 3 and digests[0] == digests[1] == digests[2]


def test_an_arm_model_applies_to_the_same_urdf_wherever_it_is_read_from():
    """A checkpoint records the path its data's URDF was read from; a plan may name the same
    file elsewhere. Another file, joint noise or self-collision setting is another robot."""
    shipped = ArmRobotConfig(urdf="arm_7dof.urdf")
    copied = ArmRobotConfig(urdf="/elsewhere/arm_7dof.urdf", max_steps=10)
    assert robot_differences(shipped, copied) == []
    other = ArmRobotConfig(urdf="planar_arm_3.urdf", motion_noise=2e-3, self_collision=True)
    assert robot_differences(shipped, other) == [
        ("urdf", "arm_7dof.urdf", "planar_arm_3.urdf"),
        ("self_collision", False, True),
        ("motion_noise", 1e-3, 2e-3),
    ]


@pytest.mark.parametrize(
    "text", ["not xml at all", '<robot name="x"><joint name="j" type="fixed"/></robot>']
)
def test_a_file_that_is_no_urdf_is_named_in_one_line(tmp_path, text):
    path = tmp_path / "broken.urdf"
    path.write_text(text)
    with pytest.raises(ConfigError) as caught:
        make_robot(ArmRobotConfig(urdf=str(path)))
    message = str(caught.value)
    assert message.startswith(f"field 'robot.urdf': {path}: not a URDF (") and "\n" not in message

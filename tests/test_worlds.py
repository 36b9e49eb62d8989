"""Signed distance against python-fcl (outside) and analytic depth (inside); world parsing."""

from __future__ import annotations

import fcl
import numpy as np
import pytest
import torch

from ccgp_torch.config import WorldConfig
from ccgp_torch.errors import ConfigError
from ccgp_torch.worlds import World, load_world
from tests.helpers import TINY_WORLD, write_yaml

WORLD = World.from_config(
    WorldConfig.model_validate(
        {
            "bounds": [[0, 10], [0, 10]],
            "robot_radius": 0.1,
            "obstacles": [
                {"type": "box", "center": [2.0, 3.0], "size": [1.0, 2.0]},
                {"type": "box", "center": [7.0, 7.5], "size": [2.5, 0.6]},
                {"type": "circle", "center": [5.0, 5.0], "radius": 0.5},
                {"type": "circle", "center": [8.0, 2.0], "radius": 1.2},
            ],
        }
    )
)


def fcl_distance(world: World, point: np.ndarray) -> float:
    """Distance of the robot sphere to the nearest obstacle extruded along z, by fcl (GJK)."""
    robot = fcl.CollisionObject(
        fcl.Sphere(world.robot_radius), fcl.Transform(np.array([*point, 0.0]))
    )
    shapes = [
        (fcl.Box(2 * h[0], 2 * h[1], 50.0), c)
        for c, h in zip(world.box_centers, world.box_half_sizes, strict=True)
    ] + [
        (fcl.Cylinder(r, 50.0), c)
        for c, r in zip(world.circle_centers, world.circle_radii, strict=True)
    ]
    best = np.inf
    for shape, center in shapes:
        obstacle = fcl.CollisionObject(shape, fcl.Transform(np.array([*center, 0.0])))
        result = fcl.DistanceResult()
        best = min(best, fcl.distance(robot, obstacle, fcl.DistanceRequest(), result))
    return best


def test_signed_distance_matches_fcl_outside_obstacles():
    rng = np.random.default_rng(0)
    points = rng.uniform(-1, 11, (300, 2))
    d = WORLD.signed_distance(torch.as_tensor(points)).numpy()
    outside = d > 1e-3
    assert outside.sum() > 200
    expected = np.array([fcl_distance(WORLD, p) for p in points[outside]])
    np.testing.assert_allclose(d[outside], expected, atol=1e-5)


def test_signed_distance_inside_is_minus_depth():
    rng = np.random.default_rng(1)
    # Inside the first box (centre (2, 3), half sizes (0.5, 1)): depth = distance to nearest side.
    p = rng.uniform([1.5, 2.0], [2.5, 4.0], (200, 2))
    depth = np.min(np.stack([p[:, 0] - 1.5, 2.5 - p[:, 0], p[:, 1] - 2.0, 4.0 - p[:, 1]]), 0)
    d = WORLD.signed_distance(torch.as_tensor(p)).numpy()
    np.testing.assert_allclose(d, -depth - WORLD.robot_radius, atol=1e-12)
    # Inside the big circle (centre (8, 2), r = 1.2): depth = r - |p - c|.
    angle, radius = rng.uniform(0, 2 * np.pi, 200), rng.uniform(0, 1.2, 200)
    q = np.array([8.0, 2.0]) + radius[:, None] * np.stack([np.cos(angle), np.sin(angle)], 1)
    d = WORLD.signed_distance(torch.as_tensor(q)).numpy()
    np.testing.assert_allclose(d, radius - 1.2 - WORLD.robot_radius, atol=1e-12)


def test_signed_distance_batches_any_leading_shape():
    p = torch.rand(4, 5, 2, dtype=torch.float64) * 10
    assert torch.equal(
        WORLD.signed_distance(p), WORLD.signed_distance(p.reshape(-1, 2)).reshape(4, 5)
    )


def test_numpy_points_get_the_same_signed_distance():
    p = torch.rand(3, 50, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(1)) * 10
    np.testing.assert_allclose(
        WORLD.signed_distance(p.numpy()), WORLD.signed_distance(p), atol=1e-12
    )
    empty = World.from_config(WorldConfig.model_validate({"bounds": [[0, 1], [0, 1]]}))
    assert np.isinf(empty.signed_distance(np.zeros((4, 2)))).all()


def test_random_world_is_reproducible_and_in_range():
    cfg = {"bounds": [[0, 10], [0, 10]], "random": {"boxes": 5, "circles": 6, "seed": 4}}
    a = World.from_config(WorldConfig.model_validate(cfg))
    b = World.from_config(WorldConfig.model_validate(cfg))
    c = World.from_config(
        WorldConfig.model_validate({**cfg, "random": {"boxes": 5, "circles": 6, "seed": 5}})
    )
    assert a.content_hash() == b.content_hash() != c.content_hash()
    assert (len(a.box_centers), len(a.circle_centers)) == (5, 6)
    centers = np.concatenate([a.box_centers, a.circle_centers])
    assert centers.min() >= 0.5 and centers.max() <= 9.5
    np.testing.assert_array_equal(a.box_half_sizes, 0.5)
    np.testing.assert_array_equal(a.circle_radii, 0.5)


def test_world_yaml_loads_and_bad_files_raise_config_error(tmp_path):
    world = load_world(write_yaml(tmp_path / "ok.yaml", TINY_WORLD))
    assert world.num_obstacles == 2 and world.robot_radius == 0.1
    bad = {**TINY_WORLD, "obstacles": [{"type": "triangle", "center": [1, 1]}]}
    with pytest.raises(ConfigError, match=r"(?s)bad.yaml.*obstacles\.0"):
        load_world(write_yaml(tmp_path / "bad.yaml", bad))
    with pytest.raises(ConfigError, match="bounds"):
        load_world(write_yaml(tmp_path / "empty.yaml", {**TINY_WORLD, "bounds": [[1, 1], [0, 2]]}))
    (tmp_path / "broken.yaml").write_text("bounds: [[0, 1]\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_world(tmp_path / "broken.yaml")


@pytest.mark.parametrize(
    "obstacle, words",
    [
        ({"type": "box", "center": [5.5, 3.0], "size": [1.5, 1.0]}, "box spans x [4.75, 6.25]"),
        ({"type": "circle", "center": [1.0, -0.3], "radius": 0.5}, "circle spans x [0.5, 1.5]"),
    ],
)
def test_an_obstacle_past_the_bounds_is_refused_naming_file_and_spans(tmp_path, obstacle, words):
    world = {**TINY_WORLD, "obstacles": [*TINY_WORLD["obstacles"], obstacle]}
    with pytest.raises(ConfigError) as caught:
        load_world(write_yaml(tmp_path / "past.yaml", world))
    message = str(caught.value)
    assert "past.yaml: field 'bounds': a " + words in message
    assert "past the bounds x [0, 6], y [0, 6]" in message


def test_segment_distance_is_the_minimum_along_the_segment():
    g = torch.Generator().manual_seed(0)
    a = torch.rand(500, 2, generator=g, dtype=torch.float64) * 10
    b = a + (torch.rand(500, 2, generator=g, dtype=torch.float64) - 0.5) * 3
    d = WORLD.segment_distance(a, b)
    t = torch.linspace(0, 1, 20_001, dtype=torch.float64)[:, None, None]
    brute = (
        torch.stack([WORLD.signed_distance(a + tc * (b - a)).min(0).values for tc in t.split(2000)])
        .min(0)
        .values
    )
    assert torch.all(d <= brute + 1e-12)  # never above any sampled point
    assert torch.all(brute - d < 2e-4)  # and within the sampling resolution of the minimum
    assert 20 < int((d < 0).sum()) < 480
    # A segment that passes through a box although both its ends are clear of it.
    through = WORLD.segment_distance(
        torch.tensor([0.5, 3.0]).double(), torch.tensor([3.5, 3.0]).double()
    )
    assert float(through) == pytest.approx(-0.5 - WORLD.robot_radius, abs=1e-9)

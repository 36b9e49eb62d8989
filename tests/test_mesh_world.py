"""Mesh obstacles: the cross-section's signed distance against trimesh and python-fcl on the
mesh itself, segment distance against brute force, and the shipped floor plan."""

from __future__ import annotations

import fcl
import numpy as np
import pytest
import torch
import trimesh

from ccgp_torch.errors import ConfigError
from ccgp_torch.worlds import load_world
from ccgp_torch.worlds.floorplan import floorplan_stl
from tests.helpers import REPO, write_yaml

INDOOR = REPO / "configs" / "worlds" / "indoor.yaml"
STL = REPO / "configs" / "worlds" / "indoor" / "floorplan.stl"
HEIGHT = 0.25


@pytest.fixture(scope="module")
def world():
    return load_world(INDOOR)


@pytest.fixture(scope="module")
def mesh():
    return trimesh.load_mesh(STL)


def _points(count: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform([-0.5, -0.5], [12.5, 10.5], (count, 2))


def test_sign_and_outside_distance_match_trimesh(world, mesh):
    x = _points(2000)
    d = world.signed_distance(torch.as_tensor(x)).numpy() + world.robot_radius
    lifted = np.column_stack([x, np.full(len(x), HEIGHT)])
    reference = -trimesh.proximity.signed_distance(mesh, lifted)  # trimesh: positive inside
    clear = np.abs(reference) > 1e-9
    assert 300 < (reference < 0).sum() < 1700
    np.testing.assert_array_equal(d[clear] < 0, reference[clear] < 0)
    outside = reference > 1e-9  # outside, the nearest mesh point is on a side (a vertical face)
    np.testing.assert_allclose(d[outside], reference[outside], atol=1e-9)
    # Inside, the 2D depth is to the nearest side; in 3D the floor or top may be nearer still.
    inside = reference < -1e-9
    assert np.all(d[inside] <= reference[inside] + 1e-9)


def test_outside_distance_matches_fcl_on_the_mesh(world, mesh):
    model = fcl.BVHModel()
    model.beginModel(len(mesh.vertices), len(mesh.faces))
    model.addSubModel(mesh.vertices, mesh.faces)
    model.endModel()
    obstacle = fcl.CollisionObject(model, fcl.Transform())
    x = _points(200, seed=1)
    d = world.signed_distance(torch.as_tensor(x)).numpy()
    checked = 0
    for point, expected in zip(x, d, strict=True):
        if expected <= 0.05:
            continue
        robot = fcl.CollisionObject(
            fcl.Sphere(world.robot_radius), fcl.Transform(np.array([*point, HEIGHT]))
        )
        got = fcl.distance(robot, obstacle, fcl.DistanceRequest(), fcl.DistanceResult())
        assert got == pytest.approx(expected, abs=1e-6)
        checked += 1
    assert checked > 100


@pytest.mark.slow
def test_segment_distance_is_the_minimum_along_the_segment_or_negative(world):
    g = torch.Generator().manual_seed(3)
    a = torch.as_tensor(_points(400, seed=4))
    b = a + (torch.rand(400, 2, generator=g, dtype=torch.float64) - 0.5) * 2
    d = world.segment_distance(a, b)
    t = torch.linspace(0, 1, 4001, dtype=torch.float64)[:, None, None]
    brute = torch.stack([world.signed_distance(a + tc * (b - a)) for tc in t]).min(0).values
    assert torch.equal(d < 0, brute < 0)  # collision exactly when some point collides
    free = brute > 0
    assert torch.all((d[free] - brute[free]).abs() < 1e-3)  # exact up to the sampling
    assert 50 < int((d < 0).sum()) < 350
    # Through the inner wall at x = 5..5.2 with both ends in the rooms.
    through = world.segment_distance(
        torch.tensor([4.0, 4.5]).double(), torch.tensor([6.0, 4.5]).double()
    )
    assert float(through) < 0


def test_shipped_floor_plan_is_what_the_generator_makes():
    assert STL.read_bytes() == floorplan_stl()


def test_mesh_errors_name_the_file_and_field(tmp_path):
    bad = write_yaml(
        tmp_path / "w.yaml",
        {"bounds": [[0, 1], [0, 1]], "obstacles": [{"type": "mesh", "path": "none.stl"}]},
    )
    with pytest.raises(ConfigError, match="none.stl: mesh file not found"):
        load_world(bad)
    (tmp_path / "plan.stl").write_bytes(STL.read_bytes())
    high = write_yaml(
        tmp_path / "w2.yaml",
        {
            "bounds": [[0, 1], [0, 1]],
            "obstacles": [{"type": "mesh", "path": "plan.stl", "height": 9.0}],
        },
    )
    with pytest.raises(ConfigError, match="field 'height' 9.0 m does not cut the mesh"):
        load_world(high)
    (tmp_path / "junk.stl").write_bytes(b"solid nonsense\n")
    junk = write_yaml(
        tmp_path / "w3.yaml",
        {"bounds": [[0, 1], [0, 1]], "obstacles": [{"type": "mesh", "path": "junk.stl"}]},
    )
    with pytest.raises(ConfigError, match="junk.stl"):
        load_world(junk)

"""Oriented boxes and cylinders, and MoveIt planning scenes: signed distances against fcl and
brute-force surface sampling; a rotated box is the same box in its own frame."""

from __future__ import annotations

import hashlib
import json

import fcl
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from ccgp_torch.cli import _with_request
from ccgp_torch.config import PlanConfig, SceneConfig, load_config, validate_config
from ccgp_torch.errors import ConfigError
from ccgp_torch.robots.arm_collision import distance_request
from ccgp_torch.worlds import load_world
from ccgp_torch.worlds.scene import Scene
from tests.helpers import REPO

TURN = Rotation.from_euler("xyz", [0.4, -0.7, 1.1])
Q = TURN.as_quat().tolist()


def oriented_scene() -> Scene:
    obstacles = [
        {"type": "box", "center": [0.5, 0.2, 0.3], "size": [0.4, 0.2, 0.1], "orientation": Q},
        {"type": "cylinder", "center": [-0.3, 0.4, 0.1], "radius": 0.1, "length": 0.5,
         "orientation": Q},
        {"type": "sphere", "center": [0.0, -0.5, 0.2], "radius": 0.15},
    ]  # fmt: skip
    return Scene.from_config(
        validate_config(SceneConfig, {"kind": "scene", "obstacles": obstacles}, "t", None)
    )


def surface_samples(scene: Scene, count: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Per box and cylinder, `count` points uniform-ish on its surface (world frame)."""
    out = []
    for c, s, r in zip(scene.box_centers, scene.box_sizes, scene.box_rotations, strict=True):
        u = rng.uniform(-0.5, 0.5, (count, 3)) * s
        axis = rng.integers(3, size=count)
        u[np.arange(count), axis] = np.sign(rng.uniform(-1, 1, count)) * s[axis] / 2
        out.append(c + u @ r.T)
    for c, radius, length, r in zip(
        scene.cylinder_centers,
        scene.cylinder_radii,
        scene.cylinder_lengths,
        scene.cylinder_rotations,
        strict=True,
    ):
        angle = rng.uniform(0, 2 * np.pi, count)
        rho = np.where(
            rng.uniform(size=count) < 0.5, radius, radius * np.sqrt(rng.uniform(size=count))
        )
        z = np.where(rho < radius, np.sign(rng.uniform(-1, 1, count)) * length / 2,
                     rng.uniform(-length / 2, length / 2, count))  # fmt: skip
        out.append(c + np.column_stack([rho * np.cos(angle), rho * np.sin(angle), z]) @ r.T)
    return out


def test_signed_distance_matches_fcl_and_surface_sampling():
    scene, rng = oriented_scene(), np.random.default_rng(0)
    points = rng.uniform(-1.0, 1.0, (300, 3))
    sdf = scene.signed_distance(points)  # (P, O): boxes, spheres, cylinders
    order = [0, 2]  # the box and the cylinder among the obstacle columns
    samples = surface_samples(scene, 200_000, rng)
    objects = scene.collision_objects()
    probe_radius = 1e-3
    probe = fcl.CollisionObject(fcl.Sphere(probe_radius))
    for column, surface in zip(order, samples, strict=True):
        brute = np.array([np.linalg.norm(surface - p, axis=1).min() for p in points])
        np.testing.assert_allclose(np.abs(sdf[:, column]), brute, atol=0.01)
        for p, expected in zip(points[:60], sdf[:60, column], strict=True):
            probe.setTranslation(p)
            got = fcl.distance(probe, objects[column], distance_request(), fcl.DistanceResult())
            assert got + probe_radius == pytest.approx(expected, abs=2e-4)
    inside = scene.cylinder_centers[0] + TURN.apply([0.05, 0.0, 0.2])
    assert scene.signed_distance(inside)[2] == pytest.approx(-0.05)


def test_a_rotated_box_is_the_same_box_in_its_own_frame():
    scene, rng = oriented_scene(), np.random.default_rng(1)
    local = rng.uniform(-0.6, 0.6, (500, 3))
    world = scene.box_centers[0] + TURN.apply(local)
    aligned = Scene(
        box_centers=np.zeros((1, 3)),
        box_sizes=scene.box_sizes[:1],
        sphere_centers=np.zeros((0, 3)),
        sphere_radii=np.zeros(0),
    )
    np.testing.assert_allclose(
        scene.signed_distance(world)[:, 0], aligned.signed_distance(local)[:, 0], atol=1e-12
    )


def test_axis_aligned_scenes_keep_their_hash():
    scene = Scene(
        box_centers=np.array([[0.5, 0.0, 0.2]]),
        box_sizes=np.array([[0.2, 0.2, 0.2]]),
        sphere_centers=np.array([[0.0, 0.4, 0.1]]),
        sphere_radii=np.array([0.1]),
    )
    before = {"boxes": [[0.5, 0.0, 0.2, 0.2, 0.2, 0.2]], "spheres": [[0.0, 0.4, 0.1, 0.1]]}
    expected = hashlib.sha256(json.dumps(before, sort_keys=True).encode()).hexdigest()
    assert scene.content_hash() == expected
    assert oriented_scene().content_hash() != expected


MOVEIT_SCENE = {
    "name": "",
    "robot_model_name": "panda",
    "world": {
        "collision_objects": [
            {
                "id": "shelf",
                "pose": {"position": {"x": 1.0, "y": 0.0, "z": 0.0},
                         "orientation": {"x": 0.0, "y": 0.0, "z": 0.7071067811865476,
                                         "w": 0.7071067811865476}},
                "primitives": [{"type": "box", "dimensions": [0.4, 0.2, 0.1]},
                               {"type": "cylinder", "dimensions": [0.5, 0.05]}],
                "primitive_poses": [{"position": [0.1, 0.0, 0.2], "orientation": [0, 0, 0, 1]},
                                    {"position": [0.0, 0.0, 0.0], "orientation": [0, 0, 0, 1]}],
            },
            {
                "id": "ball",
                "primitives": [{"type": "sphere", "dimensions": [0.1]}],
                "primitive_poses": [{"position": [0.0, 0.5, 0.3], "orientation": [0, 0, 0, 1]}],
            },
        ]
    },
}  # fmt: skip


def write_moveit(tmp_path, scene: dict):
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(scene))
    world = tmp_path / "world.yaml"
    world.write_text("format_version: 1\nkind: moveit\nscene: scene.yaml\n")
    return world


def test_a_moveit_scene_composes_object_and_primitive_poses(tmp_path):
    scene = load_world(write_moveit(tmp_path, MOVEIT_SCENE))
    assert scene.num_obstacles == 3
    # the object pose turns the box's offset (0.1, 0, 0.2) by 90 degrees about z
    np.testing.assert_allclose(scene.box_centers[0], [1.0, 0.1, 0.2], atol=1e-12)
    np.testing.assert_allclose(scene.box_rotations[0] @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    assert scene.cylinder_lengths[0] == 0.5 and scene.cylinder_radii[0] == 0.05
    np.testing.assert_allclose(scene.sphere_centers[0], [0.0, 0.5, 0.3])
    # the box's long side now runs along y: 0.2 m past its centre it is still inside
    assert scene.signed_distance(np.array([1.0, 0.29, 0.2]))[0] < 0


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda s: s["world"]["collision_objects"][1]["primitives"][0].update(type="cone"),
         "collision_objects[1].primitives[0].type"),
        (lambda s: s["world"]["collision_objects"][0]["primitive_poses"].pop(),
         "collision_objects[0]"),
        (lambda s: s["world"]["collision_objects"][0]["primitives"][0].update(dimensions=[1]),
         "collision_objects[0].primitives[0].dimensions"),
        (lambda s: s.pop("world"), "world.collision_objects"),
        (lambda s: s["world"]["collision_objects"][0]["pose"]["position"].pop("y"),
         "collision_objects[0].pose.position"),
    ],
)  # fmt: skip
def test_a_bad_moveit_scene_names_the_file_and_field(tmp_path, change, words):
    bad = json.loads(json.dumps(MOVEIT_SCENE))
    change(bad)
    with pytest.raises(ConfigError, match="scene.yaml") as info:
        load_world(write_moveit(tmp_path, bad))
    assert words in str(info.value)


REQUEST = {
    "group_name": "arm",
    "start_state": {"joint_state": {"name": ["finger", "joint3", "joint1", "joint2"],
                                    "position": [0.04, 0.3, 0.1, 0.2]}},
    "goal_constraints": [{"joint_constraints": [
        {"joint_name": "joint2", "position": -0.2}, {"joint_name": "joint1", "position": -0.1},
        {"joint_name": "joint3", "position": -0.3}]}],
}  # fmt: skip


def test_a_motion_plan_request_gives_start_and_goal_by_joint_name(tmp_path):
    path, request = tmp_path / "request.yaml", json.loads(json.dumps(REQUEST))
    path.write_text(yaml.safe_dump(request))
    config = load_config(PlanConfig, REPO / "configs" / "plan" / "arm3.yaml")
    planned = _with_request(config, path)
    assert planned.start == (0.1, 0.2, 0.3) and planned.goal == (-0.1, -0.2, -0.3)
    request["goal_constraints"][0]["joint_constraints"].pop()
    path.write_text(yaml.safe_dump(request))
    with pytest.raises(ConfigError, match="request.yaml: field goal_constraints.*joint3"):
        _with_request(config, path)
    with pytest.raises(ConfigError, match="for arms"):
        _with_request(load_config(PlanConfig, REPO / "configs" / "plan" / "ccgp_rrt.yaml"), path)

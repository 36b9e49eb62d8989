"""Schemas of worlds: planar obstacles and random worlds, 3D scenes and MoveIt scenes."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from ccgp_torch.config.base import FORMAT_VERSION, Frozen, _resolve_path


class BoxSpec(Frozen):
    type: Literal["box"]
    center: tuple[float, float] = Field(description="Box centre (x, y), metres.")
    size: tuple[Annotated[float, Field(gt=0)], Annotated[float, Field(gt=0)]] = Field(
        description="Full width and height, metres."
    )


class CircleSpec(Frozen):
    type: Literal["circle"]
    center: tuple[float, float] = Field(description="Circle centre (x, y), metres.")
    radius: float = Field(gt=0, description="Radius, metres.")


class MeshSpec(Frozen):
    """A mesh (STL, OBJ, PLY, ...) cut at the robot's height: walls, furniture, a scan."""

    type: Literal["mesh"]
    path: Path = Field(description="Mesh file, relative to the world YAML.")
    height: float = Field(0.25, description="Height of the horizontal cut the robot sees, m.")

    _resolve = field_validator("path")(_resolve_path)


ObstacleSpec = Annotated[BoxSpec | CircleSpec | MeshSpec, Field(discriminator="type")]


class RandomObstacles(Frozen):
    """Random obstacles added to the listed ones (the paper: 1x1 boxes, r=0.5 circles)."""

    boxes: int = Field(0, ge=0, description="Number of random boxes.")
    circles: int = Field(0, ge=0, description="Number of random circles.")
    seed: int = Field(0, ge=0, description="Seed of the world generator.")
    box_size: float = Field(1.0, gt=0, description="Side of each random box, metres.")
    circle_radius: float = Field(0.5, gt=0, description="Radius of each random circle, metres.")
    center_low: float = Field(0.5, description="Lower bound of the uniform centre coordinates.")
    center_high: float = Field(9.5, description="Upper bound of the uniform centre coordinates.")

    @model_validator(mode="after")
    def _check_range(self) -> RandomObstacles:
        if self.center_high <= self.center_low:
            raise ValueError("center_high must be greater than center_low")
        return self


class WorldConfig(Frozen):
    """A 2D world of axis-aligned boxes and circles."""

    format_version: Literal[1] = Field(FORMAT_VERSION, description="File format version.")
    bounds: tuple[tuple[float, float], tuple[float, float]] = Field(
        description="[[xmin, xmax], [ymin, ymax]], metres."
    )
    robot_radius: float = Field(0.0, ge=0, description="Radius of the robot disc, metres.")
    obstacles: tuple[ObstacleSpec, ...] = Field((), description="Listed obstacles.")
    random: RandomObstacles | None = Field(None, description="Random obstacles to add.")

    @field_validator("bounds")
    @classmethod
    def _nonempty_bounds(cls, v: tuple[tuple[float, float], ...]) -> Any:
        for axis, (lo, hi) in zip("xy", v, strict=True):
            if not hi > lo:
                raise ValueError(f"{axis} bounds are empty: max {hi} must exceed min {lo}")
        return v


Quaternion = tuple[float, float, float, float]
IDENTITY: Quaternion = (0.0, 0.0, 0.0, 1.0)


def _unit_quaternion(value: Quaternion) -> Quaternion:
    norm = math.sqrt(sum(c * c for c in value))
    if not 0.5 < norm < 2.0:  # a typo, not rounding: MoveIt writes unit quaternions
        raise ValueError(
            f"an orientation is a unit quaternion (x, y, z, w); {value} has norm {norm:.3g}"
        )
    x, y, z, w = value
    return (x / norm, y / norm, z / norm, w / norm)


class Box3Spec(Frozen):
    type: Literal["box"]
    center: tuple[float, float, float] = Field(description="Box centre (x, y, z), metres.")
    size: tuple[
        Annotated[float, Field(gt=0)], Annotated[float, Field(gt=0)], Annotated[float, Field(gt=0)]
    ] = Field(description="Full extents along the box's own x, y, z, metres.")
    orientation: Quaternion = Field(
        IDENTITY, description="The box's rotation, a quaternion (x, y, z, w) as in ROS."
    )

    _unit = field_validator("orientation")(_unit_quaternion)


class SphereSpec(Frozen):
    type: Literal["sphere"]
    center: tuple[float, float, float] = Field(description="Sphere centre (x, y, z), metres.")
    radius: float = Field(gt=0, description="Radius, metres.")


class CylinderSpec(Frozen):
    type: Literal["cylinder"]
    center: tuple[float, float, float] = Field(description="Cylinder centre (x, y, z), metres.")
    radius: float = Field(gt=0, description="Radius, metres.")
    length: float = Field(gt=0, description="Length along the cylinder's own z axis, metres.")
    orientation: Quaternion = Field(
        IDENTITY, description="The cylinder's rotation, a quaternion (x, y, z, w) as in ROS."
    )

    _unit = field_validator("orientation")(_unit_quaternion)


SceneObstacle = Annotated[Box3Spec | SphereSpec | CylinderSpec, Field(discriminator="type")]


class RandomScene(Frozen):
    """Random boxes and spheres added to a scene's listed obstacles, centres uniform in a box."""

    boxes: int = Field(0, ge=0, description="Number of random boxes.")
    spheres: int = Field(0, ge=0, description="Number of random spheres.")
    seed: int = Field(0, ge=0, description="Seed of the scene generator.")
    box_size: float = Field(0.3, gt=0, description="Side of each random (cube) box, metres.")
    sphere_radius: float = Field(0.15, gt=0, description="Radius of each random sphere, metres.")
    center_low: tuple[float, float, float] = Field(description="Lower corner of the centres.")
    center_high: tuple[float, float, float] = Field(description="Upper corner of the centres.")
    min_base_clearance: float = Field(
        0.3, ge=0, description="Random obstacles keep this far from the robot base, metres."
    )

    @model_validator(mode="after")
    def _check_range(self) -> RandomScene:
        if any(h <= lo for lo, h in zip(self.center_low, self.center_high, strict=True)):
            raise ValueError("center_high must exceed center_low on every axis")
        return self


class SceneConfig(Frozen):
    """A 3D world of boxes and spheres, for robot arms (`kind: scene` tells it from a 2D world)."""

    format_version: Literal[1] = Field(FORMAT_VERSION, description="File format version.")
    kind: Literal["scene"] = Field(description="Marks a 3D scene.")
    obstacles: tuple[SceneObstacle, ...] = Field((), description="Listed obstacles.")
    random: RandomScene | None = Field(None, description="Random obstacles to add.")


class MoveItSceneConfig(Frozen):
    """A 3D scene read from a MoveIt PlanningScene YAML (its `world.collision_objects`: box,
    cylinder and sphere primitives with their poses), for arms."""

    format_version: Literal[1] = Field(FORMAT_VERSION, description="File format version.")
    kind: Literal["moveit"] = Field(description="Marks a MoveIt planning scene.")
    scene: Path = Field(description="The PlanningScene YAML, relative to this file.")

    _resolve = field_validator("scene")(_resolve_path)

"""MoveIt's YAML messages: a PlanningScene's collision objects as a scene config, and a
MotionPlanRequest's start and goal as joint vectors of a planned chain.

MoveIt writes them with `rosmsg`/`ros2 topic echo` (vectors as mappings {x: .., y: ..}) or, as
MotionBenchMaker does, as lists; both are read. The scene's frame is taken to be the robot
base's (the MotionBenchMaker scenes' virtual joint is the identity).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ccgp_torch.config import SceneConfig, read_yaml, validate_config
from ccgp_torch.errors import ConfigError


def _vector(value, names: str, where: str) -> list[float]:
    """A ROS vector written as a list or as a mapping ({x: .., y: .., ...})."""
    if isinstance(value, dict):
        value = [value.get(n) for n in names]
    try:
        if len(value) == len(names):
            return [float(v) for v in value]
    except (TypeError, ValueError):
        pass
    raise ValueError(f"{where}: expected {len(names)} numbers ({', '.join(names)})")


def _pose(value, where: str) -> tuple[np.ndarray, Rotation]:
    if value is None:
        return np.zeros(3), Rotation.identity()
    if not isinstance(value, dict):
        raise ValueError(f"{where}: expected a pose with position and orientation")
    position = _vector(value.get("position", [0, 0, 0]), "xyz", f"{where}.position")
    orientation = _vector(value.get("orientation", [0, 0, 0, 1]), "xyzw", f"{where}.orientation")
    return np.array(position), Rotation.from_quat(orientation)


def moveit_scene_config(path: Path) -> SceneConfig:
    """The SceneConfig of a MoveIt PlanningScene YAML's collision objects.

    Raises:
        ConfigError: naming the file and the field, for a missing file, a malformed object or
            geometry other than box, sphere and cylinder primitives.
    """
    data = read_yaml(path)
    objects = (data.get("world") or {}).get("collision_objects")
    if not isinstance(objects, list):
        raise ConfigError(f"{path}: field 'world.collision_objects' is missing or not a list")
    obstacles = []
    for i, obj in enumerate(objects):
        where = f"world.collision_objects[{i}]"
        try:
            if not isinstance(obj, dict):
                raise ValueError(f"{where}: expected a mapping")
            name = obj.get("id", "")
            if obj.get("meshes") or obj.get("planes"):
                raise ValueError(f"{where} ({name!r}): meshes and planes are not supported")
            primitives, poses = obj.get("primitives") or [], obj.get("primitive_poses") or []
            if len(primitives) != len(poses):
                raise ValueError(
                    f"{where} ({name!r}): {len(primitives)} primitives, {len(poses)} poses"
                )
            origin, turn = _pose(obj.get("pose"), f"{where}.pose")
            for k, (primitive, pose) in enumerate(zip(primitives, poses, strict=True)):
                here = f"{where}.primitives[{k}]"
                position, rotation = _pose(pose, f"{where}.primitive_poses[{k}]")
                center = (origin + turn.apply(position)).tolist()
                quaternion = (turn * rotation).as_quat().tolist()
                obstacles.append(_primitive(primitive, center, quaternion, here))
        except ValueError as exc:
            raise ConfigError(f"{path}: field {exc}") from None
    return validate_config(SceneConfig, {"kind": "scene", "obstacles": obstacles}, path, None)


def _primitive(primitive, center: list[float], quaternion: list[float], where: str) -> dict:
    """A scene obstacle of a shape_msgs/SolidPrimitive (box [x, y, z], sphere [radius],
    cylinder [height, radius])."""
    if not isinstance(primitive, dict):
        raise ValueError(f"{where}: expected a mapping with type and dimensions")
    kind, dims = str(primitive.get("type", "")).lower(), primitive.get("dimensions")
    sizes = {"box": 3, "sphere": 1, "cylinder": 2}
    if kind not in sizes:
        raise ValueError(f"{where}.type: {kind!r} (box, sphere and cylinder are supported)")
    if not isinstance(dims, list) or len(dims) != sizes[kind]:
        raise ValueError(f"{where}.dimensions: a {kind} has {sizes[kind]} numbers")
    if kind == "box":
        return {"type": "box", "center": center, "size": dims, "orientation": quaternion}
    if kind == "sphere":
        return {"type": "sphere", "center": center, "radius": dims[0]}
    return {
        "type": "cylinder",
        "center": center,
        "length": dims[0],
        "radius": dims[1],
        "orientation": quaternion,
    }


def motion_plan_request(path: Path, joint_names: list[str]) -> tuple[list[float], list[float]]:
    """(start, goal) of a moveit_msgs/MotionPlanRequest YAML in the order of `joint_names`:
    `start_state.joint_state` (name, position) and the first goal's `joint_constraints`
    (joint_name, position). Joints the request names beyond the chain (fingers) are ignored.

    Raises:
        ConfigError: naming the file and field, for a missing joint or a malformed request.
    """
    data = read_yaml(path)
    try:
        state = (data.get("start_state") or {}).get("joint_state") or {}
        names, positions = state.get("name") or [], state.get("position") or []
        if len(names) != len(positions):
            raise ValueError("start_state.joint_state: as many names as positions")
        start = dict(zip(names, positions, strict=True))
        goals = data.get("goal_constraints") or []
        if not goals or not isinstance(goals[0], dict):
            raise ValueError("goal_constraints: missing")
        goal = {c["joint_name"]: c["position"] for c in goals[0].get("joint_constraints") or []}
        for where, values in (("start_state.joint_state", start), ("goal_constraints[0]", goal)):
            missing = [n for n in joint_names if n not in values]
            if missing:
                raise ValueError(f"{where}: no position for {', '.join(missing)}")
        return [float(start[n]) for n in joint_names], [float(goal[n]) for n in joint_names]
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise ConfigError(f"{path}: field {exc}") from None

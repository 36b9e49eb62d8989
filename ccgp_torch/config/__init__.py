"""Pydantic models of every YAML file, and the one loader that reads them.

Config flows one way: YAML (+ `--set a.b=value` overrides) -> a frozen, validated model ->
plain constructor arguments. Library code never reads YAML; only `load_config` does.
Paths inside a YAML file are resolved relative to that file.

The schemas live by domain (base, worlds, robots, stages, planning, experiments) and the
loader in loading.py; every name is importable from here.
"""

from __future__ import annotations

from ccgp_torch.config.base import (
    FORMAT_VERSION,
    GOAL_THRESHOLD,
    WAYPOINT_SPACING,
    Frozen,
    default,
    kind_union,
)
from ccgp_torch.config.experiments import (
    ExperimentConfig,
    ExperimentSize,
    PairSampling,
    PlannerSpec,
    Setup,
)
from ccgp_torch.config.loading import (
    Model,
    apply_overrides,
    dump_config,
    load_config,
    load_world_config,
    parse_override,
    read_yaml,
    replace_fields,
    validate_config,
)
from ccgp_torch.config.planning import (
    CertifiedValidatorConfig,
    DenseValidatorConfig,
    GeometricValidatorConfig,
    PlanConfig,
    PlannerSettings,
    ShgoValidatorConfig,
    ValidatorConfig,
    VerifyConfig,
)
from ccgp_torch.config.robots import (
    ArmRobotConfig,
    DubinsRobotConfig,
    LinearRobotConfig,
    RobotConfig,
    robot_differences,
)
from ccgp_torch.config.stages import (
    CollectConfig,
    StageConfig,
    TrainConfig,
)
from ccgp_torch.config.worlds import (
    IDENTITY,
    Box3Spec,
    BoxSpec,
    CircleSpec,
    CylinderSpec,
    MeshSpec,
    MoveItSceneConfig,
    ObstacleSpec,
    Quaternion,
    RandomObstacles,
    RandomScene,
    SceneConfig,
    SceneObstacle,
    SphereSpec,
    WorldConfig,
)

__all__ = [
    "GOAL_THRESHOLD",
    "WAYPOINT_SPACING",
    "default",
    "robot_differences",
    "ArmRobotConfig",
    "Box3Spec",
    "BoxSpec",
    "CertifiedValidatorConfig",
    "CircleSpec",
    "CollectConfig",
    "CylinderSpec",
    "DenseValidatorConfig",
    "DubinsRobotConfig",
    "ExperimentConfig",
    "ExperimentSize",
    "FORMAT_VERSION",
    "Frozen",
    "GeometricValidatorConfig",
    "IDENTITY",
    "LinearRobotConfig",
    "MeshSpec",
    "Model",
    "MoveItSceneConfig",
    "ObstacleSpec",
    "PairSampling",
    "PlanConfig",
    "PlannerSettings",
    "PlannerSpec",
    "Quaternion",
    "RandomObstacles",
    "RandomScene",
    "RobotConfig",
    "SceneConfig",
    "SceneObstacle",
    "Setup",
    "ShgoValidatorConfig",
    "SphereSpec",
    "StageConfig",
    "TrainConfig",
    "ValidatorConfig",
    "VerifyConfig",
    "WorldConfig",
    "apply_overrides",
    "dump_config",
    "kind_union",
    "load_config",
    "load_world_config",
    "parse_override",
    "read_yaml",
    "replace_fields",
    "validate_config",
]

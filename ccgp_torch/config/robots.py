"""Schemas of robots: the linear point robot, the Dubins car, arms from URDFs."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Literal

from pydantic import Field, ValidationInfo, field_validator

from ccgp_torch.config.base import Frozen, kind_union


class LinearRobotConfig(Frozen):
    """The paper's 2D linear point robot: x' = x + u + m, z = x' + n, KF + LQR."""

    kind: Literal["linear"] = Field("linear", description="Robot model.")
    motion_noise: float = Field(0.1, gt=0, description="Variance of m per axis, m^2.")
    observation_noise: float = Field(0.01, gt=0, description="Variance of n per axis, m^2.")
    initial_covariance: float = Field(
        0.0, ge=0, description="Variance of the initial state per axis, m^2."
    )
    state_weight: float = Field(10.0, gt=0, description="LQR state weight C (times I).")
    control_weight: float = Field(0.1, gt=0, description="LQR control weight D (times I).")
    control_limit: float = Field(0.75, gt=0, description="Each control component clipped to +-.")
    goal_tolerance: float = Field(0.5, gt=0, description="Goal reached within this, metres.")
    max_steps: int = Field(1500, gt=0, description="Steps before a rollout gives up.")


class DubinsRobotConfig(Frozen):
    """The paper's Dubins car: velocity motion model with noisy controls, EKF, LQR tracker."""

    kind: Literal["dubins"] = Field("dubins", description="Robot model.")
    dt: float = Field(0.05, gt=0, description="Time step, s (the paper's code: 1/20).")
    speed: float = Field(0.5, gt=0, description="Constant forward speed v, m/s.")
    turning_radius: float = Field(
        0.5, gt=0, description="Minimum turning radius; the tracker clips |w| to speed / this."
    )
    control_noise: tuple[float, float, float] = Field(
        (0.1, 0.1, 0.030461741978670857),
        description="Variances of the noise on (v, w, final rotation gamma) per step; the "
        "paper's code: (0.1, 0.1, (10 deg)^2).",
    )
    observation_noise: tuple[float, float, float] = Field(
        (0.1, 0.1, 0.007615435494667714),
        description="Variances of the (x, y, theta) observation noise; (0.1, 0.1, (5 deg)^2).",
    )
    lateral_weight: float = Field(10.0, gt=0, description="LQR weight of the cross-track error.")
    heading_weight: float = Field(1.0, gt=0, description="LQR weight of the heading error.")
    control_weight: float = Field(0.1, gt=0, description="LQR weight of the turn-rate change.")
    goal_tolerance: float = Field(0.3, gt=0, description="Goal reached within this, metres.")
    max_steps: int = Field(4000, gt=0, description="Steps before a rollout gives up.")

    @field_validator("control_noise", "observation_noise")
    @classmethod
    def _nonnegative(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if min(v) < 0:
            raise ValueError(f"variances must be >= 0, got {v}")
        return v


class ArmRobotConfig(Frozen):
    """A serial arm from a URDF, in joint space: q' = q + u + m, z = q' + n, KF + LQR (the
    linear robot's model per joint); its collision geometry is the URDF's primitives."""

    kind: Literal["arm"] = Field("arm", description="Robot model.")
    urdf: str = Field(
        "planar_arm_3.urdf",
        description="URDF file: a path (relative to this file), or a name shipped in "
        "ccgp_torch/robots/urdf (planar_arm_3.urdf, arm_7dof.urdf, panda/panda_spherized.urdf).",
    )
    end_link: str | None = Field(None, description="Last link of the chain; null = the URDF's.")
    base_link: str | None = Field(None, description="First link of the chain; null = the root.")
    srdf: str | None = Field(
        None,
        description="MoveIt SRDF, a path or a shipped name as urdf (panda/panda.srdf): its "
        "disable_collisions pairs, and the chain of `group`.",
    )
    group: str | None = Field(
        None, description="An SRDF group whose chain is planned (sets base_link and end_link)."
    )
    held_joints: dict[str, float] = Field(
        {},
        description="Values of movable joints off the planned chain (e.g. the Panda's "
        "fingers), rad or m; unlisted ones are held at 0, within their limits.",
    )
    self_collision: bool = Field(
        False,
        description="Also keep the arm's links apart (fcl), except the SRDF's disabled pairs "
        "or, without an SRDF, links joined by a joint.",
    )
    motion_noise: float = Field(1e-3, gt=0, description="Variance of m per joint, rad^2.")
    observation_noise: float = Field(1e-4, gt=0, description="Variance of n per joint, rad^2.")
    initial_covariance: float = Field(
        0.0, ge=0, description="Variance of the initial joint angles, rad^2."
    )
    state_weight: float = Field(10.0, gt=0, description="LQR state weight C (times I).")
    control_weight: float = Field(0.1, gt=0, description="LQR control weight D (times I).")
    control_limit: float = Field(0.1, gt=0, description="Each joint step clipped to +-, rad.")
    goal_tolerance: float = Field(0.05, gt=0, description="Goal reached within this, rad.")
    max_steps: int = Field(1500, gt=0, description="Steps before a rollout gives up.")
    check_spacing: float = Field(
        0.02, gt=0, description="Largest joint step between checked configurations on a motion."
    )

    @field_validator("urdf", "srdf")
    @classmethod
    def _relative_to_the_yaml(cls, value: str | None, info: ValidationInfo) -> str | None:
        """A file beside the YAML that names it wins over one of that name in the working
        directory or shipped with the package (read_urdf, read_srdf)."""
        base = (info.context or {}).get("base_dir")
        if value is None or base is None or Path(value).expanduser().is_absolute():
            return value if value is None else str(Path(value).expanduser())
        beside = Path(base) / value
        return str(beside.resolve()) if beside.is_file() else value


if TYPE_CHECKING:  # what the tagged union validates to
    RobotConfig = LinearRobotConfig | DubinsRobotConfig | ArmRobotConfig
else:
    RobotConfig = kind_union("linear", LinearRobotConfig, DubinsRobotConfig, ArmRobotConfig)


# How an execution ends, not what its steps meet: a model trained with other values still holds.
EXECUTION_ONLY = frozenset({"goal_tolerance", "max_steps"})


def _model_settings(config: RobotConfig) -> dict[str, object]:
    """The settings a model's distances depend on; a URDF or SRDF by file name, since a
    dataset records the path it was read from."""
    fields = config.model_dump(exclude=set(EXECUTION_ONLY))
    for name in ("urdf", "srdf"):
        if fields.get(name):
            fields[name] = Path(fields[name]).name
    return fields


def robot_differences(
    trained: RobotConfig, planned: RobotConfig
) -> list[tuple[str, object, object]]:
    """(field, trained value, planned value) for every setting a model's distances depend on
    (noise, controller, geometry; not EXECUTION_ONLY) that differs between the robot a model
    was trained for and a plan's robot of the same kind."""
    was, now = _model_settings(trained), _model_settings(planned)
    return [(name, was[name], now.get(name)) for name in was if was[name] != now.get(name)]

"""The config reference (docs/config.md), generated from the config models' fields and
descriptions.

Regenerate it with `python -m ccgp_torch.docs` (`make docs` does, before it builds the site).
"""

from __future__ import annotations

import sys
import types
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel

from ccgp_torch.config import (
    ArmRobotConfig,
    Box3Spec,
    CertifiedValidatorConfig,
    CollectConfig,
    CylinderSpec,
    DenseValidatorConfig,
    DubinsRobotConfig,
    ExperimentConfig,
    ExperimentSize,
    GeometricValidatorConfig,
    LinearRobotConfig,
    MeshSpec,
    MoveItSceneConfig,
    PairSampling,
    PlanConfig,
    PlannerSpec,
    RandomObstacles,
    RandomScene,
    SceneConfig,
    Setup,
    ShgoValidatorConfig,
    TrainConfig,
    VerifyConfig,
    WorldConfig,
)
from ccgp_torch.files import atomic_write_text

START, END = "<!-- config-reference:start -->", "<!-- config-reference:end -->"


def _type_name(annotation: Any) -> str:
    """A short, readable name of a field's type for the config reference."""
    origin, args = get_origin(annotation), get_args(annotation)
    if origin is Literal:
        return " or ".join(repr(a) for a in args)
    if origin is Annotated:
        return _type_name(args[0])
    if origin in (Union, types.UnionType):
        return " or ".join(_type_name(a) for a in args)
    if origin is tuple:
        return "[" + ", ".join("..." if a is Ellipsis else _type_name(a) for a in args) + "]"
    if annotation is type(None):
        return "null"
    return getattr(annotation, "__name__", str(annotation))


def reference_markdown() -> str:
    """The config reference (docs/config.md), generated from the models' fields and descriptions."""
    sections: list[tuple[str, type[BaseModel]]] = [
        ("World YAML (`configs/worlds/`)", WorldConfig),
        ("Random obstacles (`random:` in a world)", RandomObstacles),
        ("Mesh obstacle (`{type: mesh, ...}` in `obstacles:`)", MeshSpec),
        ("Linear robot (`robot:` in a collect config)", LinearRobotConfig),
        ("Dubins car (`robot: {kind: dubins, ...}`)", DubinsRobotConfig),
        ("3D scene (`kind: scene` world YAML, for arms)", SceneConfig),
        ("Box of a scene (`{type: box, ...}` in `obstacles:`)", Box3Spec),
        ("Cylinder of a scene (`{type: cylinder, ...}` in `obstacles:`)", CylinderSpec),
        ("MoveIt planning scene (`kind: moveit` world YAML, for arms)", MoveItSceneConfig),
        ("Random obstacles of a scene (`random:` in a scene)", RandomScene),
        ("Arm (`robot: {kind: arm, ...}`)", ArmRobotConfig),
        ("Collect (`configs/collect/`)", CollectConfig),
        ("Train (`configs/train/`)", TrainConfig),
        ("Certified validator (`validator:` in a plan config)", CertifiedValidatorConfig),
        ("Dense validator (`validator:` in a plan config)", DenseValidatorConfig),
        ("SHGO validator (`validator:` in a plan config)", ShgoValidatorConfig),
        ("Geometric validator (`validator:` in a plan config)", GeometricValidatorConfig),
        ("Plan (`configs/plan/`)", PlanConfig),
        ("Verification by execution (`verify:` in a plan config or planner)", VerifyConfig),
        ("Experiment (`configs/experiments/`)", ExperimentConfig),
        ("A planner of an experiment (`planners:`)", PlannerSpec),
        ("An experiment's size (`full:`, `quick:`)", ExperimentSize),
        ("A setup of an experiment (`setups:`)", Setup),
        ("Start/goal sampling of an experiment (`pair_sampling:`)", PairSampling),
    ]
    out = []
    for title, model in sections:
        out += [f"## {title}", "", "| field | type | default | meaning |", "|---|---|---|---|"]
        for name, info in model.model_fields.items():
            default = "required" if info.is_required() else f"`{info.get_default()!r}`"
            if isinstance(info.get_default(), BaseModel):
                default = "(table above)"
            doc = (info.description or "").replace("|", "\\|")
            out.append(f"| `{name}` | `{_type_name(info.annotation)}` | {default} | {doc} |")
        out.append("")
    return "\n".join(out)


def update_reference(path: Path) -> None:
    """Rewrite the generated part of `path` (between START and END)."""
    text = path.read_text()
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    atomic_write_text(path, f"{head}{START}\n{reference_markdown()}\n{END}{tail}")


if __name__ == "__main__":
    update_reference(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/config.md"))

"""Config primitives every schema builds on: the frozen base model, paths relative to their YAML
file, unions told apart by `kind`, and `default` (the schema's default of a field, so code
that needs one reads it from the one place it is written)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Tag,
    ValidationInfo,
)

FORMAT_VERSION: Literal[1] = 1
# Defaults that several schemas share, written once (code beneath reads them with `default`).
WAYPOINT_SPACING = 0.5  # m between the waypoints a tracker follows
GOAL_THRESHOLD = 0.05  # m, the goal region's radius


class Frozen(BaseModel):
    """Base of all config models: immutable, unknown keys rejected, no NaN or infinite numbers
    (a world with a NaN coordinate would otherwise be collected and then blamed on its data)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


def _resolve_path(value: Path | None, info: ValidationInfo) -> Path | None:
    """Resolve a relative path against the directory of the YAML file that names it."""
    base = (info.context or {}).get("base_dir")
    if value is None:
        return None
    value = value.expanduser()
    if base is not None and not value.is_absolute():
        value = Path(base) / value
    return value.resolve() if base is not None else value


def kind_union(default: str, *models: type[BaseModel]) -> Any:
    """A union of config models told apart by their `kind` field, where a mapping without one
    is the `default` kind (so `--set robot.motion_noise=0.2` works on a config that names no
    robot, as its default robot is that kind)."""

    def kind_of(value: Any) -> str | None:
        return (
            value.get("kind", default) if isinstance(value, dict) else getattr(value, "kind", None)
        )

    tagged = tuple(Annotated[m, Tag(m.model_fields["kind"].default)] for m in models)
    return Annotated[Union[tagged], Discriminator(kind_of)]  # noqa: UP007 (a runtime tuple)


def default(model: type[BaseModel], name: str) -> Any:
    """The schema's default of `model`'s field `name`: code that needs a default (a function's
    keyword argument) reads it here, so that every default is written once, in the schema."""
    return model.model_fields[name].default

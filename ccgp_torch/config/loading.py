"""The one loader of YAML files: overrides, validation errors that name file and field, dumps."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from ccgp_torch.config.worlds import MoveItSceneConfig, SceneConfig, WorldConfig
from ccgp_torch.errors import ConfigError

Model = TypeVar("Model", bound=BaseModel)


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split `a.b=value` into (["a", "b"], value), the value parsed as YAML."""
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise ConfigError(f"--set {text!r}: expected key=value, e.g. --set delta=0.01")
    try:
        value = yaml.safe_load(raw) if raw else ""
    except yaml.YAMLError as exc:
        raise ConfigError(f"--set {text!r}: the value is not valid YAML ({exc})") from None
    return key.split("."), value


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Return a copy of `data` with each `a.b=value` override set (validated later)."""
    data = dict(data)
    for text in overrides:
        keys, value = parse_override(text)
        node = data
        for key in keys[:-1]:
            child = node.get(key)
            child = dict(child) if isinstance(child, dict) else {}
            node[key] = child
            node = child
        node[keys[-1]] = value
    return data


def _as_written(data: Any, loc: tuple) -> str:
    """A pydantic error location as the user wrote the key: without the tags pydantic adds for
    a discriminated union (validator.certified.spacing -> validator.spacing)."""
    keys, node = [], data
    for i, part in enumerate(loc):
        in_dict = isinstance(node, dict) and part in node
        in_list = isinstance(node, list | tuple) and isinstance(part, int) and part < len(node)
        if in_dict or in_list:
            node = node[part]
        elif i < len(loc) - 1:  # a union's tag (the last part may be a missing field)
            continue
        keys.append(str(part))
    return ".".join(keys) or "(top level)"


def _validation_error(path: Path | str, data: Any, exc: ValidationError) -> ConfigError:
    lines, fields = [f"{path}: invalid configuration"], []
    for err in exc.errors():
        field = _as_written(data, err["loc"])
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown field (check its spelling; see the config reference, docs/config.md)"
        elif "input" in err and err["type"] != "missing" and err["loc"]:
            msg = f"{msg} (got {err['input']!r})"
        lines.append(f"  field '{field}': {msg}")
        fields.append((field, msg))
    one = fields[0] if len(fields) == 1 else (None, None)
    return ConfigError("\n".join(lines), *one)


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping, or raise ConfigError naming the file."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of fields, got {type(data).__name__}")
    return data


def validate_config(
    model: type[Model], data: dict[str, Any], source: Path | str, base_dir: Path | None
) -> Model:
    """Validate a mapping against a config model; errors name the source and the field."""
    try:
        return model.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as exc:
        raise _validation_error(source, data, exc) from None


def replace_fields(config: Model, source: str, **changes: Any) -> Model:
    """A copy of `config` with `changes`, validated again (pydantic's `model_copy` does not
    validate); an error names `source` and the field."""
    return validate_config(type(config), config.model_dump() | changes, source, None)


def load_config(model: type[Model], path: Path | str, overrides: Sequence[str] = ()) -> Model:
    """Read a YAML file, apply `--set` overrides, and validate it against `model`."""
    path = Path(path)
    data = apply_overrides(read_yaml(path), list(overrides))
    return validate_config(model, data, path, path.resolve().parent)


def load_world_config(path: Path | str) -> WorldConfig | SceneConfig | MoveItSceneConfig:
    """Read and validate a world YAML file: a 2D world, a 3D scene (`kind: scene`), or a
    MoveIt planning scene (`kind: moveit`)."""
    path = Path(path)
    kind = read_yaml(path).get("kind")
    if kind == "scene":
        return load_config(SceneConfig, path)
    if kind == "moveit":
        return load_config(MoveItSceneConfig, path)
    return load_config(WorldConfig, path)


def dump_config(config: BaseModel) -> str:
    """The resolved config as YAML, as written into every run directory."""
    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)

"""Atomic file writes (a reader never sees a half-written dataset, checkpoint or report) and
the checked reads of the meta.json and safetensors files they write."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from ccgp_torch.errors import CcgpError

Schema = TypeVar("Schema", bound=BaseModel)


def atomic_write_bytes(path: Path | str, data: bytes) -> None:
    """Write `data` to a temp file beside `path`, fsync it, then rename it over `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; the result is an ordinary file
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path | str, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def display_path(path: Path) -> str:
    """`path` relative to the working directory when it lies below it (as a user typed it, and
    the same in every clone), else absolute."""
    path = Path(path).resolve()
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def strict_json(obj: Any) -> Any:
    """`obj` with every NaN or infinite float replaced by None, the null that JSON has (Python's
    json module would write NaN, which strict parsers reject)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict_json(v) for v in obj]
    return obj


def atomic_write_json(path: Path | str, obj: Any) -> None:
    """Write `obj` as strict JSON (non-finite numbers as null)."""
    text = json.dumps(strict_json(obj), indent=2, sort_keys=True, allow_nan=False)
    atomic_write_text(path, text + "\n")


def meta_format(directory: Path | str) -> str | None:
    """The `format` DIR/meta.json declares (a dataset, scene set or checkpoint), or None when
    there is no readable meta.json with one."""
    try:
        meta = json.loads((Path(directory) / "meta.json").read_text())
    except (OSError, ValueError):
        return None
    return meta.get("format") if isinstance(meta, dict) else None


def read_meta_json(
    directory: Path, error: type[CcgpError], fmt: str, version: int, what: str, remedy: str
) -> dict[str, Any]:
    """Read DIR/meta.json of a `fmt` directory at format `version`, or raise `error`.

    Each message names the file and the field, and ends with `remedy` (what to run instead).
    """
    path = directory / "meta.json"
    if not directory.is_dir():
        raise error(f"{directory}: no such {what} directory ({remedy})")
    try:
        meta = json.loads(path.read_text())
    except FileNotFoundError:
        raise error(f"{path}: missing; {directory} is not a complete {what} ({remedy})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{path}: not valid JSON ({exc}); {remedy}") from None
    if not isinstance(meta, dict) or meta.get("format") != fmt:
        raise error(f"{path}: not a ccgp_torch {what} (field 'format' is not '{fmt}')")
    if meta.get("format_version") != version:
        raise error(
            f"{path}: field 'format_version' is {meta.get('format_version')!r}; this version of "
            f"ccgp_torch reads version {version}: {remedy}"
        )
    return meta


def validate_meta(
    schema: type[Schema], values: dict[str, Any], path: Path, error: type[CcgpError]
) -> Schema:
    """`values` (a meta.json's) validated by `schema`, or `error` naming the file, the first
    bad field and, where there was one, the value found."""
    try:
        return schema.model_validate(values)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "(top level)"
        got = f" (got {err['input']!r})" if err["type"] != "missing" and err["loc"] else ""
        raise error(f"{path}: field '{field}': {err['msg']}{got}") from None


def read_safetensors(path: Path, error: type[CcgpError], what: str) -> dict[str, Any]:
    """Load a safetensors file (never a pickle), or raise `error` naming the file."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    try:
        return load_file(str(path))
    except FileNotFoundError:
        raise error(f"{path}: missing; {what}") from None
    except (OSError, SafetensorError, ValueError) as exc:
        raise error(f"{path}: not a readable safetensors file ({exc})") from None

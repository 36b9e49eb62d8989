"""Scene sets: many worlds drawn by one world file's generator, for one model of them all.

A collect config with `scenes: N` collects in the N worlds that its world file's `random:`
generator draws with seeds seed, seed + 1, ..., seed + N - 1: one dataset per scene under the
output directory (scene-<seed>/, each as `ccgp collect` writes one, with its world's resolved
config in its meta.json, so that the dataset says where it was collected without a world file),
and its own meta.json listing them once every scene is complete. `ccgp train --data DIR`
pools them into a model whose inputs are the same function of any world (feature_map:
clearances), and holds out whole scenes, so that its conformal quantiles speak of a scene it
never saw.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ccgp_torch.config import WorldConfig
from ccgp_torch.data import Dataset, read_dataset
from ccgp_torch.errors import CcgpError, ConfigError, DataError
from ccgp_torch.files import atomic_write_json, meta_format, read_meta_json
from ccgp_torch.worlds import Scene, World, load_world

SCENES_FORMAT = "ccgp_scenes"
SCENES_VERSION = 1
INDEX = "meta.json"  # of the scene set's directory (the name files.read_meta_json reads)


@dataclass(frozen=True)
class SceneData:
    """One scene of a set: its dataset and the world it was collected in."""

    data: Dataset
    world: World | Scene
    directory: Path


def scene_configs(config: WorldConfig, count: int, path: Path) -> list[WorldConfig]:
    """The `count` worlds that the generator of `config` (read from `path`) draws with its seed,
    its seed + 1, ...

    Raises:
        ConfigError: a world without a `random:` generator.
    """
    if config.random is None:
        raise ConfigError(
            f"{path}: field 'random': collect's `scenes` redraws the world's random obstacles "
            "with other seeds; this world has none (add a `random:` generator, or set scenes: 0)",
            "scenes",
        )
    first = config.random.seed
    return [
        config.model_copy(update={"random": config.random.model_copy(update={"seed": s})})
        for s in range(first, first + count)
    ]


def scene_directory(config: WorldConfig) -> str:
    assert config.random is not None
    return f"scene-{config.random.seed:05d}"


def write_scene_index(directory: Path, names: list[str]) -> None:
    """DIR/meta.json of a scene set: its format and its scenes' directories (written last)."""
    index = {"format": SCENES_FORMAT, "format_version": SCENES_VERSION, "scenes": names}
    atomic_write_json(directory / INDEX, index)


def is_scene_set(directory: Path | str) -> bool:
    """Whether `directory` holds a scene set (its meta.json says so) rather than one dataset."""
    return meta_format(directory) == SCENES_FORMAT


def read_scenes(directory: Path | str) -> list[SceneData]:
    """Every scene of the set in `directory` (read_scene).

    Raises:
        DataError: not a scene set, or a scene's (read_scene).
    """
    directory = Path(directory)
    remedy = "collect with `scenes: N` in the collect config"
    index = read_meta_json(directory, DataError, SCENES_FORMAT, SCENES_VERSION, "scene set", remedy)
    names = index.get("scenes")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise DataError(f"{directory}/{INDEX}: field 'scenes' must list the scenes' directories")
    return [read_scene(directory / Path(name).name) for name in names]  # never leave the set


def read_scene(directory: Path) -> SceneData:
    """A dataset with the world it was collected in: its recorded world config (a scene's),
    else the world file it names, checked against the hash the collection recorded.

    Raises:
        DataError: a world that does not load or is not the one its data were collected in.
    """
    data = read_dataset(directory)
    if data.meta.world_config is not None:
        world: World | Scene = World.from_config(WorldConfig.model_validate(data.meta.world_config))
    else:
        try:
            world = load_world(data.meta.world or "")
        except (CcgpError, OSError) as exc:
            raise DataError(
                f"{directory}/meta.json: field 'world': pooling datasets needs each one's world; "
                f"{data.meta.world!r} does not load ({exc}); run train where it was collected"
            ) from None
    if world.content_hash() != data.meta.world_hash:
        raise DataError(
            f"{directory}/meta.json: field 'world_hash': its world does not rebuild the one its "
            "data were collected in (the world file or its generator changed): recollect"
        )
    return SceneData(data, world, directory)

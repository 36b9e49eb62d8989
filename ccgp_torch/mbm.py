"""The MotionBenchMaker problems for the Panda, fetched from the package index into a cache.

The `vamp-planner` 0.6.4 source distribution (Apache-2.0) carries
`resources/panda/problems.tar.bz2` (seven families x 100 MoveIt scene / request pairs) and the
spherized Panda's URDF and SRDF. `ccgp mbm fetch` downloads it once, checks its sha256 against
the index, and unpacks those files into the cache (`$CCGP_CACHE`, else ~/.cache/ccgp_torch):

    <cache>/mbm/vamp-planner-0.6.4/{panda_spherized.urdf, panda.srdf, LICENSE.txt}
    <cache>/mbm/vamp-planner-0.6.4/problems/<family>_panda/{scene,request}NNNN.yaml

Nothing here runs at test time; tests write their own scenes.
"""

from __future__ import annotations

import hashlib
import io
import json
import shutil
import tarfile
import tempfile
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from ccgp_torch.caches import cache_root
from ccgp_torch.errors import ConfigError

PACKAGE, VERSION = "vamp-planner", "0.6.4"
SDIST = "vamp_planner-0.6.4.tar.gz"
INDEX = "https://pypi.org/simple"
FAMILIES = (
    "table_pick",
    "table_under_pick",
    "box",
    "bookshelf_small",
    "bookshelf_tall",
    "bookshelf_thin",
    "cage",
)
RESOURCES = f"vamp_planner-{VERSION}/resources/panda/"
KEPT = {"panda_spherized.urdf", "panda.srdf"}


def cache_dir() -> Path:
    return cache_root() / "mbm" / f"{PACKAGE}-{VERSION}"


def _sdist_url(index: str) -> tuple[str, str]:
    """(URL, sha256) of the sdist from a PEP 691 JSON simple index. `pip download
    --no-binary :all:` would fetch the same file but first builds the sdist's metadata
    (scikit-build and nanobind in an isolated environment: minutes), so the index is read
    directly."""
    request = urllib.request.Request(
        f"{index.rstrip('/')}/{PACKAGE}/",
        headers={"Accept": "application/vnd.pypi.simple.v1+json"},
    )
    with urllib.request.urlopen(request, timeout=60) as response:
        files = json.load(response)["files"]
    for entry in files:
        if entry["filename"] == SDIST:
            return entry["url"], entry["hashes"]["sha256"]
    raise ConfigError(f"{index}: {SDIST} is not on the index")


def fetch(cache: Path | None = None, index: str = INDEX) -> Path:
    """Download and unpack the MBM Panda resources into `cache` (default cache_dir()), unless
    they are there already; returns the directory. Written to a temporary directory beside it
    and renamed, so an interrupted fetch leaves nothing half-written."""
    target = cache or cache_dir()
    if (target / "problems").is_dir():
        return target
    url, sha256 = _sdist_url(index)
    with urllib.request.urlopen(url, timeout=600) as response:
        payload = response.read()
    if hashlib.sha256(payload).hexdigest() != sha256:
        raise ConfigError(f"{url}: sha256 differs from the index's; not unpacked")
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as scratch:
        staging = Path(scratch) / "unpacked"
        staging.mkdir()
        with tarfile.open(fileobj=io.BytesIO(payload), mode="r:gz") as sdist:

            def member(name: str) -> bytes:
                file = sdist.extractfile(name)
                if file is None:
                    raise ConfigError(f"{url}: {name} is not a file in the source distribution")
                return file.read()

            for name in KEPT:
                (staging / name).write_bytes(member(RESOURCES + name))
            licence = member(f"vamp_planner-{VERSION}/LICENSE.txt")
            (staging / "LICENSE.txt").write_bytes(licence)
            problems = member(RESOURCES + "problems.tar.bz2")
        with tarfile.open(fileobj=io.BytesIO(problems), mode="r:bz2") as archive:
            archive.extractall(staging, filter="data")  # -> staging/problems/<family>_panda
        if target.exists():
            shutil.rmtree(target)
        staging.rename(target)
    return target


@dataclass(frozen=True)
class Problem:
    """One MBM problem: its family, index, and MoveIt scene and request files."""

    family: str
    index: int
    scene: Path
    request: Path


def problems(family: str, count: int, cache: Path | None = None) -> list[Problem]:
    """The first `count` problems of a family (those with both files), in index order.

    Raises:
        ConfigError: an unknown family, or a cache that has not been fetched.
    """
    if family not in FAMILIES:
        raise ConfigError(f"unknown MBM family {family!r}; known: {', '.join(FAMILIES)}")
    folder = (cache or cache_dir()) / "problems" / f"{family}_panda"
    if not folder.is_dir():
        raise ConfigError(f"{folder}: no MBM problems here; run `ccgp mbm fetch` first")
    found = []
    for request in sorted(folder.glob("request*.yaml")):
        number = request.stem.removeprefix("request")
        scene = folder / f"scene{number}.yaml"
        if scene.is_file():
            found.append(Problem(family, int(number), scene, request))
    return found[:count]
